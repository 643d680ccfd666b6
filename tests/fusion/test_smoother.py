"""RTS smoothing of the EKF runs: textbook equations, never worse than the filter."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.frames import wrap_angle
from pocketnav.fusion.config import EkfConfig, TcEkfConfig
from pocketnav.fusion.ekf import EkfRun, measurement_arrays, run_ekf
from pocketnav.fusion.ekf_hb import q_per_s_hb, run_ekf_hb
from pocketnav.fusion.smoother import rts_smooth


def _walk(n: int = 400, seed: int = 3, fix_sigma_m: float = 4.0, heading_bias_rad: float = 0.0):
    """Truth and measurements: slow turns crossing +-pi, jittered T, a 0 s step, fixes in 60 %."""
    rng = np.random.default_rng(seed)
    dt = 1.0 + rng.uniform(-0.05, 0.05, n)
    dt[rng.integers(1, n, 4)] = 2.0
    dt[n // 2] = 0.0  # two epochs at the same time stamp
    t = 5.0 + np.cumsum(dt)
    psi = 3.0 + np.cumsum(np.full(n, 0.02))
    v = 1.25 + 0.1 * np.sin(np.arange(n) / 15.0)
    xy = np.column_stack([np.cumsum(v * dt * np.cos(psi)), np.cumsum(v * dt * np.sin(psi))])
    fix = xy + rng.normal(0, fix_sigma_m / np.sqrt(2), (n, 2))
    fix[rng.random(n) > 0.6] = np.nan
    v_m = v + rng.normal(0, 0.1, n)
    h_m = wrap_angle(psi + heading_bias_rad + rng.normal(0, 0.05, n))
    return t, xy, fix, v_m, h_m


def _reference_rts(run: EkfRun, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The extended RTS recursion written out with numpy, one epoch at a time."""
    xs, Ps = run.x.copy(), run.P.copy()
    m = xs.shape[1]
    angles = [3] + ([4] if m == 5 else [])
    for k in range(len(xs) - 2, -1, -1):
        T = run.t_s[k + 1] - run.t_s[k]
        x = run.x[k]
        F = np.eye(m)
        F[0, 2], F[0, 3] = T * np.cos(x[3]), -T * x[2] * np.sin(x[3])
        F[1, 2], F[1, 3] = T * np.sin(x[3]), T * x[2] * np.cos(x[3])
        xp = x.copy()
        xp[0] += T * x[2] * np.cos(x[3])
        xp[1] += T * x[2] * np.sin(x[3])
        Pp = F @ run.P[k] @ F.T + np.diag(q) * T
        C = run.P[k] @ F.T @ np.linalg.inv(Pp)
        d = xs[k + 1] - xp
        d[angles] = wrap_angle(d[angles])
        xs[k] = x + C @ d
        xs[k, angles] = wrap_angle(xs[k, angles])
        Ps[k] = run.P[k] + C @ (Ps[k + 1] - Pp) @ C.T
    return xs, Ps


def _runs(cfg: EkfConfig, hb: bool, **kw):
    t, truth, fix, v, h = _walk(**kw)
    z, R, mask = measurement_arrays(fix, v, h, cfg)
    x0 = np.array([0.0, 0.0, 0.0, 3.0])
    if hb:
        return truth, run_ekf_hb(x0, 5.0, t, z, R, mask, cfg), q_per_s_hb(cfg)
    return truth, run_ekf(x0, 5.0, t, z, R, mask, cfg), cfg.q_per_s


@pytest.mark.parametrize("hb", [False, True])
def test_rts_equals_the_written_out_recursion(hb):
    cfg = EkfConfig(q_bias_rad2ps=1e-5)
    _, run, q = _runs(cfg, hb)
    sm = rts_smooth(run, q)
    xr, Pr = _reference_rts(run, q)
    np.testing.assert_allclose(sm.x, xr, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sm.P, Pr, rtol=0, atol=1e-9)
    # the last epoch has no future: smoothed == filtered; innovations are the filter's own
    np.testing.assert_array_equal(sm.x[-1], run.x[-1])
    np.testing.assert_array_equal(sm.nis, run.nis)


@pytest.mark.parametrize("hb", [False, True])
def test_smoother_is_more_certain_and_more_accurate_than_the_filter(hb):
    cfg = EkfConfig(r_xy_m2=8.0, q_bias_rad2ps=1e-5)
    truth, run, q = _runs(cfg, hb, heading_bias_rad=0.15 if hb else 0.0)
    sm = rts_smooth(run, q)
    tr_f = np.trace(run.P[:, :2, :2], axis1=1, axis2=2)
    tr_s = np.trace(sm.P[:, :2, :2], axis1=1, axis2=2)
    assert np.all(tr_s <= tr_f + 1e-12)
    assert np.mean(tr_s[:-20]) < 0.8 * np.mean(tr_f[:-20])
    err_f = np.linalg.norm(run.x[:, :2] - truth, axis=1)
    err_s = np.linalg.norm(sm.x[:, :2] - truth, axis=1)
    assert np.sqrt(np.mean(err_s**2)) < 0.85 * np.sqrt(np.mean(err_f**2))
    # smoothed covariances stay symmetric positive definite
    assert np.allclose(sm.P, np.transpose(sm.P, (0, 2, 1)))
    assert np.all(np.linalg.eigvalsh(sm.P) > 0)


