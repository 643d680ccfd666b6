"""How well the phone's step headings follow the walk on the IPIN 2023 logfiles (issue 12): the
yaw (GetSensorData ``AHRS``), the gyro about gravity (``pocketnav.imu.handheld.vertical_rate``)
and the gyro heading (``pocketnav.imu.handheld.gyro_heading``: the phone's attitude turned by the
gyro).

Per logfile it prints and writes

- the slope and correlation of each gyro heading's turn on the yaw's turn over 1 s windows where
  the yaw turns by more than 0.3 rad (a turn the walker makes shows in both);
- the straight landmark segments' heading offset less the walk's mean, RMS, for the yaw and for
  the gyro heading (``--bias-dps``) without and with its hand-over to the yaw (the offset of a segment: its direction minus the circular mean
  heading inside it, the first and last second left out, as
  ``pocketnav.imu.handheld.segment_heading_offsets`` takes it);
- the drift of ``yaw - gyro heading`` fitted over the walk (deg/s, a large one is a gyro bias),
  and over the 40 s before the start where the phone is not being handled;
- the gyro's mean over the still seconds before the start (:func:`still_gyro`: 1 s blocks where
  the acceleration norm's and every gyro axis's standard deviation are below 0.15 m/s^2 and
  0.06 rad/s), its norm and its ratio to its standard error (a bias stands out of the hand's
  slow turning).

    .venv/bin/python scripts/gyro_heading_check.py --out OUT [--bias-dps 1]

writes ``OUT/gyro_heading_check.json`` (version, commit, inputs' SHA-256).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pocketnav import __version__
from pocketnav.csvio import file_sha256
from pocketnav.imu.handheld import gyro_heading, segment_heading_offsets, vertical_rate
from pocketnav.readers.getsensordata import read_getsensordata_file
from pocketnav.records import ImuLog, Landmarks, Orientation
from pocketnav.validate import code_revision


def segment_offsets_deg(t: np.ndarray, h: np.ndarray, lm: Landmarks) -> np.ndarray:
    """Per straight segment (>= 3 m, coherent heading): direction - mean heading, deg, less
    the walk's mean (:func:`pocketnav.imu.handheld.segment_heading_offsets`)."""
    o = np.unwrap(np.angle(segment_heading_offsets(Orientation(t, h), lm)))
    return np.degrees(o - o.mean()) if len(o) else o


def still_gyro(imu: ImuLog, t_end_s: float, acc_sd: float = 0.15, gyr_sd: float = 0.06
               ) -> tuple[int, float, float]:
    """The still 1 s blocks before ``t_end_s`` (non-overlapping, trailing), the norm of the mean
    gyro over them (deg/s) and that norm over its standard error (the blocks' spread / sqrt n)."""
    t, w = imu.t_s, imu.gyr_b_radps
    assert w is not None
    n = max(int(round(1.0 / float(np.median(np.diff(t))))), 2)
    blocks, i = [], n - 1
    a = np.linalg.norm(imu.acc_b_mps2, axis=1)
    while i < len(t) and t[i] <= t_end_s:
        sl = slice(i - n + 1, i + 1)
        if a[sl].std() < acc_sd and w[sl].std(axis=0).max() < gyr_sd:
            blocks.append(w[sl].mean(axis=0))
            i += n
        else:
            i += 1
    if len(blocks) < 2:
        return len(blocks), float("nan"), float("nan")
    b = np.array(blocks)
    m = float(np.linalg.norm(b.mean(axis=0)))
    se = float(np.linalg.norm(b.std(axis=0, ddof=1))) / np.sqrt(len(b))
    return len(b), float(np.degrees(m)), m / se


