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
REPORT_COLUMNS = ("placement", "subject", "detected_pocket.label", "detected_pocket.confidence",
                  "detected_pocket.cue", "pocket_leave_subject_out.label",
                  "cadence_walking_steps_per_s", "n_steps_seated", "leave_subject_out.pass", "pass")
"""The per-execution columns of ``pocketnav validate``'s report (the leave-subject-out choices
beside the default ones)."""

CADENCE_MIN_STEPS_PER_S = 1.2
"""Issue 18's walking cadence range, steps/s of both feet (was 1.4 before issue 18, which states
1.2-2.4: subjects s02 and s04 walk at 1.36-1.37 steps/s)."""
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
    return _check(ex, config)[0]


def _check(ex: Execution, config: Any) -> tuple[dict[str, Any], Any]:
    from pocketnav.imu import ImuConfig, run_imu

    cfg = ImuConfig() if config is None else config
    res = run_imu(ex.imu, (0.0, 0.0, 0.0), config=cfg)
    out = step_checks(ex, res.cycles)
    walk_ok = out.pop("_walk_ok")
    turn = _turn_checks(ex, res)
    turns_ok = bool(turn["turn_heading_change_deg"]) and all(
        abs(abs(d) - TURN_DEG) <= TURN_TOL_DEG for d in turn["turn_heading_change_deg"])
    pocket = res.pocket.to_dict() if res.pocket else None
    return {
        "placement": ex.info.placement,
        "subject": ex.info.subject,
        "n_steps": len(res.steps),
        **out,
        **turn,
        "placement_skewness": res.placement.skewness,
        "sign_cue": res.placement.sign_cue,
        "gait_sign_agrees": res.placement.gait_sign_agrees,
        "detected_pocket": pocket,
        "pocket_right": None if pocket is None else pocket["label"] == ex.info.placement,
        "rhythm": res.rhythm.to_dict() if res.rhythm else None,
        "lever_arm_estimate_t_m": [float(v) for v in res.lever_arm_estimate_t_m],
        "turns_ok": turns_ok,
        "pass": bool(walk_ok and turns_ok),
    }, res


def step_checks(ex: Execution, cycles: Any) -> dict[str, Any]:
    """The step checks of one execution for given cycles (steps in WALKING, cadence, SEATED).

    ``"_walk_ok"`` is all three together (the cross-validation re-runs this per candidate).
    """
    from pocketnav.imu.steps import cycles_to_steps

    segs = ex.segments()
    t_step = cycles_to_steps(cycles).t_s
    t_max = cycles.t_max_s
    walk = [(a, b) for lab, a, b in segs if lab == "WALKING" and b - a > 0.5]
    seated = [(a, b) for lab, a, b in segs if lab == "SEATED"]
    steps_per_walk = [int(np.sum((t_step >= a) & (t_step < b))) for a, b in walk]
    mid = 0.5 * (t_max[1:] + t_max[:-1])
    per = np.diff(t_max)
    in_walk = np.zeros(mid.size, bool)
    for a, b in walk:
        in_walk |= (mid >= a) & (mid < b)
    cadence = float(2.0 / np.median(per[in_walk])) if in_walk.any() else float("nan")
    n_seated = int(sum(np.sum((t_step >= a) & (t_step < b)) for a, b in seated))
    steps_ok = bool(walk) and all(n > 0 for n in steps_per_walk)
    cadence_ok = bool(CADENCE_MIN_STEPS_PER_S <= cadence <= CADENCE_MAX_STEPS_PER_S)
    return {"steps_per_walking_segment": steps_per_walk, "cadence_walking_steps_per_s": cadence,
            "n_steps_seated": n_seated, "steps_ok": steps_ok, "cadence_ok": cadence_ok,
            "seated_ok": n_seated == 0, "_walk_ok": bool(steps_ok and cadence_ok and n_seated == 0)}


