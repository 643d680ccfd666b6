"""The venue EKF: dead reckoning exactly, filterpy's Kalman update for a fix, the gate, the building
directions, and an RTS smoother equal to filterpy's."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter, rts_smoother

from pocketnav.fusion.venue_ekf import FIX, STEP, VenueEkfParams, rts_venue, run_venue_ekf

DIRS = np.array([np.radians(20.0), np.radians(110.0)])


def _steps(n: int, psi: float, length: float = 0.7, t0: float = 1.0):
    t = t0 + np.arange(n) * 0.55
    return (t, np.full(n, STEP), np.full(n, length), np.full(n, psi), np.zeros((n, 2)))


def test_steps_alone_are_dead_reckoning_to_the_last_digit():
    rng = np.random.default_rng(1)
    n = 50
    psi = np.cumsum(rng.normal(0, 0.2, n))
    length = 0.6 + 0.2 * rng.random(n)
    t = np.arange(n, dtype=float)
    run = run_venue_ekf(t, np.full(n, STEP), length, psi, np.zeros((n, 2)),
                        np.array([2.0, -1.0, 0.0]), DIRS,
                        params=VenueEkfParams(hde_gate_rad=0.0))
    want = np.array([2.0, -1.0]) + np.cumsum(np.column_stack([length * np.cos(psi),
                                                              length * np.sin(psi)]), axis=0)
    np.testing.assert_allclose(run.x[:, :2], want, atol=1e-12)
    assert np.all(run.x[:, 2] == 0.0)
    # the position covariance grows with every step
    tr = np.trace(run.P[:, :2, :2], axis1=1, axis2=2)
    assert np.all(np.diff(tr) > 0)


def test_a_fix_is_filterpys_kalman_update_and_a_far_fix_is_gated():
    p = VenueEkfParams(hde_gate_rad=0.0, fix_sigma_m=4.0)
    t, kind, length, psi, xy = _steps(10, 0.3)
    z = np.array([[9.0, 3.0]])
    for fix, gated in ((z, False), (np.array([[80.0, 3.0]]), True)):
        tt = np.concatenate([t, [t[-1] + 0.1]])
        run = run_venue_ekf(tt, np.concatenate([kind, [FIX]]), np.concatenate([length, [0.0]]),
                            np.concatenate([psi, [0.0]]), np.vstack([xy, fix]),
                            np.array([0.0, 0.0, 0.0]), DIRS, params=p)
        kf = KalmanFilter(dim_x=3, dim_z=2)
        kf.x, kf.P = run.x[-2].copy(), run.P[-2].copy()
        kf.H = np.array([[1.0, 0, 0], [0, 1.0, 0]])
        kf.R = np.eye(2) * p.fix_sigma_m ** 2
        r = fix[0] - kf.x[:2]
        nis = float(r @ np.linalg.solve(kf.H @ kf.P @ kf.H.T + kf.R, r))
        assert run.nis[-1] == pytest.approx(nis, rel=1e-10)
        assert bool(run.used[-1]) is (not gated)
        if gated:
            np.testing.assert_array_equal(run.x[-1], run.x[-2])
        else:
            kf.update(fix[0])
            np.testing.assert_allclose(run.x[-1], kf.x, atol=1e-10)
            np.testing.assert_allclose(run.P[-1], kf.P, atol=1e-10)


def test_building_directions_remove_a_heading_bias_only_on_straight_steps():
    bias = np.radians(8.0)
    t, kind, length, psi, xy = _steps(120, DIRS[0] + bias)
    on = run_venue_ekf(t, kind, length, psi, xy, np.zeros(3), DIRS,
                       params=VenueEkfParams(hde_gate_rad=np.radians(15.0)))
    assert abs(on.x[-1, 2] + bias) < np.radians(1.0)  # the bias state cancels the offset
    off = run_venue_ekf(t, kind, length, psi, xy, np.zeros(3), DIRS,
                        straight=np.zeros(len(t), bool),
                        params=VenueEkfParams(hde_gate_rad=np.radians(15.0)))
    assert np.all(off.x[:, 2] == 0.0)
    far = run_venue_ekf(t, kind, length, np.full(len(t), DIRS[0] + np.radians(30.0)), xy,
                        np.zeros(3), DIRS, params=VenueEkfParams(hde_gate_rad=np.radians(15.0)))
    assert np.all(far.x[:, 2] == 0.0)  # outside the gate: no correction


def test_the_yaw_gate_keeps_a_drifted_bias_from_snapping_an_off_axis_corridor():
    """A walk along a corridor 28 deg off the axes, started with a bias of -20 deg (as after a
    wrong snap): ``psi + b`` is 8 deg from the axis, inside the 25 deg gate, so without the yaw
    gate the filter pulls the bias on to -28 deg; the step's own heading is 28 deg off, outside a
    20 deg yaw gate, so with it the bias is left alone (its state only random-walks)."""
    t, kind, length, psi, xy = _steps(60, DIRS[0] + np.radians(28.0))
    x0 = np.array([0.0, 0.0, np.radians(-20.0)])
    free = run_venue_ekf(t, kind, length, psi, xy, x0, DIRS,
                         params=VenueEkfParams(hde_gate_rad=np.radians(25.0)))
    assert abs(free.x[-1, 2] - np.radians(-28.0)) < np.radians(1.0)
    for yaw_gate, moved in ((20.0, False), (30.0, True)):
        run = run_venue_ekf(t, kind, length, psi, xy, x0, DIRS,
                            params=VenueEkfParams(hde_gate_rad=np.radians(25.0),
                                                  hde_yaw_gate_rad=np.radians(yaw_gate)))
        if moved:
            np.testing.assert_array_equal(run.x, free.x)
        else:
            assert np.all(run.x[:, 2] == x0[2])


def test_rts_equals_filterpys_filter_and_smoother_on_the_linear_case():
    """With the heading bias known (zero variance) the model is linear in the position once the
    known step vectors are taken out: y_k = x_k - sum of the step vectors is a random walk with
    Q_k = G diag((f L)^2, s_psi^2) G^T. filterpy's KalmanFilter and rts_smoother on y must give
    our filtered and smoothed positions."""
    rng = np.random.default_rng(4)
    n = 40
    t = np.repeat(np.arange(n, dtype=float), 2)
    kind = np.tile([STEP, FIX], n)
    psi_s = np.cumsum(rng.normal(0, 0.1, n))
    psi = np.repeat(psi_s, 2)
    length = np.full(2 * n, 0.7)
    xy = rng.normal(0, 3.0, (2 * n, 2)) + np.repeat(np.arange(n)[:, None] * 0.7, 2, axis=0)
    p = VenueEkfParams(hde_gate_rad=0.0, fix_sigma_m=3.0, fix_gate_chi2=1e9, bias_sigma_rad=0.0,
                       bias0_sigma_rad=0.0)
    run = run_venue_ekf(t, kind, length, psi, xy, np.zeros(3), DIRS, params=p)
    xs, Ps = rts_venue(run)
    steps = np.cumsum(np.column_stack([0.7 * np.cos(psi_s), 0.7 * np.sin(psi_s)]), axis=0)
    kf = KalmanFilter(dim_x=2, dim_z=2)
    kf.x, kf.P = np.zeros(2), np.eye(2) * p.pos0_sigma_m ** 2
    kf.H, kf.R, kf.F = np.eye(2), np.eye(2) * p.fix_sigma_m ** 2, np.eye(2)
    fx, fP, Qs = [], [], []
    for k in range(n):
        c, s_ = np.cos(psi_s[k]), np.sin(psi_s[k])
        G = np.array([[c, -0.7 * s_], [s_, 0.7 * c]])
        Qs.append(G @ np.diag([(p.len_frac * 0.7) ** 2, p.psi_sigma_rad ** 2]) @ G.T)
        kf.predict(Q=Qs[-1])
        kf.update(xy[2 * k + 1] - steps[k])
        fx.append(kf.x.copy())
        fP.append(kf.P.copy())
    np.testing.assert_allclose(run.x[1::2, :2] - steps, np.array(fx), atol=1e-9)
    # filterpy's Qs[k] is the noise of the transition k -> k + 1 (ours: Qs[k + 1])
    ref, ref_P, _, _ = rts_smoother(np.array(fx), np.array(fP), np.tile(np.eye(2), (n, 1, 1)),
                                    np.array(Qs[1:] + Qs[:1]))
    np.testing.assert_allclose(xs[1::2, :2] - steps, ref, atol=1e-9)
    np.testing.assert_allclose(Ps[1::2, :2, :2], ref_P, atol=1e-9)
    assert np.max(np.abs(xs[1::2, :2] - run.x[1::2, :2])) > 0.1  # the smoother did move them


def _corridor_run(y0: float, floor: int = 0, psi: float = 0.0, n: int = 30, x0: float = 0.0,
                  gate: float = 3.0):
    """Steps along +x from (x0, y0); one corridor segment from (0, 0) along +x, 10 m, floor 0."""
    t, kind, length, psis, xy = _steps(n, psi, length=0.5)
    seg = np.array([[0.0, 0.0, 1.0, 0.0, 10.0]])
    return run_venue_ekf(t, kind, length, psis, xy, np.array([x0, y0, 0.0]), DIRS,
                         params=VenueEkfParams(hde_gate_rad=0.0, corridor_gate_m=gate,
                                               corridor_sigma_m=0.5),
                         segments=seg, segment_floor=np.array([0]),
                         floor=np.full(n, floor))


def test_a_corridor_pulls_the_cross_track_offset_and_only_where_it_applies():
    on = _corridor_run(1.5)
    assert on.x[0, 1] < 1.5  # the first step is already pulled towards the line
    # and the walk then stays on it (the heading bias it learnt bends it by centimetres)
    assert np.all(np.abs(on.x[5:, 1]) < 0.3)
    # outside the gate, on another floor, or walking across the corridor: no correction
    for run in (_corridor_run(3.5), _corridor_run(1.5, floor=-1)):
        np.testing.assert_allclose(run.x[:, 1], run.x[0, 1])
    across = _corridor_run(1.5, psi=np.pi / 2, n=3)
    np.testing.assert_allclose(across.x[:, 0], 0.0, atol=1e-12)
    # the segment ends CORRIDOR_END_M (1 m) beyond its 10 m: a walk starting 11.5 m along is
    # not corrected at all, one starting at 10.2 m is on its first step
    from pocketnav.fusion.venue_ekf import CORRIDOR_END_M

    assert CORRIDOR_END_M == 1.0
    beyond = _corridor_run(1.5, x0=11.0, n=1)  # the first step lands at 11.5 m
    assert beyond.x[0, 1] == 1.5
    inside = _corridor_run(1.5, x0=10.0, n=1)  # lands at 10.5 m: within 1 m of the end
    assert inside.x[0, 1] < 1.5


def test_the_default_gate_is_the_99_percent_chi_square_of_two_dof():
    """A fix at NIS 12 (between chi2(2) 0.99 = 9.21 and twice it) is refused by the default gate
    and taken by a gate of 18.42."""
    from scipy.stats import chi2

    assert VenueEkfParams().fix_gate_chi2 == pytest.approx(chi2.ppf(0.99, 2), abs=0.01)
    t, kind, length, psi, xy = _steps(10, 0.3)
    pre = run_venue_ekf(t, kind, length, psi, xy, np.zeros(3), DIRS,
                        params=VenueEkfParams(hde_gate_rad=0.0))
    S = pre.P[-1][:2, :2] + np.eye(2) * VenueEkfParams().fix_sigma_m ** 2
    u = np.array([0.6, 0.8])
    z = pre.x[-1, :2] + np.sqrt(12.0 / (u @ np.linalg.solve(S, u))) * u
    for gate, used in ((None, False), (18.42, True)):
        p = VenueEkfParams(hde_gate_rad=0.0) if gate is None else \
            VenueEkfParams(hde_gate_rad=0.0, fix_gate_chi2=gate)
        run = run_venue_ekf(np.append(t, t[-1] + 0.1), np.append(kind, FIX),
                            np.append(length, 0.0), np.append(psi, 0.0), np.vstack([xy, z]),
                            np.zeros(3), DIRS, params=p)
        assert run.nis[-1] == pytest.approx(12.0, rel=1e-9)
        assert bool(run.used[-1]) is used


def _predicted(L: float, psi: float, P0: np.ndarray, p: VenueEkfParams):
    """One step of length ``L`` and heading ``psi`` from the origin with covariance ``P0``: the
    EKF's predicted state and covariance, written out."""
    c, s_ = np.cos(psi), np.sin(psi)
    F = np.array([[1.0, 0, -L * s_], [0, 1.0, L * c], [0, 0, 1.0]])
    G = np.array([[c, -L * s_], [s_, L * c], [0, 0]])
    Pp = F @ P0 @ F.T + G @ np.diag([(p.len_frac * L) ** 2, p.psi_sigma_rad ** 2]) @ G.T
    Pp[2, 2] += p.bias_sigma_rad ** 2
    return np.array([L * c, L * s_, 0.0]), Pp


