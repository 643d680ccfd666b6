"""The inner leave-route-out of ``venue build``: every survey walk tracked with the venue of the
other routes for every setting of the grid, and its competition landmark errors
(:func:`pocketnav.venue.build.choose_heading_tau`, :func:`pocketnav.venue.build.choose_settings`
make the tables and choose from them).

Every setting's errors are, to the last bit, those of tracking the walk with that setting
(:func:`pocketnav.venue.track.filter_events`) and scoring its 2 Hz track (:func:`score_walk`).
What does not depend on the setting is done once instead of once per setting:

- per walk (:class:`WalkScorer`): the 2 Hz output grid and the grid time each landmark is scored
  at (the latest at or before its press);
- per event set (the steps and fixes of one walk, window, ``k`` and search radius, shared by every
  step model, fix sigma and gate): the event each landmark then reads and its floor error; a run
  gives only its positions at those events;
- per window and search radius: the kNN fixes of every ``k`` from one neighbour search
  (:func:`pocketnav.venue.track.knn_fixes_ks`);
- without radio (an infinite fix sigma, a gate of -1): a fix is an event that changes neither the
  state nor its covariance, so such a run is the run of the steps alone, read at the events: the
  heading stage's run of the same setting, or one run per step model and gate shared by every
  window and ``k`` (:func:`dead_reckoning`).

A run whose positions are not all finite is scored the slow way (:func:`score_walk` of
:func:`pocketnav.venue.track.filter_events`), where the sampled track drops rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from itertools import product
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.fusion.venue_ekf import STEP, VenueEkfParams
from pocketnav.metrics import FLOOR_PENALTY_M, landmark_errors
from pocketnav.venue.model import Venue
from pocketnav.venue.steps import arbiter_half_life
from pocketnav.venue.track import (
    _events,
    baro_floors,
    filter_events,
    knn_fixes_ks,
    output_grid,
    prior_track,
    run_events,
    sample,
    start_of,
)
from pocketnav.venue.walk import Walk

FloatArray = NDArray[np.float64]
Fold = tuple[str, list[Walk], Venue, list[Walk]]
Errors = dict[tuple[Any, ...], list[tuple[str, dict[str, Any]]]]


def score_walk(walk: Walk, ev: dict[str, Any]) -> dict[str, Any]:
    """Competition landmark errors of an event track sampled at 2 Hz (the first press started
    it)."""
    lm = walk.landmarks
    assert lm is not None
    s = sample(ev, output_grid(walk))
    return landmark_errors(s["t_s"], s["xy_m"], s["floor"], lm.t_s,
                           np.column_stack([lm.x_m, lm.y_m]), walk.landmarks_floor, skip=1)


@dataclass(frozen=True)
class EventSet:
    """What every run over one event list reads (:meth:`WalkScorer.event_set`)."""

    row: NDArray[np.int64]
    """Per scored landmark, the row of the event track (0 = the start) it is scored at."""
    floor_error: FloatArray
    step_row: NDArray[np.int64]
    """Per scored landmark, how many steps precede its row (the row of a steps-only run + 1)."""


class WalkScorer:
    """:func:`score_walk` of one walk without sampling each track (module docstring)."""

    def __init__(self, walk: Walk):
        lm = walk.landmarks
        assert lm is not None
        self.walk = walk
        self.t0, self.p0, _ = start_of(walk)
        grid = output_grid(walk)
        self.tl = np.asarray(lm.t_s, dtype=float).reshape(-1)[1:]
        self.pl = np.column_stack([lm.x_m, lm.y_m]).astype(float).reshape(-1, 2)[1:]
        fl = walk.landmarks_floor
        self.fll = np.zeros(len(self.tl)) if fl is None else \
            np.asarray(fl, dtype=float).reshape(-1)[1:]
        k = np.searchsorted(grid, self.tl, side="right") - 1  # as landmark_errors on the grid
        self.have = k >= 0
        self.t_at = grid[np.where(self.have, k, 0)]
        self.n_missing = int(np.sum(~self.have))

    def event_set(self, events: tuple[Any, ...], floors: NDArray[np.int64]) -> EventSet:
        """The rows the landmarks read in an event track of ``events`` (:func:`_events`) with
        ``floors`` (at the start and every event), and their floor errors."""
        t = np.concatenate([[self.t0], events[0]])
        row = np.searchsorted(t, self.t_at, side="right") - 1  # as sample(): latest at or before
        fl_k = np.round(np.asarray(floors, dtype=float)[row])
        ferr = np.where(self.have, np.abs(fl_k - self.fll), np.nan)
        n_steps = np.concatenate([[0], np.cumsum(np.asarray(events[1]) == STEP)])
        return EventSet(row, ferr, n_steps[row])

    def errors(self, es: EventSet, xy: FloatArray) -> dict[str, Any]:
        """:func:`landmark_errors`' dict from the positions ``xy`` at ``es.row``."""
        hor = np.where(self.have, np.hypot(*(xy - self.pl).T), np.nan)
        return {"t_s": self.tl, "horizontal_m": hor, "floor_error": es.floor_error,
                "error_m": hor + FLOOR_PENALTY_M * es.floor_error, "n_missing": self.n_missing}

    def of_run(self, es: EventSet, x: FloatArray) -> dict[str, Any] | None:
        """Errors of a run's states ``x`` (one per event); None when a position is not finite."""
        if not (np.isfinite(x[:, :2]).all() and np.isfinite(self.p0).all()):
            return None
        return self.errors(es, np.vstack([self.p0[None], x[:, :2]])[es.row])

    def of_steps(self, es: EventSet, x_steps: FloatArray) -> dict[str, Any] | None:
        """Errors of a radio-free run read from the steps-only run's states ``x_steps``."""
        if not (np.isfinite(x_steps[:, :2]).all() and np.isfinite(self.p0).all()):
            return None
        return self.errors(es, np.vstack([self.p0[None], x_steps[:, :2]])[es.step_row])


