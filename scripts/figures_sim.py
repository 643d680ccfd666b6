"""Figures and numbers of docs/simulator.md.

Usage: .venv/bin/python scripts/figures_sim.py [--out docs/figures] [--data ../shared/data]

Simulates the replica with its own seed into a temporary folder, then writes
sim_floorplan.png, sim_anchor_hist.png, sim_radio_fit.png, sim_gait.png (with the walking specific
force and the real front pockets apart: the replica's placement) and prints every number the
document quotes (as JSON).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pocketnav.epochs import distinct_anchors_per_epoch, n_epochs  # noqa: E402
from pocketnav.info import summarize  # noqa: E402
from pocketnav.session import read_session  # noqa: E402
from pocketnav.sim import REPLICA, load_scenario, simulate  # noqa: E402
from pocketnav.sim.geometry import build_path  # noqa: E402
from pocketnav.sim.realism import (  # noqa: E402
    gait_statistics,
    radio_statistics,
    real_gait_segments,
    rtt_hku_pairs,
    session_radio_pairs,
    turn_windows,
    walking_windows,
)

PATHS = ("path1", "path2", "path3")


def floorplan(sc, out: Path) -> Path:  # noqa: ANN001
    fig, axes = plt.subplots(2, 2, figsize=(13, 8.5), sharex=True, sharey=True)
    segs = sc.floor.segments_m
    loss = sc.floor.segment_loss_db
    for ax, name in zip(axes.ravel(), ("calibration",) + PATHS, strict=True):
        for (x0, y0, x1, y1), ls in zip(segs, loss, strict=True):
            ax.plot([x0, x1], [y0, y1], color="0.2" if ls >= 6 else "0.65", lw=1.6 if ls >= 6 else 0.8)
        walk = sc.path(name)
        g = build_path(walk.xy_m, sc.walker.turn_radius_m)
        x, y, _ = g.at(np.linspace(0, g.length_m, 4000))
        ax.plot(x, y, color="tab:blue", lw=1.5, label=f"{name} ({g.length_m:.0f} m)")
        lm = walk.xy_m[list(walk.landmarks)]
        ax.plot(lm[:, 0], lm[:, 1], "o", ms=4, mfc="white", mec="tab:blue", label="landmarks")
        ax.plot(*walk.xy_m[0], "g^", ms=9, label="start")
        ax.plot(*walk.xy_m[-1], "rs", ms=7, label="end")
        a = sc.anchor_xy_m
        ax.plot(a[:, 0], a[:, 1], "*", color="tab:red", ms=11, label="anchors")
        for an in sc.anchors:
            ax.annotate(an.id, (an.x_m, an.y_m), xytext=(3, 3), textcoords="offset points", fontsize=7)
        ax.set_aspect("equal")
        ax.set_title(name)
        ax.legend(loc="upper right", fontsize=7, ncol=2)
    for ax in axes[-1]:
        ax.set_xlabel("x (m, east)")
    for ax in axes[:, 0]:
        ax.set_ylabel("y (m, north)")
    fig.suptitle(f"{sc.name}: {sc.floor.area_m2:.0f} m2, {len(sc.anchors)} anchors "
                 "(dark: corridor/outer walls, grey: partitions)")
    fig.tight_layout()
    p = out / "sim_floorplan.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def anchor_hist(sessions, out: Path) -> tuple[Path, dict]:  # noqa: ANN001
    c1, c2 = [], []
    for p in PATHS:
        s = sessions[p]
        t0 = s.t_start_s
        n = n_epochs(t0, s.t_end_s)
        c1.append(distinct_anchors_per_epoch([s.wifi["phone"]], t0, n))
        c2.append(distinct_anchors_per_epoch([s.wifi["phone"], s.wifi["watch"]], t0, n))
    a, b = np.concatenate(c1), np.concatenate(c2)
    m = max(a.max(), b.max()) + 1
    fig, ax = plt.subplots(figsize=(7, 3.8))
    k = np.arange(m)
    ax.bar(k - 0.2, np.bincount(a, minlength=m) / a.size, 0.4, label=f"phone (>=3: {np.mean(a >= 3):.0%})")
    ax.bar(k + 0.2, np.bincount(b, minlength=m) / b.size, 0.4,
           label=f"phone + watch (>=3: {np.mean(b >= 3):.0%})")
    ax.set_xlabel("distinct anchors heard in a 1 s epoch")
    ax.set_ylabel("share of epochs")
    ax.set_title("Replica, paths 1-3 pooled (paper's Figure 4: 44 % / 61 %)")
    ax.legend()
    fig.tight_layout()
    p = out / "sim_anchor_hist.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    meas = {pp: {"phone": len(sessions[pp].wifi["phone"]), "watch": len(sessions[pp].wifi["watch"])}
            for pp in PATHS}
    return p, {"phone_ge3": float(np.mean(a >= 3)), "combined_ge3": float(np.mean(b >= 3)),
               "n_epochs": int(a.size), "measurements": meas,
               "watch_over_phone": {pp: v["watch"] / v["phone"] for pp, v in meas.items()},
               "watch_over_phone_pooled": sum(v["watch"] for v in meas.values())
               / sum(v["phone"] for v in meas.values())}


def radio_fit(sessions, data: Path, out: Path) -> tuple[Path, dict]:  # noqa: ANN001
    res = {}
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), sharey=True)
    sets = [("sim phone (calibration walk)", session_radio_pairs(sessions["calibration"], "phone")),
            ("sim watch (calibration walk)", session_radio_pairs(sessions["calibration"], "watch"))]
    lib = data / "rtt_hku"
    if (lib / "clean_data" / "dataset_Library.csv").is_file():
        sets.append(("real rtt_hku Library", rtt_hku_pairs(lib)))
    for ax, (label, (d, r)) in zip(axes, sets, strict=False):
        st = radio_statistics(d, r)
        res[label] = st
        ax.semilogx(d, r + np.random.default_rng(0).uniform(-0.4, 0.4, len(r)), ".", ms=2, alpha=0.3)  # RSS jittered +-0.4 dB for display only
        dd = np.geomspace(max(d.min(), 0.5), d.max(), 50)
        ax.semilogx(dd, st["p0_dbm"] - 10 * st["alpha"] * np.log10(dd), "r-",
                    label=f"P0 {st['p0_dbm']:.1f} dBm, alpha {st['alpha']:.2f}, sigma {st['sigma_db']:.1f} dB")
        ax.set_title(label)
        ax.set_xlabel("true distance (m)")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("RSS (dBm)")
    fig.tight_layout()
    p = out / "sim_radio_fit.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p, res


def _table(rows: list[dict], key: str) -> list[float] | None:
    v = np.array([x[key] for x in rows], float)
    v = v[np.isfinite(v)]
    if not v.size:
        return None
    return [float(v.min()), float(np.percentile(v, 5)), float(np.median(v)), float(np.percentile(v, 95)),
            float(v.max())]


def gait(sessions, data: Path, out: Path) -> tuple[Path, dict]:  # noqa: ANN001
    """Two like-for-like comparisons: straight walking (real WALKING runs vs simulated 2.5 s
    straight windows) and walking bouts with a turn (real walk-turn-walk vs 7 s around a turn)."""
    sim_runs, sim_turn = [], []
    for pp in PATHS:
        s = sessions[pp]
        sim_runs += [gait_statistics(s.imu.slice_time(a, b)) for a, b in walking_windows(s, 2.5)]
        sim_turn += [gait_statistics(s.imu.slice_time(a, b)) for a, b in turn_windows(s, 7.0)]
    root = data / "sp_sw_har"
    real_runs: list[dict] = []
    real_front: list[dict] = []
    real_bouts: list[dict] = []
    if root.is_dir():
        runs = [(pl, gait_statistics(imu)) for _, pl, imu in real_gait_segments(root, 1.5, "runs")]
        real_runs = [st for _, st in runs]
        real_front = [st for pl, st in runs if pl == "front"]  # the replica's placement
        real_bouts = [gait_statistics(imu) for _, _, imu in real_gait_segments(root, 4.0, "bout")]
    keys = [k for k in sim_runs[0] if k != "duration_s"]
    groups = (("real_runs", real_runs), ("real_runs_front", real_front), ("sim_straight_2.5s", sim_runs),
              ("real_bouts", real_bouts), ("sim_turn_7s", sim_turn))
    summary = {k: {name: _table(rows, k) for name, rows in groups if rows} for k in keys}
    show = ("pitch_ptp_deg", "cadence_steps_per_s", "swing_rate_p99_dps", "gyro_rms_dps",
            "acc_excess_rms_mps2", "psd_share_0_0.5hz", "psd_share_0.5_1.5hz", "psd_share_1.5_3hz",
            "psd_share_3_6hz", "psd_share_6_15hz")
    fig, axes = plt.subplots(2, 5, figsize=(19, 7.5))
    for ax, k in zip(axes.ravel(), show, strict=True):
        used = [(name, rows) for name, rows in groups if rows]
        vals = [np.array([x[k] for x in rows], float) for _, rows in used]
        ax.boxplot([v[np.isfinite(v)] for v in vals], tick_labels=[n for n, _ in used], whis=(0, 100))
        ax.set_title(k)
        ax.tick_params(axis="x", labelsize=7, rotation=20)
    fig.suptitle("Pocket gait statistics, same code on real sp_sw_har and simulated replica walks "
                 "(whiskers: min-max; acc_excess_rms_mps2 = walking |f| - g RMS; the replica's phone "
                 "is in a front pocket)")
    fig.tight_layout()
    p = out / "sim_gait.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p, {name: len(rows) for name, rows in groups} | {"stats": summary}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("docs/figures"))
    ap.add_argument("--data", type=Path, default=Path("../shared/data"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    sc = load_scenario(REPLICA)
    with tempfile.TemporaryDirectory() as d:
        folders = simulate(sc, Path(d))
        sessions = {n: read_session(f) for n, f in folders.items()}
        numbers = {"seed": sc.seed, "summary": {n: summarize(s)["anchors_per_epoch"]
                                                for n, s in sessions.items()}}
        numbers["drift_end_deg"] = {n: float(np.degrees(s.truth.extra["heading_drift_rad"][-1]))
                                    for n, s in sessions.items()}
        numbers["walked_m"] = {n: s.meta["simulated"]["walked_length_m"] for n, s in sessions.items()}
        floorplan(sc, args.out)
        _, numbers["anchors"] = anchor_hist(sessions, args.out)
        _, numbers["radio"] = radio_fit(sessions, args.data, args.out)
        _, numbers["gait"] = gait(sessions, args.data, args.out)
    for n in numbers["summary"].values():
        for g in ("phone", "combined"):
            n[g].pop("hist", None)
    print(json.dumps(numbers, indent=1))


if __name__ == "__main__":
    main()
