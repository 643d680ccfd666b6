"""Statistics of landmark-referenced walks: the same code on real recordings and on the replica.

A landmark-referenced walk is a list of presses ``(t_i, p_i)`` (the walker presses a button at
each landmark) and, from the IMU, the step times and a heading. :func:`landmark_walk_statistics`
measures what decides how good the constant-speed reference path between the presses is
(:func:`pocketnav.reference.reference_positions`):

Places and dwells
    Consecutive presses less than ``same_place_m`` apart are one *place*; the time between its
    first and last press is its dwell (the walker stopped there and pressed on arrival and on
    leaving, as the IPIN 2023 walks do at their turn-around points).
Segments
    Between consecutive places: straight length ``d`` (m), duration ``T`` from the last press at one
    place to the first at the next (s), speed ``d / T`` and cadence (steps in the segment / ``T``).
Pauses
    Gaps between consecutive steps longer than ``pause_s`` inside the walk: duration, and whether a
    press brackets them (a dwell overlaps the gap), a press is within 1 s of them, or neither
    (mid-segment).
Step-timing reference error
    Inside a segment, with a constant step length, the walker's distance along it is the step
    count: ``F(t)`` through ``(t_leave, 0), (s_k, k - 1/2), (t_arrive, N)``. The constant-speed
    reference puts him at ``d (t - t_leave) / T``, so ``e(t) = d |F(t) / N - (t - t_leave) / T|``
    is the reference's along-track error that the step rhythm implies (sampled every 0.1 s; zero
    while dwelling at a double-pressed place). It ignores step-length changes and corner cuts, so
    it is a proxy; on the replica it is compared with the exact error.
Turns
    The direction change at each interior place (deg, from the places' positions).
Press timing against the turn
    At each interior place with a single press, a turn of at least ``min_turn_deg`` and segments of
    at least ``2 turn_window_s`` on both sides: the time ``t_half`` at which the heading has made
    half of its change (mean heading over ``[t - 2w, t - w]`` before, ``[t + w, t + 2w]`` after,
    ``w = turn_window_s / 2``); the press offset is ``t_press - t_half``. When the walker presses
    at the apex of the turn, its spread is the press timing error (plus the turn's asymmetry).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _places(t_s: FloatArray, xy_m: FloatArray, same_place_m: float
            ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
    """Group consecutive presses at the same place: (xy (P, 2), t_arrive (P,), t_leave (P,),
    number of presses (P,))."""
    xy, ta, tl, n = [xy_m[0]], [t_s[0]], [t_s[0]], [1]
    for i in range(1, len(t_s)):
        if np.hypot(*(xy_m[i] - xy[-1])) < same_place_m:
            tl[-1] = t_s[i]
            n[-1] += 1
        else:
            xy.append(xy_m[i])
            ta.append(t_s[i])
            tl.append(t_s[i])
            n.append(1)
    return np.array(xy), np.array(ta), np.array(tl), np.array(n)


def _step_timing_error(t0: float, t1: float, d: float, steps: FloatArray, dt: float = 0.1
                       ) -> FloatArray:
    n = len(steps)
    tg = np.arange(t0, t1, dt)
    if n == 0 or t1 <= t0:
        return np.full(len(tg), np.nan)
    kt = np.concatenate([[t0], steps, [t1]])
    kv = np.concatenate([[0.0], np.arange(n) + 0.5, [float(n)]])
    f = np.interp(tg, kt, kv) / n
    return np.asarray(d * np.abs(f - (tg - t0) / (t1 - t0)))


def _half_turn_time(t_s: FloatArray, yaw_rad: FloatArray, t: float, w: float) -> float:
    before = (t_s >= t - 2 * w) & (t_s < t - w)
    after = (t_s > t + w) & (t_s <= t + 2 * w)
    if not (before.any() and after.any()):
        return float("nan")
    h0, h1 = float(np.mean(yaw_rad[before])), float(np.mean(yaw_rad[after]))
    m = (t_s >= t - 2 * w) & (t_s <= t + 2 * w)
    u = (yaw_rad[m] - h0) / (h1 - h0)
    k = np.flatnonzero((u[:-1] < 0.5) & (u[1:] >= 0.5))
    if k.size == 0:
        return float("nan")
    tt = t_s[m]
    j = k[np.argmin(np.abs(tt[k] - t))]
    return float(tt[j] + (0.5 - u[j]) / (u[j + 1] - u[j]) * (tt[j + 1] - tt[j]))


def landmark_walk_statistics(landmark_t_s: FloatArray, landmark_xy_m: FloatArray,
                             step_t_s: FloatArray, yaw_t_s: FloatArray | None = None,
                             yaw_rad: FloatArray | None = None, same_place_m: float = 0.5,
                             pause_s: float = 1.5, min_turn_deg: float = 60.0,
                             turn_window_s: float = 3.0) -> dict[str, Any]:
    """The statistics of one landmark-referenced walk (module docstring).

    Parameters
    ----------
    landmark_t_s : (L,) float
        Press times, s (increasing).
    landmark_xy_m : (L, 2) float
        Landmark positions in the floor frame, m.
    step_t_s : (S,) float
        Step times of either foot, s.
    yaw_t_s, yaw_rad : (Y,) float, optional
        A heading (any offset, unwrapped here) for the press timing against the turns.

    Returns
    -------
    dict of arrays
        ``segment_length_m``, ``segment_speed_mps``, ``segment_cadence_hz`` (per segment),
        ``dwell_s`` (per place pressed more than once), ``pause_s`` / ``pause_kind`` (per pause:
        ``"bracketed"``, ``"at_press"``, ``"mid_segment"``), ``turn_deg`` (per interior place,
        absolute), ``press_offset_s`` / ``press_offset_place`` (per usable turn: the offset and the
        place's index), ``step_timing_error_m`` (the 0.1 s samples
        of the step-timing reference error), ``n_places``, ``duration_s``.
    """
    t = np.asarray(landmark_t_s, float)
    xy = np.asarray(landmark_xy_m, float).reshape(-1, 2)
    st = np.sort(np.asarray(step_t_s, float))
    pxy, ta, tl, npress = _places(t, xy, same_place_m)
    seg = np.hypot(*np.diff(pxy, axis=0).T)
    dur = ta[1:] - tl[:-1]
    nst = np.array([np.sum((st > a) & (st <= b)) for a, b in zip(tl[:-1], ta[1:], strict=True)])
    ok = dur > 0
    err = [_step_timing_error(a, b, d, st[(st > a) & (st <= b)])
           for a, b, d in zip(tl[:-1], ta[1:], seg, strict=True)]
    dwell_err = [np.zeros(int(np.ceil((b - a) / 0.1))) for a, b in zip(ta, tl, strict=True) if b > a]
    e = np.concatenate(err + dwell_err) if err else np.zeros(0)

    inside = st[(st >= t[0]) & (st <= t[-1])]
    gi = np.flatnonzero(np.diff(inside) > pause_s)
    pauses, kinds = [], []
    for k in gi:
        a, b = inside[k], inside[k + 1]
        pauses.append(b - a)
        if np.any((tl > ta) & (ta < b) & (tl > a)):
            kinds.append("bracketed")
        elif np.any((t >= a - 1.0) & (t <= b + 1.0)):
            kinds.append("at_press")
        else:
            kinds.append("mid_segment")

    hd = np.arctan2(*np.diff(pxy, axis=0).T[::-1])
    turn = np.degrees(np.angle(np.exp(1j * np.diff(hd))))
    offsets: list[float] = []
    offset_place: list[int] = []
    if yaw_t_s is not None and yaw_rad is not None and len(pxy) > 2:
        yt = np.asarray(yaw_t_s, float)
        yw = np.unwrap(np.asarray(yaw_rad, float))
        w = 0.5 * turn_window_s
        for j in range(1, len(pxy) - 1):
            if npress[j] != 1 or abs(turn[j - 1]) < min_turn_deg:
                continue
            if dur[j - 1] < 2 * turn_window_s or dur[j] < 2 * turn_window_s:
                continue
            th = _half_turn_time(yt, yw, float(ta[j]), w)
            if np.isfinite(th):
                offsets.append(ta[j] - th)
                offset_place.append(j)
    return {
        "n_places": len(pxy),
        "duration_s": float(t[-1] - t[0]),
        "segment_length_m": seg[ok],
        "segment_duration_s": dur[ok],
        "segment_speed_mps": seg[ok] / dur[ok],
        "segment_cadence_hz": nst[ok] / dur[ok],
        "dwell_s": (tl - ta)[npress > 1],
        "pause_s": np.array(pauses, float),
        "pause_kind": np.array(kinds, dtype=str),
        "turn_deg": np.abs(turn),
        "press_offset_s": np.array(offsets, float),
        "press_offset_place": np.array(offset_place, int),
        "step_timing_error_m": e[np.isfinite(e)],
    }


def cadence_variability(step_t_s: FloatArray, max_interval_s: float = 1.5, max_lag: int = 40
                        ) -> dict[str, Any]:
    """Step-to-step and slow variability of the step interval inside walking bouts.

    Bouts are runs of intervals shorter than ``max_interval_s``. On ``x_k = log(dt_k)`` minus its
    bout mean: ``sd_log_interval`` (all variability), ``sd_log_stride_mean`` (of the mean of two
    consecutive intervals, which removes the left/right alternation), and the autocorrelation of
    ``x`` at lags 2..``max_lag`` (even lags only, for the same reason), ``acf_lag`` / ``acf``.
    """
    st = np.sort(np.asarray(step_t_s, float))
    dt = np.diff(st)
    cut = np.flatnonzero(dt > max_interval_s)
    bounds = np.concatenate([[0], cut + 1, [len(dt)]])
    xs, ms = [], []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        seg = dt[a:b]
        seg = seg[seg <= max_interval_s]
        if len(seg) < 2 * max_lag:
            continue
        x = np.log(seg) - np.mean(np.log(seg))
        xs.append(x)
        ms.append(0.5 * (x[1:] + x[:-1]))
    if not xs:
        return {"n_intervals": 0}
    lags = np.arange(2, max_lag + 1, 2)
    acf = np.zeros(len(lags))
    var = float(np.mean(np.concatenate(xs) ** 2))
    for i, k in enumerate(lags):
        acf[i] = np.mean(np.concatenate([x[k:] * x[:-k] for x in xs])) / var
    return {"n_intervals": int(sum(len(x) for x in xs)),
            "median_interval_s": float(np.exp(np.median(np.concatenate(
                [np.log(dt[(dt <= max_interval_s)])])))),
            "sd_log_interval": float(np.sqrt(var)),
            "sd_log_stride_mean": float(np.std(np.concatenate(ms))),
            "acf_lag": lags, "acf": acf}
