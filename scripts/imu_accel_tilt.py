"""Issue 18: is the accelerometer-only tilt's swing at the STEP frequency a rotation of the phone?

    OMP_NUM_THREADS=1 .venv/bin/python scripts/imu_accel_tilt.py [--data ../shared/data]

``oxford_steps`` has no gyroscope, so the question is settled on ``sp_sw_har`` (accelerometer +
gyroscope, the same four pockets): per execution, from the first WALKING sample to the end of the
last WALKING / TURNING segment, the thigh pitch by integrating the gyroscope about the swing axis
``y_t`` (the real rotation; a quadratic trend removed for the gyro drift) against the pitch of
:func:`pocketnav.imu.attitude.attitude_from_accel`'s kind of gravity estimate (``passes``
zero-phase first-order low-passes at ``cutoff``, then ``atan2(f_x, |f_yz|)`` in the thigh frame).
Prints

1. per placement, for the old estimate (one pass at 3 Hz) and the default: how many executions
   have the spectral peak (0.3-3 Hz) of the gyro angle / of the accelerometer tilt / of their
   difference at the step frequency (> 1.3 Hz), and the median step-to-stride power ratio;
2. the median RMS difference (deg) between the accelerometer tilt and the gyro angle on the grid
   cut-off 0.8-3 Hz x 1-3 passes, per placement and over all executions, the all-data choice
   (:data:`pocketnav.imu.attitude.GRAVITY_CUTOFF_HZ`, :data:`~pocketnav.imu.attitude.GRAVITY_PASSES`)
   and the leave-subject-out choice for each subject with its held-out RMS;
3. ``oxford_steps``: the tilt swing frequency (as in ``tests/imu/test_attitude_realdata.py``) over
   the stride rate, old and default, per walk.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from pocketnav.datasets import oxford_steps, sp_sw_har
from pocketnav.imu import ImuConfig, estimate_placement
from pocketnav.imu._kernels import lowpass_zero_phase
from pocketnav.imu.attitude import GRAVITY_CUTOFF_HZ, GRAVITY_PASSES, attitude_from_accel
from pocketnav.imu.placement import to_thigh

FS = 50.0
CUTOFFS = (0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.5, 3.0)
PASSES = (1, 2, 3)
OLD = (3.0, 1)
NEW = (GRAVITY_CUTOFF_HZ, GRAVITY_PASSES)


def _grid(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    tg = np.arange(t[0], t[-1], 1.0 / FS)
    return tg, np.interp(tg, t, x)


def _spectrum(x: np.ndarray, pad: int = 8) -> tuple[np.ndarray, np.ndarray]:
    x = (x - x.mean()) * np.hanning(len(x))
    return np.fft.rfftfreq(pad * len(x), 1.0 / FS), np.abs(np.fft.rfft(x, pad * len(x))) ** 2


def _peak(f: np.ndarray, s: np.ndarray, lo: float = 0.3, hi: float = 3.0) -> float:
    b = (f >= lo) & (f <= hi)
    return float(f[b][np.argmax(s[b])])


def _band(f: np.ndarray, s: np.ndarray, f0: float) -> float:
    return float(s[(f >= 0.85 * f0) & (f <= 1.15 * f0)].sum())


def _detrend(tg: np.ndarray, x: np.ndarray) -> np.ndarray:
    u = (tg - tg.mean()) / max(float(np.ptp(tg)), 1e-9)
    return x - np.polyval(np.polyfit(u, x, 2), u)


def _accel_pitch(t: np.ndarray, acc_t: np.ndarray, cutoff: float, passes: int) -> np.ndarray:
    f = np.ascontiguousarray(acc_t)
    for _ in range(passes):
        f = lowpass_zero_phase(np.ascontiguousarray(t), f, 1.0 / (2.0 * math.pi * cutoff))
    return np.arctan2(f[:, 0], np.hypot(f[:, 1], f[:, 2]))


def sp_rows(root: Path) -> list[dict]:
    rows = []
    for info in sp_sw_har.discover(root):
        ex = sp_sw_har.load(info)
        imu = ex.imu
        v = to_thigh(imu, estimate_placement(imu, ImuConfig()))
        seg = ex.segments()
        t0 = min(a for lab, a, _ in seg if lab == "WALKING")
        t1 = max(b for lab, _, b in seg if lab in ("WALKING", "TURNING"))
        sl = (imu.t_s >= t0) & (imu.t_s < t1)
        assert v.gyr_b_radps is not None  # every sp_sw_har execution has a gyroscope
        w = v.gyr_b_radps[:, 1]
        gyro = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(v.t_s))])[sl]
        tg, g = _grid(imu.t_s[sl], gyro)
        g = _detrend(tg, g)
        f, sg = _spectrum(g)
        stride = _peak(f, sg, 0.6, 1.3)
        r: dict = {"id": info.execution_id, "subject": info.subject, "placement": info.placement,
                   "gyro_at_step": _peak(f, sg) > 1.3,
                   "gyro_ratio": _band(f, sg, 2 * stride) / _band(f, sg, stride), "rms": {}}
        for fc in CUTOFFS:
            for p in PASSES:
                a = _detrend(tg, _grid(imu.t_s[sl], _accel_pitch(v.t_s, v.acc_b_mps2, fc, p)[sl])[1])
                r["rms"][(fc, p)] = float(np.degrees(np.sqrt(np.mean((a - g) ** 2))))
                if (fc, p) in (OLD, NEW):
                    _, sa = _spectrum(a)
                    _, se = _spectrum(a - g)
                    r[(fc, p)] = (_peak(f, sa) > 1.3, _band(f, sa, 2 * stride) / _band(f, sa, stride),
                                  _peak(f, se) > 1.3)
        rows.append(r)
    return rows


def report_sp(rows: list[dict]) -> None:
    pls = [p for p in sp_sw_har.PLACEMENTS if any(r["placement"] == p for r in rows)]
    print("sp_sw_har (gyro angle = real rotation): executions whose spectral peak is at the step "
          "frequency; median P(step) / P(stride)")
    print("placement   n  gyro angle (ratio)  | tilt 3 Hz x1: peak (ratio), tilt - gyro peak  "
          f"| tilt {NEW[0]} Hz x{NEW[1]}: peak (ratio), tilt - gyro peak")
    for pl in pls:
        rs = [r for r in rows if r["placement"] == pl]
        cells = [f"{sum(r['gyro_at_step'] for r in rs):2d} ({np.median([r['gyro_ratio'] for r in rs]):.2f})"]
        for k in (OLD, NEW):
            cells.append(f"{sum(r[k][0] for r in rs):2d} ({np.median([r[k][1] for r in rs]):.2f}), "
                         f"{sum(r[k][2] for r in rs):2d}")
        print(f"{pl:<9} {len(rs):3d}  " + "  |  ".join(cells))
    keys = [(fc, p) for fc in CUTOFFS for p in PASSES]
    print("\nmedian RMS(accelerometer tilt - gyro angle), deg, on the grid (cut-off Hz / passes)")
    print("placement " + " ".join(f"{fc}/{p}".rjust(6) for fc, p in keys))
    for pl in [*pls, "all"]:
        rs = [r for r in rows if pl in ("all", r["placement"])]
        print(f"{pl:<9} " + " ".join(f"{np.median([r['rms'][k] for r in rs]):6.1f}" for k in keys))
    best = min(keys, key=lambda k: np.median([r["rms"][k] for r in rows]))
    print(f"all-data choice {best[0]} Hz x {best[1]} (default {NEW[0]} Hz x {NEW[1]})")
    print("leave-subject-out: subject, choice on the others, held-out median RMS (choice / old 3 Hz x1)")
    for s in sorted({r["subject"] for r in rows}):
        tr = [r for r in rows if r["subject"] != s]
        te = [r for r in rows if r["subject"] == s]
        k = min(keys, key=lambda k: np.median([r["rms"][k] for r in tr]))
        print(f"  {s}: {k[0]} Hz x {k[1]}, {np.median([r['rms'][k] for r in te]):.1f} / "
              f"{np.median([r['rms'][OLD] for r in te]):.1f} deg")


def report_oxford(root: Path) -> None:
    print("\noxford_steps: accelerometer tilt swing frequency / (true step rate / 2)")
    for info in oxford_steps.discover(root):
        walk = oxford_steps.load(info)
        st = walk.truth_step_t_s
        rate = (len(st) - 1) / (st[-1] - st[0])
        cells = []
        cutoff: float | None
        for name, cutoff in (("3 Hz x1", 3.0), (f"default {NEW[0]} Hz x{NEW[1]}", None)):
            att = attitude_from_accel(walk.imu, cutoff)
            m = (att.t_s >= st[0]) & (att.t_s <= st[-1])
            a = max([att.roll_rad[m], att.pitch_rad[m]], key=lambda x: float(np.nanvar(x)))
            _, x = _grid(att.t_s[m], np.unwrap(a))
            f, s = _spectrum(x, pad=1)
            cells.append(f"{name} {_peak(f, s):.3f} Hz = {_peak(f, s) / (rate / 2):.2f}")
        print(f"  {info.walk_id:<50} {rate:.3f} steps/s; " + "; ".join(cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared" / "data")
    args = ap.parse_args()
    report_sp(sp_rows(args.data / "sp_sw_har"))
    report_oxford(args.data / "oxford_steps")


if __name__ == "__main__":
    main()
