"""Compiled kernels of the attitude UKF (see :mod:`pocketnav.imu.attitude` for the model).

Every function here is ``@njit(cache=True)`` and works on preallocated arrays, so one filter step
allocates nothing. The streaming class :class:`pocketnav.imu.attitude_stream.AttitudeUkf` calls
:func:`ukf_predict` / :func:`ukf_update` once per sample; the batch driver
:func:`run_batch` is a compiled loop over the very same two functions, which is why the two paths
agree bit for bit (tested).

Layout
------
State ``x`` (6,): roll, pitch, yaw (rad), gyro bias x, y, z (rad/s). Covariance ``P`` (6, 6).
Parameters are packed in one float array ``prm`` (indices ``I_*`` below) by
:func:`pocketnav.imu.attitude._params`.
"""

from __future__ import annotations

import math

import numpy as np

from pocketnav.jit import njit

NX = 6
"""State dimension."""
NS = 2 * NX + 1
"""Number of sigma points."""

# indices into the packed parameter vector
I_GYRO_PSD = 0  # gyro white-noise PSD, (rad/s)^2/Hz
I_TAU = 1  # bias AR(1) time constant, s
I_BIAS_VAR = 2  # bias steady-state variance, (rad/s)^2
I_ACC_VAR0 = 3  # base variance of the normalised accelerometer, (unit vector)^2 ~ rad^2
I_ACC_GAIN = 4  # growth k of R with ((|f| - g) / g)^2
I_MIN_F = 5  # smallest |f| that is used for an update, m/s^2
I_G = 6  # gravity, m/s^2
I_MAX_SUB = 7  # longest integration sub-step, s
I_SIGMA_SCALE = 8  # sqrt(n + lambda)
I_MIN_COS = 9  # smallest |cos(pitch)| used in the kinematics (gimbal-lock guard)
I_GAP_T = 10  # steps longer than this are gaps, s
I_GAP_RATE_VAR = 11  # variance of the unknown body rate during a gap, (rad/s)^2
I_GAP_MAX_VAR = 12  # cap of the extra angle variance of one gap, rad^2
I_BIAS_ALWAYS = 13  # 1: the accelerometer always updates the biases; 0: only when still
I_STILL_RATE = 14  # |gyro| at most this for "still", rad/s
I_STILL_ACC = 15  # ||f| - g| / g at most this for "still"
I_STILL_MIN = 16  # still for at least this long before the biases are updated, s
I_ACC_VAR_STILL = 17  # variance of the normalised accelerometer while still (bias learning)
N_PRM = 18

JITTER_REL = 1e-12
"""First jitter added to the diagonal (relative to the mean variance) when Cholesky fails."""


@njit(cache=True)
def cholesky_lower(a, out):
    """Lower Cholesky factor of ``a`` into ``out``; False if ``a`` is not positive definite."""
    n = a.shape[0]
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= out[j, k] * out[j, k]
        if not (s > 0.0) or not math.isfinite(s):
            return False
        d = math.sqrt(s)
        out[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= out[i, k] * out[j, k]
            out[i, j] = s / d
        for i in range(j):
            out[i, j] = 0.0
    return True


@njit(cache=True)
def cholesky_jitter(a, out, tmp):
    """Cholesky of ``a`` with a growing diagonal jitter if needed.

    Returns the number of jitter attempts that were needed (0: ``a`` itself was positive
    definite), or -1 if even the largest jitter failed (``a`` is not finite).
    """
    if cholesky_lower(a, out):
        return 0
    n = a.shape[0]
    scale = 0.0
    for i in range(n):
        scale += abs(a[i, i])
    scale = scale / n
    if not (scale > 0.0) or not math.isfinite(scale):
        scale = 1.0
    jit = JITTER_REL * scale
    for attempt in range(1, 9):
        for i in range(n):
            for j in range(n):
                tmp[i, j] = 0.5 * (a[i, j] + a[j, i])
            tmp[i, i] += jit
        if cholesky_lower(tmp, out):
            return attempt
        jit *= 100.0
    return -1


@njit(cache=True)
def sigma_points(x, chol, c, out):
    """Merwe sigma points: ``out[0] = x``, ``out[1+k] = x + c L[:, k]``, ``out[1+n+k] = x - c L[:, k]``."""
    n = x.shape[0]
    for j in range(n):
        out[0, j] = x[j]
    for k in range(n):
        for j in range(n):
            d = c * chol[j, k]
            out[k + 1, j] = x[j] + d
            out[n + k + 1, j] = x[j] - d


@njit(cache=True)
def euler_rates(phi, theta, p, q, r, min_cos):
    """ZYX Euler-angle rates (roll, pitch, yaw) from body rates (p, q, r), rad/s."""
    return _euler_rates_trig(math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta),
                             p, q, r, min_cos)


