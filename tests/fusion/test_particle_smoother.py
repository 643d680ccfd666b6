"""The particle filter's fixed-lag smoother (``pf-*-smooth``): it fixes the filter's lag at a
turn, it is seeded, it keeps the walls, and it smooths the very run of the filter."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import ConfigError, InputError
from pocketnav.fusion.methods import MethodSpec, method_spec
from pocketnav.fusion.particle import ParticleConfig, run_particle, run_particle_smooth
from pocketnav.walkable import from_plan

L_OUTLINE = [[0, 0], [20, 0], [20, 3], [3, 3], [3, 20], [0, 20]]
CFG = ParticleConfig(n_particles=300, seed=3)


def _walk(way: np.ndarray, speed: float = 1.2) -> np.ndarray:
    """Positions every second along the polyline ``way`` (its first point first)."""
    pts = [way[0]]
    for a, b in zip(way[:-1], way[1:], strict=True):
        n = int(np.ceil(np.hypot(*(b - a)) / speed))
        pts += [a + (b - a) * (k + 1) / n for k in range(n)]
    return np.array(pts)


@pytest.mark.parametrize("seed", [3, 6])
def test_the_smoother_fixes_the_filters_lag_at_a_turn(seed):
    """The PDR's steps are 10 % short and there is no radio before the turn: the filter's
    estimate falls behind the walker along the first leg of the L (about 1.5 m by the turn).
    Fixes after the turn show where the walker is; only the particles with the right step scale
    are then left, and the smoother carries their weight back onto the first leg."""
    sp = from_plan([{"outline": L_OUTLINE, "walls": []}])
    way = np.array([[1.5, 18.0], [1.5, 1.5], [18.0, 1.5]])
    truth = _walk(way)
    n = len(truth) - 1
    t = np.arange(1, n + 1, dtype=float)
    d = np.diff(truth, axis=0) * 0.9
    turn = int(np.argmin(np.hypot(*(truth[1:] - way[1]).T)))
    rng = np.random.default_rng(seed)
    fix = truth[1:] + rng.normal(0.0, 1.0, (n, 2))
    fix[:turn + 2] = np.nan
    cfg = CFG.replace(seed=seed)
    sm = run_particle_smooth(sp, *way[0], 0.0, t, d, cfg, fix_xy_m=fix,
                             fix_sigma_m=np.ones(n), lag_epochs=10)
    filt = run_particle(sp, *way[0], 0.0, t, d, cfg, fix_xy_m=fix, fix_sigma_m=np.ones(n))
    np.testing.assert_array_equal(sm.filtered.xy_m, filt.xy_m)  # the same filter run
    before = slice(turn - 4, turn + 2)
    e_f = np.hypot(*(filt.xy_m - truth[1:]).T)[before].mean()
    e_s = np.hypot(*(sm.xy_m - truth[1:]).T)[before].mean()
    assert e_f > 1.2  # the filter does lag
    assert e_s < 0.5 * e_f
    # without a lag the smoother is the filter's weights again: it cannot see the fixes
    sm0 = run_particle_smooth(sp, *way[0], 0.0, t, d, cfg, fix_xy_m=fix,
                              fix_sigma_m=np.ones(n), lag_epochs=0)
    assert np.hypot(*(sm0.xy_m - truth[1:]).T)[before].mean() > 0.8 * e_f


def _u_plan_walk(bias_rad: float):
    """A U round a 16 m wall in a 20 x 8 m room: east below the wall, north round its end, west
    above it; the PDR's heading biased towards the wall."""
    plan = [{"outline": [[0, 0], [20, 0], [20, 8], [0, 8]], "walls": [[[0, 4], [16, 4]]]}]
    sp = from_plan(plan)
    truth = _walk(np.array([[1.5, 2.0], [18.0, 2.0], [18.0, 6.0], [1.5, 6.0]]))
    c, s = np.cos(bias_rad), np.sin(bias_rad)
    d = np.diff(truth, axis=0) @ np.array([[c, s], [-s, c]])
    return sp, truth, d


