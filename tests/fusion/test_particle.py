"""The map-aware particle filter: walls, floors, recovery, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import ConfigError
from pocketnav.fusion.methods import TABLE, map_free_names, method_spec
from pocketnav.fusion.particle import ParticleConfig, ParticleFilter, run_particle
from pocketnav.walkable import from_plan, inside_polygon

L_OUTLINE = [[0, 0], [20, 0], [20, 3], [3, 3], [3, 20], [0, 20]]
CFG = ParticleConfig(n_particles=300, seed=3)


def _l_walk(bias_rad=0.25, n_pad=0):
    """PDR displacements of a walk along the L's two legs (1.2 m a second), its heading biased so
    that dead reckoning runs into the walls."""
    way = np.array([[1.5, 18.0], [1.5, 1.5], [18.0, 1.5]])
    pts = [way[0]]
    for a, b in zip(way[:-1], way[1:], strict=True):
        n = int(np.ceil(np.hypot(*(b - a)) / 1.2))
        pts += [a + (b - a) * (k + 1) / n for k in range(n)]
    d = np.diff(np.array(pts), axis=0)
    c, s = np.cos(bias_rad), np.sin(bias_rad)
    d = d @ np.array([[c, s], [-s, c]])
    return way[0], np.vstack([d, np.zeros((n_pad, 2))])


def test_no_particle_ends_inside_a_wall_on_an_l_corridor():
    sp = from_plan([{"outline": L_OUTLINE, "walls": []}])
    start, d = _l_walk()
    pf = ParticleFilter(sp, *start, config=CFG)
    dead = 0
    for k in range(len(d)):
        out = pf.update(d[k], 1.0)
        dead += int(out[8])
        P, w = pf.state()
        live = P[w > 0]
        assert inside_polygon(live[:, 0], live[:, 1], np.array(L_OUTLINE)).all()
        assert sp.is_free(live[:, :2]).all()
    assert dead > 0  # the biased steps did run into walls: the rule was exercised
    # and the estimate came round the corner instead of leaving the building
    assert out[0] > 12.0 and out[1] < 3.0


def test_the_estimate_does_not_cut_a_corner_when_the_cloud_is_out_of_its_sight():
    """Seed 20161117's path 1 at epoch 337 (docs/map_aware.md): the estimate sat in one leg of a
    junction while every live particle had gone round the corner into the other; the estimate
    jumped to the nearest particle and its 1 s segment crossed the corner's two walls. Here the
    same situation on the L: the estimate in the lower leg, the whole cloud in the upper one."""
    sp = from_plan([{"outline": L_OUTLINE, "walls": []}])
    pf = ParticleFilter(sp, 6.0, 2.5, config=CFG)
    rng = np.random.default_rng(1)
    pf.px[:] = rng.uniform(1.0, 2.5, len(pf.px))
    pf.py[:] = rng.uniform(5.0, 7.0, len(pf.px))
    assert sp.is_free(pf.state()[0][:, :2]).all()
    prev = pf.est[:2].copy()
    track = [prev]
    for _ in range(3):  # standing still: the cloud stays where it is
        out = pf.update([0.0, 0.0], 1.0)
        track.append(out[:2].copy())
    xy = np.array(track)
    assert sp.wall_crossings(xy) == 0 and sp.is_free(xy).all()
    assert np.hypot(xy[-1, 0] - 1.75, xy[-1, 1] - 6.0) < 0.5  # and it reached the cloud


def test_soft_walkable_space_weights_instead_of_killing():
    """off_walkable_p > 0 (a survey's corridors): a particle that leaves walkable space lives on
    with that share of the weight; with 1 the walkable space has no effect at all."""
    corridor = [[0, 0], [40, 0], [40, 3], [0, 3]]
    sp = from_plan([{"outline": corridor}])
    d = np.array([[1.0, 0.35]])  # heading out of the corridor through its side
    for p in (0.2, 1.0):
        cfg = CFG.replace(off_walkable_p=p, resample_frac=1e-9)
        pf = ParticleFilter(sp, 2.0, 1.5, config=cfg)
        for _ in range(3):
            out = pf.update(d[0], 1.0)
            assert out[8] == 0  # nobody died
        P, w = pf.state()
        inside = sp.is_free(P[:, :2])
        assert 0 < inside.sum() < len(w)  # the cloud straddles the corridor's side
        if p == 1.0:
            np.testing.assert_allclose(w, 1.0 / len(w))
            assert abs(out[1] - P[:, 1].mean()) < 1e-9  # the estimate is the plain mean
            assert out[1] > 2.5  # dead reckoning: the estimate leaves the corridor with it
        else:
            assert w[~inside].max() < w[inside].max() * (p + 1e-9)
    with pytest.raises(ConfigError, match="off_walkable_p"):
        ParticleConfig(off_walkable_p=1.5)


def test_streaming_equals_batch_and_the_seed_decides():
    sp = from_plan([{"outline": L_OUTLINE, "walls": []}])
    start, d = _l_walk()
    n = len(d)
    t = np.arange(1, n + 1, dtype=float)
    rng = np.random.default_rng(0)
    fix = np.full((n, 2), np.nan)
    fix[::3] = np.array([[1.5, 10.0]]) + rng.normal(0, 1, (len(fix[::3]), 2))
    sd = np.full(n, 2.0)
    batch = run_particle(sp, *start, 0.0, t, d, CFG, fix_xy_m=fix, fix_sigma_m=sd)
    pf = ParticleFilter(sp, *start, config=CFG)
    stream = np.array([pf.update(d[k], 1.0, None if np.isnan(fix[k, 0]) else fix[k], sd[k])
                       for k in range(n)])
    np.testing.assert_array_equal(stream[:, :2], batch.xy_m)
    again = run_particle(sp, *start, 0.0, t, d, CFG, fix_xy_m=fix, fix_sigma_m=sd)
    np.testing.assert_array_equal(again.xy_m, batch.xy_m)
    other = run_particle(sp, *start, 0.0, t, d, CFG.replace(seed=4), fix_xy_m=fix,
                         fix_sigma_m=sd)
    assert not np.array_equal(other.xy_m, batch.xy_m)
    assert np.all(batch.cov_m2[:, 0, 0] >= 0) and np.all(np.isfinite(batch.cov_m2))


def test_floor_changes_only_at_connectors():
    corridor = [[0, 0], [40, 0], [40, 3], [0, 3]]
    conn = np.array([[30.0, 1.5, 2.0, 0, 1]])
    sp = from_plan([{"floor": 0, "outline": corridor}, {"floor": 1, "outline": corridor}],
                   connectors=conn)
    d = np.tile([[1.0, 0.0]], (36, 1))
    cfg = CFG.replace(resample_frac=1e-9)  # no resampling: a particle keeps its index
    pf = ParticleFilter(sp, 2.0, 1.5, 0, cfg)
    changed_at = []
    prev = pf.state()[0]
    for k in range(len(d)):
        out = pf.update(d[k], 1.0, floor=1 if k >= 5 else 0)  # the barometer says 1 from 5 s
        P = pf.state()[0]
        ch = P[:, 2] != prev[:, 2]
        changed_at += np.hypot(P[ch, 0] - 30.0, P[ch, 1] - 1.5).tolist()
        assert (P[P[:, 0] < 27.9, 2] == 0).all()  # short of the stairs nobody changed floor
        prev = P
    assert changed_at and max(changed_at) <= 2.0
    assert int(out[5]) == 1  # the estimate ends on floor 1 (layer 1)


def test_recovery_when_every_particle_dies():
    sp = from_plan([{"outline": L_OUTLINE, "walls": []}])
    pf = ParticleFilter(sp, 1.5, 10.0, config=CFG)
    out = pf.update([0.5, 0.0], 1.0)
    assert out[7] == 0
    out = pf.update([60.0, 0.0], 1.0)  # through the wall: every step dies, every retry too
    assert out[7] == 2
    P, w = pf.state()
    assert np.isfinite(P).all() and w.sum() == pytest.approx(1.0)
    assert P[:, 0].mean() > 30.0  # the walls were ignored for that step: the track goes on


def test_config_and_method_table():
    with pytest.raises(ConfigError, match="n_particles"):
        ParticleConfig(n_particles=0)
    with pytest.raises(ConfigError, match="outlier_eps"):
        ParticleConfig(outlier_eps=0.0)
    assert method_spec("pf-smart-pl").needs_plan and method_spec("pf-smart-pl").causal
    assert method_spec("ekf-smart-pl-tc-rts-map").needs_plan
    assert set(TABLE) - set(map_free_names()) == {"pf-smart-pl", "ekf-smart-pl-tc-rts-map",
                                                  "pf-smart-pl-smooth"}


def test_soft_walkable_space_lets_the_floor_change_off_the_connectors_at_a_price():
    corridor = [[0, 0], [40, 0], [40, 3], [0, 3]]
    conn = np.array([[30.0, 1.5, 2.0, 0, 1]])
    sp = from_plan([{"floor": 0, "outline": corridor}, {"floor": 1, "outline": corridor}],
                   connectors=conn)
    for p, expect in ((0.0, 0), (0.3, 1)):
        pf = ParticleFilter(sp, 2.0, 1.5, 0, CFG.replace(off_walkable_p=p, resample_frac=1e-9))
        out = pf.update([1.0, 0.0], 1.0, floor=1)  # the barometer says 1, far from the stairs
        P, w = pf.state()
        assert int(out[5]) == expect and (P[:, 2] == expect).all()
        if p:  # every particle paid the off-connector share: the weights stay equal
            np.testing.assert_allclose(w, 1.0 / len(w))