@njit(cache=True)
def _euler_rates_trig(sp, cp, st, ct, p, q, r, min_cos):
    """:func:`euler_rates` from the sines and cosines of roll and pitch."""
    if abs(ct) < min_cos:
        ct = min_cos if ct >= 0.0 else -min_cos
    a = q * sp + r * cp
    a_ct = a / ct
    return p + a_ct * st, q * cp - r * sp, a_ct


_S3, _S5, _S7, _S9 = 1.0 / 6.0, 1.0 / 120.0, 1.0 / 5040.0, 1.0 / 362880.0
_C2, _C4, _C6, _C8 = 0.5, 1.0 / 24.0, 1.0 / 720.0, 1.0 / 40320.0
TAYLOR_MAX = 0.05
"""Largest |e| (rad) for which :func:`_shift_sincos` uses its polynomial (error < 1e-17)."""


@njit(cache=True)
def _shift_sincos(s, c, e):
    """``sin(a + e), cos(a + e)`` from ``s = sin a``, ``c = cos a`` (angle addition).

    For ``|e| < TAYLOR_MAX`` the sine and cosine of ``e`` come from their Taylor polynomials
    (to ``e^9`` / ``e^8``: truncation below 1e-17), which saves two libm calls in the hot loop.
    """
    if abs(e) < TAYLOR_MAX:
        e2 = e * e
        # Horner form with constant reciprocals (multiplications, no divisions in the chain)
        se = e * (1.0 - e2 * (_S3 - e2 * (_S5 - e2 * (_S7 - e2 * _S9))))
        ce = 1.0 - e2 * (_C2 - e2 * (_C4 - e2 * (_C6 - e2 * _C8)))
    else:
        se = math.sin(e)
        ce = math.cos(e)
    return s * ce + c * se, c * ce - s * se


@njit(cache=True)
def _propagate(sig, i, out, om, h, nsub, decay, sp, cp, st, ct, min_cos):
    """:func:`process_model` of row ``i`` of ``sig`` into row ``i`` of ``out``, with precomputed
    step constants and the trig of the row's roll and pitch (rows, not views: no refcounting)."""
    p = om[0] - sig[i, 3]
    q = om[1] - sig[i, 4]
    r = om[2] - sig[i, 5]
    phi = sig[i, 0]
    theta = sig[i, 1]
    psi = sig[i, 2]
    hh = 0.5 * h
    for m in range(nsub):
        if m > 0:
            sp = math.sin(phi)
            cp = math.cos(phi)
            st = math.sin(theta)
            ct = math.cos(theta)
        # explicit midpoint rule (RK2): slope at the half step
        d0, d1, d2 = _euler_rates_trig(sp, cp, st, ct, p, q, r, min_cos)
        spm, cpm = _shift_sincos(sp, cp, hh * d0)
        stm, ctm = _shift_sincos(st, ct, hh * d1)
        d0, d1, d2 = _euler_rates_trig(spm, cpm, stm, ctm, p, q, r, min_cos)
        phi += h * d0
        theta += h * d1
        psi += h * d2
    out[i, 0] = phi
    out[i, 1] = theta
    out[i, 2] = psi
    out[i, 3] = decay * sig[i, 3]
    out[i, 4] = decay * sig[i, 4]
    out[i, 5] = decay * sig[i, 5]


@njit(cache=True)
def _step_constants(dt, prm):
    """Sub-step length, number of sub-steps and bias decay of a step of ``dt`` s."""
    dt_rot = min(dt, prm[I_GAP_T])
    nsub = int(math.ceil(dt_rot / prm[I_MAX_SUB]))
    if nsub < 1:
        nsub = 1
    return dt_rot / nsub, nsub, math.exp(-dt / prm[I_TAU])


