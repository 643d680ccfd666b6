"""ipin2023 hand-held PDR: acceleration-norm peaks, Weinberg step length and the gyroscope's turn
rate about the vertical (package docstring: "Hand-held PDR")."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.datasets.ipin2023._common import (
    DEFAULT,
    FloatArray,
    Ipin2023Config,
    _landmarks,
    _path_length,
    _split_time,
    _stats,
)
from pocketnav.epochs import epoch_times, n_epochs
from pocketnav.frames import wrap_angle
from pocketnav.imu.handheld import (
    fit_heading_offset,
    segment_heading_offsets,
    yaw_at,
)
from pocketnav.imu.handheld import handheld_steps as _handheld_steps
from pocketnav.imu.handheld import vertical_rate as _vertical_rate
from pocketnav.records import Landmarks
from pocketnav.reference import reference_positions
from pocketnav.session import Session


def handheld_steps(imu: Any, config: Ipin2023Config = DEFAULT) -> dict[str, FloatArray]:
    """:func:`pocketnav.imu.handheld.handheld_steps` with this check's parameters."""
    return _handheld_steps(imu, config.steps)


def vertical_rate(imu: Any, config: Ipin2023Config = DEFAULT) -> FloatArray:
    """:func:`pocketnav.imu.handheld.vertical_rate` with this check's parameters."""
    return _vertical_rate(imu, config.steps)


def _still_mask(imu: Any, config: Ipin2023Config) -> NDArray[np.bool_]:
    norm = np.linalg.norm(imu.acc_b_mps2, axis=1)
    dt = float(np.median(np.diff(imu.t_s)))
    n = max(int(round(config.still_window_s / dt)), 2)
    k = np.ones(n) / n
    m1 = np.convolve(norm, k, mode="same")
    m2 = np.convolve(norm * norm, k, mode="same")
    return np.sqrt(np.maximum(m2 - m1 * m1, 0.0)) < config.still_std_mps2


STRAIGHT_MIN_CHORD_REL = 0.5
"""A segment between two presses is walked straight when its chord (the landmarks' distance) is at
least this share of the length the PDR walked between the presses. A stair flight between two
landings is not: on the stair walks 3.5 m of chord take 28 s and 10 m of steps (chord 0.32-0.38 of
the steps, every level segment 0.55 or more), and its chord's direction is no heading the walker
ever had."""


def straight_segments(lm: Landmarks, walked_m: FloatArray) -> NDArray[np.bool_]:
    """Which segments between consecutive presses are walked straight (chord over 1 m and at least
    :data:`STRAIGHT_MIN_CHORD_REL` of ``walked_m``, the PDR's length of each segment): the
    segments whose chord direction is the walker's heading."""
    chord = np.hypot(np.diff(lm.x_m), np.diff(lm.y_m))
    return np.asarray((chord > 1.0) & (chord >= STRAIGHT_MIN_CHORD_REL * walked_m))


def _reference_turn_deg(lm: Landmarks, straight: NDArray[np.bool_]) -> float:
    """Net heading change of the landmark reference: the sum of the wrapped turns between its
    straight segments (:func:`straight_segments`), deg."""
    d = np.arctan2(np.diff(lm.y_m), np.diff(lm.x_m))[straight]
    return float(np.degrees(np.sum(wrap_angle(np.diff(d))))) if len(d) > 1 else 0.0