def test_one_step_and_each_measurement_are_the_textbook_kalman_equations():
    """The prediction's covariance, and the building-direction and corridor updates, against the
    EKF equations written out here with the variances squared from the sigmas."""
    p = VenueEkfParams(hde_gate_rad=np.radians(20.0), hde_sigma_rad=np.radians(4.0),
                       corridor_gate_m=3.0, corridor_sigma_m=0.7, bias_sigma_rad=np.radians(2.0))
    L, psi = 0.8, DIRS[0] + np.radians(5.0)
    P0 = np.diag([p.pos0_sigma_m ** 2, p.pos0_sigma_m ** 2, p.bias0_sigma_rad ** 2])
    xp, Pp = _predicted(L, psi, P0, p)
    # no measurement applies (walking 5 deg off an axis outside a 1 deg gate, no corridor)
    only = run_venue_ekf(np.array([1.0]), np.array([STEP]), np.array([L]), np.array([psi]),
                         np.zeros((1, 2)), np.zeros(3), DIRS,
                         params=VenueEkfParams(hde_gate_rad=np.radians(1.0),
                                               bias_sigma_rad=p.bias_sigma_rad))
    np.testing.assert_allclose(only.Pp[0], Pp, atol=1e-12)
    np.testing.assert_allclose(only.P[0], Pp, atol=1e-12)
    # building direction: H = [0, 0, 1], innovation wrap(theta - psi - b) = -5 deg
    H = np.array([0.0, 0, 1])
    K = Pp @ H / (H @ Pp @ H + p.hde_sigma_rad ** 2)
    x1 = xp + K * np.radians(-5.0)
    P1 = Pp - np.outer(K, H @ Pp)
    # a corridor along the corridor axis DIRS[0] (within 10 deg of the corrected heading), its
    # line 0.3 m to the left of the position: H = [n_x, n_y, 0] (the normal), innovation -n.(p - a)
    u = np.array([np.cos(DIRS[0]), np.sin(DIRS[0])])
    n_ = np.array([-u[1], u[0]])
    a = x1[:2] - 5.0 * u + 0.3 * n_
    seg = np.array([[a[0], a[1], u[0], u[1], 20.0]])
    Hc = np.array([n_[0], n_[1], 0.0])
    Kc = P1 @ Hc / (Hc @ P1 @ Hc + p.corridor_sigma_m ** 2)
    x2 = x1 - Kc * (n_ @ (x1[:2] - a))
    P2 = P1 - np.outer(Kc, Hc @ P1)
    run = run_venue_ekf(np.array([1.0]), np.array([STEP]), np.array([L]), np.array([psi]),
                        np.zeros((1, 2)), np.zeros(3), DIRS, params=p, segments=seg,
                        segment_floor=np.array([0]), floor=np.array([0]))
    np.testing.assert_allclose(run.x[0], x2, atol=1e-12)
    np.testing.assert_allclose(run.P[0], P2, atol=1e-12)


