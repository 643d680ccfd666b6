r"""Heading from stride-to-stride rotations: a yaw that does not rectify the thigh swing.

Why
---
The attitude UKF (:mod:`pocketnav.imu.attitude`) integrates yaw through the Euler kinematics
:math:`\dot\psi = (q \sin\phi + r \cos\phi)/\cos\theta`. While the thigh swings, its tilt error
:math:`\delta(t)` is phase-locked with the swing rate, so the product of the two has a non-zero
mean: the swing itself is rectified into a yaw drift (27.6 deg in 180 s on the synthetic swinging
thigh of ``tests/imu/test_attitude.py`` with no gyro bias at all; docs/imu_attitude.md).

Model
-----
Over one full stride, from one pitch maximum of the instrumented thigh to the next, the thigh
returns to the same gait phase. With :math:`C(t) = C^l_b(t)` the body attitude (z up) and a
periodic gait, :math:`C(t_{k+1}) = R_z(\Delta\psi_k)\, C(t_k)`, so the body rotation over the
stride, which the gyro alone gives (the product of the sub-step rotations, no tilt involved),

.. math::

    C(t_k)^T C(t_{k+1}) = C(t_k)^T R_z(\Delta\psi_k)\, C(t_k),

is a rotation by :math:`\Delta\psi_k` about the vertical seen in the body frame,
:math:`g_b(t_k) = C(t_k)^T e_z`. The heading change of the stride is the rotation vector
:math:`\rho_k` projected on the body vertical that the UKF's roll and pitch give at the two
boundaries (the same axis in a periodic gait; their normalised mean),
:math:`\Delta\psi_k = \rho_k \cdot \hat g_b`. A tilt error :math:`\delta` of :math:`\hat g_b`
only scales it by :math:`\cos\delta`: the swing's rotation is not in :math:`\rho_k` at all, so
nothing is rectified. A constant gyro bias :math:`b` adds :math:`\int (C b)_z\,dt` over the
stride to first order, exactly the vertical-bias drift of the gyro itself.

The heading is chained over the stride boundaries (cumulative sum of :math:`\Delta\psi_k`) and
interpolated linearly in time between them, plus the time mean, over the stride, of the Euler
kinematics' yaw above its chord: the boundary phase's yaw differs from the thigh's mean yaw (the
thigh turns about its own axis with the swing; 5 deg on the replica), and without it every change
between standing and walking offsets the heading by that much. The chord removes any trend of the
Euler yaw within the stride, so the swing's rectified drift does not enter through it. Everywhere else (standing, turning on the spot,
shuffles, a stride longer than ``max_stride_s`` or holding a gap longer than ``max_gap_rel``
strides, or a stride whose rotation exceeds ``max_turn_rad``) the heading integrates the Euler kinematics
:math:`\dot\psi = (q \sin\phi + r \cos\phi)/\cos\theta` at the UKF's tilt, as the UKF's own
yaw does (no swing to rectify there). The gyro is corrected by the UKF's bias estimate; each step
holds the mean of the two samples that bound it.

Sampling gaps (Android drops samples when busy) are where a gyro-only heading loses what it
cannot measure. Outside the strides a gap integrates the held rate over ``gap_threshold_s`` only,
as the UKF does. Inside a stride of the replica the thigh turns about the vertical by several
degrees in a quarter of a second (its own twist with the swing and the pocket's wobble), so any
rule that integrates the gap is off by ~6 deg RMS per 0.25 s gap (``scripts/imu_stride_heading.py
gaps``). ``gap_fill`` (see :data:`GAP_FILLS`):

- ``"bridge"`` (default): when the strides on either side turn by less than
  :data:`BRIDGE_STRAIGHT_RAD` (straight walking), the gap's stride gets the heading change that
  makes the stride mean yaws on either side equal; otherwise (a turn) as ``"hold"`` plus the time
  that left out at the neighbouring strides' mean turn rate (the expected rotation of the missing
  piece: the thigh's twist averages out over a whole stride, the turn does not);
- ``"hold"``: the held rate over ``gap_threshold_s``, as the UKF;
- ``"template"``: the rate of the same phase one stride earlier plus the linearly interpolated
  difference between the gap's edge rates and their template values (:func:`_fill_gap`): right for
  a gait that repeats (0.07 deg RMS on the synthetic thigh), worse than holding on the replica,
  whose pocket wobble does not repeat.

Cost: one compiled pass over the samples (:func:`stride_heading_kernel`, ``cache=True``).
Non-causal by one stride: a stride's heading change is known at its end (for the batch PDR).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import InputError

FloatArray = NDArray[np.float64]

MAX_TURN_RAD = math.radians(150.0)
"""A stride whose rotation angle exceeds this is not trusted (its rotation vector would alias
near 180 deg); the UKF's yaw increments are used over it instead."""

