"""Figures and numbers of docs/imu_attitude.md (attitude UKF on the synthetic swinging thigh).

    .venv/bin/python scripts/figures_imu_attitude.py [--out docs/figures]

Uses the synthetic walk of ``tests/imu/test_attitude.py`` (exact truth) with its seed, prints the
numbers quoted in the doc and writes ``imu_attitude_pitch.png``; ``imu_attitude_yaw_bias.png`` is
from the simulated paper replica (path1, the scenario's own seed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "imu"))

from test_attitude import DEG, synth_walk  # noqa: E402

from pocketnav.imu.attitude import AttitudeConfig, attitude_from_accel, estimate_attitude  # noqa: E402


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

    # replica path1: heading error against the simulator's own gyro drift, biases against truth
    from pocketnav.sim import REPLICA, load_scenario, simulate_session

    sess = simulate_session(load_scenario(REPLICA), "path1", None)
    ra = estimate_attitude(sess.imu, cfg)
    k0 = int(np.searchsorted(ra.t_s, ra.t_s[0] + 5.0))
    err = ra.yaw_unwrapped_rad - np.unwrap(sess.truth.heading_rad)
    err = (err - err[k0]) / DEG
    drift = (sess.truth.extra["heading_drift_rad"] - sess.truth.extra["heading_drift_rad"][k0]) / DEG
    true_b = np.c_[sess.truth.extra["gyr_bias_x_radps"], sess.truth.extra["gyr_bias_y_radps"],
                   sess.truth.extra["gyr_bias_z_radps"]]
    print(f"replica path1: {len(sess.imu)} samples, yaw error at the end {err[-1]:.1f} deg, true gyro "
          f"drift {drift[-1]:.1f} deg; max |bias error| x/z "
          f"{np.abs(ra.bias_radps - true_b)[:, [0, 2]].max():.2e} rad/s; "
          f"{np.mean(ra.bias_learned == 2) * 100:.1f} % of samples learned the biases")
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax[0].plot(ra.t_s, err, "C0", label="UKF yaw error (vs truth heading)")
    ax[0].plot(ra.t_s, drift, "C3--", label="simulator's own gyro drift (heading_drift_rad)")
    ax[0].set_ylabel("deg")
    ax[0].legend(fontsize=8, loc="upper left")
    ax[0].set_title("Simulated replica path1: heading error follows the gyro drift; biases")
    for j, c in enumerate("xyz"):
        ax[1].plot(ra.t_s, ra.bias_radps[:, j] / DEG, f"C{j}", label=f"b_{c} estimate")
        ax[1].plot(ra.t_s, true_b[:, j] / DEG, f"C{j}:", lw=1)
    learned = ra.bias_learned == 2
    ax[1].fill_between(ra.t_s, 0, 1, where=learned, transform=ax[1].get_xaxis_transform(),
                       color="0.8", label="biases learned (still)")
    ax[1].set_ylabel("gyro bias, deg/s (dotted: truth)")
    ax[1].set_xlabel("t, s")
    ax[1].legend(fontsize=8, ncol=4)
    fig.tight_layout()
    p2 = args.out / "imu_attitude_yaw_bias.png"
    fig.savefig(p2, dpi=110)
    plt.close(fig)
    print(f"wrote {p1} and {p2}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
