"""Compiled kernels of the IMU block (the attitude UKF's own are in :mod:`pocketnav.imu._ukf_kernels`).

Every function here is ``@njit(cache=True)`` and works on plain arrays; the public drivers beside
them validate the inputs and give the results their meaning:

- :func:`detect_cycles_kernel`: :func:`pocketnav.imu.steps.detect_cycles`;
- :func:`lowpass_zero_phase`: :func:`pocketnav.imu.attitude.attitude_from_accel`;
- :func:`lever_arm_kernel`: :func:`pocketnav.imu.lever_arm.remove_lever_arm`;
- :func:`pdr_kernel`: :func:`pocketnav.imu.pdr.run_imu`;
- :func:`complementary_yaw_kernel`: :func:`pocketnav.imu.handheld.complementary_heading`;
- :func:`attitude_heading_kernel`: :func:`pocketnav.imu.handheld.gyro_heading`.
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


@njit(cache=True)
def attitude_heading_kernel(t, gyr, t_o, quat, yaw, t0, lam_radps, min_span_s, pre_s):  # noqa: ANN001, ANN201
    """Causal gyro heading at every orientation sample (one pass, forward in time).

    Between orientation samples ``k-1`` and ``k`` the gyro's rotation vector (the trapezoid
    integral of ``gyr`` over the IMU samples, linear between them) turns the rotation-vector
    attitude of sample ``k-1``; the heading moves by the change of the phone's y axis azimuth
    that this gives (so the yaw's magnetic reference cancels and the tilt comes from the phone's
    fusion). From ``t0 - pre_s`` on, the least-squares slope of ``yaw - gyro heading`` (their
    drift) over the samples since then is the vertical gyro bias once they span ``min_span_s``,
    used only where it exceeds ``lam_radps`` (a magnetic disturbance moves the yaw by less than
    that on average); the bias is integrated out from then on. The heading is then anchored at
    the yaw: the circular mean of ``yaw - heading`` over ``(t0 - pre_s, t0]`` (the first sample
    after ``t0`` without one), added to every sample. Output ``k`` reads nothing after sample
    ``k`` except that anchor, which reads nothing after ``t0``.

    Parameters
    ----------
    t : (N,) float
        IMU times, s, non-decreasing (N >= 2).
    gyr : (N, 3) float
        Angular rate in the body frame, rad/s.
    t_o : (M,) float
        Orientation times, s, non-decreasing.
    quat : (M, 3) float
        Rotation-vector ``x, y, z`` of the device-to-world (east, north, up) rotation.
    yaw : (M,) float
        The phone's yaw (rad, counter-clockwise, unwrapped).
    t0, lam_radps, min_span_s, pre_s : float

    Returns
    -------
    h : (M,) float
        Heading, rad, counter-clockwise (on the yaw's branch at the anchor).
    """
    n = t.size
    m = t_o.size
    cum = np.zeros((n, 3))
    for i in range(1, n):
        dt = t[i] - t[i - 1]
        for c in range(3):
            cum[i, c] = cum[i - 1, c] + 0.5 * (gyr[i, c] + gyr[i - 1, c]) * dt
    ci = np.empty((m, 3))
    for c in range(3):
        ci[:, c] = np.interp(t_o, t, cum[:, c])
    g = np.empty(m)  # the gyro's heading, unanchored
    h = np.empty(m)  # ... less the integrated bias
    g[0] = 0.0
    b = 0.0
    corr = 0.0
    s0 = s1 = s2 = sy = sty = 0.0
    e_prev = 0.0
    started = False
    ts = t0 - pre_s
    for k in range(m):
        if k > 0:
            x, y, z = quat[k - 1, 0], quat[k - 1, 1], quat[k - 1, 2]
            w = math.sqrt(max(1.0 - x * x - y * y - z * z, 0.0))
            r00 = 1.0 - 2.0 * (y * y + z * z)
            r01 = 2.0 * (x * y - z * w)
            r02 = 2.0 * (x * z + y * w)
            r10 = 2.0 * (x * y + z * w)
            r11 = 1.0 - 2.0 * (x * x + z * z)
            r12 = 2.0 * (y * z - x * w)
            p0 = ci[k, 0] - ci[k - 1, 0]
            p1 = ci[k, 1] - ci[k - 1, 1]
            p2 = ci[k, 2] - ci[k - 1, 2]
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
            g[k] = g[k - 1] - math.atan2(math.sin(d), math.cos(d))
            corr += b * (t_o[k] - t_o[k - 1])
        if t_o[k] >= ts:  # the drift of yaw - g since ts, unwrapped sample to sample
            e = yaw[k] - g[k]
            if started:
                de = e - e_prev
                e = e_prev + math.atan2(math.sin(de), math.cos(de))
            started = True
            e_prev = e
            u = t_o[k] - ts
            s0 += 1.0
            s1 += u
            s2 += u * u
            sy += e
            sty += u * e
            den = s0 * s2 - s1 * s1
            if u >= min_span_s and den > 0.0:
                sl = (s0 * sty - s1 * sy) / den
                b = sl if abs(sl) > lam_radps else 0.0
        h[k] = g[k] + corr
    # the anchor: the circular mean of yaw - h over (t0 - pre_s, t0], else the first after t0
    cs_ = 0.0
    sn_ = 0.0
    kref = -1
    for k in range(m):
        if t0 - pre_s < t_o[k] <= t0:
            cs_ += math.cos(yaw[k] - h[k])
            sn_ += math.sin(yaw[k] - h[k])
            kref = k
    if kref < 0:
        kref = m - 1
        for k in range(m):
            if t_o[k] > t0:
                kref = k
                break
        cs_ = math.cos(yaw[kref] - h[kref])
        sn_ = math.sin(yaw[kref] - h[kref])
    a = math.atan2(sn_, cs_)
    # on the yaw's branch at the anchor sample
    a += 2.0 * math.pi * round((yaw[kref] - h[kref] - a) / (2.0 * math.pi))
    return h + a