@njit(cache=True)
def process_model(s, out, om, dt, prm):
    """One transition of one state vector ``s`` -> ``out`` with body rate ``om`` over ``dt`` s.

    Angles: explicit-midpoint (RK2) integration of the ZYX kinematics with the bias-corrected
    rate held constant over ``dt_rot = min(dt, gap_t)``, in ``ceil(dt_rot / max_substep)`` equal
    sub-steps (beyond ``gap_t`` the rotation during a gap is unknown: it is not extrapolated, its
    variance is added by :func:`process_noise`). Biases: AR(1) decay ``exp(-dt / tau)`` over the
    whole ``dt``.
    """
    h, nsub, decay = _step_constants(dt, prm)
    _propagate(s.reshape(1, NX), 0, out.reshape(1, NX), om, h, nsub, decay, math.sin(s[0]),
               math.cos(s[0]), math.sin(s[1]), math.cos(s[1]), prm[I_MIN_COS])


@njit(cache=True)
def process_noise(x, dt, prm, q_out):
    """Additive process noise ``Q`` for a step of ``dt`` s from state ``x`` (the prior mean).

    Angles: ``(gyro_psd * min(dt, gap_t) + gap_var) * E E^T`` with ``E`` the body-rate -> Euler-rate
    matrix at ``x`` (white gyro noise in the body frame mapped to the Euler angles), where
    ``gap_var = min(gap_rate_var * (dt - gap_t)^2, gap_max_var)`` for a step longer than
    ``gap_t`` (the body rate during a gap is unknown: holding the mean of the two bounding
    samples is wrong by up to the whole swing), else 0. Biases:
    ``bias_var * (1 - exp(-2 dt / tau)) I`` (exact AR(1) discretisation). Cross terms are zero
    (the bias noise enters the angles only at second order in ``dt``).
    """
    for i in range(NX):
        for j in range(NX):
            q_out[i, j] = 0.0
    sp = math.sin(x[0])
    cp = math.cos(x[0])
    st = math.sin(x[1])
    ct = math.cos(x[1])
    min_cos = prm[I_MIN_COS]
    if abs(ct) < min_cos:
        ct = min_cos if ct >= 0.0 else -min_cos
    tt = st / ct
    # rows of E: [1, sp tt, cp tt], [0, cp, -sp], [0, sp/ct, cp/ct]
    e00, e01, e02 = 1.0, sp * tt, cp * tt
    e10, e11, e12 = 0.0, cp, -sp
    e20, e21, e22 = 0.0, sp / ct, cp / ct
    g = prm[I_GYRO_PSD] * min(dt, prm[I_GAP_T])
    excess = dt - prm[I_GAP_T]
    if excess > 0.0:
        g += min(prm[I_GAP_RATE_VAR] * excess * excess, prm[I_GAP_MAX_VAR])
    q_out[0, 0] = g * (e00 * e00 + e01 * e01 + e02 * e02)
    q_out[0, 1] = g * (e00 * e10 + e01 * e11 + e02 * e12)
    q_out[0, 2] = g * (e00 * e20 + e01 * e21 + e02 * e22)
    q_out[1, 1] = g * (e10 * e10 + e11 * e11 + e12 * e12)
    q_out[1, 2] = g * (e10 * e20 + e11 * e21 + e12 * e22)
    q_out[2, 2] = g * (e20 * e20 + e21 * e21 + e22 * e22)
    q_out[1, 0] = q_out[0, 1]
    q_out[2, 0] = q_out[0, 2]
    q_out[2, 1] = q_out[1, 2]
    qb = prm[I_BIAS_VAR] * (1.0 - math.exp(-2.0 * dt / prm[I_TAU]))
    q_out[3, 3] = qb
    q_out[4, 4] = qb
    q_out[5, 5] = qb


