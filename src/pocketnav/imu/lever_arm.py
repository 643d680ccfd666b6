"""Lever arm of the phone in the pocket: its estimation from the data and its removal.

The phone sits at ``r`` from the hip joint, so besides gravity and the hip's own acceleration the
accelerometer feels the lever-arm accelerations ``alpha x r + omega x (omega x r)`` of the swinging
thigh. :func:`estimate_lever_arm` fits ``r`` from a log's own walking samples (least squares, beyond
the paper), :func:`remove_lever_arm` subtracts those accelerations before the attitude filter runs
(:func:`pocketnav.imu.pdr.run_imu`; see :attr:`pocketnav.imu.config.ImuConfig.lever_arm_m`).

Both work on the virtual IMU in the UKF frame ``u`` of :mod:`pocketnav.imu.pdr`
(:data:`pocketnav.imu.pdr.MAT_UT`: x right = the swing axis, y forward, z up the thigh; ``w``
is the watch in :mod:`pocketnav.frames`, never a frame here).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pocketnav.imu._kernels import lever_arm_kernel
from pocketnav.imu.iir import butter2, sosfiltfilt
from pocketnav.imu.placement import lowpass
from pocketnav.records import ImuLog

FloatArray = NDArray[np.float64]


def lever_arm_vector(lever_arm: float | FloatArray) -> FloatArray:
    """``r`` in the UKF frame ``u`` from a distance below the hip (float) or a (3,) ``r_u``."""
    r = np.asarray(lever_arm, dtype=float)
    return np.array([0.0, 0.0, -float(r)]) if r.ndim == 0 else r.reshape(3)


def remove_lever_arm(virt_u: ImuLog, lever_arm_m: float | FloatArray, lowpass_hz: float) -> ImuLog:
    """The virtual IMU (frame ``u``, z up along the thigh) without the lever-arm accelerations of
    the phone at ``r`` from the hip: ``f - (alpha x r + omega x (omega x r))``, with ``omega`` the
    low-passed gyro and ``alpha`` its time derivative (each sample's own time stamp).

    ``lever_arm_m`` is either a distance below the hip along the thigh, m (``r = (0, 0,
    -lever_arm_m)``), or the (3,) vector ``r`` in ``u`` (x right, y forward, z up), m, e.g. from
    :func:`estimate_lever_arm`. See :class:`ImuConfig` ``lever_arm_m``."""
    if virt_u.gyr_b_radps is None:
        return virt_u
    omega = lowpass(virt_u.t_s, virt_u.gyr_b_radps, lowpass_hz)
    acc = lever_arm_kernel(np.ascontiguousarray(virt_u.t_s), np.ascontiguousarray(omega),
                           np.ascontiguousarray(virt_u.acc_b_mps2), lever_arm_vector(lever_arm_m))
    return ImuLog(virt_u.t_s, acc, virt_u.gyr_b_radps, virt_u.device)


LEVER_FIT_HIGHPASS_HZ = 0.3
"""High-pass of the gyro-integrated swing angle in :func:`estimate_lever_arm`, Hz (removes the
integration drift and each walking bout's mean; well below the ~0.9 Hz stride)."""
MAX_LEVER_FIT_SAMPLES = 30_000
""":func:`estimate_lever_arm` uses the log's first this many swinging samples (5 min at 100 Hz)."""


def estimate_lever_arm(virt_u: ImuLog, swinging: NDArray[np.bool_], lowpass_hz: float,
                       max_m: float) -> FloatArray:
    """The phone's position ``r`` relative to the hip, from the log's own walking samples.

    Model (frame ``u``: x the swing axis, y forward, z up the thigh; ``r = (0, r_y, r_z)``)::

        f_y = c sin(th) + s cos(th) + [alpha x r + omega x (omega x r)]_y + b_y
        f_z = c cos(th) - s sin(th) + [alpha x r + omega x (omega x r)]_z + b_z

    ``th`` is the swing angle integrated from the gyro about ``x_u`` and high-passed at
    :data:`LEVER_FIT_HIGHPASS_HZ` (so the gravity terms ``(c, s) = g (cos th_0, sin th_0)`` absorb
    the unknown mean pitch ``th_0``), ``b`` the mean hip acceleration. The six unknowns
    ``(c, s, r_y, r_z, b_y, b_z)`` are linear: one least-squares solve over the swinging samples
    (both rows stacked). ``alpha x r`` is told from gravity by the gait's harmonics (for a pure
    sine swing the two regressors are collinear); ``f`` and ``omega`` are low-passed at
    ``lowpass_hz`` first (noise in the differentiated-gyro regressor biases ``r`` towards 0). The
    result is clipped to ``|r| <= max_m``. Beyond the paper; measured in docs/imu.md.

    Parameters
    ----------
    virt_u : ImuLog
        Virtual IMU in frame ``u`` (with a gyroscope).
    swinging : (N,) bool
        The walking samples (:func:`pocketnav.imu.placement.motion_masks`).
    lowpass_hz : float
        :attr:`ImuConfig.lever_arm_fit_lowpass_hz`.
    max_m : float
        :attr:`ImuConfig.lever_arm_max_m`.

    Returns
    -------
    (3,) float
        ``r`` in ``u``, m (x component 0); zeros when there is no gyroscope or too few samples.
    """
    k = np.flatnonzero(swinging)
    if virt_u.gyr_b_radps is None or k.size < 32 or virt_u.t_s.size < 32:
        return np.zeros(3)
    # a long log: only the stretch holding its first MAX_LEVER_FIT_SAMPLES swinging samples is
    # filtered and fitted (the pocket does not change within a log)
    end = min(int(k[min(k.size, MAX_LEVER_FIT_SAMPLES) - 1]) + 1, virt_u.t_s.size)
    k = k[k < end]
    t = virt_u.t_s[:end]
    f = lowpass(t, virt_u.acc_b_mps2[:end], lowpass_hz)
    omega = lowpass(t, virt_u.gyr_b_radps[:end], lowpass_hz)
    ax = np.gradient(omega[:, 0], t)
    th = np.concatenate([[0.0], np.cumsum(0.5 * (omega[1:, 0] + omega[:-1, 0]) * np.diff(t))])
    fs = 1.0 / float(np.median(np.diff(t)))
    th = sosfiltfilt(butter2(LEVER_FIT_HIGHPASS_HZ / (0.5 * fs), "high"), th)
    ox, oy, oz, a = omega[k, 0], omega[k, 1], omega[k, 2], ax[k]
    n2 = ox * ox + oy * oy + oz * oz
    sn, cs = np.sin(th[k]), np.cos(th[k])
    # [alpha x r + omega (omega . r) - |omega|^2 r]_{y,z} for r = (0, r_y, r_z), alpha ~ (alpha_x, 0, 0);
    # rows y then z, columns (c, s, r_y, r_z, b_y, b_z)
    m = k.size
    mat = np.zeros((2 * m, 6))
    mat[:m, 0], mat[:m, 1], mat[:m, 2], mat[:m, 3], mat[:m, 4] = sn, cs, oy * oy - n2, oy * oz - a, 1.0
    mat[m:, 0], mat[m:, 1], mat[m:, 2], mat[m:, 3], mat[m:, 5] = cs, -sn, oz * oy + a, oz * oz - n2, 1.0
    rhs = np.concatenate([f[k, 1], f[k, 2]])
    try:  # normal equations: 6 unknowns, well scaled (m/s^2 against rad/s^2 and m)
        sol = np.linalg.solve(mat.T @ mat, mat.T @ rhs)
    except np.linalg.LinAlgError:
        sol = np.linalg.lstsq(mat, rhs, rcond=None)[0]
    r = np.array([0.0, sol[2], sol[3]])
    d = float(np.linalg.norm(r))
    if not np.isfinite(d):
        return np.zeros(3)
    return r * (max_m / d) if d > max_m else r
