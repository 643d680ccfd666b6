"""The inner leave-route-out of ``venue build`` (pocketnav.venue.crossval) gives, setting by
setting, the errors of tracking every walk with ``filter_events`` and scoring its 2 Hz track with
``score_walk`` to the last bit: against the plain loops it replaced (below, as they were at
ec50562), on a survey with two phone models, two ``k``, a local search, fixes and no radio, two
blend time constants and two noise pairs; and the shortcuts it takes one by one."""

from __future__ import annotations

from dataclasses import replace
from itertools import product

import numpy as np
import pytest

from pocketnav.fusion.venue_ekf import VenueEkfParams
from pocketnav.venue import build_venue, prepare, routes
from pocketnav.venue.build import (
    BuildGrid,
    _folds,
    fingerprints,
    venue_with_heading,
    with_heading_noise,
)
from pocketnav.venue.crossval import (
    Search,
    heading_errors,
    run_states,
    score_walk,
    settings_errors,
)
from pocketnav.venue.track import (
    _events,
    baro_floors,
    filter_events,
    knn_fixes,
    knn_fixes_ks,
    prior_track,
    start_of,
    track_events,
)
from pocketnav.venue.walkable import track_pf
from pocketnav.venue.walkable_learn import attach_walkable
from venue_synth import ROUTES, stair_walk, walk

GRID = BuildGrid(windows=((("wifi", 4.0),), (("ble", 4.0), ("wifi", 8.0))), k=(2, 4),
                 fix_sigma_m=(10.0, float("inf")), hde_gate_deg=(0.0, 15.0),
                 corridor_gate_m=(0.0, 2.5), own_path_gate_m=(0.0, 3.0),
                 per_device_k=(False, True),
                 knn_radius_m=(float("inf"), 12.0), heading_tau_s=(0.0, 2.0),
                 heading_gyro_dps=(1.0,), heading_noise_deg=((0.5, 5.0), (2.0, 2.5)))


@pytest.fixture(scope="module")
def survey():
    # two phone models, so that a fold's training walks give one of them its own K
    return [prepare(walk(r, s, device="A" if s % 2 else "B", attitude=True)) for r in ROUTES
            for s in (1, 2, 3)] + [prepare(stair_walk(7))]


@pytest.fixture(scope="module")
def folds(survey):
    return _folds(survey, routes(survey), GRID, VenueEkfParams())


def _heading_reference(folds, grid):
    """choose_heading_tau's loops at ec50562."""
    errs = {}
    for r, train, fold, test in folds:
        for w, (tau, gyro) in product(test, grid.heading_options()):
            t0, p0, _ = start_of(w)
            vt = venue_with_heading(fold, train, tau, gyro)
            evs = {pd: _events(w, vt if pd else replace(vt, per_device={}), t0, np.zeros(0),
                               np.zeros((0, 2))) for pd in grid.per_device_k}
            fl = baro_floors(w, vt, np.concatenate([[t0], evs[grid.per_device_k[0]][0]]))
            for per_dev, gate, cg, noise in product(grid.per_device_k, grid.hde_gate_deg,
                                                    grid.corridor_gate_m,
                                                    grid.heading_noise_deg):
                if gate == 0 and cg == 0 and noise != grid.heading_noise_deg[0]:
                    continue
                prm = replace(with_heading_noise(vt.params, noise), fix_sigma_m=float("inf"),
                              corridor_gate_m=cg, hde_gate_rad=float(np.radians(gate)))
                ev = filter_events(vt, t0, p0, evs[per_dev], fl, prm)
                errs.setdefault((per_dev, gate, cg, tau, gyro, tuple(noise)), []).append(
                    (r, score_walk(w, ev)))
    return errs


