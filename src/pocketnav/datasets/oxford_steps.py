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
REPORT_COLUMNS = ("pocket", "detected_pocket.label", "detected_pocket.confidence", "n_true_steps",
                  "n_steps", "count_error", "leave_walk_out.count_error", "leave_walk_out.pass",
                  "pass")
"""The per-walk columns of ``pocketnav validate``'s report (the leave-walk-out count beside the
default one)."""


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
    from pocketnav.imu.cv import grid_configs
    from pocketnav.imu.gait import detect_steps
    from pocketnav.imu.placement import lowpass
    from pocketnav.imu.steps import cycles_to_steps

    cfg = ImuConfig() if config is None else config
    walks = discover(root)
    if not walks:
        raise InputError(f"{NAME}: no walk (accelerometer.csv + stepcounter.csv) under {root}")
    units: dict[str, dict[str, Any]] = {}
    grid = grid_configs(cfg)
    grid_err: dict[str, list[float]] = {}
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
        t, pitch = walk.imu.t_s, res.attitude.pitch_rad
        lp = lowpass(t, pitch, cfg.pitch_lowpass_hz)
        grid_err[w.walk_id] = [
            (len(cycles_to_steps(detect_steps(t, pitch, res.still, g, lp)[0])) - n_true) / n_true
            for g in grid]
        true_pocket = pocket_of(w.walk_id)
        units[w.walk_id] = {
            "n_true_steps": n_true, "n_steps": n, "count_error": err, "duration_s": dur,
            "rate_hz": (len(walk.imu) - 1) / dur, "placement_skewness": res.placement.skewness,
            "pocket": true_pocket, "detected_pocket": res.pocket.to_dict() if res.pocket else None,
            "pocket_right": (None if true_pocket is None or res.pocket is None
                             else res.pocket.is_back == (true_pocket == "back")),
            "rhythm": res.rhythm.to_dict() if res.rhythm else None,
            "pass": bool(abs(err) <= MAX_COUNT_ERROR),
        }
    cv = _leave_walk_out(units, grid_err)
    errs = [abs(u["count_error"]) for u in units.values() if "error" not in u]
    return {
        "dataset": NAME,
        "units": units,
        "summary": {"n_walks": len(units), "n_pass": sum(u["pass"] for u in units.values()),
                    "n_errors": sum("error" in u for u in units.values()),
                    "max_abs_count_error": max(errs) if errs else None,
                    "threshold": MAX_COUNT_ERROR,
                    "all_pass": all(u["pass"] for u in units.values()),
                    "leave_walk_out": cv,
                    "per_pocket": _per_pocket(units),
                    "n_pocket_right": sum(bool(u.get("pocket_right")) for u in units.values()),
                    "n_pocket_known": sum(u.get("pocket") is not None for u in units.values())},
    }


def pocket_of(walk_id: str) -> str | None:
    """The pocket a walk's folder name states (``..._BackPocket_1`` -> ``"back"``), else None."""
    low = walk_id.lower()
    return "back" if "backpocket" in low else "front" if "frontpocket" in low else None


def _leave_walk_out(units: dict[str, dict[str, Any]], grid_err: dict[str, list[float]]) -> dict[str, Any]:
    """Each walk's count error with the step thresholds chosen on the OTHER walks (imu.cv)."""
    from pocketnav.imu.cv import STEP_GRID, STEP_NEIGHBOURS, choice_summary, leave_group_out

    ids = list(grid_err)
    if not ids:
        return {"n_walks": 0}
    passed = [[abs(e) <= MAX_COUNT_ERROR for e in grid_err[i]] for i in ids]
    chosen = leave_group_out(passed, ids, [[abs(e) for e in grid_err[i]] for i in ids],
                             STEP_NEIGHBOURS)
    for i, c in zip(ids, chosen, strict=True):
        units[i]["leave_walk_out"] = {"grid": STEP_GRID[c], "count_error": grid_err[i][c],
                                      "pass": bool(abs(grid_err[i][c]) <= MAX_COUNT_ERROR)}
    return {"n_walks": len(ids),
            "n_pass": sum(units[i]["leave_walk_out"]["pass"] for i in ids),
            "max_abs_count_error": max(abs(units[i]["leave_walk_out"]["count_error"]) for i in ids),
            "choices": choice_summary(chosen)}


def _per_pocket(units: dict[str, dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for u in units.values():
        if "error" in u or u.get("pocket") is None:
            continue
        s = out.setdefault(u["pocket"], {"n": 0, "n_pass": 0, "n_pass_leave_walk_out": 0,
                                         "n_pocket_right": 0, "max_abs_count_error": 0.0})
        s["n"] += 1
        s["n_pass"] += bool(u["pass"])
        s["n_pass_leave_walk_out"] += bool(u.get("leave_walk_out", {}).get("pass"))
        s["n_pocket_right"] += bool(u["pocket_right"])
        s["max_abs_count_error"] = max(s["max_abs_count_error"], abs(u["count_error"]))
    return out
