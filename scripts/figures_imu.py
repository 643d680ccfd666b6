"""Figures and numbers of docs/imu.md: run ``.venv/bin/python scripts/figures_imu.py``.

Writes ``docs/figures/imu_*.png`` and prints every number quoted in docs/imu.md (simulated replica
with its own seed; real data from ``../shared/data``). Options: ``--data DIR`` (shared data folder),
``--out DIR`` (figures folder).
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

from pocketnav.imu import fit_step_model_report, run_imu, start_pose_of  # noqa: E402
from pocketnav.imu.pdr import HEADING_WINDOW_S, centred_mean  # noqa: E402
from pocketnav.imu.placement import lowpass  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def replica_numbers(out: Path) -> dict:
    from pocketnav.session import read_session
    from pocketnav.sim import REPLICA, load_scenario, simulate

    tmp = Path(tempfile.mkdtemp(prefix="pocketnav-imu-fig-"))
    simulate(load_scenario(REPLICA), tmp)
    ss = {p.name: read_session(p) for p in sorted(tmp.iterdir()) if p.is_dir()}
    model, rep = fit_step_model_report([ss["calibration"]])
    res = {n: run_imu(s.imu, start_pose_of(s), model) for n, s in ss.items()}
    nums: dict = {"step_model": model.to_dict(), "fit_rms_residual_m": rep["rms_residual_m"],
                  "fit_n_segments": rep["n_segments"], "paths": {}}
    fig_h, ax_h = plt.subplots(figsize=(8, 4))
    for n, s in ss.items():
        r = res[n]
        tr = s.truth
        true_len = float(np.sum(np.hypot(*np.diff(tr.xy_m, axis=0).T)))
        pt = np.interp(s.imu.t_s, tr.t_s, tr.extra["pitch_rad"])
        e = r.attitude.pitch_rad - pt
        rows = r.track.extra["is_step"] == 1
        t = r.track.t_s[rows]
        herr = np.unwrap(r.track.heading_rad[rows]) - centred_mean(
            tr.t_s, np.unwrap(tr.heading_rad), t, HEADING_WINDOW_S)
        herr = np.unwrap(herr - herr[0])
        drift = np.interp(t, tr.t_s, tr.extra["heading_drift_rad"])
        drift = drift - drift[0]
        end_err = float(np.hypot(*(r.track.xy_m[-1] - tr.xy_m[-1])))
        nums["paths"][n] = {
            "n_steps": len(r.steps), "n_true_steps": len(s.truth_steps),
            "step_count_error": (len(r.steps) - len(s.truth_steps)) / len(s.truth_steps),
            "distance_m": r.distance_m, "true_length_m": true_len,
            "distance_error": r.distance_m / true_len - 1,
            "pitch_rms_deg": float(np.degrees(np.sqrt(np.mean(e**2)))),
            "pitch_offset_deg": float(np.degrees(np.mean(e))),
            "pitch_err_std_deg": float(np.degrees(np.std(e))),
            "heading_err_end_deg": float(np.degrees(herr[-1])),
            "true_gyro_drift_end_deg": float(np.degrees(drift[-1])),
            "heading_minus_drift_rms_deg": float(np.degrees(np.sqrt(np.mean((herr - drift) ** 2)))),
            "end_position_error_m": end_err,
            "placement": s.meta.get("simulated", {}).get("placement"),
            "sign_cue": r.placement.sign_cue,
        }
        (ln,) = ax_h.plot(t - t[0], np.degrees(herr), label=f"{n}: PDR heading error")
        ax_h.plot(t - t[0], np.degrees(drift), "--", color=ln.get_color(), label=f"{n}: true gyro drift")
    ax_h.set_xlabel("time since first step, s")
    ax_h.set_ylabel("deg")
    ax_h.set_title("Heading error of the PDR vs the simulator's integrated gyro error (replica)")
    ax_h.legend(fontsize=7, ncol=2)
    fig_h.tight_layout()
    fig_h.savefig(out / "imu_heading_drift.png", dpi=110)

    # pitch vs truth (path1, 12 s of walking)
    s, r = ss["path1"], res["path1"]
    t0 = s.imu.t_s[0] + 60.0
    m = (s.imu.t_s >= t0) & (s.imu.t_s < t0 + 12.0)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.plot(s.imu.t_s[m] - t0, np.degrees(np.interp(s.imu.t_s[m], s.truth.t_s, s.truth.extra["pitch_rad"])),
            "k", lw=2, label="truth (simulator)")
    ax.plot(s.imu.t_s[m] - t0, np.degrees(r.attitude.pitch_rad[m]), "C0", label="UKF thigh pitch")
    c = r.cycles
    cm = (c.t_max_s >= t0) & (c.t_max_s < t0 + 12)
    pl = lowpass(s.imu.t_s, r.attitude.pitch_rad, r.config.pitch_lowpass_hz)
    ax.plot(c.t_max_s[cm] - t0, np.degrees(pl[c.i_max[cm]]), "rv", label="detected maxima (steps)")
    ax.plot(c.t_min_s[cm] - t0, np.degrees(pl[c.i_min[cm]]), "g^", label="cycle minima (other foot)")
    ts = s.truth_steps.t_s
    tm = (ts >= t0) & (ts < t0 + 12)
    for x in ts[tm]:
        ax.axvline(x - t0, color="0.8", lw=0.8, zorder=0)
    ax.set_xlabel("s")
    ax.set_ylabel("thigh pitch, deg")
    ax.set_title("Thigh pitch on the simulated replica (path1); grey: true steps of both feet")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(out / "imu_pitch_vs_truth.png", dpi=110)

    # PDR track vs truth
    fig, axs = plt.subplots(1, 3, figsize=(12, 4.2))
    for ax, n in zip(axs, ("path1", "path2", "path3"), strict=True):
        s, r = ss[n], res[n]
        ax.plot(s.truth.x_m, s.truth.y_m, "k", lw=1.5, label="truth")
        ax.plot(r.track.x_m, r.track.y_m, "C1", lw=1, label="PDR (imu)")
        ax.plot(*r.track.xy_m[0], "go")
        ax.set_aspect("equal")
        ax.set_title(f"{n}: {nums['paths'][n]['true_length_m']:.0f} m, end error "
                     f"{nums['paths'][n]['end_position_error_m']:.1f} m", fontsize=9)
        ax.set_xlabel("x_m")
    axs[0].set_ylabel("y_m")
    axs[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "imu_pdr_replica.png", dpi=110)
    plt.close("all")
    return nums


def oxford_numbers(root: Path, out: Path) -> dict:
    from pocketnav.datasets import oxford_steps

    r = oxford_steps.validate(root)
    names = list(r["units"])
    fig, ax = plt.subplots(figsize=(8, 3.5))
    x = np.arange(len(names))
    ax.bar(x - 0.2, [r["units"][k]["n_true_steps"] for k in names], 0.4, label="foot switches (truth)")
    ax.bar(x + 0.2, [r["units"][k]["n_steps"] for k in names], 0.4, label="pitch-cycle steps (ours)")
    # "Pixel_Jamie_Hard_BackPocket_1" -> "Pixel Jamie\nBackPocket_1": the walks' names side by side
    ax.set_xticks(x, ["{0} {1}\n{3}".format(*k.split("/")[-1].split("_", 3)) for k in names],
                  fontsize=7)
    ax.set_ylabel("steps (both feet)")
    ax.set_title("oxford_steps: step counts, accelerometer only (front and back pockets)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "imu_oxford_counts.png", dpi=110)
    plt.close(fig)
    return r


def sp_sw_har_numbers(root: Path, out: Path) -> dict:
    from pocketnav.datasets import sp_sw_har

    r = sp_sw_har.validate(root)
    infos = sp_sw_har.discover(root)
    fig, axs = plt.subplots(4, 1, figsize=(9, 10))
    colors = {"WALKING": "C2", "TURNING": "C3", "SEATED": "0.6", "STANDING_UP": "C0", "SITTING_DOWN": "C4"}
    for ax, pl in zip(axs, sp_sw_har.PLACEMENTS, strict=True):
        info = next(i for i in infos if i.placement == pl)
        ex = sp_sw_har.load(info)
        res = run_imu(ex.imu, (0.0, 0.0, 0.0))
        t0 = ex.imu.t_s[0]
        for lab, a, b in ex.segments():
            ax.axvspan(a - t0, b - t0, color=colors[lab], alpha=0.15, lw=0)
            ax.text(a - t0 + 0.05, 0.92, lab.lower(), transform=ax.get_xaxis_transform(), fontsize=6)
        ax.plot(ex.imu.t_s - t0, np.degrees(res.attitude.pitch_rad), "k", lw=1)
        p = np.degrees(np.interp(res.steps.t_s, ex.imu.t_s, res.attitude.pitch_rad))
        ax.plot(res.steps.t_s - t0, p, "rv", label="steps (both feet)")
        u = r["units"][info.execution_id]
        ax.set_title(f"{info.execution_id} ({pl}): cadence {u['cadence_walking_steps_per_s']:.2f} steps/s, "
                     f"turns {', '.join(f'{d:.0f}' for d in u['turn_heading_change_deg'])} deg, "
                     f"sign cue {res.placement.sign_cue}", fontsize=8)
        ax.set_ylabel("thigh pitch, deg")
    axs[0].legend(fontsize=7, loc="lower right")
    axs[-1].set_xlabel("s")
    fig.tight_layout()
    fig.savefig(out / "imu_sp_sw_har_placements.png", dpi=110)
    plt.close(fig)
    return r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=(REPO / ".." / "shared" / "data").resolve())
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "figures")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"replica": replica_numbers(args.out)}
    if (args.data / "oxford_steps").is_dir():
        ox = oxford_numbers(args.data / "oxford_steps", args.out)
        doc["oxford_steps"] = {"units": ox["units"], "summary": ox["summary"]}
    if (args.data / "sp_sw_har").is_dir():
        sp = sp_sw_har_numbers(args.data / "sp_sw_har", args.out)
        cues: dict = {}
        for u in sp["units"].values():
            c = cues.setdefault(u["placement"], {"n": 0, "seated_cue": 0, "gait_agrees": 0})
            c["n"] += 1
            if u.get("sign_cue") == "seated":
                c["seated_cue"] += 1
                c["gait_agrees"] += bool(u.get("gait_sign_agrees"))
        fails = {k: {kk: u.get(kk) for kk in ("placement", "cadence_walking_steps_per_s",
                                                "steps_per_walking_segment", "turn_heading_change_deg")}
                 for k, u in sp["units"].items() if not u["pass"]}
        doc["sp_sw_har"] = {"summary": sp["summary"], "sign_cues": cues, "failures": fails}
    print(json.dumps(doc, indent=1, default=float))


if __name__ == "__main__":
    main()
