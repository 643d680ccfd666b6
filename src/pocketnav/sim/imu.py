"""The phone in the pocket: kinematics of the swinging thigh, MEMS errors and the sampling clock.

Frames (see :mod:`pocketnav.frames`): ``n`` here is 3-D east-north-up; the walker frame ``w`` is
forward-right-down with ``C_nw = [f, r, d]``, ``f = (cos psi, sin psi, 0)``,
``r = (sin psi, -cos psi, 0)``, ``d = (0, 0, -1)``; the thigh ``t`` is
``C_wt = Rz(gamma) Ry(theta) Rx(phi)`` (yaw, pitch = swing, roll of the thigh); the phone ``b`` is
held by a fixed placement rotation ``C_tb`` (front / back pocket, upright or inverted, times a small
random tilt). So ``C_nb = C_nw C_wt C_tb``.

Exact signals (on the 200 Hz motion grid):

- phone position ``p = hip + C_nw (0, hip_lateral + sway, 0) + C_nf (+-forward, 0, along)``, hip =
  body centre + bounce + surge, ``C_nf`` the femur: the thigh's angles without the pocket's wobble
  (soft tissue and a loose pocket turn the phone about itself, they do not swing it about the hip); acceleration ``a_n = d2p/dt2`` (numerical, 2nd order); specific
  force ``f_b = C_bn (a_n + (0, 0, g))``: gravity plus all of the thigh's tangential and centripetal
  accelerations and the body's own.
- turn rate ``w_b = C_bt (C_tw (0, 0, -psi') + Rx^T Ry^T (0, 0, gamma') + Rx^T (0, theta', 0)
  + (phi', 0, 0)) + C_bn w_ie`` with the Earth rate ``w_ie = Omega (0, cos lat, sin lat)``.

Measured: ``y = (I + S + M) x + b_on + b_gm(t) + n`` per sensor, ``S`` diagonal scale error, ``M``
cross-axis misalignment, ``b_on`` turn-on bias, ``b_gm`` first-order Gauss-Markov drift, ``n`` white
noise of density ``N`` (std ``N / sqrt(dt)``). The clock: mean rate drawn per session, a slow
Gauss-Markov rate drift, per-interval jitter, Poisson gaps of log-uniform length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pocketnav.frames import GRAVITY_MPS2
from pocketnav.sim.scenario_types import ImuModel, Walker
from pocketnav.sim.walker import GRID_DT_S, Motion, gauss_markov

FloatArray = NDArray[np.float64]
EARTH_RATE_RADPS = 7.2921150e-5
MG_MPS2 = 1e-3 * GRAVITY_MPS2


def _rx(a: FloatArray) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def _ry(a: FloatArray) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def _rz(a: FloatArray) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def placement_matrix(placement: str, tilt_rad: FloatArray | None = None) -> FloatArray:
    """``C_tb`` (3, 3): phone axes (columns) in the thigh frame for a pocket placement.

    ``front``: screen facing forward (out of the front pocket), top of the phone up the thigh;
    ``back``: screen facing backward; ``_inv``: top of the phone down. ``tilt_rad`` (3,) applies a
    small extra rotation ``Rz Ry Rx`` in the phone frame.
    """
    z_b = np.array([1.0, 0.0, 0.0]) if placement.startswith("front") else np.array([-1.0, 0.0, 0.0])
    y_b = np.array([0.0, 0.0, 1.0]) if placement.endswith("_inv") else np.array([0.0, 0.0, -1.0])
    x_b = np.cross(y_b, z_b)
    c = np.column_stack([x_b, y_b, z_b])
    if tilt_rad is not None:
        t = np.asarray(tilt_rad, float)
        c = c @ (_rz(np.array(t[2])) @ _ry(np.array(t[1])) @ _rx(np.array(t[0])))
    return c


@dataclass(frozen=True)
class PocketKinematics:
    """Exact phone signals on the motion grid.

    Attributes
    ----------
    acc_b_mps2, gyr_b_radps : (G, 3) float
        Exact specific force and turn rate in ``b``.
    c_nb : (G, 3, 3) float
        Phone attitude (maps ``b`` to ``n``).
    """

    acc_b_mps2: FloatArray
    gyr_b_radps: FloatArray
    c_nb: FloatArray


def pocket_kinematics(motion: Motion, walker: Walker, c_tb: FloatArray, latitude_deg: float,
                      back: bool) -> PocketKinematics:
    """Exact specific force and turn rate of the phone on the thigh (see the module docstring)."""
    psi = motion.heading_rad
    cp, sp = np.cos(psi), np.sin(psi)
    z = np.zeros_like(psi)
    f = np.stack([cp, sp, z], -1)
    r = np.stack([sp, -cp, z], -1)
    d = np.stack([z, z, -np.ones_like(psi)], -1)
    c_nw = np.stack([f, r, d], -1)  # columns
    rz, ry, rx = _rz(motion.thigh_yaw_rad), _ry(motion.pitch_rad), _rx(motion.thigh_roll_rad)
    c_wt = rz @ ry @ rx
    c_nt = c_nw @ c_wt
    c_nb = c_nt @ c_tb
    fwd = -walker.phone_forward_m if back else walker.phone_forward_m
    r_t = np.array([fwd, 0.0, walker.phone_along_thigh_m])
    hip = np.stack([motion.x_m, motion.y_m, motion.hip_up_m], -1)
    hip = hip + f * motion.surge_m[:, None] + r * (walker.hip_lateral_m + motion.sway_m)[:, None]
    # the pocket's wobble turns the phone about itself: its position follows the femur without it
    wob = motion.wobble_rad
    c_femur = c_nw @ (_rz(motion.thigh_yaw_rad - wob[1]) @ _ry(motion.pitch_rad - wob[0])
                      @ _rx(motion.thigh_roll_rad - wob[2]))
    p = hip + c_femur @ r_t
    acc_n = np.gradient(np.gradient(p, GRID_DT_S, axis=0), GRID_DT_S, axis=0)
    acc_n[:, 2] += GRAVITY_MPS2
    c_bn = np.swapaxes(c_nb, -1, -2)
    acc_b = np.einsum("nij,nj->ni", c_bn, acc_n)

    dpsi = np.gradient(psi, GRID_DT_S)
    dgam = np.gradient(motion.thigh_yaw_rad, GRID_DT_S)
    dthe = np.gradient(motion.pitch_rad, GRID_DT_S)
    dphi = np.gradient(motion.thigh_roll_rad, GRID_DT_S)
    rx_t, ry_t = np.swapaxes(rx, -1, -2), np.swapaxes(ry, -1, -2)
    c_tw = np.swapaxes(c_wt, -1, -2)
    w_t = np.einsum("nij,nj->ni", c_tw, np.stack([z, z, -dpsi], -1))
    w_t += np.einsum("nij,nj->ni", rx_t @ ry_t, np.stack([z, z, dgam], -1))
    w_t += np.einsum("nij,nj->ni", rx_t, np.stack([z, dthe, z], -1))
    w_t += np.stack([dphi, z, z], -1)
    w_b = w_t @ c_tb  # (C_bt w_t)^T = w_t^T C_tb
    lat = np.radians(latitude_deg)
    w_ie_n = EARTH_RATE_RADPS * np.array([0.0, np.cos(lat), np.sin(lat)])
    w_b += np.einsum("nij,j->ni", c_bn, w_ie_n)
    return PocketKinematics(acc_b, w_b, c_nb)


def sample_clock(imu: ImuModel, duration_s: float, rng: np.random.Generator) -> tuple[FloatArray, float]:
    """IMU sample instants over ``[0, duration_s]`` and the session's mean rate (Hz)."""
    rate = imu.rate_hz + imu.rate_spread_hz * (2.0 * rng.random() - 1.0)
    n = int(duration_s * rate * 1.2) + 10
    drift = imu.rate_drift_rel * gauss_markov(rng, n, 1.0 / rate, imu.rate_drift_tau_s)
    dt = 1.0 / (rate * (1.0 + drift)) + imu.jitter_s * rng.standard_normal(n)
    dt = np.maximum(dt, 0.2 / rate)
    t = rng.random() / rate + np.concatenate([[0.0], np.cumsum(dt[:-1])])
    t = t[t <= duration_s]
    n_gaps = rng.poisson(imu.gap_rate_per_min * duration_s / 60.0)
    g0 = rng.random(n_gaps) * duration_s
    if imu.gap_max_s > 0 and imu.gap_min_s > 0:
        glen = np.exp(np.log(imu.gap_min_s) + rng.random(n_gaps) * np.log(imu.gap_max_s / imu.gap_min_s))
    else:
        glen = imu.gap_max_s * rng.random(n_gaps)
    keep = np.ones(len(t), bool)
    for a, ln in zip(g0, glen, strict=True):
        keep &= ~((t >= a) & (t < a + ln))
    t = t[keep]
    if imu.time_resolution_s > 0:
        t = np.round(t / imu.time_resolution_s) * imu.time_resolution_s
        t = np.round(t, 9)
    t = np.unique(t)
    return t, float(rate)


