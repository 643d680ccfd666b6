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

The heading is defined at the stride boundaries (cumulative sum of :math:`\Delta\psi_k`) and
interpolated linearly in time between them. Everywhere else (standing, turning on the spot,
shuffles, a stride longer than ``max_stride_s`` or holding a sampling gap, or a stride whose
rotation exceeds ``max_turn_rad``) the heading follows the UKF's own yaw increments, which carry no
swing there. The gyro is corrected by the UKF's bias estimate and integrated as the UKF does:
the mean of the two samples that bound each step, held over the step, a gap's step integrated over
``gap_threshold_s`` only.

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

__all__ = ["MAX_TURN_RAD", "stride_heading", "stride_heading_kernel", "stride_rotation_kernel"]


@njit(cache=True)
def stride_rotation_kernel(t, gyr, bias, i0, i1, gap_t):  # noqa: ANN001, ANN201
    """Rotation vector (3,) of the body rotation from sample ``i0`` to ``i1`` (body frame at i0).

    The bias-corrected mean rate of each step, held over ``min(dt, gap_t)``, is composed as an
    exact quaternion rotation; returns ``(rho, has_gap)``.
    """
    w0, w1, w2, w3 = 1.0, 0.0, 0.0, 0.0
    has_gap = False
    for j in range(i0 + 1, i1 + 1):
        dt = t[j] - t[j - 1]
        if dt > gap_t:
            has_gap = True
            dt = gap_t
        ox = 0.5 * (gyr[j - 1, 0] + gyr[j, 0]) - bias[j - 1, 0]
        oy = 0.5 * (gyr[j - 1, 1] + gyr[j, 1]) - bias[j - 1, 1]
        oz = 0.5 * (gyr[j - 1, 2] + gyr[j, 2]) - bias[j - 1, 2]
        rate = math.sqrt(ox * ox + oy * oy + oz * oz)
        half = 0.5 * rate * dt
        if rate > 0.0:
            s = math.sin(half) / rate
            a0, a1, a2, a3 = math.cos(half), ox * s, oy * s, oz * s
        else:
            a0, a1, a2, a3 = 1.0, 0.0, 0.0, 0.0
        # q <- q * dq (increments in the current body frame)
        n0 = w0 * a0 - w1 * a1 - w2 * a2 - w3 * a3
        n1 = w0 * a1 + w1 * a0 + w2 * a3 - w3 * a2
        n2 = w0 * a2 - w1 * a3 + w2 * a0 + w3 * a1
        n3 = w0 * a3 + w1 * a2 - w2 * a1 + w3 * a0
        w0, w1, w2, w3 = n0, n1, n2, n3
    nrm = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3)
    w0, w1, w2, w3 = w0 / nrm, w1 / nrm, w2 / nrm, w3 / nrm
    if w0 < 0.0:
        w0, w1, w2, w3 = -w0, -w1, -w2, -w3
    vn = math.sqrt(w1 * w1 + w2 * w2 + w3 * w3)
    rho = np.zeros(3)
    if vn > 0.0:
        ang = 2.0 * math.atan2(vn, w0)
        rho[0] = ang * w1 / vn
        rho[1] = ang * w2 / vn
        rho[2] = ang * w3 / vn
    return rho, has_gap


@njit(cache=True)
def stride_heading_kernel(t, gyr, bias, roll, pitch, yaw_fb, i_bound, max_stride_s, gap_t,
                          max_turn):  # noqa: ANN001, ANN201
    """Heading per sample (see the module docstring); starts at ``yaw_fb[0]``.

    Returns ``(heading, n_strides)``: the number of strides whose rotation was used.
    """
    n = t.size
    out = np.empty(n)
    out[0] = yaw_fb[0]
    cur = 0
    used = 0
    for k in range(i_bound.size - 1):
        a = i_bound[k]
        b = i_bound[k + 1]
        if a < cur or b <= a or b >= n:
            continue
        if t[b] - t[a] > max_stride_s:
            continue
        rho, has_gap = stride_rotation_kernel(t, gyr, bias, a, b, gap_t)
        if has_gap:
            continue
        ang = math.sqrt(rho[0] * rho[0] + rho[1] * rho[1] + rho[2] * rho[2])
        if ang > max_turn:
            continue
        # up to the stride's start: the UKF's increments
        for j in range(cur + 1, a + 1):
            out[j] = out[cur] + (yaw_fb[j] - yaw_fb[cur])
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
        span = t[b] - t[a]
        for j in range(a + 1, b + 1):
            out[j] = out[a] + dpsi * (t[j] - t[a]) / span
        cur = b
        used += 1
    for j in range(cur + 1, n):
        out[j] = out[cur] + (yaw_fb[j] - yaw_fb[cur])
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
                   pitch_rad: ArrayLike, yaw_rad: ArrayLike, i_stride: ArrayLike, *,
                   max_stride_s: float = 2.0, gap_threshold_s: float = 0.05,
                   max_turn_rad: float = MAX_TURN_RAD) -> tuple[FloatArray, int]:
    """Heading (unwrapped yaw, rad, counter-clockwise, z up) from stride-to-stride rotations.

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
    yaw_rad : (N,) float
        The filter's unwrapped yaw: the heading follows its increments outside the strides, and
        the result starts at ``yaw_rad[0]``.
    i_stride : (M,) int
        Sample indices of the stride boundaries, increasing: the same gait phase each (the
        instrumented thigh's pitch maxima, :attr:`pocketnav.imu.steps.Cycles.i_max`).
    max_stride_s : float
        Consecutive boundaries further apart than this are not one stride (a stop between them).
    gap_threshold_s : float
        A step longer than this is a sampling gap (as ``AttitudeConfig.gap_threshold_s``); a
        stride holding one is not used.
    max_turn_rad : float
        A stride rotating more than this is not used (see :data:`MAX_TURN_RAD`).

    Returns
    -------
    heading : (N,) float
        Unwrapped heading per sample, rad.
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
    yaw = _arr("yaw_rad", yaw_rad, n)
    idx = np.ascontiguousarray(i_stride, dtype=np.int64).reshape(-1)
    if idx.size and (idx.min() < 0 or idx.max() >= n or np.any(np.diff(idx) <= 0)):
        raise InputError(f"stride_heading: i_stride expected increasing indices in [0, {n}), "
                         f"got min {idx.min()}, max {idx.max()}")
    for name, v in (("max_stride_s", max_stride_s), ("gap_threshold_s", gap_threshold_s),
                    ("max_turn_rad", max_turn_rad)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"stride_heading: {name} expected a positive number, got {v!r}")
    out, used = stride_heading_kernel(t, gyr, bias, roll, pitch, yaw, idx, float(max_stride_s),
                                      float(gap_threshold_s), float(max_turn_rad))
    return out, int(used)