def _out_and_back(gate: float, drift_deg: float = 5.0, floor_back: int = 0, n: int = 20,
                  back_psi: float = np.pi, across_m: float = 0.0):
    """20 straight steps of 0.7 m along +x, a turn-around of 3 short steps (not straight) that
    moves ``across_m`` to the left, then 20 straight steps back whose heading is ``drift_deg`` off
    the way out: the dead reckoning drifts off the outward path; the own path
    (``own_path_gate_m``) keeps it on."""
    psi = np.concatenate([np.zeros(n), np.radians([90.0, 90.0, 180.0]),
                          np.full(n, back_psi + np.radians(drift_deg))])
    length = np.concatenate([np.full(n, 0.7), [across_m / 2, across_m / 2, 0.05],
                             np.full(n, 0.7)])
    m = len(psi)
    straight = np.ones(m, bool)
    straight[n:n + 3] = False
    floor = np.concatenate([np.zeros(n + 3, np.int64), np.full(n, floor_back, np.int64)])
    return run_venue_ekf(np.arange(m) * 0.55, np.full(m, STEP), length, psi, np.zeros((m, 2)),
                         np.zeros(3), DIRS, straight,
                         VenueEkfParams(hde_gate_rad=0.0, own_path_gate_m=gate), floor=floor)