def run_states(venue: Venue, p0: FloatArray, events: tuple[Any, ...],
               floors: NDArray[np.int64], params: VenueEkfParams) -> FloatArray:
    """The venue EKF's state per event, as :func:`pocketnav.venue.track.filter_events` runs it."""
    return run_events(venue, p0, events, floors, params).x


class Search:
    """The per-walk products shared by both stages of the leave-route-out: the scorers and the
    radio-free runs (their steps-only states, by fold, walk and setting)."""

    def __init__(self) -> None:
        self.scorers: dict[int, WalkScorer] = {}
        self.steps_only: dict[tuple[Any, ...], FloatArray] = {}

    def scorer(self, walk: Walk) -> WalkScorer:
        if id(walk) not in self.scorers:
            self.scorers[id(walk)] = WalkScorer(walk)
        return self.scorers[id(walk)]

    def score(self, walk: Walk, venue: Venue, events: tuple[Any, ...], es: EventSet,
              floors: NDArray[np.int64], params: VenueEkfParams,
              x: FloatArray | None = None, steps: bool = False) -> dict[str, Any]:
        """Errors of one setting from its states (``x``, one per event, or one per step with
        ``steps``; run here when None), the slow way where a position is not finite."""
        sc = self.scorer(walk)
        if x is None:
            x = run_states(venue, sc.p0, events, floors, params)
        out = sc.of_steps(es, x) if steps else sc.of_run(es, x)
        if out is None:
            out = score_walk(walk, filter_events(venue, sc.t0, sc.p0, events, floors, params))
        return out

    def dead_reckoning(self, key: tuple[Any, ...], walk: Walk, venue: Venue,
                       params: VenueEkfParams) -> FloatArray:
        """The steps-only run of a radio-free setting (``key``: fold, walk, step model, gates,
        own-path gate, blend time constant, gyro heading threshold, noise pair), run once."""
        if key not in self.steps_only:
            t0, p0, _ = start_of(walk)
            ev = _events(walk, venue, t0, np.zeros(0), np.zeros((0, 2)),
                         params.hde_gate_rad > 0)
            fl = baro_floors(walk, venue, np.concatenate([[t0], ev[0]]))
            self.steps_only[key] = run_states(venue, p0, ev, fl, params)
        return self.steps_only[key]


