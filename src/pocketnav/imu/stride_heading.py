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
Euler yaw within the stride, so the swing's rectified drift does not enter through it.
Everywhere else (standing, turning on the spot, shuffles, a stride longer than ``max_stride_s``
or holding a gap longer than ``max_gap_rel`` strides, or a stride whose rotation exceeds
``max_turn_rad``) the heading integrates the Euler kinematics
:math:`\dot\psi = (q \sin\phi + r \cos\phi)/\cos\theta` at the UKF's tilt, as the UKF's own
yaw does (no swing to rectify there). The gyro is corrected by the UKF's bias estimate; each step
holds the mean of the two samples that bound it (plus the two-sample coning term inside the
strides, :func:`stride_rotation_kernel`).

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
- ``"hold"``: the held rate over ``gap_threshold_s``, as the UKF.

Tried and dropped (docs/imu_attitude.md): filling the gap from the same gait phase one stride
earlier (exact for a gait that repeats, 0.07 deg RMS per 0.25 s gap on the synthetic thigh, but
9.6 deg on the replica, whose pocket wobble does not repeat, against 5.6 deg holding
``gap_threshold_s`` and 6.5 deg holding the whole gap).

Cost: one compiled pass over the stride samples for the rotations (:func:`stride_rotations_kernel`,
``cache=True``; the only numba code, so a fresh compile stays short), the rest vectorised
(:func:`euler_yaw_steps`, :func:`assemble_heading`). Non-causal by one stride (a stride's heading
change is known at its end) and, for a gap, by two (the bridge looks at the next stride): for the
batch PDR.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import InputError
from pocketnav.jit import njit

FloatArray = NDArray[np.float64]

MAX_TURN_RAD = math.radians(150.0)
"""A stride whose rotation angle exceeds this is not trusted (its rotation vector would alias
near 180 deg); the Euler fallback crosses it instead."""

MAX_GAP_REL = 0.5
"""Longest sampling gap inside a usable stride, in strides: a stride with a longer gap is not used
(the Euler fallback crosses it, holding ``gap_threshold_s``); half a stride still leaves most of
the stride's rotation measured."""

BRIDGE_STRAIGHT_RAD = math.radians(15.0)
"""``gap_fill="bridge"`` joins the strides on either side of a gap only when both turn by less
than this (straight walking; the replica's straight strides turn by +-5 deg from boundary to
boundary, the thigh's own yaw at the boundary phase)."""

GAP_FILLS = ("bridge", "hold")
"""Values of ``stride_heading(gap_fill=)`` (module docstring)."""

__all__ = ["BRIDGE_STRAIGHT_RAD", "GAP_FILLS", "MAX_GAP_REL", "MAX_TURN_RAD", "assemble_heading",
           "euler_yaw_rate", "euler_yaw_steps", "stride_heading", "stride_rotation_kernel", "stride_rotations_kernel"]


