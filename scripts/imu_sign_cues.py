"""Compare pitch-sign cues on real ``sp_sw_har`` data: ``.venv/bin/python scripts/imu_sign_cues.py``.

For every execution whose sign the seated posture decided (the reference), print per placement how
often (a) the gait-asymmetry cue used by :mod:`pocketnav.imu.placement` and (b) a heel-strike impact
cue (not used by the library) agree with it. The impact cue: high-pass (8 Hz) energy of the
specific-force norm in the 0.25 s after each pitch maximum vs after each minimum; the instrumented
foot lands just after the maximum (correct sign), so its impact should dominate.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from pocketnav.datasets import sp_sw_har
from pocketnav.imu import run_imu

REPO = Path(__file__).resolve().parents[1]


def impact_ratio(t_s: np.ndarray, acc: np.ndarray, i_max: np.ndarray, i_min: np.ndarray,
                 window_s: float = 0.25) -> float:
    fs = 1.0 / float(np.median(np.diff(t_s)))
    sos = butter(2, 8.0 / (0.5 * fs), "high", output="sos")
    e = sosfiltfilt(sos, np.linalg.norm(acc, axis=1)) ** 2

    def energy(idx: np.ndarray) -> float:
        return float(np.mean([e[(t_s >= t_s[i]) & (t_s < t_s[i] + window_s)].sum() for i in idx]))

    return energy(i_max) / energy(i_min)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=(REPO / ".." / "shared" / "data" / "sp_sw_har").resolve())
    args = ap.parse_args()
    agg: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0])
    others = []
    for info in sp_sw_har.discover(args.data):
        ex = sp_sw_har.load(info)
        r = run_imu(ex.imu, (0.0, 0.0, 0.0))
        ratio = impact_ratio(ex.imu.t_s, ex.imu.acc_b_mps2, r.cycles.i_max, r.cycles.i_min)
        if r.placement.sign_cue != "seated":
            others.append((info.execution_id, info.placement, ratio))
            continue
        a = agg[info.placement]
        a[0] += 1
        a[1] += bool(r.placement.gait_sign_agrees)
        a[2] += ratio > 1.0
    print("placement  n(seated cue)  gait cue agrees  impact cue agrees")
    for pl in sp_sw_har.PLACEMENTS:
        if pl in agg:
            n, g, i = agg[pl]
            print(f"{pl:<10} {n:>13} {g:>16} {i:>18}")
    print("\nexecutions decided by the gait cue: impact ratio (> 1: the impact cue agrees)")
    for eid, pl, ratio in others:
        print(f"{eid} {pl:<10} {ratio:.2f}")


if __name__ == "__main__":
    main()