def check_pdr(session: Session, config: Ipin2023Config = DEFAULT) -> tuple[dict[str, Any], dict]:
    """Hand-held PDR between the landmarks (K fitted on the outbound half); errors at the presses
    and along the reference."""
    imu, lm = session.imu, _landmarks(session)
    if imu is None or imu.gyr_b_radps is None:
        return {"status": "no accelerometer + gyroscope"}, {}
    t0, tm, t1 = _split_time(session)
    stp = handheld_steps(imu, config)
    ts, w = stp["t_s"], stp["weinberg"]
    inside = (ts > t0) & (ts <= t1)
    ts, w = ts[inside], w[inside]
    out: dict[str, Any] = {"step_detector": "acceleration-norm peaks, Weinberg length",
                           "heading": "gyroscope about the low-passed gravity direction "
                                      "(AHRS lines not used)"}
    cal = ts <= tm
    if cal.sum() < 5:
        out["status"] = "fewer than 5 steps in the outbound half"
        return out, {}
    len_cal_m = _path_length(lm, t0, tm)
    k_weinberg = len_cal_m / float(np.sum(w[cal]))
    step_len = k_weinberg * w
    # heading: the phone's absolute yaw with an offset fitted on the outbound half when the logfile
    # has AHRS lines; else the gyro about gravity from the first segment's direction
    rate = vertical_rate(imu, config)
    still = _still_mask(imu, config) & (imu.t_s < t0)
    bias = float(np.median(rate[still])) if still.sum() >= 25 else 0.0
    psi_dot = rate - bias
    psi_int = np.concatenate([[0.0], np.cumsum(0.5 * (psi_dot[1:] + psi_dot[:-1])
                                               * np.diff(imu.t_s))])
    psi0 = float(np.arctan2(lm.y_m[1] - lm.y_m[0], lm.x_m[1] - lm.x_m[0]))
    gyro_at = lambda t: psi0 + np.interp(t, imu.t_s, psi_int) - np.interp(t0, imu.t_s, psi_int)  # noqa: E731
    ori = session.orientation
    half = np.asarray(lm.t_s <= tm)
    z = segment_heading_offsets(ori, Landmarks(lm.t_s[half], lm.x_m[half], lm.y_m[half])) \
        if ori is not None and half.sum() >= 2 else np.zeros(0, complex)
    if len(z) and ori is not None:
        c, _ = fit_heading_offset(z)
        o = ori
        psi_at = lambda t: c + yaw_at(o, np.atleast_1d(np.asarray(t, float)))  # noqa: E731
        out["heading"] = ("the phone's fused yaw (AHRS) + an offset fitted on the outbound half's "
                          "straight segments")
    else:
        psi_at = gyro_at
    psi_steps = psi_at(ts)
    xy: FloatArray = np.vstack([np.array([[lm.x_m[0], lm.y_m[0]]]),
                    np.column_stack([lm.x_m[0] + np.cumsum(step_len * np.cos(psi_steps)),
                                     lm.y_m[0] + np.cumsum(step_len * np.sin(psi_steps))])])
    t_track = np.concatenate([[t0], ts])

    def pos(t: FloatArray) -> FloatArray:
        return np.column_stack([np.interp(t, t_track, xy[:, 0]), np.interp(t, t_track, xy[:, 1])])

    e_lm = np.hypot(*(pos(lm.t_s) - np.column_stack([lm.x_m, lm.y_m])).T)
    t_grid = epoch_times(t0, n_epochs(t0, t1))
    t_grid = t_grid[t_grid <= t1]
    ref = reference_positions(lm, t_grid)
    e_grid = np.hypot(*(pos(t_grid) - ref).T)
    ret = t_grid > tm
    len_all_m = _path_length(lm, t0, t1)
    walked = float(np.sum(step_len))
    # the net heading change from the first straight segment's start to the last one's end
    # (for a walk that starts and ends straight: from the first step to the last press)
    walked_m = np.diff(np.concatenate([[0.0], np.cumsum(step_len)])[
        np.searchsorted(ts, lm.t_s, side="right")])
    straight = straight_segments(lm, walked_m)
    seg = np.flatnonzero(straight)
    first, last = (int(seg[0]), int(seg[-1])) if len(seg) else (0, len(lm.t_s) - 2)
    in_first = (ts > lm.t_s[first]) & (ts <= lm.t_s[first + 1])
    t_a = float(ts[in_first][0]) if in_first.any() else float(ts[0])
    t_b = float(lm.t_s[last + 1])
    psi_first = float(np.arctan2(lm.y_m[first + 1] - lm.y_m[first],
                                 lm.x_m[first + 1] - lm.x_m[first]))
    psi_a, psi_b = (float(np.ravel(psi_at(t))[0]) for t in (t_a, t_b))
    out.update({
        "n_steps": int(len(ts)), "n_steps_outbound": int(cal.sum()),
        "cadence_steps_per_s": float(len(ts) / (t1 - t0)),
        "weinberg_k": float(k_weinberg),
        "gyro_bias_vertical_radps": bias, "n_still_samples_for_bias": int(still.sum()),
        "reference_length_m": len_all_m, "pdr_length_m": walked,
        "length_error_return_pct": float(100.0 * (float(np.sum(step_len[~cal]))
                                                  / _path_length(lm, tm, t1) - 1.0))
        if _path_length(lm, tm, t1) > 0 else None,
        "error_at_landmarks_m": [float(v) for v in e_lm],
        "final_error_m": float(e_lm[-1]),
        "final_error_pct_of_length": float(100.0 * e_lm[-1] / len_all_m) if len_all_m else None,
        "along_reference": _stats(e_grid),
        "along_reference_return": _stats(e_grid[ret]),
        "heading_change_total_deg": float(np.degrees(psi_b - psi_a
                                                     + wrap_angle(psi_a - psi_first))),
        "heading_change_reference_deg": _reference_turn_deg(lm, straight),
        "heading_change_span_s": [t_a, t_b],
        "n_segments_not_straight": int(np.sum(np.hypot(np.diff(lm.x_m), np.diff(lm.y_m)) > 1.0)
                                       - len(seg)),
        "heading_change_gyro_only_deg": float(np.degrees(gyro_at(t1) - psi0)),
        "heading_at_end_vs_reverse_deg": float(np.degrees(wrap_angle(
            np.ravel(psi_at(t1))[0] - np.arctan2(lm.y_m[-1] - lm.y_m[-2],
                                                lm.x_m[-1] - lm.x_m[-2])))),
    })
    return out, {"t_track": t_track, "xy_track": xy, "t_grid": t_grid, "e_grid": e_grid,
                 "steps": stp}


def plot_pdr(ax: Any, session: Session, arrays: dict[str, Any]) -> None:
    """Draw the POSI reference and :func:`check_pdr`'s hand-held PDR track on the map ``ax``."""
    lm = _landmarks(session)
    ax.plot(lm.x_m, lm.y_m, "k.-", lw=1, label="POSI reference")
    if "xy_track" in arrays:
        ax.plot(arrays["xy_track"][:, 0], arrays["xy_track"][:, 1], "-", color="tab:blue", lw=1,
                label="hand-held PDR")
