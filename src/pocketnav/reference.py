"""Where the walker really was: the landmark reference path and the exact (simulated) truth.

One implementation for every user: evaluation (:mod:`pocketnav.pipeline`), calibration
(:mod:`pocketnav.calibration`, the receiver positions of the survey walk) and tuning
(:mod:`pocketnav.tuning`).

Landmark reference (Correa et al. 2016, Section 6): the walker presses a button at each landmark;
between two consecutive presses ``(t_i, p_i)`` and ``(t_{i+1}, p_{i+1})`` the walker is assumed to
move at constant speed along the straight segment, so the reference position at ``t`` is::

    p_ref(t) = p_i + (t - t_i) / (t_{i+1} - t_i) * (p_{i+1} - p_i),      t_i <= t <= t_{i+1}

and it is undefined (NaN) outside ``[t_first, t_last]``. The truth of a simulated session is its
per-sample pose, interpolated linearly, NaN outside its span.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import InputError
from pocketnav.records import Landmarks, Trajectory

FloatArray = NDArray[np.float64]


def _interp_xy(t_s: ArrayLike, tk: FloatArray, xk: FloatArray, yk: FloatArray) -> FloatArray:
    t = np.asarray(t_s, dtype=float).reshape(-1)
    out = np.column_stack([np.interp(t, tk, xk), np.interp(t, tk, yk)])
    out[(t < tk[0]) | (t > tk[-1])] = np.nan
    return out


def reference_positions(landmarks: Landmarks, t_s: ArrayLike) -> FloatArray:
    """Landmark reference position at each time (constant speed between consecutive presses).

    Parameters
    ----------
    landmarks : Landmarks
        At least two presses.
    t_s : (n,) float
        Query times, s.

    Returns
    -------
    (n, 2) float
        Reference ``(x_m, y_m)``; NaN rows outside ``[first press, last press]``.
    """
    if landmarks is None or len(landmarks) < 2:
        raise InputError("the landmark reference path needs at least two landmark presses")
    return _interp_xy(t_s, landmarks.t_s, landmarks.x_m, landmarks.y_m)


def step_reference_positions(landmarks: Landmarks, step_t_s: ArrayLike, t_s: ArrayLike,
                             min_steps: int = 2) -> FloatArray:
    """Landmark reference position at each time, advancing with the steps between presses.

    Between two presses the walker's fraction of the segment is the fraction of the segment's
    steps taken so far (each step at its time, linear in between), so a pause inside a segment
    holds the position instead of spreading it over the segment at constant speed. A segment with
    fewer than ``min_steps`` steps falls back to constant speed (:func:`reference_positions`).

    Returns the same as :func:`reference_positions`.
    """
    t = np.asarray(t_s, dtype=float).reshape(-1)
    st = np.sort(np.asarray(step_t_s, dtype=float).reshape(-1))
    out = reference_positions(landmarks, t)
    tk = landmarks.t_s
    seg = np.searchsorted(tk, t, side="right") - 1
    for k in range(len(tk) - 1):
        inside = st[(st > tk[k]) & (st <= tk[k + 1])]
        m = (seg == k) | ((seg == k + 1) & (t == tk[-1]) & (k == len(tk) - 2))
        if len(inside) < min_steps or not m.any():
            continue
        # cumulative fraction: 0 at the press, j / n after the j-th of n steps, 1 at the next press
        ct = np.concatenate([[tk[k]], inside, [tk[k + 1]]])
        cf = np.concatenate([[0.0], np.arange(1, len(inside) + 1) / len(inside), [1.0]])
        f = np.interp(t[m], ct, cf)
        a = np.array([landmarks.x_m[k], landmarks.y_m[k]])
        b = np.array([landmarks.x_m[k + 1], landmarks.y_m[k + 1]])
        out[m] = a + f[:, None] * (b - a)
    return out


def truth_positions(truth: Trajectory, t_s: ArrayLike) -> FloatArray:
    """Exact position (linear interpolation of the per-sample truth) at each time; NaN outside."""
    return _interp_xy(t_s, truth.t_s, truth.x_m, truth.y_m)


def positions_source(session: object) -> str | None:
    """Where :func:`best_positions` takes a session's positions from: ``"truth"`` (exact, simulated),
    ``"landmark reference"`` (at least two presses) or None (neither)."""
    truth = getattr(session, "truth", None)
    if truth is not None and len(truth):
        return "truth"
    lm = getattr(session, "landmarks", None)
    if lm is not None and len(lm) >= 2:
        return "landmark reference"
    return None


def best_positions(session: object, t_s: ArrayLike, what: str = "this") -> tuple[FloatArray, str]:
    """The best known position at each time: the exact truth when the session has it, else the
    landmark reference. Returns ``(xy (n, 2), "truth" | "landmark reference")``; InputError (naming
    ``what`` needs it) when the session has neither."""
    source = positions_source(session)
    if source == "truth":
        return truth_positions(session.truth, t_s), source  # type: ignore[attr-defined]
    if source == "landmark reference":
        return reference_positions(session.landmarks, t_s), source  # type: ignore[attr-defined]
    raise InputError(f"{what} needs a session with ground truth (truth/pose.csv) or at least two "
                     "landmark presses", getattr(session, "path", None))
