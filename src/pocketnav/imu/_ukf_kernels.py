"""Compiled kernels of the attitude UKF (see :mod:`pocketnav.imu.attitude` for the model).

Every function here is ``@njit(cache=True)`` and works on preallocated arrays, so one filter step
allocates nothing. The streaming class :class:`pocketnav.imu.attitude.AttitudeUkf` calls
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
from numba import njit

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
N_PRM = 13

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
    sp = math.sin(phi)
    cp = math.cos(phi)
    st = math.sin(theta)
    ct = math.cos(theta)
    if abs(ct) < min_cos:
        ct = min_cos if ct >= 0.0 else -min_cos
    a = q * sp + r * cp
    return p + a * st / ct, q * cp - r * sp, a / ct


@njit(cache=True)
def process_model(s, out, w, dt, prm):
    """One transition of one state vector ``s`` -> ``out`` with body rate ``w`` over ``dt`` s.

    Angles: explicit-midpoint (RK2) integration of the ZYX kinematics with the bias-corrected
    rate held constant over ``dt_rot = min(dt, gap_t)``, in ``ceil(dt_rot / max_substep)`` equal
    sub-steps (beyond ``gap_t`` the rotation during a gap is unknown: it is not extrapolated, its
    variance is added by :func:`process_noise`). Biases: AR(1) decay ``exp(-dt / tau)`` over the
    whole ``dt``.
    """
    dt_rot = min(dt, prm[I_GAP_T])
    nsub = int(math.ceil(dt_rot / prm[I_MAX_SUB]))
    if nsub < 1:
        nsub = 1
    h = dt_rot / nsub
    p = w[0] - s[3]
    q = w[1] - s[4]
    r = w[2] - s[5]
    phi = s[0]
    theta = s[1]
    psi = s[2]
    min_cos = prm[I_MIN_COS]
    hh = 0.5 * h
    for _ in range(nsub):
        # explicit midpoint rule (RK2): slope at the half step
        dphi, dtheta, dpsi = euler_rates(phi, theta, p, q, r, min_cos)
        dphi, dtheta, dpsi = euler_rates(phi + hh * dphi, theta + hh * dtheta, p, q, r, min_cos)
        phi += h * dphi
        theta += h * dtheta
        psi += h * dpsi
    out[0] = phi
    out[1] = theta
    out[2] = psi
    decay = math.exp(-dt / prm[I_TAU])
    out[3] = decay * s[3]
    out[4] = decay * s[4]
    out[5] = decay * s[5]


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
def gravity_direction(phi, theta, out):
    """Unit specific-force direction at rest in the body frame: ``[-s th, s ph c th, c ph c th]``."""
    ct = math.cos(theta)
    out[0] = -math.sin(theta)
    out[1] = math.sin(phi) * ct
    out[2] = math.cos(phi) * ct


@njit(cache=True)
def acc_measurement(f, prm, z_out):
    """Normalised accelerometer ``z = f / |f|`` and its variance ``r`` (per axis).

    ``r = acc_var0 * (1 + gain * ((|f| - g) / g)^2)``. Returns ``r``, or NaN when
    ``|f| < min_f`` (free fall: no gravity direction), in which case no update is done.
    """
    nf = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
    if not (nf >= prm[I_MIN_F]):
        return math.nan
    for i in range(3):
        z_out[i] = f[i] / nf
    g = prm[I_G]
    dev = (nf - g) / g
    return prm[I_ACC_VAR0] * (1.0 + prm[I_ACC_GAIN] * dev * dev)


@njit(cache=True)
def ukf_predict(x, P, w, dt, prm, wm, wc, work_l, work_t, sig, sig_f, q):
    """UKF time update in place: ``x``, ``P`` <- prediction over ``dt`` s with body rate ``w``.

    Work arrays: ``work_l``, ``work_t``, ``q`` (6, 6); ``sig``, ``sig_f`` (13, 6). Returns the
    number of Cholesky jitter attempts (0 normally, -1 on failure).
    """
    status = cholesky_jitter(P, work_l, work_t)
    process_noise(x, dt, prm, q)
    sigma_points(x, work_l, prm[I_SIGMA_SCALE], sig)
    for i in range(NS):
        process_model(sig[i], sig_f[i], w, dt, prm)
    for j in range(NX):
        s = 0.0
        for i in range(NS):
            s += wm[i] * sig_f[i, j]
        x[j] = s
    for j in range(NX):
        for k in range(j, NX):
            s = 0.0
            for i in range(NS):
                s += wc[i] * (sig_f[i, j] - x[j]) * (sig_f[i, k] - x[k])
            s += 0.5 * (q[j, k] + q[k, j])
            P[j, k] = s
            P[k, j] = s
    return status


@njit(cache=True)
def ukf_update(x, P, f, prm, wm, wc, work_l, work_t, sig, sig_h, buf):
    """UKF measurement update in place from the specific force ``f`` (3,), m/s^2.

    The measurement is the normalised specific force ``f / |f|`` against the predicted gravity
    direction of each sigma point, with ``R = r I_3`` from :func:`acc_measurement`. Sigma points
    are redrawn from the prior ``(x, P)`` (as filterpy does). Work arrays: ``work_l``, ``work_t``
    (6, 6), ``sig`` (13, 6), ``sig_h`` (13, 3), ``buf`` (64,). Returns the normalised innovation
    squared ``y^T S^-1 y`` (NaN when the update was skipped), and writes the jitter status in
    ``buf[63]``.
    """
    z = buf[0:3]
    r = acc_measurement(f, prm, z)
    if math.isnan(r):
        buf[63] = 0.0
        return math.nan
    status = cholesky_jitter(P, work_l, work_t)
    buf[63] = status
    sigma_points(x, work_l, prm[I_SIGMA_SCALE], sig)
    for i in range(NS):
        gravity_direction(sig[i, 0], sig[i, 1], sig_h[i])
    zp = buf[3:6]
    for j in range(3):
        s = 0.0
        for i in range(NS):
            s += wm[i] * sig_h[i, j]
        zp[j] = s
    # innovation covariance S (3x3), stored row-major in buf[6:15]
    S = buf[6:15]
    for j in range(3):
        for k in range(j, 3):
            s = 0.0
            for i in range(NS):
                s += wc[i] * (sig_h[i, j] - zp[j]) * (sig_h[i, k] - zp[k])
            if j == k:
                s += r
            S[3 * j + k] = s
            S[3 * k + j] = s
    # inverse of S by cofactors, buf[15:24]
    Si = buf[15:24]
    a, b, c = S[0], S[1], S[2]
    d, e, ff = S[3], S[4], S[5]
    g, h, k_ = S[6], S[7], S[8]
    c00 = e * k_ - ff * h
    c01 = -(d * k_ - ff * g)
    c02 = d * h - e * g
    det = a * c00 + b * c01 + c * c02
    Si[0] = c00 / det
    Si[1] = -(b * k_ - c * h) / det
    Si[2] = (b * ff - c * e) / det
    Si[3] = c01 / det
    Si[4] = (a * k_ - c * g) / det
    Si[5] = -(a * ff - c * d) / det
    Si[6] = c02 / det
    Si[7] = -(a * h - b * g) / det
    Si[8] = (a * e - b * d) / det
    # cross covariance Pxz (6x3), buf[24:42]
    Pxz = buf[24:42]
    for j in range(NX):
        for k in range(3):
            s = 0.0
            for i in range(NS):
                s += wc[i] * (sig[i, j] - x[j]) * (sig_h[i, k] - zp[k])
            Pxz[3 * j + k] = s
    # gain K = Pxz Si (6x3), buf[42:60]
    K = buf[42:60]
    for j in range(NX):
        for k in range(3):
            s = 0.0
            for m in range(3):
                s += Pxz[3 * j + m] * Si[3 * m + k]
            K[3 * j + k] = s
    y = buf[60:63]
    for j in range(3):
        y[j] = z[j] - zp[j]
    nis = 0.0
    for j in range(3):
        for k in range(3):
            nis += y[j] * Si[3 * j + k] * y[k]
    for j in range(NX):
        s = 0.0
        for k in range(3):
            s += K[3 * j + k] * y[k]
        x[j] += s
    # P <- P - K S K^T, kept exactly symmetric; K S = Pxz
    for j in range(NX):
        for k in range(j, NX):
            s = 0.0
            for m in range(3):
                s += Pxz[3 * j + m] * K[3 * k + m]
            v = 0.5 * ((P[j, k] - s) + (P[k, j] - s))
            P[j, k] = v
            P[k, j] = v
    return nis


@njit(cache=True)
def run_batch(t, acc, gyr, x0, P0, prm, wm, wc, out_x, out_pdiag, out_nis):
    """The whole filter over a recording (the loop the streaming class does sample by sample).

    Sample 0: update from ``acc[0]``. Sample k >= 1: predict with the mean body rate
    ``(gyr[k-1] + gyr[k]) / 2`` over ``dt = t[k] - t[k-1]``, then update from ``acc[k]``.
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
    w = np.zeros(3)
    n_jitter = 0
    failed = False
    for k in range(n):
        if k > 0:
            for j in range(3):
                w[j] = 0.5 * (gyr[k - 1, j] + gyr[k, j])
            st = ukf_predict(x, P, w, t[k] - t[k - 1], prm, wm, wc, work_l, work_t, sig, sig_f, q)
            if st != 0:
                n_jitter += 1
                if st < 0:
                    failed = True
        out_nis[k] = ukf_update(x, P, acc[k], prm, wm, wc, work_l, work_t, sig, sig_h, buf)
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
