"""Pocket placement from the data: swing axis, long axis and pitch sign on synthetic thigh motion.

The synthetic walker here is deliberately independent of ``pocketnav.sim``: a thigh swinging with
the asymmetric gait waveform (fast forward swing over ``swing_fraction`` of the cycle, slow
backward stance), its tangential/centripetal acceleration at the pocket, heading changes about the
vertical, an irregular clock and sensor noise, seen by a phone in any pocket placement.
"""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.frames import GRAVITY_MPS2
from pocketnav.imu import ImuConfig, estimate_placement, to_thigh
from pocketnav.records import ImuLog


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# Phone axes expressed in the thigh frame (x fwd, y right, z down), as the columns of C_tb.
# front: screen facing out of the front of the thigh, phone top up; back: screen facing backward;
# _inv: phone upside down.
PLACEMENTS = {
    "front": np.column_stack([[0, -1, 0], [0, 0, -1], [1, 0, 0]]),
    "back": np.column_stack([[0, 1, 0], [0, 0, -1], [-1, 0, 0]]),
    "front_inv": np.column_stack([[0, 1, 0], [0, 0, 1], [1, 0, 0]]),
    "back_inv": np.column_stack([[0, -1, 0], [0, 0, 1], [-1, 0, 0]]),
}


def pitch_waveform(t_s: np.ndarray, t0_s: float, t1_s: float, cycle_s: float, amp_rad: float,
                   swing_fraction: float = 0.4, max_fraction: float = 0.65) -> np.ndarray:
    """Asymmetric thigh pitch: rises over ``swing_fraction`` of each cycle, falls over the rest."""
    th = np.zeros_like(t_s)
    m = (t_s >= t0_s) & (t_s < t1_s)
    ph = np.mod((t_s[m] - t0_s) / cycle_s, 1.0)
    lo, hi = -(1 - max_fraction) * amp_rad, max_fraction * amp_rad
    rise = ph < swing_fraction
    u = np.where(rise, ph / swing_fraction, (ph - swing_fraction) / (1 - swing_fraction))
    v = 0.5 - 0.5 * np.cos(np.pi * u)
    th[m] = np.where(rise, lo + (hi - lo) * v, hi - (hi - lo) * v)
    # fade in / out over one cycle so standing is at 0 and the pitch is continuous
    ramp = np.clip((t_s - t0_s) / cycle_s, 0, 1) * np.clip((t1_s - t_s) / cycle_s, 0, 1)
    return th * ramp


