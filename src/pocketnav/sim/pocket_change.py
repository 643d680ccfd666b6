"""A recording in which the phone changes pocket: two logs joined through a simulated handling.

:func:`join_logs` joins the first part of one IMU log and the rest of another as if the walker
had stopped, held the phone still, turned it into its new attitude and held it again (gyro and
accelerometer consistent with that turn, so an attitude filter can follow it).
:func:`replica_pocket_change` builds such a recording from the simulated replica: the same walk
simulated twice with the same seed (the walker's motion and the IMU clock are the same, only
the pocket differs), joined at its first stop. Used by ``tests/imu/test_pocket_change.py`` and
``scripts/imu_pocket_change.py`` (issue 18).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from pocketnav.errors import InputError
from pocketnav.frames import wrap_angle
from pocketnav.imu.config import ImuConfig
from pocketnav.imu.handover import POCKET_CHANGE_GAP_S, walking_bout_cuts
from pocketnav.imu.placement import motion_masks
from pocketnav.records import FloatArray, ImuLog

HOLD_S = 6.0
"""Seconds the phone is held still before and after the turn."""
TURN_S = 3.0
"""Seconds of the turn into the new attitude."""


def join_logs(a: ImuLog, i_a: int, b: ImuLog, i_b: int, phi: FloatArray, bias: FloatArray,
              seed: int, hold_s: float = HOLD_S, turn_s: float = TURN_S) -> tuple[ImuLog, float]:
    """``a`` up to sample ``i_a``, the phone held still for ``hold_s`` (gyro ``bias`` in ``a``'s
    body frame plus noise), turned by the rotation vector ``phi`` (``a``'s body frame; ``b``'s
    body axes are ``Rotation(phi)`` of ``a``'s) over ``turn_s`` at the smooth rate
    ``(1 - cos 2 pi s) phi / turn_s``, held ``hold_s`` in the new attitude, then ``b`` from
    sample ``i_b`` (time-shifted to follow).

    Returns
    -------
    log : ImuLog
    shift_s : float
        What was added to ``b``'s time stamps.
    """
    rng = np.random.default_rng(seed)
    dt = float(np.median(np.diff(a.t_s)))
    nh, nt = int(hold_s / dt), int(turn_s / dt)
    if a.gyr_b_radps is None or b.gyr_b_radps is None:
        raise InputError("join_logs: both logs need a gyroscope")
    f1 = a.acc_b_mps2[max(i_a - 10, 0):i_a + 1].mean(axis=0)
    g1 = np.asarray(bias, dtype=float)
    s = (np.arange(nt) + 1.0) / nt
    frac = s - np.sin(2 * np.pi * s) / (2 * np.pi)
    turned = Rotation.from_rotvec(frac[:, None] * np.asarray(phi)).as_matrix()
    rate = (1.0 - np.cos(2 * np.pi * s))[:, None] * np.asarray(phi) / turn_s
    c_21 = Rotation.from_rotvec(phi).as_matrix().T  # v_b2 = c_21 v_b1

    def noise(n: int, std: float) -> FloatArray:
        return std * rng.standard_normal((n, 3))

    acc = np.r_[a.acc_b_mps2[:i_a], f1 + noise(nh, 0.02),
                np.einsum("nji,j->ni", turned, f1) + noise(nt, 0.02), c_21 @ f1 + noise(nh, 0.02),
                b.acc_b_mps2[i_b:]]
    gyr = np.r_[a.gyr_b_radps[:i_a], g1 + noise(nh, 0.003), g1 + rate + noise(nt, 0.003),
                c_21 @ g1 + noise(nh, 0.003), b.gyr_b_radps[i_b:]]
    n_ins = 2 * nh + nt
    t_ins = a.t_s[i_a - 1] + dt * np.arange(1, n_ins + 1)
    shift = float(t_ins[-1] + dt - b.t_s[i_b])
    return ImuLog(np.r_[a.t_s[:i_a], t_ins, b.t_s[i_b:] + shift], acc, gyr, a.device), shift


def replica_pocket_change(first: str, then: str, path: str = "path3",
                          seed: int | None = None) -> tuple[Any, ImuLog, float, float]:
    """The replica's ``path`` walked with the phone in ``first`` until its first stop and in
    ``then`` after it.

    The turn between the two phone attitudes is the rotation that maps one log's gyro onto the
    other's over the walking samples (the thigh's rate seen in both bodies, Kabsch); the held
    gyro is the simulator's true bias at the stop.

    Returns
    -------
    session : Session
        The ``first`` session (its truth is the walk's truth before the join).
    log : ImuLog
        The joined log.
    cut_s : float
        The join time (middle of the first stop).
    shift_s : float
        The time inserted at the join (truth after it: ``t - shift_s``).
    """
    from pocketnav.sim import REPLICA, load_scenario
    from pocketnav.sim.engine import simulate_session

    base = load_scenario(REPLICA)

    def sess(pl: str) -> Any:
        sc = dataclasses.replace(base, paths=tuple(dataclasses.replace(w, placement=pl)
                                                   for w in base.paths))
        return simulate_session(sc, path, rng=seed)

    s1, s2 = sess(first), sess(then)
    a, b = s1.imu, s2.imu
    if not np.array_equal(a.t_s, b.t_s):
        raise InputError("replica_pocket_change: the two simulations do not share their clock")
    _, sw = motion_masks(a, ImuConfig())
    cut = walking_bout_cuts(a.t_s, sw, POCKET_CHANGE_GAP_S)[0]
    h = b.gyr_b_radps[sw].T @ a.gyr_b_radps[sw]
    u, _, vt = np.linalg.svd(h)
    c_21 = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt  # w_b2 = c_21 w_b1
    ic = int(np.searchsorted(a.t_s, cut))
    bias = np.array([s1.truth.extra[f"gyr_bias_{k}_radps"][ic] for k in "xyz"])
    log, shift = join_logs(a, ic, b, ic, Rotation.from_matrix(c_21.T).as_rotvec(), bias, 3)
    return s1, log, cut, shift


def heading_error_after_deg(track: Any, truth: Any, cut_s: float, shift_s: float) -> FloatArray:
    """|track heading - true heading| at each step row of ``track`` after ``cut_s``, deg (the
    truth of the walk before the join, at ``t - shift_s``)."""
    m = np.asarray(track.extra["is_step"]) == 1
    t, h = track.t_s[m], track.heading_rad[m]
    after = t > cut_s
    true_h = np.interp(t[after] - shift_s, truth.t_s, truth.heading_rad)
    return np.degrees(np.abs(np.asarray(wrap_angle(h[after] - true_h), dtype=float)))
