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
from pocketnav.fusion.methods import TABLE, run_methods
from pocketnav.model import load_model
from pocketnav.pipeline import (
    evaluate_run,
    load_session_with,
    paper_tracks,
    resolve_fusion,
    write_tracks,
)
from pocketnav.report import PathRun, write_report
from pocketnav.session import Session


def evaluate_session(
    session_path: str | Path, model_path: str | Path | None, out_dir: str | Path,
    ekf_config: str | Path | None = None, report: bool = True,
    load: Callable[[Path], Session] | None = None,
) -> dict[str, Any]:
    """``pocketnav evaluate``: every method of the table on one session, evaluated; writes
    ``out_dir``.

    ``out_dir`` (replaced atomically) receives ``metrics.json`` (the schema of :func:`evaluate_run`
    plus ``version``, ``config``, ``inputs``, ``notes``), one ``track_<method>.csv`` per method and,
    with ``report``, ``report.html`` / ``report.md``.
    """
    session_path = Path(session_path)
    s = load_session_with(session_path, load)
    if s.landmarks is None or len(s.landmarks) < 2:
        raise InputError("evaluation needs landmark presses (landmarks.csv with >= 2 rows)",
                         session_path)
    model = load_model(model_path) if model_path is not None else None
    fusion = resolve_fusion(model, ekf_config)
    res = run_methods(s, model, list(TABLE), fusion)
    metrics = evaluate_run(s, res)
    inputs = {"session": str(session_path), "model": None if model_path is None else str(model_path),
              "ekf_config": None if ekf_config is None else str(ekf_config)}
    metrics.update({"version": __version__, "config": fusion.to_dict(), "inputs": inputs,
                    "notes": res.notes, "seed": (s.meta.get("simulated") or {}).get("seed")})
    with atomic_dir(out_dir, overwrite=True) as tmp:
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        write_tracks(tmp, res, {"inputs": inputs})
        if report:
            write_report(tmp, {s.name: PathRun(s.name, s, paper_tracks(res), metrics, res.notes)},
                         {"paths": {s.name: metrics}, "version": __version__,
                          "seed": metrics["seed"], "config": metrics["config"], "inputs": inputs},
                         title=f"pocketnav evaluation of {s.name}")
    return metrics