def gate_events(walk: Walk, venues: dict[bool, Venue], gates_deg: Sequence[float],
                t0: float, fix_t: FloatArray, fix_xy: FloatArray
                ) -> dict[tuple[bool, bool], tuple[Any, ...]]:
    """The event lists of ``walk`` per (per-phone step length, building directions measured)
    for the gates ``gates_deg``: a gate of 0 measures no direction, so it reads the step
    headings without the heading arbiter (:func:`pocketnav.venue.steps.arbiter_half_life`);
    where the venue has no arbiter, one list serves both."""
    out: dict[tuple[bool, bool], tuple[Any, ...]] = {}
    ons = {g > 0 for g in gates_deg}
    for pd, v in venues.items():
        if arbiter_half_life(v, True) == arbiter_half_life(v, False):
            ev = _events(walk, v, t0, fix_t, fix_xy)
            out.update({(pd, on): ev for on in ons})
        else:
            out.update({(pd, on): _events(walk, v, t0, fix_t, fix_xy, on) for on in ons})
    return out


def _event_sets(sc: WalkScorer, evs: dict[Any, tuple[Any, ...]], floors: NDArray[np.int64]
                ) -> dict[Any, EventSet]:
    """:meth:`WalkScorer.event_set` of the event lists ``evs``, once per distinct list (the
    lists :func:`gate_events` shares)."""
    done: dict[int, EventSet] = {}
    out: dict[Any, EventSet] = {}
    for k, ev in evs.items():
        if id(ev) not in done:
            done[id(ev)] = sc.event_set(ev, floors)
        out[k] = done[id(ev)]
    return out


def heading_errors(folds: Sequence[Fold], grid: Any, search: Search,
                   with_noise: Any, with_heading: Any) -> Errors:
    """The heading stage's errors per setting ``(per_device_k, gate, corridor gate, tau,
    gyro, noise)``, without the own path (a position measurement, chosen by the second stage
    as the radio is) (:func:`pocketnav.venue.build.choose_heading_tau`; ``(tau, gyro)`` of
    ``grid.heading_options()``; the fold's venue with it by ``with_heading``,
    :func:`pocketnav.venue.build.venue_with_heading`), in its grid order."""
    errs: Errors = {}
    for r, train, fold, test in folds:
        heads = {h: with_heading(fold, train, *h) for h in grid.heading_options()}
        for w, (tau, gyro) in product(test, grid.heading_options()):
            sc = search.scorer(w)
            vt = heads[tau, gyro]
            venues = {pd: vt if pd else replace(vt, per_device={}) for pd in grid.per_device_k}
            evs = gate_events(w, venues, grid.hde_gate_deg, sc.t0, np.zeros(0), np.zeros((0, 2)))
            fl = baro_floors(w, vt, np.concatenate([[sc.t0], next(iter(evs.values()))[0]]))
            es = _event_sets(sc, evs, fl)
            for per_dev, gate, cg, noise in product(grid.per_device_k, grid.hde_gate_deg,
                                                    grid.corridor_gate_m,
                                                    grid.heading_noise_deg):
                if gate == 0 and cg == 0 and noise != grid.heading_noise_deg[0]:
                    continue  # nothing measures the heading: the noise pair changes no position
                prm = replace(with_noise(vt.params, noise), fix_sigma_m=float("inf"),
                              corridor_gate_m=cg, own_path_gate_m=0.0,
                              hde_gate_rad=float(np.radians(gate)))
                ek = (per_dev, gate > 0)
                x = run_states(vt, sc.p0, evs[ek], fl, prm)
                search.steps_only[(r, id(w), per_dev, gate, cg, 0.0, tau, gyro,
                                   tuple(noise))] = x
                errs.setdefault((per_dev, gate, cg, tau, gyro, tuple(noise)), []).append(
                    (r, search.score(w, vt, evs[ek], es[ek], fl, prm, x)))
    return errs