def test_rts_refuses_bad_runs():
    cfg = EkfConfig()
    _, run, q = _runs(cfg, False, n=20)
    with pytest.raises(InputError, match="expected x"):
        rts_smooth(run, np.ones(5))
    bad = EkfRun(run.t_s, np.where(np.arange(20)[:, None] == 3, np.nan, run.x), run.P, run.nis,
                 run.dof, run.gated)
    with pytest.raises(InputError, match="non-finite"):
        rts_smooth(bad, q)
    back = EkfRun(run.t_s[::-1].copy(), run.x, run.P, run.nis, run.dof, run.gated)
    with pytest.raises(InputError, match="non-decreasing"):
        rts_smooth(back, q)
    empty = EkfRun(np.zeros(0), np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros(0),
                   np.zeros(0, np.int64), np.zeros(0, np.int64))
    assert len(rts_smooth(empty, q).x) == 0


def test_rts_with_gauss_markov_range_biases_equals_the_written_out_recursion():
    """The tightly-coupled filter with per-anchor range biases: ``F`` has ``exp(-T / tau)`` on
    the bias block and ``Q_b = sigma^2 (1 - exp(-2 T / tau))``; the run records that model."""
    from pocketnav.fusion.ekf_tc import run_ekf_tc

    rng = np.random.default_rng(8)
    t, truth, _, v, h = _walk(n=200, seed=8)
    anchors = rng.uniform(truth.min(0) - 10, truth.max(0) + 10, (6, 2))
    off, aidx, dd = [0], [], []
    for k in range(len(t)):
        for j in rng.choice(6, rng.integers(0, 4), replace=False):
            aidx.append(j)
            dd.append(np.hypot(*(anchors[j] - truth[k])) + rng.normal(0, 2.0) + (3.0 if j == 2 else 0))
        off.append(len(aidx))
    aidx = np.array(aidx, dtype=np.int64)
    cfg = TcEkfConfig(range_bias_sigma_m=2.0, range_bias_tau_s=25.0, gate_chi2=0.0)
    run = run_ekf_tc([0.0, 0.0, 0.0, 3.0], 5.0, t, v, h, np.array(off), anchors[aidx],
                     np.array(dd), np.full(len(dd), 2.0), cfg, anchor=aidx, n_anchors=6)
    sm = rts_smooth(run)
    assert np.array_equal(sm.x, rts_smooth(run, cfg.q_per_s).x)  # methods.py's call
    # written out: the polar CV model on the first 5 states, the decaying bias block
    xs, Ps = run.x.copy(), run.P.copy()
    for k in range(len(xs) - 2, -1, -1):
        T = run.t_s[k + 1] - run.t_s[k]
        if T <= 0:
            xs[k], Ps[k] = xs[k + 1], Ps[k + 1]
            continue
        x = run.x[k]
        phi = np.exp(-T / cfg.range_bias_tau_s)
        F = np.eye(11)
        F[0, 2], F[0, 3] = T * np.cos(x[3]), -T * x[2] * np.sin(x[3])
        F[1, 2], F[1, 3] = T * np.sin(x[3]), T * x[2] * np.cos(x[3])
        F[5:, 5:] *= phi
        xp = F @ x
        xp[:2] = x[:2] + T * x[2] * np.array([np.cos(x[3]), np.sin(x[3])])
        Q = np.diag(np.r_[cfg.q_per_s * T, np.full(6, cfg.range_bias_sigma_m ** 2 * (1 - phi ** 2))])
        Pp = F @ run.P[k] @ F.T + Q
        C = run.P[k] @ F.T @ np.linalg.inv(Pp)
        d = xs[k + 1] - xp
        d[[3, 4]] = wrap_angle(d[[3, 4]])
        xs[k] = x + C @ d
        xs[k, [3, 4]] = wrap_angle(xs[k, [3, 4]])
        Ps[k] = run.P[k] + C @ (Ps[k + 1] - Pp) @ C.T
    np.testing.assert_allclose(sm.x, xs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sm.P, Ps, rtol=0, atol=1e-9)
    # a random-walk bias block (tau = inf) would be a different, wrong smoother here
    rw = rts_smooth(run, tau_s=np.full(11, np.inf))
    assert np.max(np.abs(rw.x[:, 5:] - sm.x[:, 5:])) > 1e-3
    with pytest.raises(InputError, match="not the process model"):
        rts_smooth(run, np.ones(5))
    with pytest.raises(InputError, match="tau_s"):
        rts_smooth(run, tau_s=np.r_[1.0, np.full(10, np.inf)])
    # the documented domain is tau > 0 (not >= 1 s): a sub-second correlation time is accepted, and
    # a bias that forgets in 0.5 s against ~1 s epochs is smoothed almost not at all (phi ~ e^-2)
    fast = rts_smooth(run, tau_s=np.r_[np.full(5, np.inf), np.full(6, 0.5)])
    assert np.all(np.isfinite(fast.x)) and not np.array_equal(fast.x, sm.x)
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(InputError, match="tau_s"):
            rts_smooth(run, tau_s=np.r_[np.full(5, np.inf), np.full(6, bad)])
