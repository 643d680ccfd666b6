"""Measure the hand-held / pocket feature of :func:`pocketnav.imu.carry.detect_carry` on the
shared datasets: per class the range of the median turn rate while moving, and the detector's
answer per recording. With ``--changes``, :func:`pocketnav.imu.carry.carry_changes` instead:
the stretches it reports on the hand-held IPIN 2023 logfiles after their first landmark (a false
alarm each), and whether it finds a pocket stretch of each ``--splice`` length spliced into every
one of them (:func:`splice_pocket`: one sp_sw_har subject's walking, in turn, at 45 % of the walk).

    .venv/bin/python scripts/carry_features.py [--data ../shared/data] [--changes [--splice 20 40]]
"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path

import numpy as np

from pocketnav.datasets import ipin2023, oxford_steps, sp_sw_har
from pocketnav.imu.carry import carry_feature, detect_carry, walk_carry_changes
from pocketnav.records import ImuLog


def pocket_walking(executions: list, seconds: float) -> tuple[np.ndarray, ...]:
    """The WALKING stretches of sp_sw_har executions (loaded), end to end, up to ``seconds``:
    time from 0 (s), specific force and turn rate (the pocket phone's)."""
    ts, acc, gyr, t0 = [], [], [], 0.0
    for ex in executions:
        for label, a, b in ex.segments():
            m = (ex.imu.t_s >= a) & (ex.imu.t_s < b)
            if label != "WALKING" or m.sum() < 50:
                continue
            tt = ex.imu.t_s[m] - ex.imu.t_s[m][0]
            ts.append(tt + t0)
            acc.append(ex.imu.acc_b_mps2[m])
            gyr.append(ex.imu.gyr_b_radps[m])
            t0 += float(tt[-1]) + 0.01
            if t0 >= seconds:
                break
        if t0 >= seconds:
            break
    return np.concatenate(ts), np.concatenate(acc), np.concatenate(gyr)


def splice_pocket(imu: ImuLog, pocket: tuple[np.ndarray, ...], t_start_s: float,
                  seconds: float) -> tuple[ImuLog, float]:
    """``imu`` with ``seconds`` from ``t_start_s`` replaced by the pocket phone's walking
    (:func:`pocket_walking`, interpolated onto ``imu``'s clock); and the length spliced (at most
    the pocket walking's)."""
    pt, pa, pg = pocket
    d = min(seconds, float(pt[-1]))
    m = (imu.t_s >= t_start_s) & (imu.t_s < t_start_s + d)
    rel = imu.t_s[m] - t_start_s
    acc, gyr = imu.acc_b_mps2.copy(), imu.gyr_b_radps.copy()
    acc[m] = np.column_stack([np.interp(rel, pt, pa[:, k]) for k in range(3)])
    gyr[m] = np.column_stack([np.interp(rel, pt, pg[:, k]) for k in range(3)])
    return ImuLog(imu.t_s, acc, gyr), d


def changes(data: Path, splices: list[float]) -> int:
    walks = [ipin2023.load(i) for i in ipin2023.discover(data / "ipin2023")]
    subjects: dict[str, list] = collections.defaultdict(list)
    for info in sp_sw_har.discover(data / "sp_sw_har"):
        subjects[info.execution_id.split("_")[0]].append(info)
    names = sorted(subjects)
    alarms = [(w.name, c) for w in walks for c in walk_carry_changes(w.imu, w.landmarks)]
    print(f"hand-held logfiles: {len(walks)}, stretches reported after the first landmark: "
          f"{len(alarms)}" + "".join(f"\n  {n}: {c}" for n, c in alarms))
    for seconds in splices:
        found, err = 0, []
        for k, w in enumerate(walks):
            ex = [sp_sw_har.load(i) for i in subjects[names[k % len(names)]]]
            t0 = float(w.imu.t_s[0] + 0.45 * (w.imu.t_s[-1] - w.imu.t_s[0]))
            imu, d = splice_pocket(w.imu, pocket_walking(ex, seconds), t0, seconds)
            hit = [c for c in walk_carry_changes(imu, w.landmarks)
                   if c["placement"] == "pocket" and c["t0_s"] < t0 + d and c["t1_s"] > t0]
            if hit:
                found += 1
                err += [hit[0]["t0_s"] - t0, hit[0]["t1_s"] - (t0 + d)]
            else:
                print(f"  missed: {w.name} ({d:.1f} s)")
        e = np.abs(err)
        print(f"pocket stretches of {seconds:g} s spliced: found {found} of {len(walks)}; start "
              f"and end off by {np.median(e):.2f} s at the median, {e.max():.2f} s at most"
              if len(e) else f"pocket stretches of {seconds:g} s spliced: found none")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data"))
    ap.add_argument("--changes", action="store_true", help="measure carry_changes instead")
    ap.add_argument("--splice", type=float, nargs="+", default=[10.0, 20.0, 40.0],
                    help="with --changes: the pocket stretches' lengths, s")
    a = ap.parse_args()
    if a.changes:
        return changes(a.data, a.splice)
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
