"""The step headings of a venue's step model: which steps are taken walking straight, and the
arbiter between the gyro heading with and without its hand-over to the yaw.

Apart from :mod:`pocketnav.venue.track` so that every consumer of the step model (the track, the
map-aware particle filter of :mod:`pocketnav.venue.walkable`, the live tracker) reads one
definition without importing the tracker.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from pocketnav.venue.model import Venue
from pocketnav.venue.walk import Walk

FloatArray = NDArray[np.float64]

STRAIGHT_STEPS = 3
STRAIGHT_TOL_RAD = float(np.radians(30.0))
"""A step is taken walking straight when the step headings of it and the ``STRAIGHT_STEPS - 1``
steps before it all lie within ``STRAIGHT_TOL_RAD`` of its own."""


def straight_steps(psi: FloatArray) -> NDArray[np.bool_]:
    """The straight-walking mask of a sequence of step headings (see :data:`STRAIGHT_TOL_RAD`)."""
    psi = np.asarray(psi, dtype=float)
    ok = np.zeros(len(psi), bool)
    if len(psi) >= STRAIGHT_STEPS:
        ok[STRAIGHT_STEPS - 1:] = True
        for lag in range(1, STRAIGHT_STEPS):  # each earlier step against step k, all k at once
            d = np.angle(np.exp(1j * (psi[STRAIGHT_STEPS - 1 - lag:len(psi) - lag]
                                      - psi[STRAIGHT_STEPS - 1:])))
            ok[STRAIGHT_STEPS - 1:] &= np.abs(d) < STRAIGHT_TOL_RAD
    return ok


ARBITER_HALF_LIFE_STEPS = 30.0
"""The heading arbiter's memory (:func:`arbitrate_heading`), in straight steps: 30, about 20 s of
walking, the span the gyro's bias estimate waits for (``GYRO_BIAS_SPAN_S``), so that the arbiter
weighs the same stretch of walk as the hand-over it arbitrates."""
ARBITER_STATE = 8
"""Floats of :func:`arbitrate_heading`'s state: per candidate its weighted misalignment sum and
weight, and its last two step headings (NaN before)."""


def arbiter_state() -> FloatArray:
    """The state of :func:`arbitrate_heading` before the first step."""
    return np.array([0.0, 0.0, 0.0, 0.0, np.nan, np.nan, np.nan, np.nan])


def arbitrate_heading(psi_a: FloatArray, psi_b: FloatArray, directions_rad: Sequence[float],
                      half_life_steps: float, state: FloatArray | None = None
                      ) -> tuple[FloatArray, FloatArray]:
    """Per step, the candidate heading whose recent straight steps lie nearer the building's
    directions: a referee for the gyro heading's hand-over to the yaw (docs/real_venue.md).

    ``psi_a`` is the gyro heading with its hand-over (the yaw once the gyro strays from it),
    ``psi_b`` the gyro heading without it; the two are the same until the hand-over fires, and
    after it one is wrong: a biased gyro turns every corridor off the building's axes, a
    disturbed yaw does so where the field is disturbed. Each candidate keeps the exponentially
    weighted mean (half-life ``half_life_steps`` of its own straight steps,
    :func:`straight_steps`' rule) of the angle from its straight steps to the nearest direction
    (modulo 180 deg); step ``k`` takes the candidate with the lower mean over the steps before it
    (``psi_a`` on a tie, before any straight step, and without directions). Causal, and
    sequential in the steps: ``state`` (:func:`arbiter_state`) carries it from one call to the
    next, which is how the live tracker feeds its final steps. Returns the headings and the state
    after the last step."""
    a = np.asarray(psi_a, dtype=float)
    b = np.asarray(psi_b, dtype=float)
    st = arbiter_state() if state is None else np.array(state, dtype=float)
    if not len(a) or not len(directions_rad) or not half_life_steps > 0:
        return a.copy(), st
    axes = np.asarray(directions_rad, dtype=float)
    decay = 0.5 ** (1.0 / half_life_steps)
    hist = [np.concatenate([st[4:6][np.isfinite(st[4:6])], a]),
            np.concatenate([st[6:8][np.isfinite(st[6:8])], b])]
    n0 = [int(np.isfinite(st[4:6]).sum()), int(np.isfinite(st[6:8]).sum())]
    straight = [straight_steps(h)[n:] for h, n in zip(hist, n0, strict=True)]
    miss = [np.abs(np.angle(np.exp(2j * (h[n:, None] - axes[None, :])))).min(axis=1) / 2.0
            for h, n in zip(hist, n0, strict=True)]
    out = a.copy()
    acc = [st[0], st[2]]
    wt = [st[1], st[3]]
    for k in range(len(a)):
        if wt[0] > 0 and wt[1] > 0 and acc[1] / wt[1] < acc[0] / wt[0]:
            out[k] = b[k]
        for c in (0, 1):
            if straight[c][k]:
                acc[c] = decay * acc[c] + miss[c][k]
                wt[c] = decay * wt[c] + 1.0
    last = [h[-2:] for h in hist]
    pad = [np.concatenate([np.full(2 - len(x), np.nan), x]) for x in last]
    return out, np.array([acc[0], wt[0], acc[1], wt[1], *pad[0], *pad[1]])


def arbiter_half_life(venue: Venue, directions: bool) -> float:
    """The arbiter's half-life in effect for a filter that measures the building's directions
    (``directions``) or not; 0 where there is no arbiter: a venue without the gyro heading or
    without the setting, and a track without the directions (``pdr``, or a building-direction
    gate of 0), which keeps the gyro heading's hand-over alone, since the arbiter referees with
    those very directions."""
    return venue.heading_arbiter_steps if directions and venue.heading_gyro_dps > 0 else 0.0


def step_headings(walk: Walk, venue: Venue, after: NDArray[np.bool_], psi: FloatArray,
                  directions: bool = True) -> FloatArray:
    """The step headings ``psi`` (the venue's step model, :meth:`Walk.steps_with`) of the steps
    ``after`` the start, arbitrated (:func:`arbitrate_heading`) where :func:`arbiter_half_life`
    says so."""
    half = arbiter_half_life(venue, directions)
    raw = walk.step_heading_gyro_only(venue.heading_gyro_dps) if half > 0 else None
    if raw is None:
        return psi[after]
    off = venue.pdr_for(walk.device)[1]
    return arbitrate_heading(psi[after], raw[after] + off, venue.directions_rad, half)[0]
