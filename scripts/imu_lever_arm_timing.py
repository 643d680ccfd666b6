"""What the default lever-arm step (``ImuConfig(lever_arm_m="auto")``) costs on one hour of 100 Hz.

Uses the IMU benchmark's synthetic hour (``benchmarks/bench_imu.py:synthetic_imu``) and its
``best_of``: times ``estimate_lever_arm`` and ``remove_lever_arm`` alone, then the whole
``run_imu`` with ``lever_arm_m=0`` and ``"auto"``, alternating twice (the machine is shared, so
compare numbers from the same run). Run:

    .venv/bin/python scripts/imu_lever_arm_timing.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from bench_imu import synthetic_imu  # noqa: E402
from pocketnav.imu import ImuConfig, run_imu  # noqa: E402
from pocketnav.imu.lever_arm import estimate_lever_arm, remove_lever_arm  # noqa: E402
from pocketnav.imu.pdr import MAT_UT  # noqa: E402
from pocketnav.imu.placement import estimate_placement, motion_masks, rotate_rows  # noqa: E402
from pocketnav.records import ImuLog  # noqa: E402

from run import best_of  # noqa: E402


def main() -> None:
    imu = synthetic_imu(3600.0, seed=3)
    cfg = ImuConfig()
    still, swinging = motion_masks(imu, cfg)
    pl = estimate_placement(imu, cfg, (still, swinging))
    m = MAT_UT @ pl.mat_tb
    virt = ImuLog(imu.t_s, rotate_rows(imu.acc_b_mps2, m), rotate_rows(imu.gyr_b_radps, m))
    r = estimate_lever_arm(virt, swinging, cfg.lever_arm_fit_lowpass_hz, cfg.lever_arm_max_m)
    remove_lever_arm(virt, r, cfg.lever_arm_lowpass_hz)  # compile / load the cache
    t_est = best_of(lambda: estimate_lever_arm(virt, swinging, cfg.lever_arm_fit_lowpass_hz,
                                               cfg.lever_arm_max_m), repeat=5)
    t_rem = best_of(lambda: remove_lever_arm(virt, np.array([0.0, 0.0, -0.3]), cfg.lever_arm_lowpass_hz),
                    repeat=5)
    print(f"{len(imu)} samples: estimate_lever_arm {t_est * 1e3:.1f} ms, remove_lever_arm {t_rem * 1e3:.1f} ms")
    for lever in (0.0, "auto", 0.0, "auto"):
        c = ImuConfig(lever_arm_m=lever)
        run_imu(imu, (0.0, 0.0, 0.0), config=c)
        t = best_of(lambda c=c: run_imu(imu, (0.0, 0.0, 0.0), config=c), repeat=3)
        print(f"run_imu, lever_arm_m={lever!r}: {t:.3f} s")


if __name__ == "__main__":
    main()
