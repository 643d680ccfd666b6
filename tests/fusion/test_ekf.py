"""The EKF: equals filterpy's ExtendedKalmanFilter, streaming == batch, no-fix epochs."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import ConfigError, InputError
from pocketnav.frames import wrap_angle
from pocketnav.fusion.ekf import Ekf, EkfConfig, measurement_arrays, run_ekf
from pocketnav.fusion.filterpy_models import FilterpyHeadingBiasEkf, FilterpyPolarEkf


def _synthetic(n: int = 300, seed: int = 1, fix_share: float = 0.6):
    """A walk turning slowly, noisy fixes in some epochs, noisy PDR speed/heading, jittered T."""
    rng = np.random.default_rng(seed)
    dt = 1.0 + rng.uniform(-0.05, 0.05, n)
    dt[rng.integers(0, n, 5)] = 2.0  # a few missing epochs
    t = 10.0 + np.cumsum(dt)
    psi = np.cumsum(np.full(n, 0.03)) + 3.0  # crosses +pi: exercises the wrap
    v = 1.2 + 0.1 * np.sin(np.arange(n) / 20.0)
    x = np.cumsum(v * dt * np.cos(psi))
    y = np.cumsum(v * dt * np.sin(psi))
    fix = np.column_stack([x, y]) + rng.normal(0, 3.0, (n, 2))
    fix[rng.random(n) > fix_share] = np.nan
    v_m = v + rng.normal(0, 0.1, n)
    h_m = wrap_angle(psi + rng.normal(0, 0.05, n))
    return t, fix, v_m, h_m


_FilterpyPolar = FilterpyPolarEkf


def _step_together(ours, ref, t0, t, z, R, mask, run=None) -> None:  # noqa: ANN001
    """Feed our streaming filter and its filterpy reference the same epochs; they must agree to
    1e-9 at every epoch (and equal the batch ``run`` bit for bit, when given)."""
    t_prev = t0
    for k in range(len(t)):
        ours.predict(t[k] - t_prev)
        ref.predict(t[k] - t_prev)
        t_prev = t[k]
        e1 = ours.update(z[k], R[k], mask[k])
        e2 = ref.update(z[k], R[k], mask[k])
        np.testing.assert_allclose(ours.x, ref.f.x.ravel(), rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.P, ref.f.P, rtol=0, atol=1e-9)
        assert abs(e1 - e2) < 1e-9
        if run is not None:
            assert np.array_equal(ours.x, run.x[k]) and np.array_equal(ours.P, run.P[k])



@pytest.mark.parametrize("adaptive", [False, True])
def test_ekf_equals_filterpy(adaptive):
    cfg = EkfConfig(adaptive_r=adaptive)
    t, fix, v, h = _synthetic()
    n = len(t)
    cov = np.broadcast_to(np.diag([4.0, 9.0]), (n, 2, 2)).copy()
    z, R, mask = measurement_arrays(fix, v, h, cfg, cov)
    x0 = np.array([0.0, 0.0, 1.0, 3.0])
    t0 = 10.0
    ours = Ekf(x0, cfg)
    ref = _FilterpyPolar(x0, np.diag(cfg.p0_diag), cfg)
    _step_together(ours, ref, t0, t, z, R, mask)


def test_streaming_equals_batch():
    cfg = EkfConfig()
    t, fix, v, h = _synthetic(seed=4)
    z, R, mask = measurement_arrays(fix, v, h, cfg)
    x0 = np.array([0.0, 0.0, 1.0, 3.0])
    run = run_ekf(x0, 10.0, t, z, R, mask, cfg)
    f = Ekf(x0, cfg)
    t_prev = 10.0
    for k in range(len(t)):
        f.predict(t[k] - t_prev)
        t_prev = t[k]
        nis = f.update(z[k], R[k], mask[k])
        assert np.array_equal(f.x, run.x[k])
        assert np.array_equal(f.P, run.P[k])
        assert (np.isnan(nis) and np.isnan(run.nis[k])) or nis == run.nis[k]
        assert f.dof == run.dof[k]


def test_epoch_without_fix_updates_speed_and_heading_only():
    cfg = EkfConfig()
    f = Ekf([0.0, 0.0, 1.0, 0.0], cfg)
    f.predict(1.0)
    x_prior, P_prior = f.state()
    # diagonal prior covariance between position and (v, psi) is non-zero after a prediction;
    # make the test sharp: with no fix, position changes only through that correlation, and the
    # speed/heading rows are used (dof 2).
    nis = f.update([np.nan, np.nan, 1.5, 0.2])
    assert f.dof == 2 and np.isfinite(nis)
    assert f.x[2] != x_prior[2] and f.x[3] != x_prior[3]
    # the update equals a Kalman update with H = rows 2, 3 of the identity
    H = np.eye(4)[2:]
    Rm = np.diag(cfg.r_diag)[2:, 2:]
    S = H @ P_prior @ H.T + Rm
    K = P_prior @ H.T @ np.linalg.inv(S)
    x_exp = x_prior + K @ (np.array([1.5, 0.2]) - x_prior[2:])
    np.testing.assert_allclose(f.x, x_exp, atol=1e-12)
    # a fix with a NaN coordinate counts as no fix
    z, R, mask = measurement_arrays(np.array([[1.0, np.nan]]), [1.0], [0.0], cfg)
    assert mask.tolist() == [[False, False, True, True]]
    # with no prior cross-covariance, position is untouched
    g = Ekf([0.0, 0.0, 1.0, 0.0], cfg)
    g.update([np.nan, np.nan, 1.5, 0.2])
    assert g.x[0] == 0.0 and g.x[1] == 0.0


def test_update_none_and_heading_wrap():
    f = Ekf([0.0, 0.0, 1.0, np.pi - 0.01], EkfConfig())
    x, P = f.state()
    assert np.isnan(f.update(None)) and f.dof == 0
    assert np.array_equal(f.x, x)
    # measured heading just across -pi: the residual is small, not ~2 pi
    f.update([np.nan, np.nan, 1.0, -np.pi + 0.01])
    assert abs(wrap_angle(f.x[3] - np.pi)) < 0.02
    assert -np.pi < f.x[3] <= np.pi


def test_covariance_stays_symmetric_positive():
    cfg = EkfConfig()
    t, fix, v, h = _synthetic(n=2000, seed=9, fix_share=0.3)
    z, R, mask = measurement_arrays(fix, v, h, cfg)
    run = run_ekf([0, 0, 1, 3], 10.0, t, z, R, mask, cfg)
    assert np.array_equal(run.P, np.transpose(run.P, (0, 2, 1)))
    assert np.all(np.linalg.eigvalsh(run.P) > 0)


# Monte Carlo consistency on walks drawn from the filter's own model (Bar-Shalom, Li & Kirubarajan,
# "Estimation with Applications to Tracking and Navigation", 5.4): N_RUNS independent runs of
# N_EPOCHS epochs; the NIS summed over all runs and epochs is chi-square with sum(dof) degrees of
# freedom, the NEES summed over the post-first-fix epochs chi-square with 4 per epoch. The test
# asks for both inside the two-sided 99 % chi-square interval (for a rate of false alarms of 1 %
# per statistic on a correct filter; the seeds are fixed, so the outcome is deterministic).
# Measured: NIS 12672 in (12352, 13175), NEES 16160 in (15543, 16465); with R and Q told 4 times
# too small NIS 50343, 4 times too large 3198: both far outside.
N_RUNS, N_EPOCHS, ALPHA = 40, 100, 0.01
X0 = np.array([0.0, 0.0, 1.2, 0.5])


def _model_walks(cfg, seed=11):
    """(truth, z, R, mask) per run, drawn from the polar constant-velocity model with the config's
    own P0, Q (per second, dt = 1 s) and R, fixes in 60 % of the epochs."""
    rng = np.random.default_rng(seed)
    q, r = cfg.q_per_s, cfg.r_diag
    for _ in range(N_RUNS):
        # the start is drawn from the filter's prior N(X0, P0), as the NEES statistic assumes
        x = X0 + rng.normal(0.0, np.sqrt(cfg.p0_diag))
        xs = np.empty((N_EPOCHS, 4))
        for k in range(N_EPOCHS):
            x = x + np.array([x[2] * np.cos(x[3]), x[2] * np.sin(x[3]), 0.0, 0.0])
            x = x + rng.normal(0.0, np.sqrt(q))
            xs[k] = x
        z = xs + rng.normal(0.0, np.sqrt(r), xs.shape)
        z[:, 3] = wrap_angle(z[:, 3])
        mask = np.ones((N_EPOCHS, 4), bool)
        mask[rng.random(N_EPOCHS) > 0.6, :2] = False
        z[~mask] = np.nan
        yield xs, z, np.broadcast_to(np.diag(r), (N_EPOCHS, 4, 4)).copy(), mask


def _nis_nees(cfg_filter, cfg_model):
    from scipy.stats import chi2

    nis = dof = nees = n_nees = 0.0
    for xs, z, R, mask in _model_walks(cfg_model):
        R_f = np.broadcast_to(np.diag(cfg_filter.r_diag), R.shape).copy()
        run = run_ekf(X0, 0.0, np.arange(1.0, N_EPOCHS + 1.0), z, R_f, mask, cfg_filter)
        ok = run.dof > 0
        nis += run.nis[ok].sum()
        dof += run.dof[ok].sum()
        e = run.x - xs
        e[:, 3] = wrap_angle(e[:, 3])
        nees += np.einsum("ki,kij,kj->", e, np.linalg.inv(run.P), e)
        n_nees += 4 * N_EPOCHS
    return (nis, chi2.ppf(ALPHA / 2, dof), chi2.ppf(1 - ALPHA / 2, dof),
            nees, chi2.ppf(ALPHA / 2, n_nees), chi2.ppf(1 - ALPHA / 2, n_nees))


def _check_consistent(stats) -> None:
    nis, lo, hi, nees, lo_e, hi_e = stats
    assert lo < nis < hi, f"NIS sum {nis:.0f} outside the 99 % chi-square interval ({lo:.0f}, {hi:.0f})"
    assert lo_e < nees < hi_e, f"NEES sum {nees:.0f} outside ({lo_e:.0f}, {hi_e:.0f})"


def test_nis_and_nees_are_chi_square_on_the_filters_own_model():
    cfg = EkfConfig()
    _check_consistent(_nis_nees(cfg, cfg))


@pytest.mark.parametrize("scale", [0.25, 4.0])
def test_consistency_check_catches_a_mis_scaled_noise(scale):
    """The filter told R and Q 4 times too small or too large: NIS/NEES leave the interval."""
    cfg = EkfConfig()
    wrong = EkfConfig(**{k: getattr(cfg, k) * scale for k in
                         ("r_xy_m2", "r_v_m2ps2", "r_psi_rad2", "q_xy_m2ps", "q_v_m2ps3",
                          "q_psi_rad2ps")})
    with pytest.raises(AssertionError, match="outside"):
        _check_consistent(_nis_nees(wrong, cfg))


def test_bad_inputs():
    with pytest.raises(ConfigError, match="r_xy_m2"):
        EkfConfig(r_xy_m2=-1.0)
    with pytest.raises(ConfigError, match="unknown"):
        EkfConfig.from_dict({"nope": 1})
    with pytest.raises(InputError, match="x0"):
        Ekf([0, 0, 1])
    f = Ekf([0, 0, 1, 0])
    with pytest.raises(InputError, match="dt_s"):
        f.predict(-1.0)
    with pytest.raises(InputError, match="4 entries"):
        f.update([1, 2])
    with pytest.raises(InputError, match="non-decreasing"):
        run_ekf([0, 0, 1, 0], 0.0, [2.0, 1.0], np.zeros((2, 4)), np.zeros((2, 4, 4)),
                np.zeros((2, 4), bool))


_FilterpyHb = FilterpyHeadingBiasEkf


def test_heading_bias_ekf_equals_filterpy_and_batch():
    from pocketnav.fusion.ekf_hb import HeadingBiasEkf, run_ekf_hb

    cfg = EkfConfig()
    t, fix, v, h = _synthetic(seed=11)
    h = wrap_angle(h + 0.2)  # a biased PDR heading
    z, R, mask = measurement_arrays(fix, v, h, cfg)
    x0 = np.array([0.0, 0.0, 1.0, 3.0])
    ours = HeadingBiasEkf(x0, cfg)
    ref = _FilterpyHb(np.r_[x0, 0.0], np.diag(np.r_[cfg.p0_diag, cfg.p0_bias_rad2]), cfg)
    run = run_ekf_hb(x0, 10.0, t, z, R, mask, cfg)
    _step_together(ours, ref, 10.0, t, z, R, mask, run)
    # the fixes make the 0.2 rad PDR heading bias observable
    assert abs(run.x[-1, 4] - 0.2) < 0.1


def test_both_streaming_filters_check_their_inputs_alike():
    from pocketnav.fusion.ekf_hb import HeadingBiasEkf

    for f, name in ((Ekf([0, 0, 1, 0]), "Ekf.update"), (HeadingBiasEkf([0, 0, 1, 0]), "HeadingBiasEkf.update")):
        with pytest.raises(InputError, match=f"{name}: z must have 4 entries"):
            f.update([1, 2])
        with pytest.raises(InputError, match=f"{name}: mask must have 4 entries"):
            f.update([1, 2, 1, 0], mask=[True, True])
        with pytest.raises(InputError, match=rf"{name}: R must be \(4, 4\)"):
            f.update([1, 2, 1, 0], R=np.eye(2))


def test_heading_bias_ekf_refuses_a_bad_start_and_reports_no_update():
    """Mutation survivors of ekf_hb: the start check must refuse a non-finite 5-state and a
    3-state (each alone), and a filter that has not corrected (new, or ``update(None)``) has
    dof 0 and NIS NaN, as :class:`Ekf` reports."""
    from pocketnav.fusion.ekf_hb import HeadingBiasEkf

    with pytest.raises(InputError, match="4 or 5 finite numbers"):
        HeadingBiasEkf([0.0, 0.0, np.nan, 0.0, 0.0])  # right shape, not finite
    with pytest.raises(InputError, match="4 or 5 finite numbers"):
        HeadingBiasEkf([0.0, 0.0, 1.0])  # finite, wrong shape
    f = HeadingBiasEkf([0.0, 0.0, 1.0, 0.0])
    assert f.dof == 0 and np.isnan(f.nis)
    f.update([1.0, 2.0, 1.0, 0.0])
    assert f.dof == 4
    assert np.isnan(f.update(None)) and f.dof == 0 and np.isnan(f.nis)


def test_measurement_arrays_r_follows_the_config_not_the_covariance_alone():
    """``R`` written out from the documented rule (mutation survivor: ``adaptive_r and cov`` ->
    ``or``): the fixed ``diag(r_xy, r_xy, r_v, r_psi)`` unless ``adaptive_r``, then the fix's own
    variances per axis clipped to ``[r_xy_min_m2, r_xy_max_m2]``; an epoch without a fix keeps the
    fixed R."""
    fix = np.array([[1.0, 2.0], [np.nan, np.nan], [3.0, 4.0]])
    v, h = np.ones(3), np.zeros(3)
    cov = np.array([[[0.01, 0.0], [0.0, 16.0]], [[5.0, 0.0], [0.0, 5.0]], [[1e6, 0.0], [0.0, 1e6]]])
    fixed = np.diag([9.0, 9.0, 0.04, 0.01])
    for adaptive in (False, True):
        cfg = EkfConfig(r_xy_m2=9.0, r_v_m2ps2=0.04, r_psi_rad2=0.01, adaptive_r=adaptive,
                        r_xy_min_m2=0.25, r_xy_max_m2=100.0)
        _, R, _ = measurement_arrays(fix, v, h, cfg, cov)
        want = np.broadcast_to(fixed, (3, 4, 4)).copy()
        if adaptive:
            want[0, 0, 0], want[0, 1, 1] = 0.25, 16.0  # floored, kept
            want[2, 0, 0], want[2, 1, 1] = 100.0, 100.0  # capped; epoch 1 has no fix
        np.testing.assert_array_equal(R, want)


def test_checked_batch_zeroes_the_values_under_a_false_mask():
    """The documented contract of the batch input check (a NaN under a False mask must not reach a
    kernel): values there become exactly 0."""
    from pocketnav.fusion.ekf import checked_batch

    z = np.array([[1.0, 2.0, np.nan, 7.0]])
    mask = np.array([[True, True, False, False]])
    _, zz, _, _ = checked_batch("t", 0.0, [1.0], z, np.zeros((1, 4, 4)), mask)
    np.testing.assert_array_equal(zz, [[1.0, 2.0, 0.0, 0.0]])


@pytest.mark.parametrize("dxy", [(8.0, 0.0), (6.0, 6.0), (6.0, -6.0), (9.5, 0.0)])
def test_position_gate_is_the_two_dof_mahalanobis_distance(dxy):
    """The fix gate written out (mutation survivor of the kernels: an element of S = P + R read
    from the wrong cell): the fix rows are rejected exactly when d^2 = r^T S^-1 r of the position
    innovation, S the position block of P + R, exceeds gate_chi2 (9.21, chi2(2) 0.99). The
    correlated P and R make every cell of S count; the cases lie on both sides of the gate
    (d^2 = 7.31, 6.86, 9.60, 10.3)."""
    P0 = np.array([[4.0, 1.0, 0, 0], [1.0, 4.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    R = np.diag([5.0, 5.0, 0.04, 0.01])
    R[0, 1] = R[1, 0] = 0.5
    r = np.array(dxy)
    d2 = float(r @ np.linalg.solve(P0[:2, :2] + R[:2, :2], r))
    f = Ekf([0.0, 0.0, 1.0, 0.0], EkfConfig(gate_chi2=9.21), P0=P0)
    f.update([r[0], r[1], 1.0, 0.0], R=R)
    assert f.gated == (d2 > 9.21) and f.dof == (2 if d2 > 9.21 else 4), d2