def test_the_own_path_keeps_a_walk_back_on_the_way_it_came():
    off, on = _out_and_back(0.0), _out_and_back(3.0)
    # the same until the walk back's first straight step
    np.testing.assert_array_equal(on.x[:23], off.x[:23])
    # 20 steps of 0.7 m at 5 deg: the dead reckoning ends ~1.2 m off the way out, the own path
    # holds it within 30 % of that (its pull weighs the old steps' own variance)
    assert off.x[-1, 1] < -1.1
    assert abs(on.x[-1, 1]) < 0.3 * abs(off.x[-1, 1])
    # a walk back 2 m to the side: taken within a 3 m gate, not within 1 m
    assert abs(_out_and_back(3.0, 0.0, across_m=2.0).x[-1, 1]) < 1.5
    np.testing.assert_array_equal(_out_and_back(1.0, 0.0, across_m=2.0).x,
                                  _out_and_back(0.0, 0.0, across_m=2.0).x)
    # on another floor, or walking across the way out: nothing matches
    np.testing.assert_array_equal(_out_and_back(3.0, floor_back=-1).x,
                                  _out_and_back(0.0, floor_back=-1).x)
    np.testing.assert_array_equal(_out_and_back(3.0, 0.0, back_psi=np.pi / 2).x,
                                  _out_and_back(0.0, 0.0, back_psi=np.pi / 2).x)