def settings_errors(folds: Sequence[Fold], grid: Any, search: Search,
                    heading: tuple[float, float], noise: Sequence[float], with_noise: Any,
                    fingerprints: Any, with_heading: Any) -> Errors:
    """The second stage's errors per setting ``(windows, k, radius, per_device_k, fix sigma,
    gate, corridor gate, own-path gate)`` (:func:`pocketnav.venue.build.choose_settings`), in its grid order,
    with the step heading ``(heading_tau_s, heading_gyro_dps)`` the first stage chose.
    ``fingerprints``: :func:`pocketnav.venue.build.fingerprints`; ``with_heading``:
    :func:`pocketnav.venue.build.venue_with_heading`."""
    errs: Errors = {}
    tau, gyro = heading
    for r, train, fold, test in folds:
        fold = with_heading(fold, train, tau, gyro)
        fold = replace(fold, params=with_noise(fold.params, noise))
        venues = {pd: fold if pd else replace(fold, per_device={}) for pd in grid.per_device_k}
        priors: dict[int, Any] = {}  # per fold: the prior depends on the training venue only
        # everything but the fingerprints is the same for every window of the fold
        for win in grid.windows:
            fp = fold.fingerprints if win == grid.windows[0] else \
                fingerprints(train, dict(win), grid.k[0])
            if fp is None:
                continue
            v = replace(fold, fingerprints=replace(fp, k=max(grid.k)))
            maps = v.fingerprints.maps()  # type: ignore[union-attr]
            fixes = {}
            for w, rad in product(test, grid.knn_radius_m):
                if np.isfinite(rad) and id(w) not in priors:
                    priors[id(w)] = prior_track(w, v)
                prior = priors.get(id(w)) if np.isfinite(rad) else None
                fixes[id(w), rad] = knn_fixes_ks(w, v, maps, search.scorer(w).t0, grid.k,
                                                 floors="baro", prior=prior, radius_m=rad)
            for k, w, rad in product(grid.k, test, grid.knn_radius_m):
                sc = search.scorer(w)
                ft, fxy, _ = fixes[id(w), rad][k]
                evs = gate_events(w, venues, grid.hde_gate_deg, sc.t0, ft, fxy)
                # the event times (so the floors) do not depend on the step model
                fl = baro_floors(w, fold, np.concatenate([[sc.t0], next(iter(evs.values()))[0]]))
                es = _event_sets(sc, evs, fl)
                for per_dev, sig, gate, cg, own in product(
                        grid.per_device_k, grid.fix_sigma_m, grid.hde_gate_deg,
                        grid.corridor_gate_m, grid.own_path_gate_m):
                    if not np.isfinite(sig) and np.isfinite(rad):
                        continue  # no radio: the search radius does not matter
                    prm = replace(fold.params, fix_sigma_m=sig, corridor_gate_m=cg,
                                  own_path_gate_m=own, hde_gate_rad=float(np.radians(gate)))
                    ek = (per_dev, gate > 0)
                    if np.isfinite(sig):
                        e = search.score(w, fold, evs[ek], es[ek], fl, prm)
                    else:
                        x = search.dead_reckoning((r, id(w), per_dev, gate, cg, own, tau, gyro,
                                                   tuple(noise)),
                                                  w, venues[per_dev], prm)
                        e = search.score(w, fold, evs[ek], es[ek], fl, prm, x, steps=True)
                    errs.setdefault((win, k, rad, per_dev, sig, gate, cg, own), []).append(
                        (r, e))
    return errs


__all__ = ["score_walk", "WalkScorer", "EventSet", "Search", "run_states", "heading_errors",
           "settings_errors"]