@dataclass(frozen=True)
class SensorErrors:
    """Drawn MEMS errors of one session (in the phone frame)."""

    gyr_turn_on_radps: FloatArray
    gyr_matrix: FloatArray
    acc_turn_on_mps2: FloatArray
    acc_matrix: FloatArray


def draw_errors(imu: ImuModel, rng: np.random.Generator,
                gyro_bias_dps: tuple[float, float, float] | None,
                gyro_scale: tuple[float, float, float] | None) -> SensorErrors:
    """Turn-on biases, scale factors and misalignments (configured values win over draws)."""
    gb = np.radians(imu.gyro_turn_on_bias_dps) * rng.standard_normal(3)
    if gyro_bias_dps is not None:
        gb = np.radians(np.array(gyro_bias_dps, float))
    gs = imu.gyro_scale_sigma * rng.standard_normal(3)
    if gyro_scale is not None:
        gs = np.array(gyro_scale, float)
    gm = np.eye(3) + np.diag(gs)
    off = imu.gyro_cross_axis_sigma * rng.standard_normal((3, 3))
    gm += off - np.diag(np.diag(off))
    ab = imu.acc_turn_on_bias_mg * MG_MPS2 * rng.standard_normal(3)
    am = np.eye(3) + np.diag(imu.acc_scale_sigma * rng.standard_normal(3))
    return SensorErrors(gb, gm, ab, am)


