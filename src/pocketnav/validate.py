"""``pocketnav validate``: every real-data check of the project on whatever known datasets a folder holds.

For each known dataset name (:data:`KNOWN_DATASETS`) whose folder ``DATA/<name>`` exists, the
dataset's module :mod:`pocketnav.datasets.<name>` runs its ``validate(root) -> dict`` (each module
discovers the scenes / walks / subjects / trials present, so any subset or superset of the shared
layout works) and, when it has one, ``figures(result, out_dir)``. The datasets run in parallel as
tasks of the batch engine (:func:`pocketnav.batch.map_tasks`: ``jobs`` worker processes of a Dask
LocalCluster, default 2; a worker that dies has its dataset retried). A dataset whose module is not installed is reported as
``"no-check"``; one whose check raises is reported as ``"error"`` with the message (the others still
run). The output folder is built in a temporary sibling and moved into place only when complete
(:func:`pocketnav.csvio.atomic_dir`)::

    OUT/validation.json    the results (structure in docs/validation.md)
    OUT/report.md          summary tables + figures (relative links)
    OUT/report.html        the same, self-contained (figures embedded)
    OUT/figures/*.png      per-dataset figures

``validation.json``::

    {"format": "pocketnav-validation", "format_version": 1, "version": "<pocketnav version>",
     "code": {"git_commit", "local_changes"}, "created_utc": "...", "inputs": {"data_dir", "datasets_found", "datasets_absent",
     "ignored_folders", "files": {name: {"n_files", "n_bytes"}}}, "config": {"jobs", "datasets"},
     "datasets": {name: {"status": "ok" | "error" | "no-check", "root", "elapsed_s",
                         "summary": {...}, "units": {unit_id: {metrics}}, "error": str | null,
                         "figures": ["figures/....png"], "extra": {other top-level keys}}},
     "timing": {"total_s", "per_dataset_s"}}

Numbers are plain JSON (NaN and infinities become ``null``).
"""

from __future__ import annotations

import importlib
import inspect
import json
import math
import os
import time
import traceback
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.csvio import atomic_dir
from pocketnav.errors import ConfigError, InputError, PocketnavError
from pocketnav.outputs import check_output_dir
from pocketnav.report import render

KNOWN_DATASETS = ("oxford_steps", "sp_sw_har", "rtt_hku", "ble_tetam", "ipin2023")
"""Dataset folder names (as in ``shared/data``), each checked by ``pocketnav.datasets.<name>``."""

FORMAT_NAME = "pocketnav-validation"
FORMAT_VERSION = 1

WHAT = {
    "oxford_steps": "step counts of the pocket IMU block against foot switches",
    "sp_sw_har": "pocket placements, steps while walking / none while seated, heading over turns",
    "rtt_hku": "WiFi path-loss vs GMM ranging and WLS positions against ground truth",
    "ble_tetam": "BLE ranging and WLS fixes of a moving beacon against ground truth",
    "ipin2023": "BLE ranging + WLS against the POSI landmarks, hand-held PDR between landmarks",
}


# ------------------------------------------------------------------------------------ helpers


def to_json(obj: Any) -> Any:
    """JSON-ready copy: numpy scalars/arrays to Python, NaN/inf to None, Paths to str."""
    if isinstance(obj, dict):
        return {str(k): to_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_json(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, str):
        return obj
    return repr(obj)


def code_revision() -> dict[str, Any]:
    """The git commit of the package source and whether it has local changes (best effort)."""
    import subprocess

    src = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(src), "status", "--porcelain", "--", "."],
                               capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return {"git_commit": None, "local_changes": None}
    return {"git_commit": rev or None, "local_changes": bool(dirty.strip())}


def find_datasets(data_dir: str | Path, names: tuple[str, ...] | None = None) -> dict[str, Path]:
    """The known dataset folders present under ``data_dir`` (``{name: path}``, in known order)."""
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise InputError("data folder not found", data_dir)
    want = KNOWN_DATASETS if names is None else names
    unknown = [n for n in want if n not in KNOWN_DATASETS]
    if unknown:
        raise ConfigError(f"unknown dataset(s) {unknown}; known: {list(KNOWN_DATASETS)}")
    return {n: data_dir / n for n in want if (data_dir / n).is_dir()}


def _inventory(root: Path) -> dict[str, int]:
    n = b = 0
    for dirpath, _, files in os.walk(root, followlinks=True):
        for f in files:
            n += 1
            try:
                b += os.stat(os.path.join(dirpath, f)).st_size
            except OSError:
                pass
    return {"n_files": n, "n_bytes": b}


