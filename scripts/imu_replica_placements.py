"""Issue 18 on the simulated replica: step count, distance and detected pocket in every placement.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/imu_replica_placements.py [--seed 20161116]

Each replica walk (calibration, path1-3) is simulated in memory with the pocket set to front,
back, front_inv and back_inv (everything else as in the packaged replica, the scenario's own seed
unless --seed), the step model is fitted on the calibration walk of the SAME placement (the
per-placement step-length model) and with the default model, and each path's step count and
walked distance are compared with the simulator's truth. Prints a markdown table (docs/imu.md).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from pocketnav.imu import fit_step_model, run_imu, start_pose_of
from pocketnav.sim import PLACEMENTS, REPLICA, load_scenario
from pocketnav.sim.engine import simulate_session


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=None)
    a = ap.parse_args()
    base = load_scenario(REPLICA)
    print("| placement | walk | steps ours / true | count error | distance ours / true (m) | "
          "distance error (own-placement fit) | distance error (default model) | detected pocket |")
    print("|---|---|---|---|---|---|---|---|")
    for pl in PLACEMENTS:
        sc = dataclasses.replace(base, paths=tuple(dataclasses.replace(w, placement=pl)
                                                   for w in base.paths))
        ss = {n: simulate_session(sc, n, rng=a.seed) for n in ("calibration", "path1", "path2", "path3")}
        model = fit_step_model([ss["calibration"]])
        for n, s in ss.items():
            if n == "calibration":
                continue
            r = run_imu(s.imu, start_pose_of(s), model)
            r0 = run_imu(s.imu, start_pose_of(s))
            true_len = float(np.sum(np.hypot(*np.diff(s.truth.xy_m, axis=0).T)))
            nt = len(s.truth_steps)
            p = r.pocket
            print(f"| {pl} | {n} | {len(r.steps)} / {nt} | {100 * (len(r.steps) - nt) / nt:+.2f} % | "
                  f"{r.distance_m:.1f} / {true_len:.1f} | {100 * (r.distance_m / true_len - 1):+.2f} % | "
                  f"{100 * (r0.distance_m / true_len - 1):+.2f} % | "
                  f"{p.label if p else '-'} ({p.cue if p else ''}) |")


if __name__ == "__main__":
    main()