@njit(cache=True)
def stride_rotation_kernel(t, gyr, bias, i0, i1, gap_t, max_gap_rel):  # noqa: ANN001, ANN201
    """Rotation vector of the body rotation from sample ``i0`` to ``i1`` (body frame at i0).

    Each step's bias-corrected mean rate plus the two-sample coning term
    ``(dt / 12) w_{j-1} x w_j`` is composed as an exact quaternion rotation (without the coning
    term the swing's rate turning about the sway's rectified 0.9 deg of vertical rotation in 180 s
    on the exact synthetic thigh; 0.44 with it, the rest shrinks with the rate). A step longer than
    ``gap_t`` (a sampling gap) holds its mean rate over ``gap_t``. Returns ``(rx, ry, rz, ok)``,
    ``ok`` False when a gap is longer than ``max_gap_rel`` strides.
    """
    w0, w1, w2, w3 = 1.0, 0.0, 0.0, 0.0
    period = t[i1] - t[i0]
    for j in range(i0 + 1, i1 + 1):
        dt = t[j] - t[j - 1]
        ax = gyr[j - 1, 0] - bias[j - 1, 0]
        ay = gyr[j - 1, 1] - bias[j - 1, 1]
        az = gyr[j - 1, 2] - bias[j - 1, 2]
        bx = gyr[j, 0] - bias[j - 1, 0]
        by = gyr[j, 1] - bias[j - 1, 1]
        bz = gyr[j, 2] - bias[j - 1, 2]
        ox, oy, oz = 0.5 * (ax + bx), 0.5 * (ay + by), 0.5 * (az + bz)
        if dt > gap_t:
            if dt > max_gap_rel * period:
                return 0.0, 0.0, 0.0, False
            dt = gap_t
        else:
            c = dt / 12.0
            ox += c * (ay * bz - az * by)
            oy += c * (az * bx - ax * bz)
            oz += c * (ax * by - ay * bx)
        rate = math.sqrt(ox * ox + oy * oy + oz * oz)
        if rate == 0.0:
            continue
        half = 0.5 * rate * dt
        sr = math.sin(half) / rate
        a0, a1, a2, a3 = math.cos(half), ox * sr, oy * sr, oz * sr
        w0, w1, w2, w3 = (w0 * a0 - w1 * a1 - w2 * a2 - w3 * a3, w0 * a1 + w1 * a0 + w2 * a3 - w3 * a2,
                          w0 * a2 - w1 * a3 + w2 * a0 + w3 * a1, w0 * a3 + w1 * a2 - w2 * a1 + w3 * a0)
    if w0 < 0.0:
        w0, w1, w2, w3 = -w0, -w1, -w2, -w3
    vn = math.sqrt(w1 * w1 + w2 * w2 + w3 * w3)
    if vn == 0.0:
        return 0.0, 0.0, 0.0, True
    ang = 2.0 * math.atan2(vn, w0) / vn
    return ang * w1, ang * w2, ang * w3, True


@njit(cache=True)
def stride_rotations_kernel(t, gyr, bias, i_bound, gap_t, max_gap_rel):  # noqa: ANN001, ANN201
    """:func:`stride_rotation_kernel` of every stride ``i_bound[k] -> i_bound[k + 1]``: ``(M - 1, 4)``
    rows ``rx, ry, rz, ok`` (``ok`` 1.0 or 0.0)."""
    m = i_bound.size - 1 if i_bound.size > 1 else 0
    out = np.zeros((m, 4))
    for k in range(m):
        rx, ry, rz, ok = stride_rotation_kernel(t, gyr, bias, i_bound[k], i_bound[k + 1], gap_t, max_gap_rel)
        out[k, 0], out[k, 1], out[k, 2], out[k, 3] = rx, ry, rz, 1.0 if ok else 0.0
    return out


def euler_yaw_rate(w: FloatArray, roll: FloatArray, pitch: FloatArray) -> FloatArray:
    """The yaw rate of body rates ``w`` (N, 3) at the tilt ``roll``, ``pitch`` by the ZYX Euler
    kinematics, ``(q sin(phi) + r cos(phi)) / cos(theta)`` (z up), with ``|cos(theta)|`` held
    at 1e-6 or more (also :func:`pocketnav.imu.pdr.tilt_heading`'s)."""
    ct = np.cos(pitch)
    ct = np.where(np.abs(ct) < 1e-6, np.copysign(1e-6, ct), ct)
    return (w[:, 1] * np.sin(roll) + w[:, 2] * np.cos(roll)) / ct


def euler_yaw_steps(t: FloatArray, gyr: FloatArray, bias: FloatArray, roll: FloatArray,
                    pitch: FloatArray, gap_t: float) -> FloatArray:
    """Yaw increment of every step ``j - 1 -> j`` (``out[0] = 0``) by the Euler kinematics at the
    filter's tilt of sample ``j - 1`` (:func:`euler_yaw_rate`) of the bias-corrected mean rate,
    held over ``min(dt, gap_t)`` as the UKF holds it."""
    w = 0.5 * (gyr[1:] + gyr[:-1]) - bias[:-1]
    out = np.zeros(t.size)
    out[1:] = euler_yaw_rate(w, roll[:-1], pitch[:-1]) * np.minimum(np.diff(t), gap_t)
    return out