@pytest.mark.parametrize("bias_rad, lag", [(-0.15, 10), (-0.6, 3), (-0.6, 1000)])
def test_no_smoothed_leg_crosses_a_wall(bias_rad, lag):
    """Steps biased into the wall (at -0.6 rad most of the cloud dies against it and is reborn
    around the estimate, whose parents come from backward simulation); lineages on both sides of
    the wall. Every 1 s leg of the smoothed track keeps out of the wall (exact crossings with the
    plan's segments) and every point is walkable, for a short lag, a longer one and the whole
    lineage (a lag longer than the walk)."""
    sp, truth, d = _u_plan_walk(bias_rad)
    n = len(d)
    t = np.arange(1, n + 1, dtype=float)
    rng = np.random.default_rng(2)
    fix = truth[1:] + rng.normal(0.0, 2.5, (n, 2))
    sm = run_particle_smooth(sp, *truth[0], 0.0, t, d, CFG, fix_xy_m=fix,
                             fix_sigma_m=np.full(n, 2.5), lag_epochs=lag)
    if bias_rad < -0.5:
        assert (sm.filtered.n_dead > 0.9 * CFG.n_particles).any()  # the rebirth was exercised
    assert sp.wall_crossings(np.vstack([truth[:1], sm.xy_m])) == 0
    assert sp.is_free(sm.xy_m).all()
    assert np.isfinite(sm.cov_m2).all() and (sm.cov_m2[:, 0, 0] >= 0).all()
    assert (sm.n_ancestors >= 1).all()
    # and it ends where the walker does, above the wall
    assert sm.xy_m[-1, 1] > 4.0 and np.hypot(*(sm.xy_m[-1] - truth[-1])) < 3.0


@pytest.mark.parametrize("lag", [0, 5, 1000])
def test_a_cloud_split_by_a_wall_is_not_smoothed_onto_it(lag):
    """Walking west from the end of the 16 m wall, along its line, with no radio: the particles
    take both sides of it half and half, and their weighted mean lies on the wall. The smoothed
    position is walkable and in sight of the one before on every epoch."""
    sp, _, _ = _u_plan_walk(0.0)
    d = np.tile([[-1.2, 0.0]], (12, 1))
    t = np.arange(1, len(d) + 1, dtype=float)
    sm = run_particle_smooth(sp, 18.0, 4.0, 0.0, t, d, CFG, lag_epochs=lag)
    assert (sm.cov_m2[-4:, 1, 1] > 1.0).all()  # the cloud is split across the wall
    assert sp.is_free(sm.xy_m).all()
    assert sp.wall_crossings(np.vstack([[[18.0, 4.0]], sm.xy_m])) == 0


def test_same_seed_same_track_and_the_seed_decides():
    sp, truth, d = _u_plan_walk(-0.15)
    n = len(d)
    t = np.arange(1, n + 1, dtype=float)
    fix = truth[1:] + np.random.default_rng(5).normal(0.0, 2.0, (n, 2))
    kw = {"fix_xy_m": fix, "fix_sigma_m": np.full(n, 2.0)}
    a = run_particle_smooth(sp, *truth[0], 0.0, t, d, CFG, **kw)
    b = run_particle_smooth(sp, *truth[0], 0.0, t, d, CFG, **kw)
    np.testing.assert_array_equal(a.xy_m, b.xy_m)
    np.testing.assert_array_equal(a.cov_m2, b.cov_m2)
    c = run_particle_smooth(sp, *truth[0], 0.0, t, d, CFG.replace(seed=4), **kw)
    assert not np.array_equal(a.xy_m, c.xy_m)


def test_lag_and_method_table():
    sp, truth, d = _u_plan_walk(0.0)
    t = np.arange(1, len(d) + 1, dtype=float)
    with pytest.raises(ConfigError, match="lag_epochs"):
        run_particle_smooth(sp, *truth[0], 0.0, t, d, CFG, lag_epochs=-1)
    s = method_spec("pf-smart-pl-smooth")
    assert s.filter == "particle" and s.smoother == "smooth" and s.needs_plan and not s.causal
    with pytest.raises(InputError, match="inconsistent method spec"):  # a particle smoother only
        MethodSpec("ranges", ("phone", "watch"), "pathloss", "tight", "smooth")
