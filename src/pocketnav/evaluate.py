"""The ``pocketnav evaluate`` command: every method on one session, evaluated against its landmark
reference, with the tracks, ``metrics.json`` and a report (the evaluation itself is
:func:`pocketnav.pipeline.evaluate_run`; the statistics :mod:`pocketnav.metrics`)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pocketnav import __version__
from pocketnav.csvio import atomic_dir
from pocketnav.errors import InputError
from pocketnav.fusion.methods import TABLE, map_free_names, run_config, run_methods
from pocketnav.model import load_model
from pocketnav.pipeline import evaluate_run, load_session_with, resolve_fusion, write_tracks
from pocketnav.report import METHODS, PathRun, write_report
from pocketnav.report.findings import best_causal, findings, is_paper_replica, shown_methods
from pocketnav.session import Session


def evaluate_session(
    session_path: str | Path, model_path: str | Path | None, out_dir: str | Path,
    ekf_config: str | Path | None = None, report: bool = True,
    load: Callable[[Path], Session] | None = None, map_aware: bool = False,
) -> dict[str, Any]:
    """``pocketnav evaluate``: every method of the table on one session, evaluated; writes
    ``out_dir``.

    ``out_dir`` (replaced atomically) receives ``metrics.json`` (the schema of :func:`evaluate_run`
    plus ``version``, ``config``, ``inputs``, ``notes``, ``best_causal`` and ``findings``,
    :mod:`pocketnav.report.findings`), one ``track_<method>.csv`` per method and, with ``report``,
    ``report.html`` / ``report.md`` (the session's floor plan, ``meta.json`` ``floor_plan``, under the
    tracks). ``map_aware``: also the map-aware methods (they need the session's floor plan;
    ``docs/map_aware.md``).
    """
    session_path = Path(session_path)
    s = load_session_with(session_path, load)
    if s.landmarks is None or len(s.landmarks) < 2:
        raise InputError("evaluation needs landmark presses (landmarks.csv with >= 2 rows)",
                         session_path)
    model = load_model(model_path) if model_path is not None else None
    fusion = resolve_fusion(model, ekf_config)
    res = run_methods(s, model, list(TABLE) if map_aware else list(map_free_names()), fusion)
    metrics = evaluate_run(s, res)
    inputs = {"session": str(session_path), "model": None if model_path is None else str(model_path),
              "ekf_config": None if ekf_config is None else str(ekf_config)}
    metrics.update({"version": __version__, "config": run_config(fusion), "inputs": inputs,
                    "notes": res.notes, "seed": (s.meta.get("simulated") or {}).get("seed")})
    sim = s.meta.get("simulated") or {}
    paths = {s.name: metrics}
    results = {"paths": paths, "version": __version__, "seed": metrics["seed"],
               "config": metrics["config"], "inputs": inputs,
               "paper_replica": is_paper_replica(sim.get("scenario_sha256")),
               "best_causal": best_causal(paths),
               "tuning": None if model is None else model.fit_stats.get("fusion_tuning")}
    metrics["best_causal"] = results["best_causal"]
    metrics["findings"] = findings(results, shown_methods(results, METHODS))
    with atomic_dir(out_dir, overwrite=True) as tmp:
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        write_tracks(tmp, res, {"inputs": inputs})
        if report:
            write_report(tmp, {s.name: PathRun(s.name, s, res.tracks, metrics, res.notes)},
                         results, s.meta.get("floor_plan"), title=f"pocketnav evaluation of {s.name}")
    return metrics


def format_metrics(metrics: dict[str, Any]) -> str:
    """The table ``pocketnav evaluate`` prints: RMSE, p90 and epochs of the paper's five methods
    and of the best causal method beyond them with its smoothed track, then the findings."""
    from pocketnav.report import method_stats, text_table

    rows = []
    for m in shown_methods(metrics, METHODS):
        v = method_stats(metrics, m)
        if not v:
            continue
        rows.append([m, f"{v['rmse_m']:.2f}" if v.get("rmse_m") is not None else "-",
                     f"{v['p90_m']:.2f}" if v.get("p90_m") is not None else "-", str(v["n"])])
    out = text_table(["method", "RMSE m", "p90 m", "epochs"], rows)
    if metrics.get("findings"):
        out += "\n" + "\n".join(f"finding: {f}" for f in metrics["findings"])
    return out