def run_dataset(name: str, root: str | Path, fig_dir: str | Path | None) -> dict[str, Any]:
    """Run one dataset's check (and figures); never raises: failures become ``status="error"``."""
    root = Path(root)
    t0 = time.perf_counter()
    entry: dict[str, Any] = {"status": "ok", "root": str(root), "what": WHAT.get(name, ""),
                             "summary": {}, "units": {}, "error": None, "figures": [],
                             "extra": {}}
    try:
        mod = importlib.import_module(f"pocketnav.datasets.{name}")
    except Exception as exc:  # a module that is absent is "no-check"; one that breaks is "error"
        absent = isinstance(exc, ModuleNotFoundError) and exc.name == f"pocketnav.datasets.{name}"
        entry.update(status="no-check" if absent else "error",
                     error=f"pocketnav.datasets.{name} is not installed" if absent
                     else f"importing pocketnav.datasets.{name}: {type(exc).__name__}: {exc}")
        entry["elapsed_s"] = time.perf_counter() - t0
        return entry
    try:
        res = mod.validate(root)
        if not isinstance(res, dict) or "units" not in res:
            raise TypeError(f"{name}.validate returned {type(res).__name__} without 'units'")
        entry["summary"] = res.get("summary", {})
        entry["units"] = res.get("units", {})
        entry["extra"] = {k: v for k, v in res.items() if k not in ("summary", "units", "dataset")}
    except PocketnavError as exc:
        entry.update(status="error", error=str(exc))
    except Exception as exc:  # a check's bug must not sink the other datasets' report
        entry.update(status="error", error=f"{type(exc).__name__}: {exc}",
                     traceback=traceback.format_exc(limit=8))
    entry["check_s"] = time.perf_counter() - t0
    if fig_dir is not None and entry["status"] == "ok":
        fig_dir = Path(fig_dir)
        try:
            paths = _figures(name, mod, res, root, fig_dir)
            entry["figures"] = [f"figures/{Path(p).name}" for p in paths]
        except Exception as exc:  # figures are a courtesy: record, do not fail the check
            entry["figure_error"] = f"{type(exc).__name__}: {exc}"
    entry["elapsed_s"] = time.perf_counter() - t0
    return to_json(entry)


def _figures(name: str, mod: Any, res: dict[str, Any], root: Path, fig_dir: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    fig_dir.mkdir(parents=True, exist_ok=True)
    fn = getattr(mod, "figures", None)
    if fn is not None:
        kw = {"root": root} if "root" in inspect.signature(fn).parameters else {}
        return [Path(p) for p in fn(res, fig_dir, **kw)]
    return _generic_figures(name, to_json(res), fig_dir)


def _numeric_leaves(d: Any, prefix: str = "", depth: int = 2) -> dict[str, float]:
    out: dict[str, float] = {}
    if not isinstance(d, dict) or depth < 0:
        return out
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, bool):
            continue
        if isinstance(v, (int, float)) and v is not None and math.isfinite(float(v)):
            out[key] = float(v)
        elif isinstance(v, dict):
            out.update(_numeric_leaves(v, key + ".", depth - 1))
    return out


def _generic_figures(name: str, res: dict[str, Any], fig_dir: Path) -> list[Path]:
    """Figures for a dataset module without its own ``figures``: its headline metrics per unit."""
    import matplotlib.pyplot as plt

    units = res.get("units", {})
    if not units:
        return []
    paths: list[Path] = []
    if name == "oxford_steps" and all("n_steps" in u for u in units.values()):
        ids = list(units)
        fig, ax = plt.subplots(figsize=(7, 3.5))
        x = np.arange(len(ids))
        ax.bar(x - 0.2, [units[i]["n_true_steps"] for i in ids], 0.4, label="foot switches")
        ax.bar(x + 0.2, [units[i]["n_steps"] for i in ids], 0.4, label="pocket IMU")
        for xi, i in zip(x, ids, strict=True):
            ax.annotate(f"{100 * units[i]['count_error']:+.1f} %", (xi, units[i]["n_steps"]),
                        ha="center", va="bottom", fontsize=8)
        ax.set_xticks(x, [i.split("/")[-1] for i in ids], rotation=15, fontsize=7)
        ax.set_ylabel("steps")
        ax.set_title("oxford_steps: step counts per walk", fontsize=9)
        ax.legend(fontsize=8)
        fig.tight_layout()
        p = fig_dir / "validation_oxford_steps_counts.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        return [p]
    per = res.get("summary", {}).get("per_placement")
    if name == "sp_sw_har" and isinstance(per, dict) and per:
        keys = [k for k in ("share_pass", "share_steps_ok", "share_cadence_ok", "share_seated_ok",
                            "share_turns_ok") if all(k in v for v in per.values())]
        fig, ax = plt.subplots(figsize=(8, 3.5))
        x = np.arange(len(per))
        w = 0.8 / max(len(keys), 1)
        for j, k in enumerate(keys):
            ax.bar(x + (j - (len(keys) - 1) / 2) * w, [v[k] or 0.0 for v in per.values()], w,
                   label=k.replace("share_", ""))
        ax.set_xticks(x, [f"{pl} (n={v.get('n')})" for pl, v in per.items()], fontsize=8)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("share of executions")
        ax.set_title("sp_sw_har: checks passed per pocket placement", fontsize=9)
        ax.legend(fontsize=7, ncol=len(keys))
        fig.tight_layout()
        p = fig_dir / "validation_sp_sw_har_placements.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
        return paths
    # any other dataset: every error-like metric (rmse / p90 / error) per unit
    leaves = {u: _numeric_leaves(v) for u, v in units.items() if isinstance(v, dict)}
    keys = sorted({k for lv in leaves.values() for k in lv
                   if any(s in k.lower() for s in ("rmse", "p90", "error"))})[:8]
    if not keys:
        return []
    ids = list(leaves)
    fig, ax = plt.subplots(figsize=(max(6, 0.6 * len(ids) + 3), 3.8))
    x = np.arange(len(ids))
    w = 0.8 / len(keys)
    for j, k in enumerate(keys):
        ax.bar(x + (j - (len(keys) - 1) / 2) * w, [leaves[i].get(k, np.nan) for i in ids], w,
               label=k)
    ax.set_xticks(x, ids, rotation=30, ha="right", fontsize=7)
    ax.set_ylabel("m")
    ax.set_title(f"{name}: error metrics per unit (m)", fontsize=9)
    ax.legend(fontsize=6)
    fig.tight_layout()
    p = fig_dir / f"validation_{name}_metrics.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return [p]