MAX_GAP_REL = 0.5
"""Longest sampling gap inside a usable stride, in strides: a stride with a longer gap is not used
(the Euler fallback crosses it, holding ``gap_threshold_s``). Half a stride keeps the gait template
of ``gap_fill="template"`` in a different part of the previous stride than the gap's edges."""

BRIDGE_STRAIGHT_RAD = math.radians(15.0)
"""``gap_fill="bridge"`` joins the strides on either side of a gap only when both turn by less
than this (straight walking; the replica's straight strides turn by +-5 deg from boundary to
boundary, the thigh's own yaw at the boundary phase)."""

GAP_FILLS = ("hold", "template", "bridge")
"""Values of ``stride_heading(gap_fill=)`` (module docstring); the kernel's ``gap_mode`` is the
index."""

__all__ = ["GAP_FILLS", "MAX_GAP_REL", "MAX_TURN_RAD", "stride_heading", "stride_heading_kernel", "stride_rotation_kernel"]


@njit(cache=True)
def _compose(w, ox, oy, oz, dt):  # noqa: ANN001, ANN201
    """``w <- w * exp(omega dt / 2)`` in place (quaternion ``w``, increment in the body frame)."""
    rate = math.sqrt(ox * ox + oy * oy + oz * oz)
    if rate == 0.0 or dt == 0.0:
        return
    half = 0.5 * rate * dt
    s = math.sin(half) / rate
    a0, a1, a2, a3 = math.cos(half), ox * s, oy * s, oz * s
    w0, w1, w2, w3 = w[0], w[1], w[2], w[3]
    w[0] = w0 * a0 - w1 * a1 - w2 * a2 - w3 * a3
    w[1] = w0 * a1 + w1 * a0 + w2 * a3 - w3 * a2
    w[2] = w0 * a2 - w1 * a3 + w2 * a0 + w3 * a1
    w[3] = w0 * a3 + w1 * a2 - w2 * a1 + w3 * a0


@njit(cache=True)
def _rate_at(t, gyr, tau, c):  # noqa: ANN001, ANN201
    """Component ``c`` of the turn rate linearly interpolated at time ``tau``."""
    k = np.searchsorted(t, tau)
    if k <= 0:
        return gyr[0, c]
    if k >= t.size:
        return gyr[t.size - 1, c]
    u = (tau - t[k - 1]) / (t[k] - t[k - 1])
    return gyr[k - 1, c] + u * (gyr[k, c] - gyr[k - 1, c])


@njit(cache=True)
def _fill_gap(w, t, gyr, bias, j, period, gap_t):  # noqa: ANN001, ANN201
    """Compose into ``w`` the rotation over the sampling gap ``t[j-1] -> t[j]``; False if no template.

    The gait repeats every stride: the rate in the gap is taken from the same phase one stride
    earlier (or later, at the start of a log), ``omega(tau -/+ period)``, plus the difference
    between the rates at the gap's two edges and their template values, interpolated linearly
    across the gap (the part that does not repeat: a turn that began or ended since). The
    template window must itself be sampled without a gap.
    """
    t0, t1 = t[j - 1], t[j]
    for sign in (-1.0, 1.0):
        s0, s1 = t0 + sign * period, t1 + sign * period
        if s0 < t[0] or s1 > t[t.size - 1]:
            continue
        k0 = np.searchsorted(t, s0)
        k1 = np.searchsorted(t, s1)
        ok = True
        for k in range(max(k0, 1), min(k1 + 1, t.size)):
            if t[k] - t[k - 1] > gap_t:
                ok = False
                break
        if not ok:
            continue
        r0 = np.empty(3)
        r1 = np.empty(3)
        for c in range(3):
            r0[c] = gyr[j - 1, c] - _rate_at(t, gyr, s0, c)
            r1[c] = gyr[j, c] - _rate_at(t, gyr, s1, c)
        span = s1 - s0
        lo = s0
        k = k0
        while lo < s1:
            hi = t[k] if k < t.size and t[k] < s1 else s1
            mid = 0.5 * (lo + hi)
            u = (mid - s0) / span
            om = np.empty(3)
            for c in range(3):
                om[c] = _rate_at(t, gyr, mid, c) + r0[c] + u * (r1[c] - r0[c]) - bias[j - 1, c]
            _compose(w, om[0], om[1], om[2], hi - lo)
            lo = hi
            k += 1
        return True
    return False


