"""The venue's walkable space and the ``pf`` venue method (the map-aware particle filter).

Walkable space (:func:`walkable_of`): the venue's survey corridors (``Venue.corridors``, the
straight landmark-to-landmark segments) widened by the width learnt from the survey walks
(:func:`survey_walkable`: how far the dead-reckoned steps between two landmarks, fitted to them,
stray from the segment, :func:`pocketnav.walkable.survey.learn_width`), per floor, with a connector
(stairs or lift) at both landmarks of every survey stretch that changes floor. The learnt width
and connectors are kept in ``venue.config["walkable"]``
(:func:`pocketnav.venue.walkable_learn.attach_walkable`); a venue without
them uses ``DEFAULT_WIDTH_M`` and lets floors change anywhere.

Tracking (:func:`track_pf`): on a :data:`EPOCH_S` epoch grid from the first landmark, each epoch's
displacement is that of the ``pdr-hde`` track over it (the venue EKF on the hand-held steps and
the building's directions alone: causal, so the epoch's displacement uses nothing after it; its
heading bias and, through their covariance, its position are corrected by the building's
directions, which the bias-corrected steps alone miss: 1.83 against 1.65 m p75 on route 23 with
no particle noise), its fix the latest kNN fix in it (chosen as the ``fused`` method chooses
them, std the venue's ``fix_sigma_m``; none when that is infinite) and its floor the barometer's.
The filter is :mod:`pocketnav.fusion.particle`.

Soft corridors: survey-learnt corridors are where the survey walked, not walls, and a tracked
route may well leave them. So the venue filter does not kill a particle that leaves them; it
weights it by ``off_walkable_p`` per epoch outside (:class:`~pocketnav.fusion.particle.ParticleConfig`).
:func:`pocketnav.venue.walkable_learn.choose_off_walkable` learns that share by leave-route-out
over the survey walks (each route tracked in the corridors, width and stairs of the other routes
only, without radio), from :data:`OFF_WALKABLE_P` (0 = the corridors as walls, 1 = the corridors
unused): the largest share within one standard error (a bootstrap of whole routes) of the lowest
pooled p75. It is kept in ``venue.config["walkable"]["off_walkable_p"]``.
A venue without it (an older file, a single survey route) uses :data:`DEFAULT_OFF_WALKABLE_P`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.fusion.particle import ParticleConfig, run_particle
from pocketnav.fusion.venue_ekf import VenueEkfParams
from pocketnav.venue.model import Venue
from pocketnav.venue.steps import step_headings
from pocketnav.venue.walk import Walk
from pocketnav.walkable import WalkableSpace
from pocketnav.walkable.survey import (
    CONNECTOR_RADIUS_M,
    fitted_stretch,
    from_corridors,
    learn_width,
)

FloatArray = NDArray[np.float64]

DEFAULT_WIDTH_M = 3.0
"""Corridor width of a venue whose survey width was not learnt, m."""
MIN_STRETCH_M = 3.0
PF_CONFIG = ParticleConfig(n_particles=1000, seed=0)
"""The venue particle filter's settings (the replica's defaults; ``off_walkable_p`` from the
venue)."""
EPOCH_S = 0.5
"""The filter's epoch, s: the tracker's output rate (``OUTPUT_HZ``), so that an estimate is not
older than the output time it is reported at (1 s epochs lagged it by up to a second: one walk of
the tests' synthetic venue, 0.90 m p75 with 1 s epochs, 0.74 m with 0.5 s)."""
OFF_WALKABLE_P = (0.0, 0.1, 0.5, 1.0)
"""The candidate weight shares of a particle outside the survey corridors (module docstring)."""
DEFAULT_OFF_WALKABLE_P = 1.0
"""The share of a venue that did not learn it: the corridors unused (no route to learn from)."""


def _steps(walk: Walk, venue: Venue) -> tuple[FloatArray, FloatArray]:
    """Step times and (S, 2) step vectors of a walk (no yaw: none), with the headings of the
    venue's step model (:func:`pocketnav.venue.steps.step_headings`)."""
    t, L, psi = walk.steps_with(*venue.pdr_for(walk.device), venue.stair_factor,
                                venue.heading_tau_s, venue.heading_gyro_dps)
    psi = step_headings(walk, venue, np.ones(len(psi), bool), psi)
    return t, np.column_stack([L * np.cos(psi), L * np.sin(psi)])


def survey_walkable(walks: Sequence[Walk], venue: Venue,
                    parts: dict[int, tuple[list[Any], list[Any], list[Any]]] | None = None
                    ) -> dict[str, Any]:
    """The learnt width and the connectors of survey walks (module docstring). ``parts``: each
    walk's stretches, chords and connectors already found with this venue's step model (by
    ``id(walk)``), used and filled (the leave-route-out learns them for every fold's walks)."""
    walked, chords, conn = [], [], []
    for w in walks:
        if parts is None or id(w) not in parts:
            got = _walk_parts(w, venue)
            if parts is not None:
                parts[id(w)] = got
        else:
            got = parts[id(w)]
        walked += got[0]
        chords += got[1]
        conn += got[2]
    return {"width_m": learn_width(walked, chords) if walked else DEFAULT_WIDTH_M,
            "n_stretches": len(walked), "connectors": conn}


def _walk_parts(w: Walk, venue: Venue) -> tuple[list[Any], list[Any], list[Any]]:
    """One walk's fitted stretches, their chords and its connectors (:func:`survey_walkable`)."""
    walked: list[Any] = []
    chords: list[Any] = []
    conn: list[Any] = []
    lm, fl = w.landmarks, w.landmarks_floor
    if lm is None or fl is None or len(lm) < 2:
        return walked, chords, conn
    st, vec = _steps(w, venue)
    for i in range(len(lm) - 1):
        a = np.array([lm.x_m[i], lm.y_m[i]])
        b = np.array([lm.x_m[i + 1], lm.y_m[i + 1]])
        if fl[i] != fl[i + 1]:
            conn += [[a[0], a[1], CONNECTOR_RADIUS_M, int(fl[i]), int(fl[i + 1])],
                     [b[0], b[1], CONNECTOR_RADIUS_M, int(fl[i]), int(fl[i + 1])]]
            continue
        if np.hypot(*(b - a)) < MIN_STRETCH_M or not len(st):
            continue
        m = (st > lm.t_s[i]) & (st <= lm.t_s[i + 1])
        if m.sum() < 3:
            continue
        rel = np.vstack([np.zeros((1, 2)), np.cumsum(vec[m], axis=0)])
        walked.append(fitted_stretch(rel, a, b))
        chords.append((a, b))
    return walked, chords, conn


def walkable_of(venue: Venue, extra_floors: Sequence[int] = ()) -> WalkableSpace:
    """The venue's walkable space (module docstring)."""
    info = venue.config.get("walkable") or {}
    width = float(info.get("width_m", DEFAULT_WIDTH_M))
    floors = sorted(set(venue.levels_hpa) | set(venue.corridor_floor.tolist()) | set(extra_floors))
    conn = np.asarray(info.get("connectors") or [], float).reshape(-1, 5)
    if "connectors" not in info and len(floors) > 1:  # unknown stairs: a change anywhere
        conn = np.array([[0.0, 0.0, np.inf, a, b] for a in floors for b in floors if a < b])
    return from_corridors(venue.corridors, venue.corridor_floor, width, conn, floors=floors)


def track_pf(walk: Walk, venue: Venue, params: VenueEkfParams,
             start: tuple[float, FloatArray, int], fix_t_s: FloatArray, fix_xy_m: FloatArray,
             floors_at: Callable[[FloatArray], NDArray[np.int64]], hde: dict[str, Any],
             config: ParticleConfig | None = None,
             spaces: dict[tuple[int, ...], WalkableSpace] | None = None) -> dict[str, Any]:
    """Event-level estimates of the ``pf`` method (the dict of
    :func:`pocketnav.venue.track.track_events`) from the start ``(t0, p0, floor0)``, the kNN fixes
    (times, positions; used when ``params.fix_sigma_m`` is finite), the barometric floor at
    given times and the ``pdr-hde`` event track ``hde`` (its ``t_s``, ``xy_m``: the steps).
    ``spaces``: walkable spaces already made of this venue's corridors, width and connectors
    (:func:`walkable_of`), by their extra floors, used and filled (the leave-route-out of
    ``off_walkable_p`` tracks a walk with several shares of one space)."""
    t0, p0, f0 = start
    t1 = max(walk.session.t_end_s, t0)
    n = int(np.floor((t1 - t0) / EPOCH_S))
    t = t0 + EPOCH_S * np.arange(1, n + 1, dtype=float)
    pos = hde["xy_m"][np.searchsorted(hde["t_s"], t, side="right") - 1]  # row 0: t0, p0
    dxy = np.diff(np.vstack([np.asarray(p0, float).reshape(1, 2), pos]), axis=0)
    fix = np.full((n, 2), np.nan)
    n_fix = 0
    if params.takes_fixes and len(fix_t_s):
        kf = np.ceil((np.asarray(fix_t_s, float) - t0) / EPOCH_S).astype(np.int64) - 1
        keep = (kf >= 0) & (kf < n)
        fix[kf[keep]] = np.asarray(fix_xy_m, float).reshape(-1, 2)[keep]  # each epoch's latest
        n_fix = int(keep.sum())
    floors = floors_at(t)
    extra = (f0, *sorted(set(floors.tolist())))
    space = None if spaces is None else spaces.get(extra)
    if space is None:
        space = walkable_of(venue, extra_floors=extra)
        if spaces is not None:
            spaces[extra] = space
    p_off = float((venue.config.get("walkable") or {}).get("off_walkable_p",
                                                             DEFAULT_OFF_WALKABLE_P))
    cfg = config or PF_CONFIG.replace(off_walkable_p=p_off)
    run = run_particle(space, float(p0[0]), float(p0[1]), t0, t, dxy, cfg,
                       floor0=f0, fix_xy_m=fix, fix_sigma_m=np.full(n, params.fix_sigma_m
                                                                     if n_fix else 0.0),
                       floor=floors)
    P0 = np.eye(2) * params.pos0_sigma_m ** 2
    return {"t_s": np.concatenate([[t0], t]), "xy_m": np.vstack([p0, run.xy_m]),
            "floor": np.concatenate([[f0], run.floor]).astype(np.int64),
            "cov_m2": np.concatenate([P0[None], run.cov_m2]), "n_fixes": n_fix,
            "n_fixes_used": n_fix, "walkable": space.summary()}


__all__ = ["walkable_of", "survey_walkable", "track_pf", "DEFAULT_WIDTH_M", "OFF_WALKABLE_P",
           "DEFAULT_OFF_WALKABLE_P", "EPOCH_S"]
