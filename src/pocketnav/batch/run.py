"""``pocketnav batch``: a spec's recordings as tasks on Dask, resumable, merged into one table.

``OUT/`` (layout in ``docs/batch.md``)::

    OUT/table.csv             one row per recording x walk x method (error rows for failures)
    OUT/summary.csv           per walk x method over the recordings: mean, std, min, max
    OUT/report.md             the summary, the counts and the error rows
    OUT/batch.json            spec, inputs, counts (run, reused, failed, retried), timing,
                              the kernels each worker compiled / loaded, scheduler memory
    OUT/model.json            the model of ``model.calibrate_on`` (when given)
    OUT/<recording>/          each recording's metrics, tracks, rows.json and manifest.json

``table.csv``, ``summary.csv`` and the recording folders depend only on the spec and its inputs
(not on the number of workers, the scheduler or the order tasks finish in). A second run on the
same ``OUT`` runs only the recordings that are not complete (:func:`pocketnav.batch.store.is_complete`).
"""

from __future__ import annotations

import json
import math
import shutil
import threading
import time
import uuid
from contextlib import nullcontext
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.batch.engine import Engine, Failed, Progress, kernels_cached, rss_mb
from pocketnav.batch.spec import BatchSpec, load_spec
from pocketnav.batch.store import (
    COLUMNS,
    ROWS,
    attempts,
    format_rows,
    is_complete,
    task_key,
)
from pocketnav.batch.tasks import (
    eval_walk,
    finish_sim,
    prepare_sim,
    run_file,
    sim_walk,
    sim_walks,
    tune_key,
    tuned_model,
)
from pocketnav.csvio import atomic_write_text, file_sha256
from pocketnav.errors import InputError
from pocketnav.outputs import MARKER, written_by_pocketnav

__all__ = ["run_batch", "summarize", "format_summary"]

FORMAT_NAME = "pocketnav-batch"
TUNE_ORDER = ("ekf_tc", "ekf", "ekf_hb")
"""The order a seed's grid searches are submitted in: the longest first (216 tightly-coupled
points, then the EKF's 384 and the heading-bias filter's 192 cheaper ones)."""


def _check_out(out: Path, spec: BatchSpec, force: bool) -> None:
    """OUT: new, empty, or an earlier batch of the same spec (resumed); another batch of another
    spec is replaced only with ``force``; anything else is refused."""
    if out.exists() and not out.is_dir():
        raise InputError("is a file, not a folder: choose another --out", out)
    if not out.is_dir() or not any(out.iterdir()):
        return
    if not written_by_pocketnav(out) or not (out / ".batch").is_dir():
        raise InputError("folder exists and is not a pocketnav batch output: refusing to write "
                         "into it (choose a new or empty --out)", out)
    try:
        prev = json.loads((out / ".batch" / "spec.json").read_text(encoding="utf-8"))["sha256"]
    except (OSError, ValueError, KeyError):
        prev = None
    if prev != spec.sha256:
        if not force:
            raise InputError("folder holds a batch of another spec: pass --force to replace it",
                             out)
        for p in out.iterdir():
            shutil.rmtree(p) if p.is_dir() else p.unlink()


def _model_sha(spec: BatchSpec) -> str | None:
    for k in ("file", "venue"):
        if spec.model.get(k):
            return file_sha256(spec.model[k])
    return None


def _inputs_sha(spec: BatchSpec) -> dict[str, str]:
    out: dict[str, str] = {}
    for r in spec.recordings:
        p = Path(r.path)
        if p.is_file():
            out[r.name] = file_sha256(p)
        elif p.is_dir():
            out[r.name] = task_key({str(q.relative_to(p)): file_sha256(q)
                                    for q in sorted(p.rglob("*")) if q.is_file()})
    return out


class _Memory:
    """Samples this process's RSS (the scheduler of a LocalCluster lives here) every 0.5 s."""

    def __init__(self) -> None:
        self.samples: list[float] = []
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            self.samples.append(rss_mb())
            self._stop.wait(0.5)

    def __enter__(self) -> _Memory:
        self._t.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._t.join()