@njit(cache=True)
def stride_rotation_kernel(t, gyr, bias, i0, i1, gap_t, max_gap_rel, template):  # noqa: ANN001, ANN201
    """Rotation vector (3,) of the body rotation from sample ``i0`` to ``i1`` (body frame at i0).

    The bias-corrected mean rate of each step, held over the step, is composed as an exact
    quaternion rotation. A step longer than ``gap_t`` (a sampling gap) holds its rate over
    ``gap_t`` only, as the UKF does, or, with ``template``, is filled from the gait's own
    repetition (:func:`_fill_gap`). Returns ``(rho, ok)``: ``ok`` False when a gap is longer than
    ``max_gap_rel`` strides (or, with ``template``, has no template).
    """
    w = np.array([1.0, 0.0, 0.0, 0.0])
    period = t[i1] - t[i0]
    for j in range(i0 + 1, i1 + 1):
        dt = t[j] - t[j - 1]
        if dt > gap_t:
            if dt > max_gap_rel * period:
                return np.zeros(3), False
            if template:
                if not _fill_gap(w, t, gyr, bias, j, period, gap_t):
                    return np.zeros(3), False
                continue
            _compose(w, 0.5 * (gyr[j - 1, 0] + gyr[j, 0]) - bias[j - 1, 0],
                     0.5 * (gyr[j - 1, 1] + gyr[j, 1]) - bias[j - 1, 1],
                     0.5 * (gyr[j - 1, 2] + gyr[j, 2]) - bias[j - 1, 2], gap_t)
            continue
        # the mean rate plus the two-sample coning term (dt / 12) w_{j-1} x w_j: without it the
        # swing's rate turning about the sway's rectifies into the vertical (0.9 deg in 180 s on
        # the exact synthetic thigh)
        ax = gyr[j - 1, 0] - bias[j - 1, 0]
        ay = gyr[j - 1, 1] - bias[j - 1, 1]
        az = gyr[j - 1, 2] - bias[j - 1, 2]
        bx = gyr[j, 0] - bias[j - 1, 0]
        by = gyr[j, 1] - bias[j - 1, 1]
        bz = gyr[j, 2] - bias[j - 1, 2]
        c = dt / 12.0
        _compose(w, 0.5 * (ax + bx) + c * (ay * bz - az * by), 0.5 * (ay + by) + c * (az * bx - ax * bz),
                 0.5 * (az + bz) + c * (ax * by - ay * bx), dt)
    nrm = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3])
    w0, w1, w2, w3 = w[0] / nrm, w[1] / nrm, w[2] / nrm, w[3] / nrm
    if w0 < 0.0:
        w0, w1, w2, w3 = -w0, -w1, -w2, -w3
    vn = math.sqrt(w1 * w1 + w2 * w2 + w3 * w3)
    rho = np.zeros(3)
    if vn > 0.0:
        ang = 2.0 * math.atan2(vn, w0)
        rho[0] = ang * w1 / vn
        rho[1] = ang * w2 / vn
        rho[2] = ang * w3 / vn
    return rho, True


@njit(cache=True)
def _euler_yaw_step(t, gyr, bias, roll, pitch, j, gap_t):  # noqa: ANN001, ANN201
    """Yaw increment of step ``j - 1 -> j`` by the Euler kinematics at the filter's tilt of
    sample ``j - 1``: ``(q sin(phi) + r cos(phi)) / cos(theta)`` of the bias-corrected mean rate,
    held over ``min(dt, gap_t)`` as the UKF holds it."""
    dt = min(t[j] - t[j - 1], gap_t)
    q = 0.5 * (gyr[j - 1, 1] + gyr[j, 1]) - bias[j - 1, 1]
    r = 0.5 * (gyr[j - 1, 2] + gyr[j, 2]) - bias[j - 1, 2]
    ct = math.cos(pitch[j - 1])
    if abs(ct) < 1e-6:
        ct = 1e-6 if ct >= 0.0 else -1e-6
    return (q * math.sin(roll[j - 1]) + r * math.cos(roll[j - 1])) / ct * dt