# --------------------------------------------------------------------------------- the report


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        s = ", ".join(_fmt(x) for x in v[:8])
        return s + (", ..." if len(v) > 8 else "")
    if isinstance(v, dict):
        return "; ".join(f"{k}: {_fmt(x)}" for k, x in list(v.items())[:6])
    return str(v)


def _flat(d: dict[str, Any], prefix: str = "", depth: int = 1) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict) and depth > 0:
            out.update(_flat(v, f"{prefix}{k}.", depth - 1))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _unit_columns(name: str, units: dict[str, Any], max_cols: int = 9) -> list[str]:
    """The module's ``REPORT_COLUMNS`` when it declares them, else the first scalar metrics."""
    try:
        declared = getattr(importlib.import_module(f"pocketnav.datasets.{name}"),
                           "REPORT_COLUMNS", None)
    except Exception:  # noqa: BLE001 - an unimportable module already shows as an error entry
        declared = None
    if declared:
        return list(declared)
    flat = [_flat(u, depth=2) if isinstance(u, dict) else {} for u in units.values()]
    cols: list[str] = []
    for f in flat:
        for k, v in f.items():
            if k not in cols and (isinstance(v, (int, float, bool)) or v is None) \
                    and "line_counts" not in k:
                cols.append(k)
    prio = [c for c in cols if any(s in c for s in ("pass", "rmse", "p90", "error", "n_steps",
                                                    "count", "share", "cadence", "placement"))]
    rest = [c for c in cols if c not in prio]
    return (prio + rest)[:max_cols]


def _tables(doc: dict[str, Any]) -> list[render.Block]:
    """The report as a list of blocks (:mod:`pocketnav.report.render`)."""
    blocks: list[render.Block] = [("h", 1, "pocketnav validation on real recordings")]
    inp = doc["inputs"]
    blocks.append(("p", f"pocketnav {doc['version']}, created {doc['created_utc']}, data "
                        f"{inp['data_dir']}; total {doc['timing']['total_s']:.1f} s with "
                        f"{doc['config']['jobs']} worker(s)."))
    rows = []
    for name, e in doc["datasets"].items():
        rows.append([name, e["status"], str(len(e.get("units") or {})),
                     f"{e.get('elapsed_s', 0.0):.1f}", e.get("what", ""),
                     e.get("error") or ""])
    blocks.append(("table", ["dataset", "status", "units", "time (s)", "checks", "error"], rows))
    if inp.get("datasets_absent"):
        blocks.append(("p", "Not found under the data folder (not checked): "
                            + ", ".join(inp["datasets_absent"]) + "."))
    for name, e in doc["datasets"].items():
        blocks.append(("h", 2, f"{name}: {e['status']}"))
        if e.get("what"):
            blocks.append(("p", e["what"] + "."))
        if e.get("error"):
            blocks.append(("p", f"Error: {e['error']}"))
        summ = _flat(e.get("summary") or {}, depth=4)
        if summ:
            blocks.append(("table", ["summary", "value"], [[k, _fmt(v)] for k, v in summ.items()]))
        units = e.get("units") or {}
        if units:
            cols = _unit_columns(name, units)
            rows = []
            for uid, u in units.items():
                f = _flat(u, depth=3) if isinstance(u, dict) else {}
                rows.append([uid] + [_fmt(f.get(c)) for c in cols])
            blocks.append(("table", ["unit"] + cols, rows))
        for fig in e.get("figures") or []:
            blocks.append(("img", fig, Path(fig).stem))
    return blocks