def run_batch(spec_path: str | Path | BatchSpec, out: str | Path, scheduler: str = "local",
              workers: int = 2, force: bool = False, progress: bool = True,
              processes: bool = True, engine: Engine | None = None) -> dict[str, Any]:
    """Run a batch spec (module docstring); returns ``batch.json``'s content.

    Parameters
    ----------
    spec_path : path or BatchSpec
        The TOML spec (:mod:`pocketnav.batch.spec`) or one already parsed.
    out : path
        Output folder: new, empty, or an earlier run of the same spec (continued).
    scheduler : str
        ``"local"`` or a Dask scheduler address ``tcp://HOST:PORT``.
    workers : int
        LocalCluster worker processes.
    force : bool
        Replace an output folder holding a batch of another spec.
    progress : bool
        The progress line on stderr.
    processes : bool
        ``False``: the LocalCluster's workers are threads of this process.
    engine : Engine, optional
        An open engine to run on (``scheduler``, ``workers`` and ``processes`` are then ignored;
        the spec's ``retries`` is the engine's).
    """
    t0 = time.perf_counter()
    spec = spec_path if isinstance(spec_path, BatchSpec) else load_spec(spec_path)
    out = Path(out).resolve()
    inputs = [r.path for r in spec.recordings if r.kind == "file"]
    for p in inputs + [spec.model.get("file"), spec.model.get("venue")]:
        if p and (out == Path(p).resolve() or out in Path(p).resolve().parents):
            raise InputError("the output folder holds an input of the batch: choose another --out",
                             out)
    _check_out(out, spec, force)
    (out / ".batch").mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text(f"pocketnav {__version__}\n", encoding="utf-8")
    atomic_write_text(out / ".batch" / "spec.json", json.dumps(
        {"sha256": spec.sha256, "spec": spec.raw}, indent=1, default=str) + "\n")
    run_id = uuid.uuid4().hex
    # each input hashed once: the task keys and batch.json's inputs name the same content
    shas, msha = _inputs_sha(spec), _model_sha(spec)
    ctx, keys = _context(spec, out, run_id, shas, msha)
    recs = list(spec.recordings)
    todo = [r for r in recs if not is_complete(out / r.name, keys[r.name])]
    bar = Progress(len(recs), enabled=progress)
    bar.update(len(recs) - len(todo), reused=True)
    results: dict[str, dict[str, Any]] = {}
    kernels: dict[str, Any] = {}
    with _Memory() as mem:
        if todo:
            if spec.model.get("calibrate_on"):
                _calibrate(spec, out, ctx)
            with (nullcontext(engine) if engine is not None else
                  Engine(scheduler, workers, spec.retries, processes)) as eng:
                n = eng.n_workers
                first = 1 if len(todo) > 1 and n > 1 and not kernels_cached() else 0
                if first:  # one worker fills the kernel cache first (engine docstring)
                    results.update(_collect(eng, todo[:1], ctx, keys, bar, 1))
                results.update(_collect(eng, todo[first:], ctx, keys, bar, 4 * n + 4))
                kernels = eng.kernel_stats()
    rows: list[dict[str, Any]] = []
    for r in recs:
        if r.name in results:
            rows += results[r.name]["rows"]
        else:
            rows += json.loads((out / r.name / ROWS).read_text(encoding="utf-8"))
    counts = {"recordings": len(recs), "run": len(todo), "reused": len(recs) - len(todo),
              "failed": len({r["recording"] for r in rows if r["status"] == "error"}),
              "attempts": sum(attempts(out, r.name, run_id) for r in todo)}
    counts["retried"] = sum(1 for r in todo if attempts(out, r.name, run_id) > 1)
    summary = summarize(rows, spec)
    atomic_write_text(out / "table.csv", format_rows(rows))
    atomic_write_text(out / "summary.csv", _summary_csv(summary))
    doc = {"format": FORMAT_NAME, "version": __version__, "name": spec.name,
           "spec": {"file": spec.file, "sha256": spec.sha256, **spec.raw},
           "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
           "inputs": {"recordings": [r.to_dict() for r in recs], "sha256": shas,
                      "model_sha256": msha},
           "config": {"scheduler": scheduler, "workers": workers, "retries": spec.retries,
                      "methods": list(spec.methods), "evaluation": spec.evaluation},
           "counts": counts, "kernels": kernels,
           "scheduler_memory_mb": _memory(mem.samples),
           "timing": {"total_s": time.perf_counter() - t0}}
    atomic_write_text(out / "batch.json", json.dumps(doc, indent=1, default=str) + "\n")
    atomic_write_text(out / "report.md", _report(doc, rows, summary))
    return doc


