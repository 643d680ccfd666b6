"""Hand-held or pocket: how fast the phone turns while the walker moves.

A phone in a trouser pocket turns with the thigh, ~1-2 rad/s while walking; a phone held in front
of the body turns with the hand and the body, well under 1 rad/s. :func:`detect_carry` names the
placement of a whole log; :func:`carry_changes` finds the stretches of a log carried each way
where it holds both (a phone put into a pocket mid-walk), and :func:`walk_carry_changes` does so
for a walk as its track sees it. The hand-held dead reckoning is :mod:`pocketnav.imu.handheld`'s.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.imu.handheld import handheld_steps, walking_bouts
from pocketnav.records import ImuLog, Landmarks

FloatArray = NDArray[np.float64]

CARRY_MOVING_STD_MPS2 = 0.5
"""Samples whose 1 s moving standard deviation of ``|f|`` exceeds this count as moving."""
CARRY_HAND_MAX_RADPS = 0.7
CARRY_POCKET_MIN_RADPS = 0.9
"""Median turn rate while moving: below the first, hand-held; above the second, a pocket; between,
unknown. Measured (``scripts/carry_features.py``): 38 hand-held IPIN 2023 logfiles 0.31-0.65 rad/s,
95 sp_sw_har pocket executions 1.11-2.31 rad/s; the thresholds split the gap."""
CARRY_MIN_MOVING_S = 5.0


def carry_feature(imu: ImuLog) -> tuple[float | None, float]:
    """Median gyro norm (rad/s) over the moving samples, and the moving time (s)."""
    if imu.gyr_b_radps is None or len(imu) < 10:
        return None, 0.0
    dt = float(np.median(np.diff(imu.t_s)))
    n = max(int(round(1.0 / dt)), 2)
    from scipy.ndimage import uniform_filter1d

    a = np.linalg.norm(imu.acc_b_mps2, axis=1)
    m1 = uniform_filter1d(a, n, mode="nearest")  # no zero padding: the ends are not "moving"
    sd = np.sqrt(np.maximum(uniform_filter1d(a * a, n, mode="nearest") - m1 * m1, 0.0))
    moving = sd > CARRY_MOVING_STD_MPS2
    if not moving.any():
        return None, 0.0
    return float(np.median(np.linalg.norm(imu.gyr_b_radps[moving], axis=1))), float(moving.sum() * dt)


def detect_carry(imu: ImuLog) -> dict[str, Any]:
    """Hand-held or pocket (module docstring): a phone in a trouser pocket turns with the thigh,
    ~1-2 rad/s while walking; a phone held in front of the body turns with the hand and the body,
    well under 1 rad/s.

    Returns
    -------
    dict
        ``placement`` (``"hand"``, ``"pocket"`` or ``"unknown"``), ``feature_radps`` (the median
        turn rate while moving), ``moving_s`` and, for ``"unknown"``, the ``reason``.
    """
    f, moving_s = carry_feature(imu)
    out: dict[str, Any] = {"feature_radps": f, "moving_s": moving_s}
    if f is None:
        return out | {"placement": "unknown", "reason": "no gyroscope or no movement"}
    if moving_s < CARRY_MIN_MOVING_S:
        return out | {"placement": "unknown", "reason": f"moving for {moving_s:.1f} s only"}
    if f < CARRY_HAND_MAX_RADPS:
        return out | {"placement": "hand"}
    if f > CARRY_POCKET_MIN_RADPS:
        return out | {"placement": "pocket"}
    return out | {"placement": "unknown", "reason": f"median turn rate {f:.2f} rad/s is between "
                  f"hand-held (< {CARRY_HAND_MAX_RADPS}) and pocket (> {CARRY_POCKET_MIN_RADPS})"}


CARRY_WINDOW_S = 5.0
"""Windows of :func:`carry_changes`, s."""
CARRY_HANDLED_RADPS = 3.0
"""A window of :func:`carry_changes` whose median turn rate is above this is the phone being
handled (waved, turned over), neither placement: sp_sw_har's pocket windows reach 2.93 rad/s,
the phone-calibration motion that starts the IPIN 2023 logfiles 4-9 rad/s."""
CARRY_CHANGE_MIN_S = 15.0
"""The least walking time of another placement that :func:`carry_changes` reports (three
windows): a shorter stretch is the hand turning the phone for a moment."""


def carry_changes(imu: ImuLog, step_t_s: FloatArray,
                  t_from_s: float = -np.inf) -> list[dict[str, Any]]:
    """The stretches of a recording, from ``t_from_s`` on, in each placement, where it holds
    more than one (a phone put into a pocket mid-walk); empty where it holds one.

    The recording from ``t_from_s`` is cut into windows of :data:`CARRY_WINDOW_S`; a window
    with at least a step a second (``step_t_s``: the walking steps) is hand-held when its
    median turn rate is below :data:`CARRY_HAND_MAX_RADPS`, in a pocket between
    :data:`CARRY_POCKET_MIN_RADPS` and :data:`CARRY_HANDLED_RADPS`, and says nothing otherwise,
    as a window without walking does. Consecutive windows that say the same form a stretch,
    and the stretches with :data:`CARRY_CHANGE_MIN_S` of walking or more count. Where both
    placements have one, every counted stretch is returned, in time order: ``placement``,
    ``t0_s``, ``t1_s`` (its first window's start, its last window's end) and ``walking_s``.
    Nothing for a recording without a gyroscope. Measured (``scripts/carry_features.py
    --changes``, docs/real_venue.md): nothing on the 38 hand-held IPIN 2023 logfiles from their
    first landmark on, and a pocket stretch of 20 s spliced into each of them found in all 38.
    """
    if imu.gyr_b_radps is None or len(imu) < 10:
        return []
    t = imu.t_s
    g = np.linalg.norm(imu.gyr_b_radps, axis=1)
    steps = np.sort(np.asarray(step_t_s, dtype=float))
    a0 = max(float(t[0]), float(t_from_s))
    edges = a0 + CARRY_WINDOW_S * np.arange(max(int((t[-1] - a0) // CARRY_WINDOW_S), 0) + 1)
    i = np.searchsorted(t, edges)
    n_steps = np.diff(np.searchsorted(steps, edges))
    runs: list[dict[str, Any]] = []
    for k in range(len(edges) - 1):
        if n_steps[k] < CARRY_WINDOW_S or i[k + 1] - i[k] < 10:
            continue  # not walking (or too few samples): no evidence
        f = float(np.median(g[i[k]:i[k + 1]]))
        c = "hand" if f < CARRY_HAND_MAX_RADPS else \
            "pocket" if CARRY_POCKET_MIN_RADPS < f <= CARRY_HANDLED_RADPS else None
        if c is None:
            continue
        if runs and runs[-1]["placement"] == c:
            runs[-1]["t1_s"] = float(edges[k + 1])
            runs[-1]["walking_s"] += CARRY_WINDOW_S
        else:
            runs.append({"placement": c, "t0_s": float(edges[k]), "t1_s": float(edges[k + 1]),
                         "walking_s": CARRY_WINDOW_S})
    kept = [r for r in runs if r["walking_s"] >= CARRY_CHANGE_MIN_S]
    return kept if len({r["placement"] for r in kept}) > 1 else []


def walk_carry_changes(imu: ImuLog, landmarks: Landmarks | None,
                       step_t_s: FloatArray | None = None) -> list[dict[str, Any]]:
    """:func:`carry_changes` of a walk as its track sees it: from the first landmark on, where a
    track starts (before it, the IPIN protocol's phone-calibration motion turns as fast as a
    pocket; the whole log without landmarks), on the walking-bout steps (``step_t_s``, or
    :func:`handheld_steps` kept by :func:`walking_bouts`)."""
    if imu.gyr_b_radps is None or len(imu) < 10:
        return []  # as carry_changes, before the steps are detected for it
    if step_t_s is None:
        st = handheld_steps(imu)["t_s"]
        step_t_s = st[walking_bouts(st)[0]]
    t_from = float(landmarks.t_s[0]) if landmarks is not None and len(landmarks) else -np.inf
    return carry_changes(imu, step_t_s, t_from)