# ---------------------------------------------------------------------------------- the driver


def run_validation(
    data_dir: str | Path,
    out_dir: str | Path,
    jobs: int = 2,
    datasets: tuple[str, ...] | None = None,
    force: bool = False,
) -> dict[str, Any]:
    """Run every known dataset check found under ``data_dir`` and write the report to ``out_dir``.

    Parameters
    ----------
    data_dir : path
        Folder holding dataset folders named as in ``shared/data`` (any subset).
    out_dir : path
        Output folder; replaced atomically if it is empty or a previous validation report,
        refused otherwise unless ``force``.
    jobs : int
        Worker processes (1: run in this process).
    datasets : tuple of str, optional
        Restrict to these dataset names.
    force : bool
        Replace ``out_dir`` even if it is not a previous report.

    Returns
    -------
    dict
        The contents of ``validation.json``.

    Raises
    ------
    InputError
        Missing data folder, no known dataset in it, or an output folder that is not replaceable.
    """
    t0 = time.perf_counter()
    data_dir = Path(data_dir).resolve()
    out = Path(out_dir)
    if int(jobs) < 1:
        raise ConfigError(f"jobs must be >= 1, got {jobs!r}")
    found = find_datasets(data_dir, datasets)
    if not found:
        raise InputError(f"no known dataset folder ({', '.join(KNOWN_DATASETS)}) in the data "
                         "folder", data_dir)
    check_output_dir(out, [data_dir], force, legacy=("validation.json",))
    with atomic_dir(out, overwrite=True) as tmp:
        fig_dir = tmp / "figures"
        entries: dict[str, dict[str, Any]] = {}
        if int(jobs) == 1 or len(found) == 1:
            for name, root in found.items():
                entries[name] = run_dataset(name, root, fig_dir)
        else:
            # the largest checks first so the two workers finish together
            order = sorted(found, key=lambda n: -_inventory(found[n])["n_bytes"])
            from pocketnav.batch import Failed, map_tasks

            done = map_tasks(run_dataset, {n: (n, str(found[n]), str(fig_dir)) for n in order},
                             workers=min(int(jobs), len(found)))
            for n, res in done.items():
                if isinstance(res, Failed):  # the worker died (crash, out of memory) 3 times
                    res = {"status": "error", "root": str(found[n]), "what": WHAT.get(n, ""),
                           "summary": {}, "units": {}, "figures": [], "extra": {},
                           "error": f"worker failed: {res.reason}"}
                entries[n] = res
        doc: dict[str, Any] = {
            "format": FORMAT_NAME, "format_version": FORMAT_VERSION, "version": __version__,
            "code": code_revision(),
            "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "inputs": {"data_dir": str(data_dir), "datasets_found": list(found),
                       "datasets_absent": [n for n in (datasets or KNOWN_DATASETS)
                                           if n not in found],
                       "ignored_folders": sorted(p.name for p in data_dir.iterdir()
                                                 if p.is_dir() and p.name not in KNOWN_DATASETS),
                       "files": {n: _inventory(p) for n, p in found.items()}},
            "config": {"jobs": int(jobs), "datasets": list(datasets) if datasets else None},
            "datasets": {n: entries[n] for n in found},
        }
        doc["timing"] = {"total_s": time.perf_counter() - t0,
                         "per_dataset_s": {n: e.get("elapsed_s") for n, e in entries.items()}}
        doc = to_json(doc)
        (tmp / "validation.json").write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n",
                                             encoding="utf-8")
        blocks = _tables(doc)
        (tmp / "report.md").write_text(render.markdown(blocks), encoding="utf-8")
        (tmp / "report.html").write_text(render.html_page(blocks, "pocketnav validation", tmp),
                                         encoding="utf-8")
    return doc


def format_summary(doc: dict[str, Any]) -> str:
    """A few lines for the terminal."""
    lines = [f"validation of {doc['inputs']['data_dir']} in {doc['timing']['total_s']:.1f} s"]
    for name, e in doc["datasets"].items():
        lines.append(f"  {name:<13} {e['status']:<8} {len(e.get('units') or {}):>4} units "
                     f"{e.get('elapsed_s') or 0.0:7.1f} s" + (f"  {e['error']}" if e.get("error")
                                                              else ""))
    return "\n".join(lines)