@njit(cache=True)
def _stride_terms(t, gyr, bias, roll, pitch, a, b, gap_t, max_gap_rel, template, inst):  # noqa: ANN001, ANN201
    """``(dpsi, mean_above, ok, has_gap)`` of the stride ``a -> b`` (module docstring)."""
    rho, ok = stride_rotation_kernel(t, gyr, bias, a, b, gap_t, max_gap_rel, template)
    if not ok:
        return 0.0, 0.0, False, False
    has_gap = False
    for j in range(a + 1, b + 1):
        if t[j] - t[j - 1] > gap_t:
            has_gap = True
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    for i in (a, b):
        cp = math.cos(pitch[i])
        g0 += -math.sin(pitch[i])
        g1 += math.sin(roll[i]) * cp
        g2 += math.cos(roll[i]) * cp
    gn = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
    dpsi = (rho[0] * g0 + rho[1] * g1 + rho[2] * g2) / gn
    # the thigh's own yaw swing within the stride, above its chord: its time mean puts the
    # heading at the stride's mean yaw rather than at the boundary phase's
    span = t[b] - t[a]
    inst[a] = 0.0
    for j in range(a + 1, b + 1):
        inst[j] = inst[j - 1] + _euler_yaw_step(t, gyr, bias, roll, pitch, j, gap_t)
    area = 0.0
    for j in range(a + 1, b + 1):
        r0 = inst[j - 1] - (t[j - 1] - t[a]) / span * inst[b]
        r1 = inst[j] - (t[j] - t[a]) / span * inst[b]
        area += 0.5 * (r0 + r1) * (t[j] - t[j - 1])
    return dpsi, area / span, True, has_gap


@njit(cache=True)
def stride_heading_kernel(t, gyr, bias, roll, pitch, i_bound, max_stride_s, gap_t, max_gap_rel,
                          max_turn, gap_mode, straight_max):  # noqa: ANN001, ANN201
    """Heading per sample from 0 (see the module docstring); returns ``(heading, n_strides)``,
    ``n_strides`` the number of strides whose rotation was used. ``gap_mode``: 0 hold, 1 template,
    2 bridge (:data:`GAP_FILLS`)."""
    n = t.size
    m = max(i_bound.size - 1, 0)
    dpsi = np.zeros(m)
    above = np.zeros(m)
    valid = np.zeros(m, dtype=np.bool_)
    gap = np.zeros(m, dtype=np.bool_)
    inst = np.empty(n)  # the Euler kinematics' yaw within a stride, relative to its start
    for k in range(m):
        a = i_bound[k]
        b = i_bound[k + 1]
        if b <= a or b >= n or t[b] - t[a] > max_stride_s:
            continue
        d, mab, ok, hg = _stride_terms(t, gyr, bias, roll, pitch, a, b, gap_t, max_gap_rel,
                                       gap_mode == 1, inst)
        if ok and abs(d) <= max_turn:
            dpsi[k], above[k], valid[k], gap[k] = d, mab, True, hg
    if gap_mode == 2:
        # a gap inside a stride of straight walking: the stride mean yaws on either side equal
        for k in range(1, m - 1):
            if not gap[k]:
                continue
            ok_prev = valid[k - 1] and not gap[k - 1]
            ok_next = valid[k + 1] and not gap[k + 1]
            if (ok_prev and ok_next and abs(dpsi[k - 1]) < straight_max
                    and abs(dpsi[k + 1]) < straight_max):
                dpsi[k] = (above[k - 1] - 0.5 * dpsi[k - 1]) - (above[k + 1] + 0.5 * dpsi[k + 1])
                continue
            # turning: the held part as "hold", plus the time it left out at the neighbouring
            # strides' mean turn rate (over whole strides the thigh's own twist averages out)
            rate = 0.0
            n_ok = 0
            for kk in (k - 1, k + 1):
                if valid[kk] and not gap[kk]:
                    rate += dpsi[kk] / (t[i_bound[kk + 1]] - t[i_bound[kk]])
                    n_ok += 1
            if n_ok:
                missing = 0.0
                for j in range(i_bound[k] + 1, i_bound[k + 1] + 1):
                    if t[j] - t[j - 1] > gap_t:
                        missing += t[j] - t[j - 1] - gap_t
                dpsi[k] += rate / n_ok * missing
    out = np.empty(n)
    out[0] = 0.0
    cur = 0
    level = 0.0  # the boundary-phase heading at sample cur
    used = 0
    for k in range(m):
        if not valid[k]:
            continue
        a = i_bound[k]
        b = i_bound[k + 1]
        # up to the stride's start: the Euler kinematics
        for j in range(cur + 1, a + 1):
            level += _euler_yaw_step(t, gyr, bias, roll, pitch, j, gap_t)
            out[j] = level
        span = t[b] - t[a]
        for j in range(a + 1, b + 1):
            out[j] = level + dpsi[k] * (t[j] - t[a]) / span + above[k]
        level += dpsi[k]
        cur = b
        used += 1
    for j in range(cur + 1, n):
        level += _euler_yaw_step(t, gyr, bias, roll, pitch, j, gap_t)
        out[j] = level
    return out, used