@njit(cache=True)
def ukf_predict(x, P, om, dt, prm, wm, wc, work_l, work_t, sig, sig_f, q):
    """UKF time update in place: ``x``, ``P`` <- prediction over ``dt`` s with body rate ``om``.

    Work arrays: ``work_l``, ``work_t``, ``q`` (6, 6); ``sig``, ``sig_f`` (13, 6). Returns the
    number of Cholesky jitter attempts (0 normally, -1 on failure).
    """
    status = cholesky_jitter(P, work_l, work_t)
    process_noise(x, dt, prm, q)
    sigma_points(x, work_l, prm[I_SIGMA_SCALE], sig)
    h, nsub, decay = _step_constants(dt, prm)
    min_cos = prm[I_MIN_COS]
    sp0 = math.sin(x[0])
    cp0 = math.cos(x[0])
    st0 = math.sin(x[1])
    ct0 = math.cos(x[1])
    for i in range(NS):
        # with a lower-triangular square root most sigma points share the mean's roll and
        # pitch exactly (bitwise): reuse its sines and cosines there
        if sig[i, 0] == x[0]:
            sp, cp = sp0, cp0
        else:
            sp, cp = math.sin(sig[i, 0]), math.cos(sig[i, 0])
        if sig[i, 1] == x[1]:
            st, ct = st0, ct0
        else:
            st, ct = math.sin(sig[i, 1]), math.cos(sig[i, 1])
        _propagate(sig, i, sig_f, om, h, nsub, decay, sp, cp, st, ct, min_cos)
    for j in range(NX):
        s = 0.0
        for i in range(NS):
            s += wm[i] * sig_f[i, j]
        x[j] = s
    # deviations from the mean (sig is free now)
    for i in range(NS):
        for j in range(NX):
            sig[i, j] = sig_f[i, j] - x[j]
    for j in range(NX):
        for k in range(j, NX):
            s = 0.0
            for i in range(NS):
                s += wc[i] * sig[i, j] * sig[i, k]
            s += 0.5 * (q[j, k] + q[k, j])
            P[j, k] = s
            P[k, j] = s
    return status


@njit(cache=True)
def ukf_update(x, P, f, prm, wm, wc, work_l, work_t, sig, sig_h, buf):
    """UKF measurement update in place from the specific force ``f`` (3,), m/s^2.

    The measurement is the normalised specific force ``f / |f|`` against the predicted gravity
    direction ``[-sin th, sin ph cos th, cos ph cos th]`` of each sigma point, with
    ``R = r I_3``, ``r = acc_var0 (1 + gain ((|f| - g) / g)^2)``; no update (NaN returned) when
    ``|f| < min_f`` (free fall: no gravity direction). Sigma points
    are redrawn from the prior ``(x, P)`` (as filterpy does). Work arrays: ``work_l``, ``work_t``
    (6, 6), ``sig`` (13, 6), ``sig_h`` (13, 3), ``buf`` (64,). Returns the normalised innovation
    squared ``y^T S^-1 y`` (NaN when the update was skipped), and writes the jitter status in
    ``buf[63]``.
    """
    return _update(x, P, f[0], f[1], f[2], prm, wm, wc, work_l, work_t, sig, sig_h, buf, True)


@njit(cache=True)
def ukf_update_consider(x, P, f, prm, wm, wc, work_l, work_t, sig, sig_h, buf, estimate_bias,
                        still):
    """:func:`ukf_update` with the consider rules of ``bias_learning="still"`` (unless
    ``prm[I_BIAS_ALWAYS]``): yaw is never corrected, the biases only with ``estimate_bias``
    (their gain rows are zero otherwise), and the covariance takes the update valid for any gain
    ``K``: ``P - K Pxz^T - Pxz K^T + K S K^T`` (the considered uncertainty still widens the tilt
    update through the correlations). ``still``: use ``R = acc_var_still I_3``."""
    return _update(x, P, f[0], f[1], f[2], prm, wm, wc, work_l, work_t, sig, sig_h, buf,
                   estimate_bias, still)


@njit(cache=True)
def stillness(state, om0, om1, om2, f0, f1, f2, dt, prm):
    """Stillness code of this sample (see ``AttitudeConfig.bias_learning``).

    ``state[0]`` is the time the phone has been still (|gyro| <= still_rate and
    ||f| - g| / g <= still_acc on every sample), s; it grows by ``dt`` on a still sample and is
    reset on any other. Returns 0 (moving), 1 (still: the tilt update uses the still R, the
    biases are not learned yet) or 2 (still for at least ``still_min``: the biases are learned
    too). With ``bias_learning="always"`` it returns 2 on every sample (the plain UKF).
    """
    rate = math.sqrt(om0 * om0 + om1 * om1 + om2 * om2)
    g = prm[I_G]
    dev = abs(math.sqrt(f0 * f0 + f1 * f1 + f2 * f2) - g) / g
    still = rate <= prm[I_STILL_RATE] and dev <= prm[I_STILL_ACC]
    if still:
        state[0] += dt
    else:
        state[0] = 0.0
    if prm[I_BIAS_ALWAYS] != 0.0:
        return 2
    if not still:
        return 0
    return 2 if state[0] >= prm[I_STILL_MIN] else 1