def measure(imu: ImuModel, t_s: FloatArray, acc_true: FloatArray, gyr_true: FloatArray,
            err: SensorErrors, rate_hz: float, rng: np.random.Generator
            ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Apply the error model at the sample instants.

    Returns
    -------
    acc_meas_mps2, gyr_meas_radps, gyr_bias_radps : (N, 3) float
        Measured specific force and turn rate, and the gyro's total bias (turn-on + drift).
    """
    n = len(t_s)
    dt_nom = 1.0 / rate_hz
    g_gm = np.radians(imu.gyro_bias_instability_dph / 3600.0) * np.column_stack(
        [gauss_markov(rng, n, dt_nom, imu.gyro_bias_tau_s) for _ in range(3)])
    a_gm = imu.acc_bias_instability_mg * MG_MPS2 * np.column_stack(
        [gauss_markov(rng, n, dt_nom, imu.acc_bias_tau_s) for _ in range(3)])
    g_n = np.radians(imu.gyro_noise_dps_rthz) / np.sqrt(dt_nom) * rng.standard_normal((n, 3))
    a_n = imu.acc_noise_ug_rthz * 1e-3 * MG_MPS2 / np.sqrt(dt_nom) * rng.standard_normal((n, 3))
    g_bias = err.gyr_turn_on_radps + g_gm
    gyr = gyr_true @ err.gyr_matrix.T + g_bias + g_n
    acc = acc_true @ err.acc_matrix.T + err.acc_turn_on_mps2 + a_gm + a_n
    return np.round(acc, 5), np.round(gyr, 6), g_bias


def interp_rows(t_new: FloatArray, t: FloatArray, v: FloatArray) -> FloatArray:
    """Linear interpolation of each column of ``v`` ((G, k)) at ``t_new``."""
    i = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, len(t) - 2)
    w = ((t_new - t[i]) / (t[i + 1] - t[i]))[:, None]
    return v[i] * (1.0 - w) + v[i + 1] * w