def _arr(name: str, v: ArrayLike, n: int, width: int | None = None) -> FloatArray:
    a = np.ascontiguousarray(v, dtype=np.float64)
    shape = (n,) if width is None else (n, width)
    if a.shape != shape:
        raise InputError(f"stride_heading: {name} expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"stride_heading: {name} contains NaN or inf")
    return a


def stride_heading(t_s: ArrayLike, gyr_radps: ArrayLike, bias_radps: ArrayLike, roll_rad: ArrayLike,
                   pitch_rad: ArrayLike, i_stride: ArrayLike, *, max_stride_s: float = 2.0,
                   gap_threshold_s: float = 0.05, max_gap_rel: float = MAX_GAP_REL,
                   max_turn_rad: float = MAX_TURN_RAD, gap_fill: str = "bridge") -> tuple[FloatArray, int]:
    """Heading change since the first sample (unwrapped, rad, counter-clockwise, z up) from
    stride-to-stride rotations.

    Parameters
    ----------
    t_s : (N,) float
        Sample times, increasing, s.
    gyr_radps : (N, 3) float
        Turn rate in the frame the attitude was estimated in, rad/s.
    bias_radps : (N, 3) float
        The attitude filter's gyro bias estimate per sample (:attr:`Attitude.bias_radps`).
    roll_rad, pitch_rad : (N,) float
        The filter's roll and pitch (ZYX, z up): they give the body vertical.
    i_stride : (M,) int
        Sample indices of the stride boundaries, increasing: the same gait phase each (the
        instrumented thigh's pitch maxima, :attr:`pocketnav.imu.steps.Cycles.i_max`).
    max_stride_s : float
        Consecutive boundaries further apart than this are not one stride (a stop between them).
    gap_threshold_s : float
        A step longer than this is a sampling gap (as ``AttitudeConfig.gap_threshold_s``).
    max_gap_rel : float
        Longest gap inside a stride that is filled, in strides (:data:`MAX_GAP_REL`).
    max_turn_rad : float
        A stride rotating more than this is not used (see :data:`MAX_TURN_RAD`).
    gap_fill : {"bridge", "hold", "template"}
        How a sampling gap inside a stride is bridged (module docstring).

    Returns
    -------
    heading : (N,) float
        Unwrapped heading change per sample, rad (0 at the first sample).
    n_strides : int
        How many strides' rotations it used.
    """
    t = np.ascontiguousarray(t_s, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise InputError(f"stride_heading: t_s expected a 1-D array of >= 2 samples, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError("stride_heading: t_s expected finite, strictly increasing times")
    n = t.size
    gyr = _arr("gyr_radps", gyr_radps, n, 3)
    bias = _arr("bias_radps", bias_radps, n, 3)
    roll = _arr("roll_rad", roll_rad, n)
    pitch = _arr("pitch_rad", pitch_rad, n)
    idx = np.ascontiguousarray(i_stride, dtype=np.int64).reshape(-1)
    if idx.size and (idx.min() < 0 or idx.max() >= n or np.any(np.diff(idx) <= 0)):
        raise InputError(f"stride_heading: i_stride expected increasing indices in [0, {n}), "
                         f"got min {idx.min()}, max {idx.max()}")
    for name, v in (("max_stride_s", max_stride_s), ("gap_threshold_s", gap_threshold_s),
                    ("max_gap_rel", max_gap_rel), ("max_turn_rad", max_turn_rad)):
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"stride_heading: {name} expected a positive number, got {v!r}")
    if gap_fill not in GAP_FILLS:
        raise InputError(f"stride_heading: gap_fill expected one of {GAP_FILLS}, got {gap_fill!r}")
    out, used = stride_heading_kernel(t, gyr, bias, roll, pitch, idx, float(max_stride_s),
                                      float(gap_threshold_s), float(max_gap_rel), float(max_turn_rad),
                                      GAP_FILLS.index(gap_fill), BRIDGE_STRAIGHT_RAD)
    return out, int(used)