def test_a_straight_walk_never_matches_its_own_run():
    t, kind, length, psi, xy = _steps(60, 0.3)
    runs = [run_venue_ekf(t, kind, length, psi, xy, np.zeros(3), DIRS,
                          params=VenueEkfParams(hde_gate_rad=0.0, own_path_gate_m=g))
            for g in (0.0, 3.0)]
    np.testing.assert_array_equal(runs[0].x, runs[1].x)
    np.testing.assert_array_equal(runs[0].P, runs[1].P)
    # the path holds one row per step: position, heading, variance, floor, straight
    path = runs[1].path
    assert path.shape == (60, 7)
    np.testing.assert_array_equal(path[:, :2], runs[1].x[:, :2])
    np.testing.assert_allclose(np.arctan2(path[:, 3], path[:, 2]), 0.3, atol=1e-12)
    np.testing.assert_allclose(path[:, 4], 0.5 * (runs[1].P[:, 0, 0] + runs[1].P[:, 1, 1]))
    assert np.all(path[:, 5] == 0) and np.all(path[:, 6] == 1)


def test_the_own_path_update_is_the_textbook_equation_and_a_carried_path_continues_the_run():
    """One straight step next to one earlier straight step of the path: H = the old step's normal,
    innovation -n.(p - q), variance corridor_sigma_m^2 + the old step's own variance. And a run
    split in two, the second given the first's state and path, is the run over all."""
    p = VenueEkfParams(hde_gate_rad=0.0, own_path_gate_m=3.0, corridor_sigma_m=0.7)
    L, psi = 0.8, np.radians(3.0)
    q = np.array([0.5, 0.4])  # the old step: heading 0, position variance 0.6 m^2
    path0 = np.array([[q[0], q[1], 1.0, 0.0, 0.6, 0.0, 1.0], [0, 0, 1.0, 0.0, 0.1, 0.0, 0.0]])
    P0 = np.diag([0.3, 0.4, 0.01])
    xp, Pp = _predicted(L, psi, P0, p)
    H = np.array([0.0, 1.0, 0.0])  # the normal of a step along +x
    K = Pp @ H / (H @ Pp @ H + p.corridor_sigma_m ** 2 + 0.6)
    want = xp - K * (xp[1] - q[1])
    run = run_venue_ekf(np.array([1.0]), np.array([STEP]), np.array([L]), np.array([psi]),
                        np.zeros((1, 2)), np.zeros(3), DIRS, params=p, P0=P0, path=path0)
    np.testing.assert_allclose(run.x[0], want, atol=1e-12)
    np.testing.assert_allclose(run.P[0], Pp - np.outer(K, H @ Pp), atol=1e-12)
    assert run.path.shape == (3, 7)
    np.testing.assert_array_equal(run.path[:2], path0)
    # a run split in two (the live tracker's batches)
    whole = _out_and_back(3.0)
    n = len(whole.x)
    psi_all = np.concatenate([np.zeros(20), np.radians([90.0, 90.0, 180.0]),
                              np.full(20, np.pi + np.radians(5.0))])
    st = np.ones(n, bool)
    st[20:23] = False
    prm = VenueEkfParams(hde_gate_rad=0.0, own_path_gate_m=3.0)
    t = np.arange(n) * 0.55
    length = np.concatenate([np.full(20, 0.7), [0.0, 0.0, 0.05], np.full(20, 0.7)])
    args = (np.full(n, STEP), length, psi_all, np.zeros((n, 2)))
    a = run_venue_ekf(t[:30], *(v[:30] for v in args), np.zeros(3), DIRS, st[:30], prm,
                      floor=np.zeros(30, np.int64))
    b = run_venue_ekf(t[30:], *(v[30:] for v in args), a.x[-1], DIRS, st[30:], prm,
                      floor=np.zeros(n - 30, np.int64), P0=a.P[-1], path=a.path)
    np.testing.assert_array_equal(np.vstack([a.x, b.x]), whole.x)
    np.testing.assert_array_equal(b.path, whole.path)
