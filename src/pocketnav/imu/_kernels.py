"""Compiled kernels of the IMU block (the attitude UKF's own are in :mod:`pocketnav.imu._ukf_kernels`).

Every function here is ``@njit(cache=True)`` and works on plain arrays; the public drivers beside
them validate the inputs and give the results their meaning:

- :func:`detect_cycles_kernel`: :func:`pocketnav.imu.steps.detect_cycles`;
- :func:`lowpass_zero_phase`: :func:`pocketnav.imu.attitude.attitude_from_accel`;
- :func:`lever_arm_kernel`: :func:`pocketnav.imu.lever_arm.remove_lever_arm`;
- :func:`pdr_kernel`: :func:`pocketnav.imu.pdr.run_imu`;
- :func:`complementary_yaw_kernel`: :func:`pocketnav.imu.handheld.complementary_heading`;
- :func:`gyro_cum_kernel`, :func:`interp_cols_kernel`, :func:`attitude_chunk_kernel` and
  :func:`attitude_anchor`: :class:`pocketnav.imu.handheld.GyroHeadingStream`;
- :func:`biquad_kernel`: :func:`pocketnav.imu.iir.sosfiltfilt`.
"""

from __future__ import annotations

import math

import numpy as np

from pocketnav.jit import njit


@njit(cache=True)
def detect_cycles_kernel(t_s, pitch_rad, still, min_amp_rad, min_cycle_s, max_cycle_s):  # noqa: ANN001, ANN201
    """Compiled cycle detector (see the module docstring).

    Parameters
    ----------
    t_s : (N,) float
        Sample times, s.
    pitch_rad : (N,) float
        Low-passed thigh pitch, rad.
    still : (N,) bool
        True where the phone is still.
    min_amp_rad, min_cycle_s, max_cycle_s : float

    Returns
    -------
    i_max, i_min : (C,) int64
    """
    n = t_s.size
    out_max = np.empty(n // 2 + 1, np.int64)
    out_min = np.empty(n // 2 + 1, np.int64)
    nc = 0
    if n < 3:
        return out_max[:0], out_min[:0]
    h = 0.5 * min_amp_rad
    # start by looking for a minimum, so that the first maximum has its preceding minimum
    looking_max = False
    cand = 0  # index of the running extremum candidate
    last_min = 0
    have_min = False
    for k in range(1, n):
        x = pitch_rad[k]
        if looking_max:
            if x > pitch_rad[cand]:
                cand = k
            elif x < pitch_rad[cand] - h:
                # confirmed maximum at cand
                im = cand
                if have_min:
                    i0 = last_min
                    if t_s[im] - t_s[i0] > max_cycle_s:
                        # walker paused: lowest pitch within max_cycle_s before the maximum
                        j = im
                        i0 = im
                        while j > 0 and t_s[im] - t_s[j - 1] <= max_cycle_s:
                            j -= 1
                            if pitch_rad[j] < pitch_rad[i0]:
                                i0 = j
                    amp = pitch_rad[im] - pitch_rad[i0]
                    if amp >= min_amp_rad and not still[im]:
                        if nc > 0 and t_s[im] - t_s[out_max[nc - 1]] < min_cycle_s:
                            if pitch_rad[im] > pitch_rad[out_max[nc - 1]]:
                                out_max[nc - 1] = im
                                # keep the earlier cycle's minimum (the lowest of the two)
                                if pitch_rad[i0] < pitch_rad[out_min[nc - 1]]:
                                    out_min[nc - 1] = i0
                        else:
                            out_max[nc] = im
                            out_min[nc] = i0
                            nc += 1
                looking_max = False
                cand = k
        else:
            if x < pitch_rad[cand]:
                cand = k
            elif x > pitch_rad[cand] + h:
                last_min = cand
                # a "minimum" at the first sample is only where the log starts, not a valley
                have_min = cand > 0
                looking_max = True
                cand = k
    return out_max[:nc].copy(), out_min[:nc].copy()


@njit(cache=True)
def lowpass_zero_phase(t, v, tau_s):
    """First-order low-pass with each sample's own dt, run forward then backward (zero phase)."""
    n, m = v.shape
    out = v.copy()
    for k in range(1, n):
        a = 1.0 - math.exp(-(t[k] - t[k - 1]) / tau_s)
        for j in range(m):
            out[k, j] = out[k - 1, j] + a * (out[k, j] - out[k - 1, j])
    for k in range(n - 2, -1, -1):
        a = 1.0 - math.exp(-(t[k + 1] - t[k]) / tau_s)
        for j in range(m):
            out[k, j] = out[k + 1, j] + a * (out[k, j] - out[k + 1, j])
    return out


@njit(cache=True)
def lever_arm_kernel(t, om, f, r):  # noqa: ANN001, ANN201
    """``f - (alpha x r + om x (om x r))`` per sample (``om`` the turn rate), ``alpha`` =
    ``numpy.gradient(om, t)`` (second order inside, first order at the ends, non-uniform steps),
    in one compiled pass."""
    n = t.size
    out = np.empty_like(f)
    al = np.zeros(3)
    for i in range(n):
        if n < 2:
            c0 = c1 = c2 = 0.0
            j0 = j1 = j2 = i
        elif i == 0 or i == n - 1:
            j = 1 if i == 0 else n - 1
            h = t[j] - t[j - 1]
            c0, c1, c2 = -1.0 / h, 1.0 / h, 0.0
            j0, j1, j2 = j - 1, j, j
        else:
            hs, hd = t[i] - t[i - 1], t[i + 1] - t[i]
            den = hs * hd * (hd + hs)
            c0, c1, c2 = -hd * hd / den, (hd * hd - hs * hs) / den, hs * hs / den
            j0, j1, j2 = i - 1, i, i + 1
        for a in range(3):
            al[a] = c0 * om[j0, a] + c1 * om[j1, a] + c2 * om[j2, a]
        ox, oy, oz = om[i, 0], om[i, 1], om[i, 2]
        omr = ox * r[0] + oy * r[1] + oz * r[2]
        n2 = ox * ox + oy * oy + oz * oz
        out[i, 0] = f[i, 0] - (al[1] * r[2] - al[2] * r[1] + ox * omr - n2 * r[0])
        out[i, 1] = f[i, 1] - (al[2] * r[0] - al[0] * r[2] + oy * omr - n2 * r[1])
        out[i, 2] = f[i, 2] - (al[0] * r[1] - al[1] * r[0] + oz * omr - n2 * r[2])
    return out


@njit(cache=True)
def pdr_kernel(t_step, len_m, psi, x0, y0, psi0, t0, t_end, rest_dt, stop_after):  # noqa: ANN001, ANN201
    """Dead-reckoned positions with explicit rest rows (compiled).

    Returns ``t, x, y, heading, is_step`` of the track: the start pose at ``t0``, one row per step,
    a pair of rest rows around every pause longer than ``stop_after`` s, and a rest row after
    the last step when the log runs on (until ``t_end``) for longer than that.
    """
    n = t_step.size
    cap = 1 + 3 * n + 1
    t = np.empty(cap)
    x = np.empty(cap)
    y = np.empty(cap)
    h = np.empty(cap)
    st = np.zeros(cap)
    t[0] = t0
    x[0] = x0
    y[0] = y0
    h[0] = psi0
    m = 1
    for k in range(n):
        t_prev = t[m - 1]
        if t_step[k] - t_prev > stop_after:
            # at rest from rest_dt after the previous row until rest_dt before this step
            if k > 0:
                t[m] = t_prev + rest_dt
                x[m] = x[m - 1]
                y[m] = y[m - 1]
                h[m] = h[m - 1]
                m += 1
            ts = t_step[k] - rest_dt
            if ts > t[m - 1]:
                t[m] = ts
                x[m] = x[m - 1]
                y[m] = y[m - 1]
                h[m] = h[m - 1]
                m += 1
        t[m] = t_step[k]
        x[m] = x[m - 1] + len_m[k] * math.cos(psi[k])
        y[m] = y[m - 1] + len_m[k] * math.sin(psi[k])
        h[m] = psi[k]
        st[m] = 1.0
        m += 1
    if n > 0 and t_end - t[m - 1] > stop_after:
        t[m] = t[m - 1] + rest_dt
        x[m] = x[m - 1]
        y[m] = y[m - 1]
        h[m] = h[m - 1]
        m += 1
    return t[:m].copy(), x[:m].copy(), y[:m].copy(), h[:m].copy(), st[:m].copy()


@njit(cache=True)
def complementary_yaw_kernel(t, acc, gyr, t_yaw, yaw, tau_s, tau_g_s, gate_rad):  # noqa: ANN001, ANN201
    """Causal complementary heading at every IMU sample (one pass, forward in time).

    Gravity in the body frame is a one-pole low-pass of the specific force (time constant
    ``tau_g_s``); the turn rate about it, ``omega . g / |g|``, is integrated and pulled toward the
    latest yaw sample at or before each IMU time (held; the first yaw before the first sample)
    with weight ``1 - exp(-dt / tau_s)``; where the result strays more than ``gate_rad`` from
    that yaw (wrapped), it restarts at the yaw. Nothing after sample ``n`` is read for output
    ``n``.

    Parameters
    ----------
    t : (N,) float
        IMU times, s, non-decreasing.
    acc, gyr : (N, 3) float
        Specific force (m/s^2) and angular rate (rad/s) in the body frame.
    t_yaw, yaw : (M,) float
        Yaw sample times and unwrapped yaw, rad (M >= 1).
    tau_s, tau_g_s : float
        Time constants (> 0), s.
    gate_rad : float
        The largest distance of the blend from the yaw, rad.

    Returns
    -------
    h : (N,) float
        Blended heading, rad (unwrapped like ``yaw``).
    """
    n = t.size
    h = np.empty(n)
    g0, g1, g2 = acc[0, 0], acc[0, 1], acc[0, 2]
    j = 0
    m = t_yaw.size
    while j + 1 < m and t_yaw[j + 1] <= t[0]:
        j += 1
    cur = yaw[j]
    h[0] = cur
    for i in range(1, n):
        dt = t[i] - t[i - 1]
        if dt < 0.0:
            dt = 0.0
        b = 1.0 - math.exp(-dt / tau_g_s)
        g0 += b * (acc[i, 0] - g0)
        g1 += b * (acc[i, 1] - g1)
        g2 += b * (acc[i, 2] - g2)
        gn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
        w = 0.0
        if gn > 0.0:
            w = (gyr[i, 0] * g0 + gyr[i, 1] * g1 + gyr[i, 2] * g2) / gn
        while j + 1 < m and t_yaw[j + 1] <= t[i]:
            j += 1
        cur = yaw[j]
        a = math.exp(-dt / tau_s)
        d = a * (h[i - 1] + w * dt - cur)
        if abs(math.atan2(math.sin(d), math.cos(d))) > gate_rad:
            d = 0.0
        h[i] = cur + d
    return h


GYRO_STATE = 24
"""The length of :func:`attitude_chunk_kernel`'s carried state (its docstring lists the slots)."""


@njit(cache=True)
def gyro_cum_kernel(t, gyr, cum0, t_prev, gyr_prev, has_prev):  # noqa: ANN001, ANN201
    """The trapezoid integral of the body rate ``gyr`` (N, 3) at the times ``t`` (N,): from 0 at
    the first sample, or continued from a previous sample (``has_prev``: its time ``t_prev``,
    rate ``gyr_prev`` (3,) and integral ``cum0`` (3,)), the same sums as one pass over both."""
    n = t.size
    cum = np.empty((n, 3))
    for i in range(n):
        for c in range(3):
            if i == 0:
                cum[0, c] = cum0[c] + 0.5 * (gyr[0, c] + gyr_prev[c]) * (t[0] - t_prev) \
                    if has_prev else 0.0
            else:
                cum[i, c] = cum[i - 1, c] + 0.5 * (gyr[i, c] + gyr[i - 1, c]) * (t[i] - t[i - 1])
    return cum


@njit(cache=True)
def interp_cols_kernel(x, xp, fp):  # noqa: ANN001, ANN201
    """``numpy.interp`` of each of the three columns of ``fp`` at ``x``."""
    out = np.empty((x.size, 3))
    for c in range(3):
        out[:, c] = np.interp(x, xp, fp[:, c])
    return out


@njit(cache=True)
def _drift_and_anchor(st, t_k, yaw_k, g_k, h_k, t0, lam_radps, min_span_s, pre_s):  # noqa: ANN001, ANN202
    """One orientation sample's share of the bias estimate and of the anchor (the state slots of
    :func:`attitude_chunk_kernel`)."""
    ts = t0 - pre_s
    if t_k >= ts:  # the drift of yaw - g since ts, unwrapped sample to sample
        e = yaw_k - g_k
        if st[17] > 0.0:
            de = e - st[16]
            e = st[16] + math.atan2(math.sin(de), math.cos(de))
        st[17] = 1.0
        st[16] = e
        u = t_k - ts
        st[11] += 1.0
        st[12] += u
        st[13] += u * u
        st[14] += e
        st[15] += u * e
        den = st[11] * st[13] - st[12] * st[12]
        if u >= min_span_s and den > 0.0:
            sl = (st[11] * st[15] - st[12] * st[14]) / den
            st[10] = sl if abs(sl) > lam_radps else 0.0
    if ts < t_k <= t0:
        st[18] += math.cos(yaw_k - h_k)
        st[19] += math.sin(yaw_k - h_k)
        st[20] += 1.0
        st[21] = yaw_k - h_k
    elif t_k > t0 and st[23] == 0.0:
        st[22] = yaw_k - h_k
        st[23] = 1.0


@njit(cache=True)
def attitude_chunk_kernel(t_o, quat, yaw, ci, t0, lam_radps, min_span_s, pre_s, st):  # noqa: ANN001, ANN201
    """The causal gyro heading at the next orientation samples, before its anchor (one pass,
    forward in time, continued from the carried state ``st``, :data:`GYRO_STATE` floats).

    Between orientation samples ``k-1`` and ``k`` the gyro's rotation vector (``ci``: the gyro's
    integral, :func:`gyro_cum_kernel`, interpolated at each sample) turns the rotation-vector
    attitude of sample ``k-1``; the heading moves by the change of the phone's y axis azimuth
    that this gives (so the yaw's magnetic reference cancels and the tilt comes from the phone's
    fusion). From ``t0 - pre_s`` on, the least-squares slope of ``yaw - gyro heading`` (their
    drift) over the samples since then is the vertical gyro bias once they span ``min_span_s``,
    used only where it exceeds ``lam_radps`` (a magnetic disturbance moves the yaw by less than
    that on average); the bias is integrated out from then on. The anchor's sums (the circular
    mean of ``yaw - heading`` over ``(t0 - pre_s, t0]``, else the first sample after ``t0``) are
    kept for :func:`attitude_anchor`. Output ``k`` reads nothing after sample ``k``.

    ``st`` (updated in place): 0 samples seen (0/1), 1-3 the previous sample's rotation vector,
    4-6 its gyro integral, 7 its time, 8 its unbiased heading ``g``, 9 the integrated bias, 10
    the bias, 11-15 the drift's least-squares sums, 16 the previous drift, 17 drift started,
    18-21 the anchor's cosine and sine sums, count and latest ``yaw - h``, 22-23 ``yaw - h`` at
    the first sample after ``t0`` and whether there is one.

    Parameters
    ----------
    t_o : (M,) float
        Orientation times, s, non-decreasing, after the state's.
    quat : (M, 3) float
        Rotation-vector ``x, y, z`` of the device-to-world (east, north, up) rotation.
    yaw : (M,) float
        The phone's yaw (rad, counter-clockwise, unwrapped).
    ci : (M, 3) float
        The gyro's integral at ``t_o``.
    t0, lam_radps, min_span_s, pre_s : float

    Returns
    -------
    h : (M,) float
        Heading before the anchor, rad, counter-clockwise.
    """
    m = t_o.size
    h = np.empty(m)
    for k in range(m):
        if st[0] == 0.0:
            g = 0.0
        else:
            if k == 0:
                x, y, z = st[1], st[2], st[3]
                p0, p1, p2 = ci[0, 0] - st[4], ci[0, 1] - st[5], ci[0, 2] - st[6]
                dt_o = t_o[0] - st[7]
            else:
                x, y, z = quat[k - 1, 0], quat[k - 1, 1], quat[k - 1, 2]
                p0 = ci[k, 0] - ci[k - 1, 0]
                p1 = ci[k, 1] - ci[k - 1, 1]
                p2 = ci[k, 2] - ci[k - 1, 2]
                dt_o = t_o[k] - t_o[k - 1]
            w = math.sqrt(max(1.0 - x * x - y * y - z * z, 0.0))
            r00 = 1.0 - 2.0 * (y * y + z * z)
            r01 = 2.0 * (x * y - z * w)
            r02 = 2.0 * (x * z + y * w)
            r10 = 2.0 * (x * y + z * w)
            r11 = 1.0 - 2.0 * (x * x + z * z)
            r12 = 2.0 * (y * z - x * w)
            th = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
            if th > 1e-12:  # exp([p]x) e_y, Rodrigues
                u0, u1, u2 = p0 / th, p1 / th, p2 / th
                sn, cs = math.sin(th), 1.0 - math.cos(th)
                e0 = -sn * u2 + cs * u0 * u1
                e1 = 1.0 + cs * (u1 * u1 - 1.0)
                e2 = sn * u0 + cs * u2 * u1
            else:
                e0, e1, e2 = -p2, 1.0, p0
            az0 = math.atan2(r01, r11)
            az1 = math.atan2(r00 * e0 + r01 * e1 + r02 * e2, r10 * e0 + r11 * e1 + r12 * e2)
            d = az1 - az0
            g = st[8] - math.atan2(math.sin(d), math.cos(d))
            st[9] += st[10] * dt_o
        h[k] = g + st[9]
        _drift_and_anchor(st, t_o[k], yaw[k], g, h[k], t0, lam_radps, min_span_s, pre_s)
        st[0] = 1.0
        st[1], st[2], st[3] = quat[k, 0], quat[k, 1], quat[k, 2]
        st[4], st[5], st[6] = ci[k, 0], ci[k, 1], ci[k, 2]
        st[7] = t_o[k]
        st[8] = g
    return h


@njit(cache=True)
def attitude_anchor(st, d_last):  # noqa: ANN001, ANN201
    """The anchor of :func:`attitude_chunk_kernel`'s heading from its state: the circular mean
    of ``yaw - h`` over ``(t0 - pre_s, t0]``, else ``yaw - h`` at the first sample after ``t0``,
    else ``d_last`` (the last sample's), on the yaw's branch at that sample."""
    if st[20] > 0.0:
        a = math.atan2(st[19], st[18])
        d = st[21]
    else:
        d = st[22] if st[23] > 0.0 else d_last
        a = math.atan2(math.sin(d), math.cos(d))
    return a + 2.0 * math.pi * round((d - a) / (2.0 * math.pi))


@njit(cache=True)
def biquad_kernel(sos, x, zi0, zi1):  # noqa: ANN001, ANN201
    """One second-order section ``sos`` (``b0 b1 b2 1 a1 a2``) run along axis 0 of ``x`` (N, M),
    direct form II transposed from the state ``(zi0, zi1)`` times each column's first sample:
    scipy's ``sosfilt`` to the bit (:mod:`pocketnav.imu.iir`)."""
    n, m = x.shape
    y = np.empty_like(x)
    b0, b1, b2, a1, a2 = sos[0], sos[1], sos[2], sos[4], sos[5]
    for c in range(m):
        z0 = zi0 * x[0, c]
        z1 = zi1 * x[0, c]
        for i in range(n):
            xi = x[i, c]
            yi = b0 * xi + z0
            z0 = b1 * xi - a1 * yi + z1
            z1 = b2 * xi - a2 * yi
            y[i, c] = yi
    return y
