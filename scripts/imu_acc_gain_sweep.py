"""Where the UKF's walking pitch offset comes from: sweep the accelerometer-noise gain and the
lever-arm compensation (a fixed distance, or ``"auto"``: estimated per log).

The attitude UKF's accelerometer noise grows with the specific force's distance from gravity,
``R = acc_noise_std^2 (1 + acc_noise_gain ((|f| - g) / g)^2)`` (:mod:`pocketnav.imu.attitude`). This
script simulates the replica (its own seed) and, for several gains, prints per walk the thigh-pitch
error against the simulator's truth while walking (mean offset and std, deg), the RMS of the PDR
heading error minus the true gyro drift (deg) and the step count. With ``--lever-arms`` it does
the same for the lever-arm compensation (``ImuConfig.lever_arm_m``: numbers in m, or ``auto``) at
the default gain, printing the lever arm each walk got (thigh frame: forward, down the thigh, m).
With ``--sp-sw-har DIR`` it also prints, for each lever arm, the real pocket recordings' pass
counts per placement, two placement cues per placement (which way the screen faces on the
thigh, the pitch swing), the estimated lever arm per placement (``auto``), and the thigh-pitch error
while WALKING against a gyro-only reference (:func:`gyro_pitch_reference`, on the executions that
start and end with a still seated posture). With ``--oxford-steps DIR`` it prints the step-count
errors (accelerometer only: the lever arm needs a gyroscope, so the counts must not move). With
``--fit-lowpass HZ...`` it prints the calibration walk's ``auto`` estimate for each fit low-pass
(how ``ImuConfig.lever_arm_fit_lowpass_hz`` was chosen), and with ``--full-vector`` the walks with
the forward component removed as well (the ``auto`` estimate's, and the simulator's true ``r``),
which is why only the along-thigh component is removed. Run:

    .venv/bin/python scripts/imu_acc_gain_sweep.py [--gains 300 10 3 1 0]
    .venv/bin/python scripts/imu_acc_gain_sweep.py --gains --lever-arms 0 0.2 0.3 0.4 auto \
        --fit-lowpass 3 6 10 15 --full-vector --sp-sw-har ../shared/data/sp_sw_har --oxford-steps ../shared/data/oxford_steps
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np

from pocketnav.frames import wrap_angle
from pocketnav.imu import ImuConfig, run_imu, start_pose_of
from pocketnav.imu.attitude import AttitudeConfig
from pocketnav.imu.config import LEVER_ARM_AUTO
from pocketnav.imu.pdr import MAT_UT
from pocketnav.imu.placement import rotate_rows
from pocketnav.session import read_session
from pocketnav.sim import REPLICA, load_scenario, simulate


def lever_value(text: str) -> float | str:
    return LEVER_ARM_AUTO if text == LEVER_ARM_AUTO else float(text)


def lever_text(r_t: np.ndarray) -> str:
    return f"r fwd {r_t[0]:+.3f} down {r_t[2]:+.3f}"


def walk_row(s, gain: float, lever_arm_m: float | str = 0.0, placement=None) -> str:
    r = run_imu(s.imu, start_pose_of(s), config=ImuConfig(lever_arm_m=lever_arm_m),
                attitude_config=AttitudeConfig(acc_noise_gain=gain), placement=placement)
    t = r.attitude.t_s
    tp = np.interp(t, s.truth.t_s, s.truth.extra["pitch_rad"])
    walking = np.interp(t, s.truth.t_s, s.truth.extra["speed_mps"]) > 0.5
    e = np.degrees(r.attitude.pitch_rad[walking] - tp[walking])
    tr = r.track
    true_heading = np.interp(tr.t_s, s.truth.t_s, np.unwrap(s.truth.heading_rad))
    drift = np.interp(tr.t_s, s.truth.t_s, s.truth.extra["heading_drift_rad"])
    he = wrap_angle(wrap_angle(tr.heading_rad - true_heading) - drift)
    lever = f" ({lever_text(r.lever_arm_estimate_t_m)}, removed down {r.lever_arm_t_m[2]:+.3f})" if lever_arm_m == LEVER_ARM_AUTO else ""
    walk_imu = np.interp(s.imu.t_s, s.truth.t_s, s.truth.extra["speed_mps"]) > 0.5
    return (f"{s.name}: pitch offset {e.mean():+.1f} std {e.std():.1f}, heading-drift RMS "
            f"{np.degrees(np.sqrt(np.mean(he ** 2))):.1f}, steps {len(r.steps)}/{len(s.truth_steps)}, "
            f"walking |f|-g RMS {specific_force_excess(s.imu, walk_imu):.1f} m/s^2{lever}")


def full_vector_row(s, r_t_m: np.ndarray | None) -> str:
    """Like :func:`walk_row` (lever arm 0 inside ``run_imu``) on an IMU log from which the lever arm
    ``r_t_m`` (thigh frame: forward, right, down; m), or the log's own full ``auto`` estimate when
    None, was removed beforehand, forward component included."""
    from pocketnav.imu.lever_arm import estimate_lever_arm, remove_lever_arm
    from pocketnav.imu.placement import estimate_placement, motion_masks
    from pocketnav.records import ImuLog

    cfg = ImuConfig()
    still, swinging = motion_masks(s.imu, cfg)
    pl = estimate_placement(s.imu, cfg, (still, swinging))
    mat_ub = MAT_UT @ pl.mat_tb
    virt = ImuLog(s.imu.t_s, rotate_rows(s.imu.acc_b_mps2, mat_ub), rotate_rows(s.imu.gyr_b_radps, mat_ub))
    r_u = (estimate_lever_arm(virt, swinging, cfg.lever_arm_fit_lowpass_hz, cfg.lever_arm_max_m)
           if r_t_m is None else MAT_UT @ np.asarray(r_t_m, dtype=float))
    comp = remove_lever_arm(virt, r_u, cfg.lever_arm_lowpass_hz)
    body = ImuLog(s.imu.t_s, rotate_rows(comp.acc_b_mps2, mat_ub.T), s.imu.gyr_b_radps, s.imu.device)

    class _S:  # the session with the compensated log
        name, truth, truth_steps, imu = s.name, s.truth, s.truth_steps, body
        start_pose, landmarks = s.start_pose, s.landmarks

    row = walk_row(_S, AttitudeConfig().acc_noise_gain, 0.0, placement=pl)  # the raw log's placement
    return f"{row} (removed {lever_text(MAT_UT.T @ r_u)})"


def specific_force_excess(imu, mask: np.ndarray) -> float:
    """RMS of ``|f| - g`` over the masked samples, m/s^2 (how hard the pocket accelerates)."""
    from pocketnav.frames import GRAVITY_MPS2

    return float(np.sqrt(np.mean((np.linalg.norm(imu.acc_b_mps2[mask], axis=1) - GRAVITY_MPS2) ** 2)))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def gyro_pitch_reference(ex, res, min_still: int = 50):
    """A gyro-only thigh pitch for a real execution, independent of the accelerometer while moving.

    In the UKF frame ``u`` of ``res``'s placement: the gravity direction of the first still SEATED
    run (at least ``min_still`` samples), carried through the execution by the gyro alone (its
    bias = the mean gyro over that run; exact rotation per sample), the pitch (roll about ``x_u``)
    then corrected by a linear-in-time drift so that it matches the gravity direction of the LAST
    still seated run. Returns ``(pitch_rad (N,), NaN before the first run; closure_deg)`` or None.
    """
    imu = ex.imu
    m = MAT_UT @ res.placement.mat_tb
    f = rotate_rows(imu.acc_b_mps2, m)
    w = rotate_rows(imu.gyr_b_radps, m)
    rs = [r for r in _runs(res.still & (ex.labels == "SEATED")) if r[1] - r[0] >= min_still]
    if len(rs) < 2:
        return None
    (a0, b0), (a1, b1) = rs[0], rs[-1]
    w = w - w[a0:b0].mean(axis=0)
    u = f[a0:b0].mean(axis=0)
    u = u / np.linalg.norm(u)
    t = imu.t_s
    phi = np.full(t.size, np.nan)
    phi[a0] = math.atan2(u[1], u[2])
    for k in range(a0, t.size - 1):  # the up vector in the rotating frame: du/dt = -omega x u
        om = 0.5 * (w[k] + w[k + 1]) * (t[k + 1] - t[k])
        a = float(np.linalg.norm(om))
        if a > 1e-12:
            ax = -om / a
            u = u * math.cos(a) + np.cross(ax, u) * math.sin(a) + ax * np.dot(ax, u) * (1 - math.cos(a))
        phi[k + 1] = math.atan2(u[1], u[2])
    phi[a0:] = np.unwrap(phi[a0:])
    fe = f[a1:b1].mean(axis=0)
    err = float(np.angle(np.exp(1j * (phi[a1:b1].mean() - math.atan2(fe[1], fe[2])))))
    t_end = t[(a1 + b1) // 2]
    phi[a0:] -= err * np.clip((t[a0:] - t[a0]) / (t_end - t[a0]), 0.0, 1.0)
    return phi, math.degrees(err)


def sp_sw_har_rows(root: Path, levers: list[float | str]) -> None:
    from pocketnav.datasets import sp_sw_har

    for lever in levers:
        cfg = ImuConfig(lever_arm_m=lever)
        per = sp_sw_har.validate(root, cfg)["summary"]["per_placement"]
        print(f"sp_sw_har, lever_arm_m {lever}: " + ", ".join(
            f"{pl} {v['n_pass']}/{v['n']} pass (cadence {v['share_cadence_ok']:.3f}, seated "
            f"{v['share_seated_ok']:.3f}, turns {v['share_turns_ok']:.3f})" for pl, v in per.items()))
    # per-execution lever-arm estimate and pitch error against the gyro-only reference
    err: dict[str, dict[str, list[float]]] = {}
    est: dict[str, list[np.ndarray]] = {}
    cues: dict[str, list[tuple[float, float, float]]] = {}
    n_ref = 0
    for info in sp_sw_har.discover(root):
        ex = sp_sw_har.load(info)
        ref = None
        for lever in levers:
            try:
                res = run_imu(ex.imu, (0.0, 0.0, 0.0), config=ImuConfig(lever_arm_m=lever))
            except Exception:  # too little walking: validate() counts it as a failure
                break
            if lever == LEVER_ARM_AUTO:
                est.setdefault(info.placement, []).append(res.lever_arm_estimate_t_m)
            if lever == levers[0]:  # placement cues that might tell a front from a back pocket
                screen_fwd = float(res.placement.mat_tb[0, 2])  # phone z (screen normal) on thigh x
                amp = res.steps.delta_pitch_rad
                cues.setdefault(info.placement, []).append(
                    (screen_fwd, float(np.degrees(np.median(amp))) if amp is not None and amp.size else np.nan,
                     specific_force_excess(ex.imu, ex.labels == "WALKING")))
            if ref is None:
                ref = gyro_pitch_reference(ex, res)
                if ref is None:
                    continue
                n_ref += 1
            walk = (ex.labels == "WALKING") & np.isfinite(ref[0])
            e = np.degrees(wrap_angle(res.attitude.pitch_rad[walk] - ref[0][walk]))
            d = err.setdefault(str(lever), {})
            d.setdefault("mean", []).append(float(e.mean()))
            d.setdefault("std", []).append(float(e.std()))
    for pl, cs in cues.items():
        c = np.array(cs)
        print(f"sp_sw_har cues, {pl} (n={len(c)}): screen normal forward on the thigh in "
              f"{int(np.sum(c[:, 0] > 0))}, backward in {int(np.sum(c[:, 0] <= 0))}; median pitch swing "
              f"per execution {np.nanmin(c[:, 1]):.1f}-{np.nanmax(c[:, 1]):.1f} deg; WALKING |f|-g RMS "
              f"{c[:, 2].min():.1f}-{c[:, 2].max():.1f} m/s^2")
    for pl, rs in est.items():
        r = np.array(rs)
        print(f"sp_sw_har auto lever arm, {pl} (n={len(r)}): fwd {np.median(r[:, 0]):+.3f} "
              f"[{r[:, 0].min():+.3f}, {r[:, 0].max():+.3f}], down {np.median(r[:, 2]):+.3f} "
              f"[{r[:, 2].min():+.3f}, {r[:, 2].max():+.3f}] m")
    for lever, d in err.items():
        mean, std = np.array(d["mean"]), np.array(d["std"])
        print(f"sp_sw_har pitch vs gyro reference, lever_arm_m {lever} ({n_ref} executions): "
              f"mean offset {mean.mean():+.1f} (|offset| median {np.median(np.abs(mean)):.1f}), "
              f"std median {np.median(std):.1f} deg")


def oxford_rows(root: Path, levers: list[float | str]) -> None:
    from pocketnav.datasets import oxford_steps

    for lever in levers:
        units = oxford_steps.validate(root, ImuConfig(lever_arm_m=lever))["units"]
        print(f"oxford_steps, lever_arm_m {lever}: " + ", ".join(
            f"{k} {u['n_steps']}/{u['n_true_steps']} ({u['count_error']:+.2%})" for k, u in units.items()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gains", type=float, nargs="*", default=[AttitudeConfig().acc_noise_gain,
                                                               10.0, 3.0, 1.0, 0.0])
    ap.add_argument("--lever-arms", type=lever_value, nargs="*", default=[])
    ap.add_argument("--sp-sw-har", type=Path, default=None)
    ap.add_argument("--oxford-steps", type=Path, default=None)
    ap.add_argument("--no-replica", action="store_true")
    ap.add_argument("--full-vector", action="store_true",
                    help="also remove the forward component: the auto estimate's, and the simulator's true r")
    ap.add_argument("--fit-lowpass", type=float, nargs="*", default=[],
                    help="print the calibration walk's auto lever arm for these fit low-passes, Hz")
    args = ap.parse_args()
    gain0 = AttitudeConfig().acc_noise_gain
    if not args.no_replica:
        with tempfile.TemporaryDirectory() as d:
            folders = simulate(load_scenario(REPLICA), Path(d) / "replica")
            sessions = [read_session(folders[n]) for n in ("calibration", "path1", "path2", "path3")]
            for gain in args.gains:
                print(f"acc_noise_gain {gain:g}: " + " | ".join(walk_row(s, gain) for s in sessions))
            for lever in args.lever_arms:
                print(f"lever_arm_m {lever}: " + " | ".join(walk_row(s, gain0, lever) for s in sessions))
            if args.full_vector:
                w = load_scenario(REPLICA).walker
                r_true = np.array([w.phone_forward_m, 0.0, w.phone_along_thigh_m])
                for name, r in (("auto, forward included", None), ("true r", r_true),
                                ("true r, along only", r_true * [0.0, 0.0, 1.0])):
                    print(f"{name}: " + " | ".join(full_vector_row(s, r) for s in sessions))
            cal = sessions[0]
            for hz in args.fit_lowpass:
                r = run_imu(cal.imu, start_pose_of(cal), config=ImuConfig(lever_arm_fit_lowpass_hz=hz))
                print(f"calibration walk, lever_arm_fit_lowpass_hz {hz:g}: {lever_text(r.lever_arm_estimate_t_m)}")
    levers = args.lever_arms or [ImuConfig().lever_arm_m]
    if args.sp_sw_har is not None:
        sp_sw_har_rows(args.sp_sw_har, levers)
    if args.oxford_steps is not None:
        oxford_rows(args.oxford_steps, levers)


if __name__ == "__main__":
    main()