@njit(cache=True)
def _update(x, P, f0, f1, f2, prm, wm, wc, work_l, work_t, sig, sig_h, buf, estimate_bias, still):
    """:func:`ukf_update_consider` with the specific force as three scalars (no array views).

    ``buf`` layout: z [0:3], zp [3:6], S [6:15], S^-1 [15:24], Pxz [24:42], K [42:60],
    y [60:63] (matrices row-major), jitter status [63].
    """
    nf = math.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
    if not (nf >= prm[I_MIN_F]):
        buf[63] = 0.0
        return math.nan
    buf[0] = f0 / nf
    buf[1] = f1 / nf
    buf[2] = f2 / nf
    g = prm[I_G]
    dev = (nf - g) / g
    plain = prm[I_BIAS_ALWAYS] != 0.0  # "always": the plain UKF, the flags are ignored
    if still and not plain:
        r = prm[I_ACC_VAR_STILL]  # still: the accelerometer sees gravity only
    else:
        r = prm[I_ACC_VAR0] * (1.0 + prm[I_ACC_GAIN] * dev * dev)
    status = cholesky_jitter(P, work_l, work_t)
    buf[63] = status
    sigma_points(x, work_l, prm[I_SIGMA_SCALE], sig)
    for i in range(NS):
        if i > 0 and sig[i, 0] == x[0] and sig[i, 1] == x[1]:
            for j in range(3):  # same roll and pitch as the mean (bitwise): same h
                sig_h[i, j] = sig_h[0, j]
        else:
            ct = math.cos(sig[i, 1])
            sig_h[i, 0] = -math.sin(sig[i, 1])
            sig_h[i, 1] = math.sin(sig[i, 0]) * ct
            sig_h[i, 2] = math.cos(sig[i, 0]) * ct
    for j in range(3):
        s = 0.0
        for i in range(NS):
            s += wm[i] * sig_h[i, j]
        buf[3 + j] = s
    # deviations: measurement sigma points (sig_h) and state sigma points (sig), in place
    for i in range(NS):
        for j in range(3):
            sig_h[i, j] = sig_h[i, j] - buf[3 + j]
        for j in range(NX):
            sig[i, j] = sig[i, j] - x[j]
    for j in range(3):
        for k in range(j, 3):
            s = 0.0
            for i in range(NS):
                s += wc[i] * sig_h[i, j] * sig_h[i, k]
            if j == k:
                s += r
            buf[6 + 3 * j + k] = s
            buf[6 + 3 * k + j] = s
    # inverse of S by cofactors
    a, b, c = buf[6], buf[7], buf[8]
    d, e, ff = buf[9], buf[10], buf[11]
    gg, h, k_ = buf[12], buf[13], buf[14]
    c00 = e * k_ - ff * h
    c01 = -(d * k_ - ff * gg)
    c02 = d * h - e * gg
    det = a * c00 + b * c01 + c * c02
    buf[15] = c00 / det
    buf[16] = -(b * k_ - c * h) / det
    buf[17] = (b * ff - c * e) / det
    buf[18] = c01 / det
    buf[19] = (a * k_ - c * gg) / det
    buf[20] = -(a * ff - c * d) / det
    buf[21] = c02 / det
    buf[22] = -(a * h - b * gg) / det
    buf[23] = (a * e - b * d) / det
    # cross covariance Pxz (6x3)
    for j in range(NX):
        for k in range(3):
            s = 0.0
            for i in range(NS):
                s += wc[i] * sig[i, j] * sig_h[i, k]
            buf[24 + 3 * j + k] = s
    # gain K = Pxz S^-1 (6x3)
    for j in range(NX):
        for k in range(3):
            s = 0.0
            for m in range(3):
                s += buf[24 + 3 * j + m] * buf[15 + 3 * m + k]
            buf[42 + 3 * j + k] = s
    for j in range(3):
        buf[60 + j] = buf[j] - buf[3 + j]
    nis = 0.0
    for j in range(3):
        for k in range(3):
            nis += buf[60 + j] * buf[15 + 3 * j + k] * buf[60 + k]
    if not plain:
        # Schmidt ("consider") states: yaw is never corrected from gravity (it is unobservable:
        # any gain on it only comes through the tilt correlation, and passes the coloured
        # walking error into the heading); the biases only when estimate_bias
        for k in range(3):
            buf[42 + 3 * 2 + k] = 0.0
        if not estimate_bias:
            for j in range(3, NX):
                for k in range(3):
                    buf[42 + 3 * j + k] = 0.0
    for j in range(NX):
        s = 0.0
        for k in range(3):
            s += buf[42 + 3 * j + k] * buf[60 + k]
        x[j] += s
    if plain:
        # optimal gain: P <- P - K S K^T, kept exactly symmetric; K S = Pxz
        for j in range(NX):
            for k in range(j, NX):
                s = 0.0
                for m in range(3):
                    s += buf[24 + 3 * j + m] * buf[42 + 3 * k + m]
                v = 0.5 * ((P[j, k] - s) + (P[k, j] - s))
                P[j, k] = v
                P[k, j] = v
        return nis
    # any gain: P <- P - K Pxz^T - Pxz K^T + K S K^T; KS (6x3) goes to buf[24:42] afterwards
    ks = work_t  # (6, 6) scratch, free after the Cholesky: columns 0..2 hold K S
    for j in range(NX):
        for k in range(3):
            s = 0.0
            for m in range(3):
                s += buf[42 + 3 * j + m] * buf[6 + 3 * m + k]
            ks[j, k] = s
    for j in range(NX):
        for k in range(j, NX):
            s = 0.0
            for m in range(3):
                s += (-buf[42 + 3 * j + m] * buf[24 + 3 * k + m] - buf[24 + 3 * j + m] * buf[42 + 3 * k + m]
                      + ks[j, m] * buf[42 + 3 * k + m])
            v = 0.5 * ((P[j, k] + s) + (P[k, j] + s))
            P[j, k] = v
            P[k, j] = v
    return nis


