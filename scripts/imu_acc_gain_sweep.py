"""Where the UKF's walking pitch offset comes from: sweep the accelerometer-noise gain and the
lever-arm compensation.

The attitude UKF's accelerometer noise grows with the specific force's distance from gravity,
``R = acc_noise_std^2 (1 + acc_noise_gain ((|f| - g) / g)^2)`` (:mod:`pocketnav.imu.attitude`). This
script simulates the replica (its own seed) and, for several gains, prints per walk the thigh-pitch
error against the simulator's truth while walking (mean offset and std, deg), the RMS of the PDR
heading error minus the true gyro drift (deg) and the step count. With ``--lever-arms`` it does
the same for the lever-arm compensation (``ImuConfig.lever_arm_m``) at the default gain, and with
``--sp-sw-har DIR`` it also prints the real pocket recordings' pass shares per placement for each
lever arm. Run:

    .venv/bin/python scripts/imu_acc_gain_sweep.py [--gains 300 10 3 1 0]
    .venv/bin/python scripts/imu_acc_gain_sweep.py --gains --lever-arms 0 0.2 0.3 0.4 \
        --sp-sw-har ../shared/data/sp_sw_har
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from pocketnav.frames import wrap_angle
from pocketnav.imu import ImuConfig, run_imu, start_pose_of
from pocketnav.imu.attitude import AttitudeConfig
from pocketnav.session import read_session
from pocketnav.sim import REPLICA, load_scenario, simulate


def walk_row(s, gain: float, lever_arm_m: float = 0.0) -> str:
    r = run_imu(s.imu, start_pose_of(s), config=ImuConfig(lever_arm_m=lever_arm_m),
                attitude_config=AttitudeConfig(acc_noise_gain=gain))
    t = r.attitude.t_s
    tp = np.interp(t, s.truth.t_s, s.truth.extra["pitch_rad"])
    walking = np.interp(t, s.truth.t_s, s.truth.extra["speed_mps"]) > 0.5
    e = np.degrees(r.attitude.pitch_rad[walking] - tp[walking])
    tr = r.track
    true_heading = np.interp(tr.t_s, s.truth.t_s, np.unwrap(s.truth.heading_rad))
    drift = np.interp(tr.t_s, s.truth.t_s, s.truth.extra["heading_drift_rad"])
    he = wrap_angle(wrap_angle(tr.heading_rad - true_heading) - drift)
    return (f"{s.name}: pitch offset {e.mean():+.1f} std {e.std():.1f}, heading-drift RMS "
            f"{np.degrees(np.sqrt(np.mean(he ** 2))):.1f}, steps {len(r.steps)}/{len(s.truth_steps)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gains", type=float, nargs="*", default=[AttitudeConfig().acc_noise_gain,
                                                               10.0, 3.0, 1.0, 0.0])
    ap.add_argument("--lever-arms", type=float, nargs="*", default=[])
    ap.add_argument("--sp-sw-har", type=Path, default=None)
    args = ap.parse_args()
    gain0 = AttitudeConfig().acc_noise_gain
    with tempfile.TemporaryDirectory() as d:
        folders = simulate(load_scenario(REPLICA), Path(d) / "replica")
        sessions = [read_session(folders[n]) for n in ("calibration", "path1", "path2", "path3")]
        for gain in args.gains:
            print(f"acc_noise_gain {gain:g}: " + " | ".join(walk_row(s, gain) for s in sessions))
        for lever in args.lever_arms:
            print(f"lever_arm_m {lever:g}: " + " | ".join(walk_row(s, gain0, lever) for s in sessions))
    if args.sp_sw_har is not None:
        from pocketnav.datasets import sp_sw_har

        for lever in args.lever_arms or [0.0]:
            per = sp_sw_har.validate(args.sp_sw_har, ImuConfig(lever_arm_m=lever))["summary"][
                "per_placement"]
            print(f"sp_sw_har, lever_arm_m {lever:g}: " + ", ".join(
                f"{pl} {v['n_pass']}/{v['n']} pass (cadence {v['share_cadence_ok']:.3f}, seated "
                f"{v['share_seated_ok']:.3f}, turns {v['share_turns_ok']:.3f})" for pl, v in per.items()))


if __name__ == "__main__":
    main()