def assemble_heading(t: FloatArray, roll: FloatArray, pitch: FloatArray, de: FloatArray,
                     i_bound: NDArray[np.int64], rot: FloatArray, max_stride_s: float, gap_t: float,
                     max_turn: float, bridge: bool, straight_max: float) -> tuple[FloatArray, int]:
    """The heading per sample from the strides' rotations (vectorised; see the module docstring).

    ``de``: :func:`euler_yaw_steps`; ``rot``: :func:`stride_rotations_kernel`; ``bridge``:
    ``gap_fill="bridge"``. Returns ``(heading, n_strides)``.
    """
    n = t.size
    a, b = i_bound[:-1], i_bound[1:]
    if a.size == 0:
        return np.cumsum(de), 0
    span = t[b] - t[a]
    ok = (span <= max_stride_s) & (rot[:, 3] == 1.0) & (np.linalg.norm(rot[:, :3], axis=1) <= max_turn)
    # the body vertical at the two boundaries (the same axis in a periodic gait)
    g = np.stack([-np.sin(pitch), np.sin(roll) * np.cos(pitch), np.cos(roll) * np.cos(pitch)], 1)
    gv = g[a] + g[b]
    dpsi = np.einsum("ij,ij->i", rot[:, :3], gv) / np.linalg.norm(gv, axis=1)
    # the Euler yaw's mean above its chord over each stride: (int E dt - E_a span) / span - (E_b -
    # E_a) / 2, the integral by the trapezoid rule
    e = np.cumsum(de)
    dt = np.diff(t, prepend=t[0])
    f = np.cumsum(0.5 * (e + np.r_[e[0], e[:-1]]) * dt)
    above = (f[b] - f[a] - e[a] * span) / span - 0.5 * (e[b] - e[a])
    lost = np.cumsum(np.maximum(dt - gap_t, 0.0))
    missing = lost[b] - lost[a]
    if bridge:
        whole = ok & (missing == 0.0)
        for k in np.flatnonzero(ok & (missing > 0.0)):
            if k == 0 or k == a.size - 1:
                continue
            if whole[k - 1] and whole[k + 1] and max(abs(dpsi[k - 1]), abs(dpsi[k + 1])) < straight_max:
                # straight walking: the stride mean yaws on either side are equal
                dpsi[k] = (above[k - 1] - 0.5 * dpsi[k - 1]) - (above[k + 1] + 0.5 * dpsi[k + 1])
                continue
            # turning: the time the gap left out at the neighbours' mean turn rate
            nb = [kk for kk in (k - 1, k + 1) if whole[kk]]
            if nb:
                dpsi[k] += float(np.mean([dpsi[kk] / span[kk] for kk in nb])) * missing[k]
    # stride id per sample over (a_k, b_k] (the strides are disjoint)
    kk = np.flatnonzero(ok)
    mark = np.zeros(n + 1)
    np.add.at(mark, a[kk] + 1, kk + 1.0)
    np.add.at(mark, b[kk] + 1, -(kk + 1.0))
    sid = np.rint(np.cumsum(mark[:n])).astype(np.int64) - 1
    inside = sid >= 0
    ks = sid[inside]
    inc = de.copy()
    inc[inside] = dpsi[ks] * dt[inside] / span[ks]
    out = np.cumsum(inc)
    out[inside] += above[ks]
    return out, int(kk.size)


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
    gap_fill : {"bridge", "hold"}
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
    de = euler_yaw_steps(t, gyr, bias, roll, pitch, float(gap_threshold_s))
    rot = stride_rotations_kernel(t, gyr, bias, idx, float(gap_threshold_s), float(max_gap_rel))
    out, used = assemble_heading(t, roll, pitch, de, idx, rot, float(max_stride_s),
                                 float(gap_threshold_s), float(max_turn_rad), gap_fill == "bridge",
                                 BRIDGE_STRAIGHT_RAD)
    return out, int(used)