def synth_walk(
    c_tb: np.ndarray,
    rng: np.random.Generator,
    *,
    walk_s: float = 30.0,
    stand_s: float = 3.0,
    cycle_s: float = 1.1,
    amp_deg: float = 40.0,
    turn_rate_radps=None,  # noqa: ANN001 - callable t -> rad/s, or None
    heading0_rad: float = 0.3,
    rate_hz: float = 100.0,
    jitter_s: float = 0.001,
    gyro: bool = True,
    gyro_bias_radps: tuple[float, float, float] = (0.0, 0.0, 0.0),
    swing_fraction: float = 0.4,
    impact_mps2: float = 0.0,
    impact_other_leg: float = 0.4,
) -> tuple[ImuLog, dict[str, np.ndarray]]:
    """A standing - walking - standing log seen by a phone at placement ``c_tb``.

    ``impact_mps2`` > 0 adds heel-strike transients along the thigh: a 15 Hz damped oscillation
    (40 ms decay) of that amplitude starting at each pitch maximum (the instrumented foot lands)
    and ``impact_other_leg`` times it at each minimum (the other foot).

    Returns the log and the truth: ``t_s, pitch_rad, heading_rad`` (dense) and the cycle count.
    """
    dur = 2 * stand_s + walk_s
    dt = 1.0 / rate_hz
    n = int(dur / dt)
    t = np.sort(np.arange(n) * dt + rng.normal(0, jitter_s, n))
    t = np.unique(np.round(t, 6))
    # fine grid for exact derivatives
    tf = np.arange(-0.5, dur + 0.5, 1e-3)
    th = pitch_waveform(tf, stand_s, stand_s + walk_s, cycle_s, np.radians(amp_deg), swing_fraction)
    rate = np.zeros_like(tf) if turn_rate_radps is None else turn_rate_radps(tf)
    psi = heading0_rad + np.cumsum(rate) * 1e-3
    thd = np.gradient(th, tf)
    up = np.array([0.0, 0.0, 1.0])
    c, s = np.cos(psi), np.sin(psi)
    x0 = np.column_stack([c, s, np.zeros_like(c)])
    z0 = np.tile([0.0, 0.0, -1.0], (tf.size, 1))
    y0 = np.cross(z0, x0)
    ct, st = np.cos(th)[:, None], np.sin(th)[:, None]
    xt = ct * x0 + st * up
    zt = ct * z0 + st * x0
    r_m = 0.25  # pocket below the hip along the thigh
    p = r_m * zt
    acc = np.gradient(np.gradient(p, tf, axis=0), tf, axis=0)
    f_l = acc + GRAVITY_MPS2 * up
    c_lt = np.stack([xt, y0, zt], axis=2)  # (n, 3, 3), columns = thigh axes in l
    f_t = np.einsum("nji,nj->ni", c_lt, f_l)
    w_l = rate[:, None] * up
    w_t = np.einsum("nji,nj->ni", c_lt, w_l)
    w_t[:, 1] += thd
    f_t_s = np.column_stack([np.interp(t, tf, f_t[:, k]) for k in range(3)])
    w_t_s = np.column_stack([np.interp(t, tf, w_t[:, k]) for k in range(3)])
    if impact_mps2 > 0:
        k = np.arange(int(round(walk_s / cycle_s)))
        t_min = stand_s + k * cycle_s
        for t_ev, gain in ((t_min + swing_fraction * cycle_s, 1.0), (t_min[1:], impact_other_leg)):
            u = t[:, None] - t_ev[None, :]
            kern = np.where(u >= 0, np.exp(-np.maximum(u, 0) / 0.04) * np.sin(2 * np.pi * 15.0 * u), 0.0)
            f_t_s[:, 2] += gain * impact_mps2 * kern.sum(axis=1)
    c_bt = c_tb.T
    f_b = f_t_s @ c_bt.T + rng.normal(0, 0.02, (t.size, 3))
    w_b = w_t_s @ c_bt.T + rng.normal(0, 0.002, (t.size, 3)) + np.asarray(gyro_bias_radps)
    truth = {"t_s": tf, "pitch_rad": th, "heading_rad": psi,
             "n_cycles": int(round(walk_s / cycle_s))}
    return ImuLog(t, f_b, w_b if gyro else None), truth


def test_placement_table_is_proper_rotations() -> None:
    for m in PLACEMENTS.values():
        assert np.allclose(m @ m.T, np.eye(3)) and np.isclose(np.linalg.det(m), 1.0)


def _angle_deg(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(u, v) / np.linalg.norm(u) / np.linalg.norm(v), -1, 1))))


@pytest.mark.parametrize("name", sorted(PLACEMENTS))
@pytest.mark.parametrize("gyro", [True, False])
def test_placement_axes_and_sign_in_every_pocket(name: str, gyro: bool) -> None:
    rng = np.random.default_rng(1)
    c_tb = PLACEMENTS[name] @ _rot("x", 0.1) @ _rot("z", -0.15)  # plus a tilt in the pocket
    imu, _ = synth_walk(c_tb, rng, gyro=gyro)
    pl = estimate_placement(imu, ImuConfig(sign_cue="gait"))
    # rows of mat_tb are the thigh axes in the body frame; the truth is C_tb's rows
    assert _angle_deg(pl.mat_tb[2], c_tb[2]) < 8.0  # long axis (walking mean gravity)
    assert _angle_deg(pl.mat_tb[1], c_tb[1]) < 5.0  # swing axis AND its sign
    assert _angle_deg(pl.mat_tb[0], c_tb[0]) < 8.0
    assert np.isclose(np.linalg.det(pl.mat_tb), 1.0)
    assert pl.sign_cue == "gait" and pl.skewness > 0
    assert pl.source == ("gyro" if gyro else "accel")