def _memory(samples: list[float]) -> dict[str, Any]:
    """Peak, first, quarter-way and last RSS of this process over the run, and 20 samples."""
    if not samples:
        return {"peak": rss_mb(), "first": None, "quarter": None, "last": None, "trace": []}
    step = max(1, len(samples) // 20)
    return {"peak": max(samples), "first": samples[0], "quarter": samples[len(samples) // 4],
            "last": samples[-1], "trace": [round(v, 1) for v in samples[::step]]}


def _context(spec: BatchSpec, out: Path, run_id: str, shas: dict[str, str], msha: str | None
             ) -> tuple[dict[str, Any], dict[str, str]]:
    """What every task gets (kept small: it travels with each task), and the recordings' task
    keys (:func:`pocketnav.batch.store.task_key`) from the inputs' hashes (``shas``:
    :func:`_inputs_sha`, ``msha``: :func:`_model_sha`)."""
    cal = spec.model.get("calibrate_on")
    ctx: dict[str, Any] = {
        "out": str(out), "run_id": run_id, "methods": list(spec.methods),
        "evaluation": spec.evaluation, "figures": spec.figures,
        "keep_sessions": spec.keep_sessions, "tune": bool(spec.model.get("tune", True)),
        "calibration_walk": spec.model.get("calibration_walk", "calibration"),
        "model": spec.model.get("file") or (str(out / "model.json") if cal else None),
        "venue": spec.model.get("venue"),
        "model_sha256": msha,  # the workers' cache of the parsed model (tasks.spec_model)
    }
    base = {k: ctx[k] for k in ("methods", "evaluation", "figures", "keep_sessions", "tune",
                                "calibration_walk")}
    base["model"] = msha or (task_key({"calibrate_on": _cal_shas(cal)}) if cal else None)
    # the input's content, not where it lies: a moved data folder is still complete
    keys = {r.name: task_key({**base, **r.to_dict(), "path": None,
                                     "input": shas.get(r.name)})
                   for r in spec.recordings}
    if ctx["venue"]:
        from pocketnav.venue.io import site

        _, locs, _ = site([Path(r.path) for r in spec.recordings])
        ctx["ble_locations"] = locs
    return ctx, keys


def _cal_shas(paths: list[str]) -> list[str]:
    return [task_key({str(q.relative_to(p)): file_sha256(q) for q in sorted(Path(p).rglob("*"))
                      if q.is_file()}) for p in paths]


def _calibrate(spec: BatchSpec, out: Path, ctx: dict[str, Any]) -> None:
    """``model.calibrate_on``: one model for every recording, saved as ``OUT/model.json``."""
    from pocketnav.model import save_model
    from pocketnav.pipeline import calibrate_and_tune
    from pocketnav.readers import load_session

    sessions = [load_session(Path(p)) for p in spec.model["calibrate_on"]]
    model, _ = calibrate_and_tune(sessions, tune=ctx["tune"])
    save_model(model, out / "model.json")


def _collect(eng: Engine, todo: list[Any], ctx: dict[str, Any], keys: dict[str, str],
             bar: Progress, window: int) -> dict[str, dict[str, Any]]:
    """Run the recordings, at most ``window`` at a time (so the scheduler holds a bounded number
    of tasks however long the spec), earliest first (a killed batch leaves the tail unfinished);
    their results as they finish (a dead worker's task: its error row). Only the failed
    recordings' rows are kept: the client's memory does not grow with the spec."""
    paths = {r.name: r.path for r in todo}
    out: dict[str, dict[str, Any]] = {}
    thunks = (lambda r=r: _submit(eng, r, ctx, keys[r.name]) for r in todo)
    for key, res in eng.results(thunks, window):
        name = key.split("/", 1)[1]
        if isinstance(res, Failed):
            res = {"rows": [{"recording": name, "walk": "", "method": "", "status": "error",
                             "error": res.reason, "file": paths[name], "line": None}]}
        failed = any(r["status"] == "error" for r in res["rows"])
        if failed:  # a complete recording's rows are read back from its rows.json at the end
            out[name] = res
        bar.update(failed=failed)
    return out


def _submit(eng: Engine, r: Any, ctx: dict[str, Any], key: str) -> Any:
    """The tasks of one recording; the one to wait for."""
    d = {**r.to_dict(), "key": key}
    if r.kind == "file":
        return eng.submit(run_file, d, ctx, key=f"run/{r.name}")
    # the seeds' chains (simulate + calibrate, then the grid searches, the longest first) before
    # the rest (priority), so that no worker waits at the end for one seed's chain; the walks'
    # simulations, apart from the chain, fill in
    prep = eng.submit(prepare_sim, d, ctx, key=f"prepare/{r.name}", priority=2)
    if not ctx.get("model") and ctx["tune"]:
        from pocketnav.fusion.config import CONFIG_KEYS

        order = [k for k in TUNE_ORDER if k in CONFIG_KEYS] + \
            [k for k in CONFIG_KEYS if k not in TUNE_ORDER]
        tuned = {k: eng.submit(tune_key, prep, k, key=f"tune-{k}/{r.name}", priority=1)
                 for k in order}
        prep = eng.submit(tuned_model, d, prep, *(tuned[k] for k in CONFIG_KEYS),
                          key=f"model/{r.name}", priority=1)
    sims = {w: eng.submit(sim_walk, d, ctx, w, key=f"sim-{w}/{r.name}") for w in sim_walks(d, ctx)}
    walks = [eng.submit(eval_walk, prep, sims.get(w), d, w, ctx, key=f"walk-{w}/{r.name}")
             for w in r.walks]
    return eng.submit(finish_sim, d, ctx, prep, *walks, key=f"finish/{r.name}")


def _stat(vals: list[Any]) -> dict[str, float | None]:
    a = np.array([v for v in vals if v is not None and math.isfinite(v)], float)
    if a.size == 0:
        return {"mean": None, "std": None, "min": None, "max": None}
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else None,
            "min": float(a.min()), "max": float(a.max())}


def summarize(rows: list[dict[str, Any]], spec: BatchSpec) -> list[dict[str, Any]]:
    """Per walk x method (in table order) over the recordings: n and the statistics of the
    headline errors (``rmse_m``, ``p90_m``; with a venue ``p75_m``, ``cep95_m``)."""
    keys = ("p75_m", "cep95_m") if spec.mode == "venue" else ("rmse_m", "p90_m")
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        if r["status"] == "ok":
            walk = "" if spec.mode == "venue" else r["walk"]
            groups.setdefault((walk, r["method"]), []).append(r)
    out = []
    for (walk, m), rs in groups.items():
        e: dict[str, Any] = {"walk": walk, "method": m, "n": len(rs)}
        for k in keys:
            e.update({f"{k}_{s}": v for s, v in _stat([r.get(k) for r in rs]).items()})
        out.append(e)
    return out


def _summary_csv(summary: list[dict[str, Any]]) -> str:
    if not summary:
        return "walk,method,n\n"
    cols = list(summary[0])
    lines = [",".join(cols)] + [",".join("" if e[c] is None else
                                         repr(e[c]) if isinstance(e[c], float) else str(e[c])
                                         for c in cols) for e in summary]
    return "\n".join(lines) + "\n"


def _report(doc: dict[str, Any], rows: list[dict[str, Any]], summary: list[dict[str, Any]]) -> str:
    from pocketnav.report import md_table

    c = doc["counts"]
    lines = [f"# pocketnav batch: {doc['name']}", "",
             f"pocketnav {doc['version']}, {c['recordings']} recordings: {c['run']} run in this "
             f"pass ({c['retried']} retried after a worker died), {c['reused']} complete from an "
             f"earlier pass, {c['failed']} failed; {doc['timing']['total_s']:.1f} s on "
             f"{doc['config']['scheduler']} ({doc['config']['workers']} workers).", "",
             "## Summary over the recordings (m)", ""]
    if summary:
        cols = list(summary[0])
        lines += [md_table(cols, [["-" if e[k] is None else f"{e[k]:.3f}"
                                   if isinstance(e[k], float) else str(e[k]) for k in cols]
                                  for e in summary]), ""]
    errs = [r for r in rows if r["status"] == "error"]
    if errs:
        lines += ["## Failed recordings", "",
                  md_table(["recording", "file", "line", "error"],
                           [[r["recording"], str(r.get("file") or ""), str(r.get("line") or ""),
                             str(r["error"])] for r in errs]), ""]
    lines += [f"The full table: `table.csv` ({len(rows)} rows; columns {', '.join(COLUMNS)}).", ""]
    return "\n".join(lines)


def format_summary(doc: dict[str, Any]) -> str:
    """A few lines for the terminal."""
    c = doc["counts"]
    return (f"batch {doc['name']}: {c['recordings']} recordings, {c['run']} run, {c['reused']} "
            f"reused, {c['failed']} failed, {c['retried']} retried; "
            f"{doc['timing']['total_s']:.1f} s")
