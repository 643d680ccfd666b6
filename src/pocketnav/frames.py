"""Frames, time base and units: the one place that defines them.

Time base
---------
All times are float seconds (``t_s``). Within one session every file shares one time base; its
origin is arbitrary (the simulator starts at 0, real readers keep the recording's own clock converted
to seconds, e.g. UNIX ms / 1000). Arrays along time are strictly increasing after validation.

Frames
------
``b`` (phone body)
    The phone's sensor frame as the OS reports it (Android: x right, y up the screen, z out of the
    screen). Accelerometer ``acc_b_mps2`` is *specific force* (reads +9.81 m/s^2 upward at rest),
    gyroscope ``gyr_b_radps`` is the turn rate of ``b`` relative to inertial space, both in ``b``.
``t`` (thigh)
    x forward along the walking direction when the leg is vertical, z down along the thigh, y to the
    walker's right. Thigh *pitch* is the rotation about the thigh y-axis (the swing axis): positive
    when the knee moves forward. The IMU block finds the ``b -> t`` placement from the data.
``n`` (local floor frame)
    x east, y north, metres from a site origin, 2-D (z up only where needed). Positions are
    ``x_m, y_m``. Heading ``heading_rad`` is measured from +x, counter-clockwise (so 0 = east,
    pi/2 = north). Anchors, landmarks, fixes and tracks are all in ``n``.
``w`` (watch body)
    Used only for its WiFi receiver; no attitude is computed for it. The letter ``w`` means the
    watch and nothing else.
``u`` (the attitude UKF's virtual IMU, inside :mod:`pocketnav.imu`)
    x right (the thigh's swing axis ``y_t``), y forward (``x_t``), z up the thigh (``-z_t``):
    ``v_u = MAT_UT @ v_t`` (:data:`pocketnav.imu.pdr.MAT_UT`).

Units
-----
Every field name ends with its unit: ``_s`` seconds, ``_m`` metres, ``_mps`` m/s, ``_mps2``
m/s^2, ``_rad`` radians, ``_radps`` rad/s, ``_dbm`` dBm, ``_db`` dB, ``_hz`` Hz, ``_deg`` degrees
(only at the edges: configuration files and printed output). Covariances carry the squared unit
(``cov_m2``).

Angles wrap in one helper, :func:`wrap_angle`, to the interval (-pi, pi].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

GRAVITY_MPS2 = 9.80665
"""Standard gravity, m/s^2."""

DEVICES = ("phone", "watch")
"""The two receivers of the system, by their names in files and records."""


def wrap_angle(angle_rad: ArrayLike) -> NDArray[np.float64] | float:
    """Wrap angles to (-pi, pi].

    Parameters
    ----------
    angle_rad : float or array_like
        Angles in radians, any shape.

    Returns
    -------
    float or ndarray
        Same shape, wrapped to (-pi, pi].
    """
    a = np.asarray(angle_rad, dtype=float)
    w = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    if w.ndim == 0:
        return float(w)
    return w
