"""Issue 18: a change of pocket inside a recording, on the simulated replica.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/imu_pocket_change.py [--path path3] [--seed N]

For every ordered pair of different pockets, the replica walk is simulated in both pockets with
the same seed and joined at its first stop through a simulated handling of the phone
(:func:`pocketnav.sim.pocket_change.replica_pocket_change`). Each joined log is tracked by
``run_imu`` (one placement per bout, the attitude carried across the change) and, for
comparison, with one placement for the whole log (the way before). Prints a markdown table:
segments found, step count against the truth, and the heading error after the change (median /
90th percentile over the steps, deg).
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from pocketnav.imu import estimate_placement, run_imu, start_pose_of
from pocketnav.sim import PLACEMENTS
from pocketnav.sim.pocket_change import heading_error_after_deg, replica_pocket_change


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--path", default="path3")
    ap.add_argument("--seed", type=int, default=None)
    a = ap.parse_args()
    print("| first -> then | segments (pocket) | steps / true | heading error after, per bout: "
          "median / p90 (deg) | one placement: steps, median / p90 (deg) |")
    print("|---|---|---|---|---|")
    for p1, p2 in itertools.permutations(PLACEMENTS, 2):
        session, log, cut, shift = replica_pocket_change(p1, p2, a.path, a.seed)
        pose = start_pose_of(session)
        res = run_imu(log, pose)
        one = run_imu(log, pose, placement=estimate_placement(log))
        e, e1 = (heading_error_after_deg(r.track, session.truth, cut, shift) for r in (res, one))
        segs = ", ".join(s.pocket.label for s in res.segments)
        print(f"| {p1} -> {p2} | {len(res.segments)} ({segs}) | {len(res.steps)} / "
              f"{len(session.truth_steps)} | {np.median(e):.1f} / {np.percentile(e, 90):.1f} | "
              f"{len(one.steps)}, {np.median(e1):.1f} / {np.percentile(e1, 90):.1f} |", flush=True)


if __name__ == "__main__":
    main()
