"""Measure the hand-held / pocket feature of :func:`pocketnav.imu.handheld.detect_carry` on the
shared datasets: per class the range of the median turn rate while moving, and the detector's
answer per recording.

    .venv/bin/python scripts/carry_features.py [--data ../shared/data]
"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path

import numpy as np

from pocketnav.datasets import ipin2023, oxford_steps, sp_sw_har
from pocketnav.imu.handheld import carry_feature, detect_carry


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data"))
    a = ap.parse_args()
    rows = []
    for info in ipin2023.discover(a.data / "ipin2023"):
        rows.append(("hand", info.trial_id, ipin2023.load(info).imu))
    for info in sp_sw_har.discover(a.data / "sp_sw_har"):
        rows.append((f"pocket ({info.placement})", info.execution_id, sp_sw_har.load(info).imu))
    for info in oxford_steps.discover(a.data / "oxford_steps"):
        rows.append(("pocket (oxford, no gyro)", str(info), oxford_steps.load(info).imu))
    feats: dict[str, list[float]] = collections.defaultdict(list)
    answers: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    for cls, _, imu in rows:
        f, _ = carry_feature(imu)
        if f is not None:
            feats[cls].append(f)
        answers[cls][detect_carry(imu)["placement"]] += 1
    print("| class | recordings | median turn rate while moving (rad/s) | detected |")
    print("|---|---|---|---|")
    for cls in answers:
        v = np.array(feats[cls])
        rng = f"{v.min():.2f} - {v.max():.2f}" if len(v) else "-"
        print(f"| {cls} | {sum(answers[cls].values())} | {rng} | "
              + ", ".join(f"{k} {n}" for k, n in sorted(answers[cls].items())) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