def _settings_reference(folds, grid, heading, noise):
    """choose_settings' loops at ec50562."""
    errs = {}
    for r, train, fold, test in folds:
        fold = venue_with_heading(fold, train, *heading)
        fold = replace(fold, params=with_heading_noise(fold.params, noise))
        priors = {}
        for win in grid.windows:
            fp = fold.fingerprints if win == grid.windows[0] else \
                fingerprints(train, dict(win), grid.k[0])
            if fp is None:
                continue
            for k in grid.k:
                v = replace(fold, fingerprints=replace(fp, k=k))
                maps = v.fingerprints.maps()
                for w, rad in product(test, grid.knn_radius_m):
                    t0, p0, _ = start_of(w)
                    if np.isfinite(rad) and w.name not in priors:
                        priors[w.name] = prior_track(w, v)
                    prior = priors.get(w.name) if np.isfinite(rad) else None
                    ft, fxy, _ = knn_fixes(w, v, maps, t0, floors="baro", prior=prior,
                                           radius_m=rad)
                    evs = {pd: _events(w, v if pd else replace(v, per_device={}), t0, ft, fxy)
                           for pd in grid.per_device_k}
                    fl = baro_floors(w, v, np.concatenate([[t0], evs[grid.per_device_k[0]][0]]))
                    for per_dev, sig, gate, cg, own in product(
                            grid.per_device_k, grid.fix_sigma_m, grid.hde_gate_deg,
                            grid.corridor_gate_m, grid.own_path_gate_m):
                        if not np.isfinite(sig) and np.isfinite(rad):
                            continue
                        prm = replace(fold.params, fix_sigma_m=sig, corridor_gate_m=cg,
                                      own_path_gate_m=own, hde_gate_rad=float(np.radians(gate)))
                        ev = filter_events(v, t0, p0, evs[per_dev], fl, prm)
                        errs.setdefault((win, k, rad, per_dev, sig, gate, cg, own), []).append(
                            (r, score_walk(w, ev)))
    return errs


def _same_errors(a, b):
    assert list(a) == list(b)  # the same settings in the same (grid) order
    for key in a:
        assert [r for r, _ in a[key]] == [r for r, _ in b[key]], key
        for (_, x), (_, y) in zip(a[key], b[key], strict=True):
            assert sorted(x) == sorted(y)
            assert x["n_missing"] == y["n_missing"]
            for f in ("t_s", "horizontal_m", "floor_error", "error_m"):
                assert x[f].dtype == y[f].dtype and x[f].tobytes() == y[f].tobytes(), (key, f)


def test_both_stages_give_the_plain_loops_errors_to_the_last_bit(survey, folds):
    fold_venues = [f[2] for f in folds]
    assert any(v.per_device for v in fold_venues)  # a fold has a phone with its own K
    search = Search()
    got = heading_errors(folds, GRID, search, with_heading_noise, venue_with_heading)
    _same_errors(got, _heading_reference(folds, GRID))
    # the second stage with a blend and the second noise pair: the radio-free rows read from
    # the heading stage's runs of the same setting
    before = set(search.steps_only)
    got = settings_errors(folds, GRID, search, (2.0, 0.0), [2.0, 2.5], with_heading_noise,
                          fingerprints, venue_with_heading)
    _same_errors(got, _settings_reference(folds, GRID, (2.0, 0.0), [2.0, 2.5]))
    # every radio-free row came from the first stage but where it skipped the second noise pair
    # (nothing measures the heading) and the own path's (not in the first stage): those
    # steps-only runs are made here, once per walk, step model (and gates, with the own path)
    made = set(search.steps_only) - before
    plain = {key for key in made if key[5] == 0}
    assert plain and all(key[3] == 0 and key[4] == 0 for key in plain)
    assert len(plain) == len(survey) * len(GRID.per_device_k)
    own = [g for g in GRID.own_path_gate_m if g > 0]
    assert len(made - plain) == len(survey) * len(GRID.per_device_k) * len(GRID.hde_gate_deg) \
        * len(GRID.corridor_gate_m) * len(own)
    # and without the first stage's runs at all (another noise grid there)
    other = replace(GRID, heading_noise_deg=((0.5, 5.0),))
    search = Search()
    heading_errors(folds, other, search, with_heading_noise, venue_with_heading)
    got = settings_errors(folds, GRID, search, (0.0, 0.0), [2.0, 2.5], with_heading_noise,
                          fingerprints, venue_with_heading)
    _same_errors(got, _settings_reference(folds, GRID, (0.0, 0.0), [2.0, 2.5]))
    # the second stage with the gyro heading
    got = settings_errors(folds, GRID, Search(), (0.0, 1.0), [0.5, 5.0], with_heading_noise,
                          fingerprints, venue_with_heading)
    _same_errors(got, _settings_reference(folds, GRID, (0.0, 1.0), [0.5, 5.0]))