def _turn_checks(ex: Execution, res: Any) -> dict[str, Any]:
    from pocketnav.imu.pdr import HEADING_WINDOW_S

    turns = [(a, b) for lab, a, b in ex.segments() if lab == "TURNING" and b - a > 0.3]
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
    return {"turn_heading_change_deg": turn_deg, "turn_direction_matches_info": turn_dir_ok}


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
    from pocketnav.imu import ImuConfig
    from pocketnav.imu.cv import grid_configs
    from pocketnav.imu.gait import detect_steps
    from pocketnav.imu.placement import lowpass

    grid = grid_configs(ImuConfig() if config is None else config)
    units: dict[str, dict[str, Any]] = {}
    grid_pass: dict[str, list[bool]] = {}
    pocket_score: dict[str, list[float]] = {}
    for info in execs:
        try:
            ex = load(info)
            u, res = _check(ex, config)
        except InputError as exc:
            units[info.execution_id] = {"placement": info.placement, "subject": info.subject,
                                        "error": str(exc), "pass": False}
            continue
        t, pitch = ex.imu.t_s, res.attitude.pitch_rad
        lp = lowpass(t, pitch, grid[0].pitch_lowpass_hz)
        grid_pass[info.execution_id] = [
            bool(step_checks(ex, detect_steps(t, pitch, res.still, g, lp)[0])["_walk_ok"]
                 and u["turns_ok"]) for g in grid]
        pocket_score[info.execution_id] = _pocket_scores(res, info.placement)
        units[info.execution_id] = u
    cv = _leave_subject_out(units, grid_pass)
    cv_pocket = _pocket_leave_subject_out(units, pocket_score)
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
            "n_pass_leave_subject_out": sum(bool(u.get("leave_subject_out", {}).get("pass")) for u in us),
            "share_pass_leave_subject_out": sum(bool(u.get("leave_subject_out", {}).get("pass"))
                                                for u in us) / len(us),
            "n_pocket_right": sum(bool(u.get("pocket_right")) for u in us),
            "n_pocket_unknown": sum((u.get("detected_pocket") or {}).get("label") == "unknown"
                                    for u in us),
            "n_pocket_right_leave_subject_out": sum(
                bool(u.get("pocket_leave_subject_out", {}).get("right")) for u in us),
            "n_pocket_unknown_leave_subject_out": sum(
                u.get("pocket_leave_subject_out", {}).get("label") == "unknown" for u in us),
            **_lever_arm_spread(ok),
        }
    return {
        "dataset": NAME,
        "units": units,
        "summary": {
            "n_executions": len(units), "n_pass": sum(u["pass"] for u in units.values()),
            "per_placement": per,
            "leave_subject_out": cv,
            "pocket_leave_subject_out": cv_pocket,
            "n_pocket_right": sum(bool(u.get("pocket_right")) for u in units.values()),
            "thresholds": {"cadence_steps_per_s": [CADENCE_MIN_STEPS_PER_S, CADENCE_MAX_STEPS_PER_S],
                           "turn_deg": TURN_DEG, "turn_tol_deg": TURN_TOL_DEG},
        },
    }


def _lever_arm_spread(units: list[dict[str, Any]]) -> dict[str, Any]:
    """The per-execution lever-arm estimates of one placement (``imu.lever_arm``, thigh frame):
    median, min and max of the components down the thigh and forward, m."""
    r = np.array([u["lever_arm_estimate_t_m"] for u in units if "lever_arm_estimate_t_m" in u],
                 dtype=float).reshape(-1, 3)
    out: dict[str, Any] = {}
    for name, k in (("down", 2), ("forward", 0)):
        v = r[np.isfinite(r[:, k]), k]
        out[f"lever_arm_{name}_m"] = ({"median": float(np.median(v)), "min": float(v.min()),
                                       "max": float(v.max())} if v.size else None)
    return out


def _leave_subject_out(units: dict[str, dict[str, Any]], grid_pass: dict[str, list[bool]]) -> dict[str, Any]:
    """Each execution's checks with the step thresholds chosen on the OTHER subjects (imu.cv)."""
    from pocketnav.imu.cv import STEP_GRID, STEP_NEIGHBOURS, choice_summary, leave_group_out

    ids = list(grid_pass)
    if not ids:
        return {"n_executions": 0}
    chosen = leave_group_out([grid_pass[i] for i in ids], [units[i]["subject"] for i in ids],
                             neighbours=STEP_NEIGHBOURS)
    for i, c in zip(ids, chosen, strict=True):
        units[i]["leave_subject_out"] = {"grid": STEP_GRID[c], "pass": grid_pass[i][c]}
    return {"n_executions": len(ids), "n_pass": sum(grid_pass[i][c] for i, c in zip(ids, chosen, strict=True)),
            "choices": choice_summary(chosen)}


def _pocket_scores(res: Any, placement: str) -> list[float]:
    """+1 right, 0 unknown, -1 wrong for every gait-cue threshold of imu.pocket.HALF_STRIDE_GRID."""
    from pocketnav.imu.pocket import HALF_STRIDE_GRID, UNKNOWN, classify_pocket

    out = []
    for thr in HALF_STRIDE_GRID:
        lab = classify_pocket(res.placement, res.rhythm, thr).label
        out.append(1.0 if lab == placement else 0.0 if lab == UNKNOWN else -1.0)
    return out


def _pocket_leave_subject_out(units: dict[str, dict[str, Any]],
                              scores: dict[str, list[float]]) -> dict[str, Any]:
    """Each execution's detected pocket with the gait-cue threshold chosen on the OTHER subjects
    (imu.cv.plateau_leave_group_out)."""
    from pocketnav.imu.cv import plateau_leave_group_out
    from pocketnav.imu.pocket import HALF_STRIDE_GRID

    ids = list(scores)
    if not ids:
        return {"n_executions": 0}
    chosen = plateau_leave_group_out([scores[i] for i in ids], [units[i]["subject"] for i in ids])
    for i, c in zip(ids, chosen, strict=True):
        sc = scores[i][c]
        units[i]["pocket_leave_subject_out"] = {
            "half_stride_back_min": HALF_STRIDE_GRID[c], "right": sc == 1.0,
            "label": units[i]["placement"] if sc == 1.0 else "unknown" if sc == 0.0 else "wrong"}
    thr: dict[str, float] = {units[i]["subject"]: HALF_STRIDE_GRID[c] for i, c in zip(ids, chosen, strict=True)}
    return {"n_executions": len(ids),
            "n_right": sum(scores[i][c] == 1.0 for i, c in zip(ids, chosen, strict=True)),
            "n_unknown": sum(scores[i][c] == 0.0 for i, c in zip(ids, chosen, strict=True)),
            "n_wrong": sum(scores[i][c] == -1.0 for i, c in zip(ids, chosen, strict=True)),
            "threshold_per_held_out_subject": thr}
