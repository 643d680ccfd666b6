"""Where the UKF's walking pitch offset comes from: sweep the accelerometer-noise gain.

The attitude UKF's accelerometer noise grows with the specific force's distance from gravity,
``R = acc_noise_std^2 (1 + acc_noise_gain ((|f| - g) / g)^2)`` (:mod:`pocketnav.imu.attitude`). This
script simulates the replica (its own seed) and, for several gains, prints per walk the thigh-pitch
error against the simulator's truth while walking (mean offset and std, deg), the RMS of the PDR
heading error minus the true gyro drift (deg) and the step count. Run:

    .venv/bin/python scripts/imu_acc_gain_sweep.py [--gains 300 10 3 1 0]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from pocketnav.frames import wrap_angle
from pocketnav.imu import run_imu, start_pose_of
from pocketnav.imu.attitude import AttitudeConfig
from pocketnav.session import read_session
from pocketnav.sim import REPLICA, load_scenario, simulate


def walk_row(s, gain: float) -> str:
    r = run_imu(s.imu, start_pose_of(s), attitude_config=AttitudeConfig(acc_noise_gain=gain))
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
    ap.add_argument("--gains", type=float, nargs="+", default=[AttitudeConfig().acc_noise_gain,
                                                               10.0, 3.0, 1.0, 0.0])
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        folders = simulate(load_scenario(REPLICA), Path(d) / "replica")
        sessions = [read_session(folders[n]) for n in ("calibration", "path1", "path2", "path3")]
        for gain in args.gains:
            print(f"acc_noise_gain {gain:g}: " + " | ".join(walk_row(s, gain) for s in sessions))


if __name__ == "__main__":
    main()