def check(path: Path, bias_dps: float) -> dict[str, object]:
    s = read_getsensordata_file(path)
    o, imu, lm = s.orientation, s.imu, s.landmarks
    if o is None or imu is None or lm is None or len(lm) < 2:
        return {"note": "no orientation, IMU or landmarks"}
    t0 = float(lm.t_s[0])
    yaw = np.unwrap(o.yaw_rad)
    raw = gyro_heading(imu, o, o.t_s, t0, float("inf"), float("inf"))  # no bias, no hand-over
    free = gyro_heading(imu, o, o.t_s, t0, bias_dps, float("inf"))  # the bias, no hand-over
    h = gyro_heading(imu, o, o.t_s, t0, bias_dps)
    if raw is None or free is None or h is None:
        return {"note": "no gyroscope or no rotation vector"}
    wv = vertical_rate(imu)
    g = np.interp(o.t_s, imu.t_s, np.concatenate(
        [[0.0], np.cumsum(0.5 * (wv[1:] + wv[:-1]) * np.diff(imu.t_s))]))
    n = int(round(1.0 / float(np.median(np.diff(o.t_s)))))
    dy = yaw[n:] - yaw[:-n]
    turn = np.abs(dy) > 0.3
    res: dict[str, object] = {}
    for name, x in (("attitude_gyro", raw), ("rate_about_gravity", g)):
        dx = (x[n:] - x[:-n])[turn]
        res[f"{name}_slope"] = float(np.polyfit(dy[turn], dx, 1)[0])
        res[f"{name}_corr"] = float(np.corrcoef(dy[turn], dx)[0, 1])
    oy, og = segment_offsets_deg(o.t_s, yaw, lm), segment_offsets_deg(o.t_s, h, lm)
    of = segment_offsets_deg(o.t_s, free, lm)
    inside = (o.t_s >= lm.t_s[0]) & (o.t_s <= lm.t_s[-1])
    # the 40 s before the start where the phone is not being handled: its y axis more than 26 deg
    # from the vertical (|R_zy| < 0.9), its screen up (R_zz > 0.1), the gyro norm below 1 rad/s
    qx, qy, qz = o.quat_xyz.T  # type: ignore[union-attr]
    qw = np.sqrt(np.clip(1.0 - qx * qx - qy * qy - qz * qz, 0.0, None))
    r_zy, r_zz = 2.0 * (qy * qz + qx * qw), 1.0 - 2.0 * (qx * qx + qy * qy)
    gn = np.interp(o.t_s, imu.t_s, np.linalg.norm(imu.gyr_b_radps, axis=1))  # type: ignore[arg-type]
    pre = (o.t_s > t0 - 40.0) & (o.t_s <= t0) & (np.abs(r_zy) < 0.9) & (r_zz > 0.1) & (gn < 1.0)
    drift = np.unwrap(yaw - raw)
    nb, still_dps, still_ratio = still_gyro(imu, t0)
    res.update({"still_blocks": nb, "still_gyro_dps": still_dps, "still_ratio": still_ratio})
    res.update({"segments": len(oy), "yaw_offset_rms_deg": float(np.sqrt(np.mean(oy ** 2))),
                "gyro_offset_rms_deg": float(np.sqrt(np.mean(og ** 2))),
                "gyro_no_handover_offset_rms_deg": float(np.sqrt(np.mean(of ** 2))),
                "drift_dps": float(np.degrees(np.polyfit(o.t_s[inside], drift[inside], 1)[0])),
                "pre_start_drift_dps": float(np.degrees(np.polyfit(o.t_s[pre], drift[pre], 1)[0]))
                if pre.sum() > 50 else None})
    return res


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--bias-dps", type=float, default=1.0)
    a = ap.parse_args(argv)
    files = sorted((a.data / "logfiles").glob("*.txt"))
    per = {p.stem: check(p, a.bias_dps) for p in files}
    print("logfile | attitude-gyro slope / corr | rate-about-gravity slope / corr | "
          "segment offset RMS yaw -> gyro without / with the hand-over (deg) | drift in the walk / "
          "before it (deg/s) | still seconds before it: blocks, mean gyro (deg/s), / its SE")
    pooled: dict[str, list[float]] = {"yaw": [], "gyro_no_handover": [], "gyro": []}
    for name, r in per.items():
        if "note" in r:
            print(f"{name} | {r['note']}")
            continue
        print(f"{name} | {r['attitude_gyro_slope']:.2f} / {r['attitude_gyro_corr']:.2f} | "
              f"{r['rate_about_gravity_slope']:.2f} / {r['rate_about_gravity_corr']:.2f} | "
              f"{r['yaw_offset_rms_deg']:.1f} -> {r['gyro_no_handover_offset_rms_deg']:.1f} / "
              f"{r['gyro_offset_rms_deg']:.1f} | "
              f"{r['drift_dps']:+.2f} / {r['pre_start_drift_dps'] or float('nan'):+.2f} | "
              f"{r['still_blocks']}, {r['still_gyro_dps']:.2f}, {r['still_ratio']:.1f}")
        for k in pooled:
            n_seg = r["segments"]
            assert isinstance(n_seg, int)
            pooled[k] += [float(r[f"{k}_offset_rms_deg"]) ** 2] * n_seg  # type: ignore[arg-type]
    summary = {k: float(np.sqrt(np.mean(v))) for k, v in pooled.items() if v}
    print("pooled segment offset RMS (deg):", {k: round(v, 1) for k, v in summary.items()})
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "gyro_heading_check.json").write_text(json.dumps({
        "version": __version__, "commit": code_revision()["git_commit"],
        "bias_dps": a.bias_dps, "logfiles": per, "pooled_offset_rms_deg": summary,
        "inputs": {p.stem: file_sha256(p) for p in files}}, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
