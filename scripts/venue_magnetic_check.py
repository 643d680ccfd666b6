"""Does the magnetometer say when the phone's yaw is disturbed (issue 12)? A lever measured, not
built.

The gyro heading hands over to the yaw where the two drift apart (``docs/real_venue.md``), and
that hand-over cannot tell a biased gyro from a disturbed yaw. Indoors a disturbed field should
show in the field itself: its magnitude and its dip (the angle below the horizontal, with the
vertical from the accelerometer) away from the building's usual values. For each straight survey
segment (two presses >= 3 m apart, 4 steps or more) this script takes the heading error of the
dead-reckoned displacement with the yaw and with the gyro heading (0.5 deg/s; offset and step
length fitted on all 38 walks: a diagnostic, not a leave-route-out), and the segment's median field
magnitude and dip and their spread (GetSensorData ``MAGN`` lines, which the package's reader
counts and skips), and prints how the errors go with the field's anomaly, and, where yaw and gyro
disagree by more than 15 deg, whether the field tells which one is right.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/venue_magnetic_check.py [--data ../shared/data/ipin2023]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pocketnav.imu.handheld import gravity_direction
from pocketnav.venue.build import calibrate_pdr

sys.path.insert(0, str(Path(__file__).resolve().parent))
from venue_error_budget import training_walks  # noqa: E402


def magnetometer(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``MAGN`` lines of a logfile: AppTs (s) and the field in the phone's frame (uT)."""
    rows = [ln.split(";") for ln in path.read_text().splitlines() if ln.startswith("MAGN;")]
    a = np.array([[float(r[1]), float(r[3]), float(r[4]), float(r[5])] for r in rows])
    return a[:, 0], a[:, 1:]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    a = ap.parse_args(argv)
    walks = training_walks(a.data)
    cal = calibrate_pdr(list(walks.values()), 0.5)
    rows = []
    for _, w in sorted(walks.items()):
        imu, lm = w.session.imu, w.landmarks
        if imu is None or lm is None or w.step_yaw_rad is None:
            continue
        tm, B = magnetometer(w.session.path)
        g = gravity_direction(imu)
        gi = np.column_stack([np.interp(tm, imu.t_s, g[:, k]) for k in range(3)])
        gi /= np.linalg.norm(gi, axis=1)[:, None]
        norm = np.linalg.norm(B, axis=1)
        dip = np.degrees(np.arcsin(np.clip(np.einsum("ij,ij->i", B, gi) / norm, -1.0, 1.0)))
        t, length = w.steps_t_s, cal["weinberg_k"] * w.weinberg
        heads = (w.step_yaw_rad, w.step_heading(0.0, 0.5))
        for k in range(len(lm) - 1):
            vec = (lm.x_m[k + 1] - lm.x_m[k]) + 1j * (lm.y_m[k + 1] - lm.y_m[k])
            m = (t > lm.t_s[k]) & (t <= lm.t_s[k + 1])
            mm = (tm > lm.t_s[k]) & (tm <= lm.t_s[k + 1])
            if abs(vec) < 3.0 or m.sum() < 4 or mm.sum() < 10:
                continue
            err = [np.degrees(np.angle(vec * np.conj(np.sum(length[m] * np.exp(
                1j * (h[m] + cal["heading_offset_rad"])))))) for h in heads]
            rows.append((*err, np.median(norm[mm]), np.std(norm[mm]), np.median(dip[mm]),
                         np.std(dip[mm])))
    r = np.array(rows)
    ey, eg = r[:, 0], r[:, 1]
    feats = {"|field - median| (uT)": np.abs(r[:, 2] - np.median(r[:, 2])),
             "field spread (uT)": r[:, 3],
             "|dip - median| (deg)": np.abs(r[:, 4] - np.median(r[:, 4])),
             "dip spread (deg)": r[:, 5]}
    print(f"{len(r)} segments; field median {np.median(r[:, 2]):.1f} uT, dip {np.median(r[:, 4]):.1f} deg")
    print("heading error RMS (deg) of the segments above / below the feature's median: yaw | gyro")
    for name, f in feats.items():
        hi = f > np.median(f)
        print(f"  {name:24s} yaw {np.sqrt(np.mean(ey[hi] ** 2)):5.1f} / {np.sqrt(np.mean(ey[~hi] ** 2)):5.1f}"
              f"   gyro {np.sqrt(np.mean(eg[hi] ** 2)):5.1f} / {np.sqrt(np.mean(eg[~hi] ** 2)):5.1f}")
    dis = np.abs((ey - eg + 180.0) % 360.0 - 180.0) > 15.0
    yaw_right = np.abs(ey) < np.abs(eg)
    print(f"yaw and gyro disagree by > 15 deg on {dis.sum()} segments, the yaw nearer on "
          f"{(dis & yaw_right).sum()}; the feature's median where the yaw / the gyro is nearer:")
    for name, f in feats.items():
        print(f"  {name:24s} {np.median(f[dis & yaw_right]):5.2f} / {np.median(f[dis & ~yaw_right]):5.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
