"""``sp_sw_har``: pocket smartphone + smartwatch IMU with activity labels (Matey-Sanz et al. 2023).

Dataset: github.com/GeoTecINIT/sp-sw-har-dataset, CC BY 4.0 ("Dataset of inertial measurements of
smartphones and smartwatches for human activity recognition", Data in Brief 109809). Layout::

    ROOT/DATA/executions_info.csv          execution_id, orientation, first_turn, second_turn
    ROOT/DATA/sXX/sXX_YY_sp.csv            x_acc,y_acc,z_acc,x_gyro,y_gyro,z_gyro,timestamp,label

(``ROOT`` may also be the ``DATA`` folder itself). Each execution is SEATED -> STANDING_UP ->
WALKING -> TURNING (~180 deg) -> WALKING -> TURNING -> SITTING_DOWN -> SEATED with the phone in a
trouser pocket in one of four placements: ``front``, ``back``, ``front_inv``, ``back_inv``.
Time stamps are UNIX ms (converted to s); accelerometer m/s^2, gyroscope rad/s.

Loader repairs (counted in :attr:`Execution.repairs`): rows whose time stamp repeats the previous
one are dropped (the ms clock gives ties at 100 Hz).

The raw-file loaders (:func:`discover`, :func:`load` and the ``*Info`` records) are
:mod:`pocketnav.readers._sp_sw_har_files`, re-exported here.

:func:`validate` runs the IMU block on every execution and checks, per execution, the issue's
"Must show": steps during every WALKING segment at a cadence of 1.4-2.4 steps/s (both legs), no
step while SEATED, and a heading change of 180 +- 45 deg across every TURNING segment.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.errors import InputError
from pocketnav.readers._sp_sw_har_files import (
    COLUMNS,
    LABELS,
    NAME,
    PLACEMENTS,
    Execution,
    ExecutionInfo,
    discover,
    load,
)

__all__ = ["NAME", "PLACEMENTS", "LABELS", "COLUMNS", "ExecutionInfo", "Execution", "discover",
           "load", "check_execution", "validate"]

CADENCE_MIN_STEPS_PER_S = 1.4
CADENCE_MAX_STEPS_PER_S = 2.4
TURN_DEG = 180.0
TURN_TOL_DEG = 45.0


def check_execution(ex: Execution, config: Any = None) -> dict[str, Any]:
    """The issue's checks on one execution (see the module docstring).

    Cadence during WALKING: ``2 / median(T_cycle)`` over the instrumented leg's cycles (consecutive
    pitch maxima) whose interval midpoint lies in a WALKING segment, steps/s of both legs (a segment
    holds only ~2-3 cycles, so counting steps per second would be quantised to ~0.9 steps/s).
    Heading change across a TURNING segment ``[a, b)``: the mean thigh yaw over one gait cycle
    after it, ``[b, b + W)``, minus the mean over one cycle before it, ``[a - W, a)``, with
    ``W`` = :data:`pocketnav.imu.pdr.HEADING_WINDOW_S` (the walking directions on either side; the
    labels mark the turn loosely, and the thigh's own yaw swing averages out over a cycle).
    """
    from pocketnav.imu import ImuConfig, run_imu
    from pocketnav.imu.pdr import HEADING_WINDOW_S

    cfg = ImuConfig() if config is None else config
    res = run_imu(ex.imu, (0.0, 0.0, 0.0), config=cfg)
    segs = ex.segments()
    t_step = res.steps.t_s
    t_max = res.cycles.t_max_s
    walk = [(a, b) for lab, a, b in segs if lab == "WALKING" and b - a > 0.5]
    seated = [(a, b) for lab, a, b in segs if lab == "SEATED"]
    turns = [(a, b) for lab, a, b in segs if lab == "TURNING" and b - a > 0.3]
    steps_per_walk = [int(np.sum((t_step >= a) & (t_step < b))) for a, b in walk]
    mid = 0.5 * (t_max[1:] + t_max[:-1])
    per = np.diff(t_max)
    in_walk = np.zeros(mid.size, bool)
    for a, b in walk:
        in_walk |= (mid >= a) & (mid < b)
    cadence = float(2.0 / np.median(per[in_walk])) if in_walk.any() else float("nan")
    n_seated = int(sum(np.sum((t_step >= a) & (t_step < b)) for a, b in seated))
    turn_deg: list[float] = []
    turn_dir_ok: list[bool] = []
    if res.attitude.yaw_rad is not None:
        for k, (a, b) in enumerate(turns):
            t, yaw = ex.imu.t_s, res.attitude.yaw_rad
            before = (t >= a - HEADING_WINDOW_S) & (t < a)
            after = (t >= b) & (t < b + HEADING_WINDOW_S)
            if not (before.any() and after.any()):
                turn_deg.append(float("nan"))
                turn_dir_ok.append(False)
                continue
            d = float(np.degrees(yaw[after].mean() - yaw[before].mean()))
            turn_deg.append(d)
            want = (ex.info.first_turn, ex.info.second_turn)[k] if k < 2 else ""
            turn_dir_ok.append((d > 0) == (want == "l") if want in ("l", "r") else True)
    steps_ok = bool(walk) and all(n > 0 for n in steps_per_walk)
    cadence_ok = bool(CADENCE_MIN_STEPS_PER_S <= cadence <= CADENCE_MAX_STEPS_PER_S)
    turns_ok = bool(turn_deg) and all(abs(abs(d) - TURN_DEG) <= TURN_TOL_DEG for d in turn_deg)
    return {
        "placement": ex.info.placement,
        "subject": ex.info.subject,
        "n_steps": len(res.steps),
        "steps_per_walking_segment": steps_per_walk,
        "cadence_walking_steps_per_s": cadence,
        "n_steps_seated": n_seated,
        "turn_heading_change_deg": turn_deg,
        "turn_direction_matches_info": turn_dir_ok,
        "placement_skewness": res.placement.skewness,
        "sign_cue": res.placement.sign_cue,
        "gait_sign_agrees": res.placement.gait_sign_agrees,
        "steps_ok": steps_ok,
        "cadence_ok": cadence_ok,
        "seated_ok": n_seated == 0,
        "turns_ok": turns_ok,
        "pass": bool(steps_ok and cadence_ok and n_seated == 0 and turns_ok),
    }


def validate(root: str | Path, config: Any = None) -> dict[str, Any]:
    """Run :func:`check_execution` on every execution under ``root``; share passing per placement.

    Returns
    -------
    dict
        ``{"dataset", "units": {execution_id: {...}}, "summary": {"n_executions", "n_pass",
        "per_placement": {placement: {"n", "n_pass", "share_pass", "share_steps_ok",
        "share_cadence_ok", "share_seated_ok", "share_turns_ok", "median_cadence_steps_per_s",
        "median_abs_turn_deg"}}, "thresholds": {...}}}``. Executions the IMU block cannot process
        (too little walking) are listed with an ``"error"`` and count as failures.
    """
    execs = discover(root)
    if not execs:
        raise InputError(f"{NAME}: no execution (sXX/sXX_YY_sp.csv) under {root}")
    units: dict[str, dict[str, Any]] = {}
    for info in execs:
        try:
            units[info.execution_id] = check_execution(load(info), config)
        except InputError as exc:
            units[info.execution_id] = {"placement": info.placement, "subject": info.subject,
                                        "error": str(exc), "pass": False}
    per: dict[str, dict[str, Any]] = {}
    for pl in PLACEMENTS:
        us = [u for u in units.values() if u["placement"] == pl]
        if not us:
            continue
        ok = [u for u in us if "error" not in u]

        def share(key: str, us: list[dict[str, Any]] = us, ok: list[dict[str, Any]] = ok) -> float:
            return sum(bool(u.get(key)) for u in ok) / len(us)

        cad = [u["cadence_walking_steps_per_s"] for u in ok if np.isfinite(u["cadence_walking_steps_per_s"])]
        turn = [abs(d) for u in ok for d in u["turn_heading_change_deg"]]
        per[pl] = {
            "n": len(us), "n_pass": sum(u["pass"] for u in us),
            "share_pass": sum(u["pass"] for u in us) / len(us),
            "share_steps_ok": share("steps_ok"), "share_cadence_ok": share("cadence_ok"),
            "share_seated_ok": share("seated_ok"), "share_turns_ok": share("turns_ok"),
            "median_cadence_steps_per_s": float(np.median(cad)) if cad else float("nan"),
            "median_abs_turn_deg": float(np.median(turn)) if turn else float("nan"),
            "subjects": sorted({u["subject"] for u in us}),
        }
    return {
        "dataset": NAME,
        "units": units,
        "summary": {
            "n_executions": len(units), "n_pass": sum(u["pass"] for u in units.values()),
            "per_placement": per,
            "thresholds": {"cadence_steps_per_s": [CADENCE_MIN_STEPS_PER_S, CADENCE_MAX_STEPS_PER_S],
                           "turn_deg": TURN_DEG, "turn_tol_deg": TURN_TOL_DEG},
        },
    }
