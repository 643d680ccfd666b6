"""Tracking one recording in a learnt venue, causally, from its first landmark.

Methods (:data:`METHODS`):

``pdr``
    Hand-held steps (:mod:`pocketnav.imu.handheld`), length ``K w_k`` (times the venue's
    ``stair_factor`` on a stair step, :meth:`pocketnav.venue.walk.Walk.stair_steps`), heading = the
    phone's yaw (blended with the gyro about gravity when the venue's ``heading_tau_s`` > 0,
    :meth:`pocketnav.venue.walk.Walk.step_heading`) + the venue's heading offset; no radio, no building directions. The filter of
    :mod:`pocketnav.fusion.venue_ekf` with only its steps, i.e. dead reckoning with a covariance.
``pdr-hde``
    ``pdr`` with the building's directions as heading measurements (heuristic drift elimination).
``knn``
    Radio only: the fingerprint kNN position and floor (all floors' map) of every 1 s epoch that
    hears a transmitter of the map, held until the next; its covariance is the neighbours'
    weighted spread (at least 1 m), split equally between the axes.
``wls``
    Radio only: WLS on the venue's learnt transmitters of the current (barometric) floor, ranged
    with their log-distance models (:mod:`pocketnav.venue.radio`), held until the next fix.
``fused``
    The venue EKF: steps, building directions, the survey's corridors and the kNN fixes of the
    current floor's map (each as the venue's settings say; with a finite ``knn_radius_m`` the kNN
    searches only around the causal dead-reckoning prior, :func:`prior_track`).
``fused-rts``
    Its RTS-smoothed track (offline, not causal: reported apart).

Start (the competition's rule): position and floor of the first landmark at its press time; nothing
is estimated before it. The initial heading comes from the data (the phone's yaw), never from the
second landmark. Floor (every method but ``knn``): from the barometer relative to the pressure at
the start, against the venue's floor levels (:meth:`pocketnav.venue.model.Venue.floor_of`).

Output (:func:`track_walk`): estimates on a 2 Hz grid (``OUTPUT_HZ``) from the start to the end of
the recording, each the latest estimate at or before its time, with the floor and the position
covariance.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.fusion.venue_ekf import (
    FIX,
    STEP,
    VenueEkfParams,
    VenueEkfRun,
    rts_venue,
    run_venue_ekf,
)
from pocketnav.records import Trajectory
from pocketnav.rss.fingerprint import FingerprintMap, align_columns
from pocketnav.venue.model import Venue
from pocketnav.venue.names import CAUSAL, METHODS
from pocketnav.venue.radio import wls_fixes
from pocketnav.venue.steps import step_headings, straight_steps
from pocketnav.venue.walk import Walk

FloatArray = NDArray[np.float64]

OUTPUT_HZ = 2.0


def start_of(walk: Walk) -> tuple[float, FloatArray, int]:
    """Start time, position and floor: the first landmark (InputError without one)."""
    lm = walk.landmarks
    if lm is None or not len(lm):
        raise InputError("no landmark to start from (the track starts at the first landmark "
                         "press)", walk.session.path)
    fl = 0 if walk.landmarks_floor is None else int(walk.landmarks_floor[0])
    return float(lm.t_s[0]), np.array([lm.x_m[0], lm.y_m[0]]), fl


def baro_floors(walk: Walk, venue: Venue, t_s: FloatArray) -> NDArray[np.int64]:
    """Floor at times ``t_s`` from the barometer (the start floor without one)."""
    t0, _, f0 = start_of(walk)
    p = walk.pressure_at(np.concatenate([[t0], np.asarray(t_s, dtype=float)]))
    if p is None:
        return np.full(len(t_s), f0, dtype=np.int64)
    return venue.floor_of(p[1:], float(p[0]), f0)


PRIOR_HDE_GATE_RAD = float(np.radians(30.0))
"""The building-direction gate of the dead-reckoning prior that centres a local kNN search."""


def prior_track(walk: Walk, venue: Venue) -> tuple[FloatArray, FloatArray]:
    """Causal dead reckoning with the building directions (gate ``PRIOR_HDE_GATE_RAD``), no radio
    and no corridors: event times and positions, the centres of a local kNN search."""
    t0, p0, _ = start_of(walk)
    ev = _events(walk, venue, t0, np.zeros(0), np.zeros((0, 2)))
    prm = replace(venue.params, fix_sigma_m=float("inf"), corridor_gate_m=0.0,
                  hde_gate_rad=PRIOR_HDE_GATE_RAD)
    out = filter_events(venue, t0, p0, ev, np.zeros(len(ev[0]) + 1, np.int64), prm)  # no
    return out["t_s"], out["xy_m"]  # corridors: the floors are not read


def knn_fixes(walk: Walk, venue: Venue, maps: dict[int | None, FingerprintMap],
              t_from_s: float, floors: str = "baro", spread: bool = False,
              prior: tuple[FloatArray, FloatArray] | None = None,
              radius_m: float = float("inf")) -> Any:
    """Times, kNN positions and floors of the epochs after ``t_from_s`` that hear the map (and,
    with ``spread``, the neighbours' weighted spread, m).

    ``floors="baro"``: each epoch queries the map of its barometric floor (all floors when that
    floor has no map); ``"radio"``: the all-floors map, floor by the neighbours' vote. With a
    ``prior`` (times, positions: :func:`prior_track`) and a finite ``radius_m``, each epoch
    searches only the map vectors within ``radius_m`` of the prior's latest position at or before
    it (causal); an epoch with none there gives no fix."""
    return knn_fixes_ks(walk, venue, maps, t_from_s, None, floors, spread, prior, radius_m)[None]


def knn_fixes_ks(walk: Walk, venue: Venue, maps: dict[int | None, FingerprintMap],
                 t_from_s: float, ks: Sequence[int] | None, floors: str = "baro",
                 spread: bool = False, prior: tuple[FloatArray, FloatArray] | None = None,
                 radius_m: float = float("inf")) -> dict[int | None, Any]:
    """:func:`knn_fixes` for several ``k`` from one neighbour search per floor (the leave-route-out
    of ``venue build``), each ``k``'s output that of :func:`knn_fixes` with maps of that ``k``
    (:meth:`FingerprintMap.predict_ks`); ``ks=None``: the maps' own ``k``, as the key None."""
    keys: list[int | None] = [None] if ks is None else [int(k) for k in ks]
    fp = venue.fingerprints
    if fp is None or None not in maps:
        empty = (np.zeros(0), np.zeros((0, 2)), np.zeros(0, np.int64))
        return {k: (*empty, np.zeros(0)) if spread else empty for k in keys}
    v = walk.vectors(fp.windows_s)
    after = v.t_s > t_from_s
    t = v.t_s[after]
    rss = v.rss_dbm[after]
    fl = baro_floors(walk, venue, t) if floors == "baro" else None
    out: dict[int | None, Any] = {}
    for k, (xy, fo, sp) in knn_by_floor_ks(maps, t, rss, v.transmitters, fl, ks, prior,
                                           radius_m).items():
        ok = np.isfinite(xy[:, 0])
        if fl is not None:
            fo = fl
        out[k] = (t[ok], xy[ok], fo[ok], sp[ok]) if spread else (t[ok], xy[ok], fo[ok])
    return out


def knn_by_floor(maps: dict[int | None, FingerprintMap], t: FloatArray, rss: FloatArray,
                 transmitters: Sequence[str], fl: NDArray[np.int64] | None,
                 prior: tuple[FloatArray, FloatArray] | None = None,
                 radius_m: float = float("inf")) -> tuple[FloatArray, NDArray[np.int64],
                                                          FloatArray]:
    """kNN positions, floors and spreads of the epochs ``t`` (their RSS rows over
    ``transmitters``; NaN where nothing the map knows is heard): each epoch queries the map of its
    floor ``fl`` (all floors' map when that floor has none, or when ``fl`` is None), searching
    within ``radius_m`` of the ``prior``'s latest position at or before it (:func:`knn_fixes`)."""
    return knn_by_floor_ks(maps, t, rss, transmitters, fl, None, prior, radius_m)[None]


def knn_by_floor_ks(maps: dict[int | None, FingerprintMap], t: FloatArray, rss: FloatArray,
                    transmitters: Sequence[str], fl: NDArray[np.int64] | None,
                    ks: Sequence[int] | None, prior: tuple[FloatArray, FloatArray] | None = None,
                    radius_m: float = float("inf")
                    ) -> dict[int | None, tuple[FloatArray, NDArray[np.int64], FloatArray]]:
    """:func:`knn_by_floor` per ``k`` of ``ks`` from one search (``None``: the maps' own ``k``,
    as the key None; :func:`knn_fixes_ks`)."""
    keys: list[int | None] = [None] if ks is None else [int(k) for k in ks]
    res = {k: (np.full((len(t), 2), np.nan), np.zeros(len(t), np.int64), np.full(len(t), np.nan))
           for k in keys}
    groups = [None] if fl is None else sorted(set(fl.tolist()))
    for g in groups:
        m = maps.get(g, maps[None])  # a floor without a map of its own: all floors'
        rows = np.ones(len(t), bool) if g is None else fl == g  # type: ignore[comparison-overlap]
        assert m.transmitters_ is not None
        q = align_columns(rss[rows], transmitters, m.transmitters_)
        heard = np.isfinite(q).any(axis=1)
        idx = np.flatnonzero(rows)[heard]
        if len(idx):
            centers = None
            if prior is not None and np.isfinite(radius_m):
                j = np.maximum(np.searchsorted(prior[0], t[idx], side="right") - 1, 0)
                centers = prior[1][j]
            got = {None: m.predict(q[heard], centers_m=centers, radius_m=radius_m)} \
                if ks is None else m.predict_ks(q[heard], keys, centers, radius_m)  # type: ignore[arg-type]
            for k, (p, f, sd) in got.items():
                xy, fo, sp = res[k]
                xy[idx], fo[idx], sp[idx] = p, f, sd
    return res


TIE_S = 1e-6
"""Events this close are at the same time for their order (:func:`merge_events`)."""


def _events(walk: Walk, venue: Venue, t0: float, fix_t: FloatArray, fix_xy: FloatArray,
            directions: bool = True
            ) -> tuple[FloatArray, NDArray[np.int64], FloatArray, FloatArray, FloatArray,
                       NDArray[np.bool_]]:
    """The events of a track with the venue's step model; ``directions``: whether its filter
    measures the building's directions (the heading arbiter's referee, :func:`step_headings`)."""
    t_st, len_st, psi_st = walk.steps_with(*venue.pdr_for(walk.device), venue.stair_factor,
                                           venue.heading_tau_s, venue.heading_gyro_dps)
    st = walk.steps_t_s > t0 if len(t_st) else t_st > t0  # taken after the start (a bout's
    # first steps before it are not applied when the bout is known after it)
    psi = step_headings(walk, venue, st, psi_st, directions)
    return merge_events(t_st[st], len_st[st], psi, straight_steps(psi), fix_t, fix_xy)


def merge_events(t_st: FloatArray, len_st: FloatArray, psi_st: FloatArray,
                 straight_st: NDArray[np.bool_], fix_t: FloatArray, fix_xy: FloatArray
                 ) -> tuple[FloatArray, NDArray[np.int64], FloatArray, FloatArray, FloatArray,
                            NDArray[np.bool_]]:
    """Steps (times, lengths, headings, straight flags) and fixes (times, positions) as the venue
    EKF's time-ordered events: times, kinds, step lengths, step headings, fix positions, straight
    flags (a step before a fix at the same time, to :data:`TIE_S`: a step on the 50 Hz grid
    and an epoch of the 1 s grid from the same first sample meet up to rounding, which the live
    tracker's clock offset changes)."""
    n_s, n_f = len(t_st), len(fix_t)
    t = np.concatenate([t_st, fix_t])
    kind = np.concatenate([np.full(n_s, STEP), np.full(n_f, FIX)]).astype(np.int64)
    length = np.concatenate([len_st, np.zeros(n_f)])
    psi = np.concatenate([psi_st, np.zeros(n_f)])
    xy = np.vstack([np.zeros((n_s, 2)), np.asarray(fix_xy).reshape(-1, 2)])
    straight = np.concatenate([straight_st, np.zeros(n_f, bool)])
    order = np.lexsort((kind, np.round(t / TIE_S)))  # time to TIE_S, then steps first
    return t[order], kind[order], length[order], psi[order], xy[order], straight[order]


def run_events(venue: Venue, p0: FloatArray, events: tuple[Any, ...], floors: NDArray[np.int64],
               params: VenueEkfParams) -> VenueEkfRun:
    """The venue EKF's run from ``p0`` over :func:`_events`' output with the venue's directions
    and corridors; ``floors`` is the floor at the start and at every event (:func:`filter_events`,
    and the leave-route-out's runs, :func:`pocketnav.venue.crossval.run_states`)."""
    t, kind, length, psi, xy, straight = events
    return run_venue_ekf(t, kind, length, psi, xy, np.array([p0[0], p0[1], 0.0]),
                         np.array(venue.directions_rad), straight, params, venue.corridors,
                         venue.corridor_floor, floors[1:])


def filter_events(venue: Venue, t0: float, p0: FloatArray, events: tuple[Any, ...],
                  floors: NDArray[np.int64], params: VenueEkfParams, smooth: bool = False
                  ) -> dict[str, Any]:
    """Run the venue EKF (and, with ``smooth``, its RTS) from ``p0`` at ``t0`` over
    :func:`_events`' output; ``floors`` is the floor at ``t0`` and at every event. Returns the
    event track as :func:`track_events` does, plus per row the event ``kind`` (-1 for the start),
    ``step_len_m``, ``step_psi_rad`` (the step's heading before the bias) and the filter's
    heading bias ``bias_rad`` (what the live tracker's speed and heading are made of)."""
    t, kind, length, psi, _, _ = events
    run = run_events(venue, p0, events, floors, params)
    x, P = rts_venue(run) if smooth else (run.x, run.P)
    P0 = np.eye(2) * params.pos0_sigma_m ** 2
    return {"t_s": np.concatenate([[t0], t]), "xy_m": np.vstack([p0, x[:, :2]]),
            "floor": floors, "cov_m2": np.concatenate([P0[None], P[:, :2, :2]]),
            "n_fixes": int(np.sum(kind == FIX)), "n_fixes_used": int(run.used.sum()),
            "kind": np.concatenate([[-1], kind]), "step_len_m": np.concatenate([[0.0], length]),
            "step_psi_rad": np.concatenate([[np.nan], psi]),
            "bias_rad": np.concatenate([[0.0], x[:, 2]])}


def method_params(params: VenueEkfParams, method: str) -> VenueEkfParams:
    """The filter settings a method runs with: ``pdr`` is the steps alone, ``pdr-hde`` the
    steps and the building's directions (no radio, no corridors, no own path); the others take
    the venue's."""
    if method not in ("pdr", "pdr-hde"):
        return params
    return replace(params, fix_sigma_m=float("inf"), corridor_gate_m=0.0, own_path_gate_m=0.0,
                   hde_gate_rad=params.hde_gate_rad if method == "pdr-hde" else 0.0)


def track_events(walk: Walk, venue: Venue, method: str,
                 maps: dict[int | None, FingerprintMap] | None = None,
                 params: VenueEkfParams | None = None) -> dict[str, Any]:
    """Event-level causal (or smoothed) estimates: ``t_s``, ``xy_m``, ``floor``, ``cov_m2``,
    plus ``n_fixes`` / ``n_fixes_used``. The start is the first row."""
    if method not in METHODS:
        raise InputError(f"unknown venue method {method!r}; expected one of {', '.join(METHODS)}")
    t0, p0, f0 = start_of(walk)
    if maps is None:  # fitted once per venue (Fingerprints.maps), read by the kNN methods only
        maps = venue.fingerprints.maps() if venue.fingerprints is not None else {}
    params = params or venue.params
    if method == "knn":
        ft, fxy, ffl, fsd = knn_fixes(walk, venue, maps, t0, floors="radio", spread=True)
        var = np.concatenate([[params.pos0_sigma_m ** 2], np.maximum(fsd, 1.0) ** 2 / 2.0])
        cov = var[:, None, None] * np.eye(2)[None]
        return {"t_s": np.concatenate([[t0], ft]), "xy_m": np.vstack([p0, fxy]),
                "floor": np.concatenate([[f0], ffl]), "cov_m2": cov, "n_fixes": len(ft),
                "n_fixes_used": len(ft)}
    if method == "wls":
        ft, fxy, fcov = wls_fixes(walk, venue, t0, lambda t: baro_floors(walk, venue, t))
        tt = np.concatenate([[t0], ft])
        cov = np.concatenate([np.eye(2)[None] * params.pos0_sigma_m ** 2, fcov])
        return {"t_s": tt, "xy_m": np.vstack([p0, fxy]), "floor": baro_floors(walk, venue, tt),
                "cov_m2": cov, "n_fixes": len(ft), "n_fixes_used": len(ft)}
    if method in ("pdr", "pdr-hde"):
        ft, fxy = np.zeros(0), np.zeros((0, 2))
        params = method_params(params, method)
    elif not params.takes_fixes:
        # the radio off (the venue's choice): every fix would be gated with no update, and the
        # 2 Hz track, its covariance and floors are the same without them (tests/live/
        # test_incremental.py), so the kNN search is not run
        ft, fxy = np.zeros(0), np.zeros((0, 2))
    else:
        local = np.isfinite(params.knn_radius_m)
        ft, fxy, _ = knn_fixes(walk, venue, maps, t0, floors="baro",
                               prior=prior_track(walk, venue) if local else None,
                               radius_m=params.knn_radius_m)
    if method == "pf":  # the map-aware particle filter (pocketnav.venue.walkable), fused's fixes
        from pocketnav.venue.walkable import track_pf
        return track_pf(walk, venue, params, (t0, p0, f0), ft, fxy,
                        lambda t: baro_floors(walk, venue, t),
                        track_events(walk, venue, "pdr-hde", maps, params))
    ev = _events(walk, venue, t0, ft, fxy, params.hde_gate_rad > 0)
    fl = baro_floors(walk, venue, np.concatenate([[t0], ev[0]]))
    return filter_events(venue, t0, p0, ev, fl, params, smooth=method == "fused-rts")


def sample(events: dict[str, Any], t_grid: FloatArray) -> dict[str, Any]:
    """The latest event estimate at or before each grid time (grid times before the start get
    none and are dropped)."""
    k = np.searchsorted(events["t_s"], t_grid, side="right") - 1
    ok = k >= 0
    k = k[ok]
    return {"t_s": t_grid[ok], "xy_m": events["xy_m"][k], "floor": events["floor"][k],
            "cov_m2": events["cov_m2"][k]}


def output_grid(walk: Walk) -> FloatArray:
    """The 2 Hz output times from the start to the end of the recording."""
    t0, _, _ = start_of(walk)
    return output_times(t0, walk.session.t_end_s)


def output_times(t0_s: float, t1_s: float) -> FloatArray:
    """The :data:`OUTPUT_HZ` output times from ``t0_s`` to ``t1_s`` (at least ``t0_s``)."""
    t1 = max(t1_s, t0_s)
    return np.asarray(t0_s + np.arange(int(np.floor((t1 - t0_s) * OUTPUT_HZ)) + 1) / OUTPUT_HZ)


def track_walk(walk: Walk, venue: Venue, method: str,
               maps: dict[int | None, FingerprintMap] | None = None,
               params: VenueEkfParams | None = None) -> Trajectory:
    """The 2 Hz track of one recording (module docstring): a Trajectory with ``cov_m2`` and
    ``extra["floor"]``."""
    ev = track_events(walk, venue, method, maps, params)
    s = sample(ev, output_grid(walk))
    return Trajectory(s["t_s"], s["xy_m"][:, 0], s["xy_m"][:, 1], method, cov_m2=s["cov_m2"],
                      extra={"floor": s["floor"].astype(float)})


__all__ = ["METHODS", "CAUSAL", "OUTPUT_HZ", "output_times", "track_walk", "track_events",
           "method_params", "filter_events",
           "run_events", "sample", "output_grid", "knn_fixes", "baro_floors", "start_of"]