@njit(cache=True)
def run_batch(t, acc, gyr, x0, P0, prm, wm, wc, out_x, out_pdiag, out_nis, out_still):
    """The whole filter over a recording (the loop the streaming class does sample by sample).

    Sample 0: update from ``acc[0]``. Sample k >= 1: predict with the mean body rate
    ``(gyr[k-1] + gyr[k]) / 2`` over ``dt = t[k] - t[k-1]``, then update from ``acc[k]``; the
    update estimates the biases when :func:`stillness` says so (``out_still[k]``), else it is a
    Schmidt update that leaves them unchanged.
    Writes the posterior state, the diagonal of ``P`` and the NIS per sample. Returns the number
    of steps that needed a Cholesky jitter (negative count if one failed).
    """
    n = t.shape[0]
    x = x0.copy()
    P = P0.copy()
    work_l = np.zeros((NX, NX))
    work_t = np.zeros((NX, NX))
    q = np.zeros((NX, NX))
    sig = np.zeros((NS, NX))
    sig_f = np.zeros((NS, NX))
    sig_h = np.zeros((NS, 3))
    buf = np.zeros(64)
    om = np.zeros(3)
    still = np.zeros(1)
    n_jitter = 0
    failed = False
    for k in range(n):
        dt = t[k] - t[k - 1] if k > 0 else 0.0
        code = stillness(still, gyr[k, 0], gyr[k, 1], gyr[k, 2], acc[k, 0], acc[k, 1], acc[k, 2],
                         dt, prm)
        out_still[k] = code
        if k > 0:
            for j in range(3):
                om[j] = 0.5 * (gyr[k - 1, j] + gyr[k, j])
            st = ukf_predict(x, P, om, dt, prm, wm, wc, work_l, work_t, sig, sig_f, q)
            if st != 0:
                n_jitter += 1
                if st < 0:
                    failed = True
        out_nis[k] = _update(x, P, acc[k, 0], acc[k, 1], acc[k, 2], prm, wm, wc, work_l, work_t,
                             sig, sig_h, buf, code == 2, code >= 1)
        if buf[63] != 0.0:
            n_jitter += 1
            if buf[63] < 0.0:
                failed = True
        for j in range(NX):
            out_x[k, j] = x[j]
            out_pdiag[k, j] = P[j, j]
    if failed:
        return -n_jitter
    return n_jitter
