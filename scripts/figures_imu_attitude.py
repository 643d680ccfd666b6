"""Figures and numbers of docs/imu_attitude.md (attitude UKF on the synthetic swinging thigh).

    .venv/bin/python scripts/figures_imu_attitude.py [--out docs/figures]

Uses the synthetic walk of ``tests/test_imu_attitude.py`` (exact truth) with its seed, prints the
numbers quoted in the doc and writes ``imu_attitude_pitch.png`` and ``imu_attitude_yaw_bias.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from pocketnav.imu.attitude import AttitudeConfig, attitude_from_accel, estimate_attitude  # noqa: E402
from test_imu_attitude import DEG, synth_walk  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "figures")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    args.out.mkdir(parents=True, exist_ok=True)
    bias = np.array([0.005, -0.004, 0.003])
    imu, tr = synth_walk(180.0, 7, gaps=[(60.0, 0.4), (120.0, 2.0)], bias_radps=bias)
    cfg = AttitudeConfig()
    att = estimate_attitude(imu, cfg)
    acc = attitude_from_accel(imu)
    settle = att.t_s > att.t_s[0] + 5.0
    rms = lambda e: float(np.sqrt(np.mean((e[settle] / DEG) ** 2)))  # noqa: E731
    print(f"synthetic walk: {len(imu)} samples, {imu.t_s[-1]:.0f} s, gaps 0.4 s at 60 s, 2 s at 120 s")
    print(f"UKF  pitch RMS error {rms(att.pitch_rad - tr['pitch_rad']):.2f} deg, "
          f"roll {rms(att.roll_rad - tr['roll_rad']):.2f} deg")
    print(f"accel-only pitch RMS error {rms(acc.pitch_rad - tr['pitch_rad']):.2f} deg, "
          f"roll {rms(acc.roll_rad - tr['roll_rad']):.2f} deg")
    yaw_err = (att.yaw_unwrapped_rad - tr["yaw_rad"]) / DEG
    raw = np.cumsum(np.r_[0.0, np.diff(imu.t_s)]) * bias[2] / DEG
    print(f"UKF yaw error after {imu.t_s[-1]:.0f} s: {yaw_err[-1]:.1f} deg "
          f"(the true z bias alone integrates to {raw[-1]:.1f} deg)")
    print(f"final bias estimate {np.round(att.bias_radps[-1], 4)} rad/s, truth {bias}")
    print(f"mean NIS {np.nanmean(att.nis):.2f} (3 dof), jitter steps {att.n_jitter}")

    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=False)
    w = (att.t_s > 110) & (att.t_s < 130)
    ax[0].plot(att.t_s[w], tr["pitch_rad"][w] / DEG, "k", lw=2, label="truth")
    ax[0].plot(att.t_s[w], att.pitch_rad[w] / DEG, "C0", label="UKF")
    ax[0].plot(att.t_s[w], acc.pitch_rad[w] / DEG, "C1", lw=0.8, label="accelerometer only")
    ax[0].axvspan(120.0, imu.t_s[np.searchsorted(imu.t_s, 122.0)], color="0.85", label="2 s gap")
    ax[0].set_ylabel("pitch, deg")
    ax[0].legend(loc="upper right", fontsize=8)
    ax[0].set_title("Swinging thigh (synthetic, exact truth): pitch around a 2 s sample gap")
    ax[1].plot(att.t_s, (att.pitch_rad - tr["pitch_rad"]) / DEG, "C0", lw=0.6, label="UKF error")
    ax[1].plot(att.t_s, 3 * np.sqrt(att.var_att_rad2[:, 1]) / DEG, "C0--", lw=0.8, label="+-3 sigma")
    ax[1].plot(att.t_s, -3 * np.sqrt(att.var_att_rad2[:, 1]) / DEG, "C0--", lw=0.8)
    ax[1].set_ylim(-15, 15)
    ax[1].set_xlabel("t, s")
    ax[1].set_ylabel("pitch error, deg")
    ax[1].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    p1 = args.out / "imu_attitude_pitch.png"
    fig.savefig(p1, dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax[0].plot(att.t_s, yaw_err, "C0", label="UKF yaw error")
    ax[0].plot(att.t_s, raw, "C3--", label="true z bias integrated (no estimate)")
    ax[0].fill_between(att.t_s, -3 * np.sqrt(att.var_att_rad2[:, 2]) / DEG,
                       3 * np.sqrt(att.var_att_rad2[:, 2]) / DEG, color="C0", alpha=0.15, label="+-3 sigma")
    ax[0].set_ylabel("yaw error, deg")
    ax[0].legend(fontsize=8, loc="upper left")
    for j, c in enumerate("xyz"):
        ax[1].plot(att.t_s, att.bias_radps[:, j] / DEG, f"C{j}", label=f"b_{c} estimate")
        ax[1].axhline(bias[j] / DEG, color=f"C{j}", ls=":", lw=1)
    ax[1].set_ylabel("gyro bias, deg/s")
    ax[1].set_xlabel("t, s")
    ax[1].legend(fontsize=8, ncol=3)
    ax[0].set_title("Yaw (unobservable) and gyro biases while walking (dotted: truth)")
    fig.tight_layout()
    p2 = args.out / "imu_attitude_yaw_bias.png"
    fig.savefig(p2, dpi=110)
    plt.close(fig)
    print(f"wrote {p1} and {p2}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
