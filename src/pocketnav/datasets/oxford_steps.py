"""``oxford_steps``: front-trouser-pocket accelerometer walks with foot-switch step ground truth.

Dataset: github.com/Oxford-step-counter/DataSet, CC BY 4.0 (Brajdic & Harle's Oxford step
counter). Layout: any folder below ``ROOT`` holding both files is one walk::

    WALK/accelerometer.csv   ts_ns, accuracy, ax, ay, az      (no header; m/s^2; 200 or 400 Hz)
    WALK/stepcounter.csv     ts_ns, foot1, foot2               (no header; 0/1 foot switches)

Both files share the ``ts_ns`` clock (converted to seconds). Ground truth: each 0 -> 1 transition
of either foot is one step, so counts are steps of both feet. Accelerometer only: the thigh pitch
comes from the gravity direction (:mod:`pocketnav.imu` accelerometer-only mode).

Loader repairs: accelerometer rows whose time stamp repeats (or goes back from) the previous one
are dropped and counted.

The raw-file loaders (:func:`discover`, :func:`load` and the ``*Info`` records) are
:mod:`pocketnav.readers._oxford_steps_files`, re-exported here.

:func:`validate` runs the IMU block on every walk and checks the issue's "Must show": the step-count
error is at most 3 % of the ground-truth count on every walk.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pocketnav.errors import InputError, PocketnavError
from pocketnav.readers._oxford_steps_files import NAME, Walk, WalkInfo, discover, load, truth_steps

__all__ = ["NAME", "MAX_COUNT_ERROR", "Walk", "WalkInfo", "discover", "load", "truth_steps",
           "validate"]

MAX_COUNT_ERROR = 0.03


def validate(root: str | Path, config: Any = None) -> dict[str, Any]:
    """Step counts of the IMU block against the foot switches on every walk under ``root``.

    Parameters
    ----------
    root : path
        The dataset folder (e.g. ``shared/data/oxford_steps``).
    config : ImuConfig, optional

    Returns
    -------
    dict
        ``{"dataset", "units": {walk_id: {"n_true_steps", "n_steps", "count_error",
        "duration_s", "rate_hz", "pass"}}, "summary": {"n_walks", "n_pass", "max_abs_count_error",
        "threshold", "all_pass"}}``.
    """
    from pocketnav.imu import ImuConfig, run_imu

    cfg = ImuConfig() if config is None else config
    walks = discover(root)
    if not walks:
        raise InputError(f"{NAME}: no walk (accelerometer.csv + stepcounter.csv) under {root}")
    units: dict[str, dict[str, Any]] = {}
    for w in walks:
        try:  # one walk that cannot be read or tracked is an error entry, not a stopped dataset
            walk = load(w)
            res = run_imu(walk.imu, (0.0, 0.0, 0.0), config=cfg)
        except PocketnavError as exc:
            units[w.walk_id] = {"error": str(exc), "pass": False}
            continue
        n_true = int(walk.truth_step_t_s.size)
        n = len(res.steps)
        err = (n - n_true) / n_true if n_true else float("nan")
        dur = float(walk.imu.t_s[-1] - walk.imu.t_s[0])
        units[w.walk_id] = {
            "n_true_steps": n_true, "n_steps": n, "count_error": err, "duration_s": dur,
            "rate_hz": (len(walk.imu) - 1) / dur, "placement_skewness": res.placement.skewness,
            "pass": bool(abs(err) <= MAX_COUNT_ERROR),
        }
    errs = [abs(u["count_error"]) for u in units.values() if "error" not in u]
    return {
        "dataset": NAME,
        "units": units,
        "summary": {"n_walks": len(units), "n_pass": sum(u["pass"] for u in units.values()),
                    "n_errors": sum("error" in u for u in units.values()),
                    "max_abs_count_error": max(errs) if errs else None,
                    "threshold": MAX_COUNT_ERROR,
                    "all_pass": all(u["pass"] for u in units.values())},
    }