def test_the_knn_of_several_k_from_one_search_is_each_k_alone(survey, folds):
    _, _, fold, test = folds[0]
    w = test[0]
    t0 = start_of(w)[0]
    prior = prior_track(w, fold)
    for rad, pr in ((float("inf"), None), (12.0, prior), (3.0, prior)):
        both = knn_fixes_ks(w, fold, replace(fold.fingerprints, k=4).maps(), t0, (2, 4),
                            prior=pr, radius_m=rad)
        for k in (2, 4):
            one = knn_fixes(w, fold, replace(fold.fingerprints, k=k).maps(), t0, prior=pr,
                            radius_m=rad)
            assert len(one[0]) > 0
            for a, b in zip(both[k], one, strict=True):
                assert a.dtype == b.dtype and a.tobytes() == b.tobytes()


def test_a_run_with_a_position_that_is_not_finite_is_scored_the_slow_way(survey, folds):
    _, _, fold, test = folds[0]
    w = test[0]
    search = Search()
    sc = search.scorer(w)
    ev = _events(w, fold, sc.t0, np.zeros(0), np.zeros((0, 2)))
    fl = baro_floors(w, fold, np.concatenate([[sc.t0], ev[0]]))
    es = sc.event_set(ev, fl)
    x = run_states(fold, sc.p0, ev, fl, fold.params)
    slow = score_walk(w, filter_events(fold, sc.t0, sc.p0, ev, fl, fold.params))
    assert sc.of_run(es, x)["error_m"].tobytes() == slow["error_m"].tobytes()
    x_bad = x.copy()
    x_bad[len(x) // 2, 0] = np.nan
    assert sc.of_run(es, x_bad) is None and sc.of_steps(es, x_bad) is None
    got = search.score(w, fold, ev, es, fl, fold.params, x_bad)
    assert got["error_m"].tobytes() == slow["error_m"].tobytes()


def test_the_pf_of_a_cached_walkable_space_is_the_pf_of_track_events(survey):
    v = build_venue(survey, grid=BuildGrid(windows=((("wifi", 4.0),),), k=(4,),
                                           fix_sigma_m=(float("inf"),), hde_gate_deg=(15.0,),
                                           corridor_gate_m=(0.0,), per_device_k=(False,),
                                           knn_radius_m=(float("inf"),), heading_tau_s=(0.0,)))
    attach_walkable(v, survey)
    prm = replace(v.params, fix_sigma_m=float("inf"))
    spaces: dict = {}
    for w in survey[:3]:
        hde = track_events(w, v, "pdr-hde", {}, prm)
        for p in (0.02, 0.2):
            v.config["walkable"] = dict(v.config["walkable"], off_walkable_p=p)
            want = track_events(w, v, "pf", maps={}, params=prm)
            got = track_pf(w, v, prm, start_of(w), np.zeros(0), np.zeros((0, 2)),
                           lambda t, w=w: baro_floors(w, v, t), hde, spaces=spaces)
            for key in ("t_s", "xy_m", "floor", "cov_m2"):
                assert got[key].tobytes() == want[key].tobytes(), key
    assert len(spaces) >= 1