@pytest.mark.parametrize("name", sorted(PLACEMENTS))
@pytest.mark.parametrize("gyro", [True, False])
def test_default_step_phase_cue_finds_the_sign_in_every_pocket(name: str, gyro: bool) -> None:
    """The default fallback without a seated posture (``sign_cue="step_phase"``, issue 18): the
    phase of f_x against f_z at the step frequency, with or without a gyroscope."""
    rng = np.random.default_rng(1)
    c_tb = PLACEMENTS[name] @ _rot("x", 0.1) @ _rot("z", -0.15)
    imu, _ = synth_walk(c_tb, rng, gyro=gyro)
    pl = estimate_placement(imu)
    assert pl.sign_cue == "step_phase" and pl.step_phase_sign_agrees is None
    assert _angle_deg(pl.mat_tb[1], c_tb[1]) < 5.0 and _angle_deg(pl.mat_tb[0], c_tb[0]) < 8.0
    # the same sign as the gait cue here; with the whole margin (|cos| >= 1) the gait cue decides
    gait = estimate_placement(imu, ImuConfig(step_phase_min_cos=1.0))
    assert gait.sign_cue == "gait" and np.allclose(gait.mat_tb, pl.mat_tb)


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan")])
def test_step_phase_margin_outside_0_1_is_a_config_error(bad: float) -> None:
    from pocketnav.errors import ConfigError

    with pytest.raises(ConfigError, match="step_phase_min_cos"):
        ImuConfig(step_phase_min_cos=bad)


@pytest.mark.parametrize("seed", [2, 3, 4])
def test_placement_arbitrary_rotation(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    c_tb = q if np.linalg.det(q) > 0 else -q
    imu, _ = synth_walk(c_tb, rng, turn_rate_radps=lambda t: 0.2 * np.sin(0.1 * t))
    pl = estimate_placement(imu)
    assert _angle_deg(pl.mat_tb[1], c_tb[1]) < 5.0
    assert _angle_deg(pl.mat_tb[2], c_tb[2]) < 8.0


def test_virtual_imu_is_in_the_thigh_frame() -> None:
    rng = np.random.default_rng(5)
    c_tb = PLACEMENTS["back_inv"]
    imu, truth = synth_walk(c_tb, rng)
    v = to_thigh(imu, estimate_placement(imu))
    still = (v.t_s < 2.5)
    f = v.acc_b_mps2[still].mean(axis=0)
    # standing: specific force up = -z_t
    assert f[2] < -0.99 * GRAVITY_MPS2 * 0.99
    # swing shows on the y (pitch) axis of the gyro
    walk = (v.t_s > 5) & (v.t_s < 30)
    e = np.var(v.gyr_b_radps[walk], axis=0)
    assert e[1] > 20 * max(e[0], e[2])


def test_seated_posture_decides_the_sign() -> None:
    """A still log with the thigh horizontal (seated) forces positive pitch there, whatever the gait."""
    rng = np.random.default_rng(6)
    c_tb = PLACEMENTS["front"]
    imu, _ = synth_walk(c_tb, rng, walk_s=20.0)
    # prepend 2 s seated: thigh pitch +90 deg, so gravity (up) lies along -x_t... f_t = g * (1, 0, 0)
    t_sit = imu.t_s[0] - 2.0 + np.arange(200) * 0.01
    f_t = np.tile([GRAVITY_MPS2, 0.0, 0.0], (200, 1))
    f_b = f_t @ c_tb + rng.normal(0, 0.02, (200, 3))
    w_b = rng.normal(0, 0.002, (200, 3))
    seated = ImuLog(np.concatenate([t_sit, imu.t_s]), np.vstack([f_b, imu.acc_b_mps2]),
                    np.vstack([w_b, imu.gyr_b_radps]))
    pl = estimate_placement(seated)
    assert pl.sign_cue == "seated" and pl.gait_sign_agrees is True
    assert _angle_deg(pl.mat_tb[1], c_tb[1]) < 5.0


def test_too_little_walking_is_an_input_error() -> None:
    rng = np.random.default_rng(7)
    imu, _ = synth_walk(PLACEMENTS["front"], rng, walk_s=0.0, stand_s=5.0)
    with pytest.raises(InputError, match="placement"):
        estimate_placement(imu, ImuConfig())
