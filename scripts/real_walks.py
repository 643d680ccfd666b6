"""The walker and landmark numbers of docs/simulator.md, measured on real walks and on the replica.

Usage: .venv/bin/python scripts/real_walks.py [--data ../shared/data] [--seeds 5] [--json F]

Real walks:
- ipin2023: 38 GetSensorData logfiles with a POSI landmark at every turn (hand-held phone; steps
  from pocketnav.imu.handheld.handheld_steps, heading from the phone's fused yaw): landmark spacing,
  speed and cadence between consecutive landmarks, dwells (places pressed twice), pauses, turn
  angles, press timing against the turns, the step-timing reference error
  (pocketnav.sim.walks.landmark_walk_statistics).
- oxford_steps: foot-switch steps of six pocket walks: step-interval variability
  (pocketnav.sim.walks.cadence_variability).
- sp_sw_har: the turns of the walk-turn-walk executions: duration of the TURNING label.
The replica: the same statistics on Paths 1-3 (truth steps and heading) for ``--seeds`` seeds, and
the exact error of its landmark reference against the truth (1 s epochs), to which the step-timing
proxy is compared.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.reference import reference_positions, truth_positions
from pocketnav.sim import REPLICA, load_scenario, simulate_session
from pocketnav.sim.walks import cadence_variability, landmark_walk_statistics

PATHS = ("path1", "path2", "path3")
SEED0 = 20161116


def q(x: Any, ps: tuple[float, ...] = (5, 50, 95)) -> list[float] | None:
    a = np.asarray(x, float)
    a = a[np.isfinite(a)]
    return [round(float(v), 3) for v in np.percentile(a, ps)] if a.size else None


def pool(stats: list[dict[str, Any]], key: str) -> np.ndarray:
    return np.concatenate([np.asarray(s[key]) for s in stats]) if stats else np.zeros(0)


def summary(stats: list[dict[str, Any]]) -> dict[str, Any]:
    v_cv = [np.std(s["segment_speed_mps"]) / np.mean(s["segment_speed_mps"]) for s in stats]
    c_cv = [np.std(s["segment_cadence_hz"]) / np.mean(s["segment_cadence_hz"]) for s in stats]
    kinds = pool(stats, "pause_kind")
    turns = pool(stats, "turn_deg")
    turns = turns[turns >= 10.0]
    dur_min = sum(s["duration_s"] for s in stats) / 60.0
    e = [s["step_timing_error_m"] for s in stats]
    return {
        "n_walks": len(stats),
        "places_per_walk": q([s["n_places"] for s in stats], (0, 50, 100)),
        "segment_length_m_p5_p50_p95_max": q(pool(stats, "segment_length_m"), (5, 50, 95, 100)),
        "segment_speed_mps_p5_p50_p95": q(pool(stats, "segment_speed_mps")),
        "speed_cv_between_landmarks_per_walk_min_med_max": q(v_cv, (0, 50, 100)),
        "cadence_cv_between_landmarks_per_walk_min_med_max": q(c_cv, (0, 50, 100)),
        "dwells_per_walk": round(len(pool(stats, "dwell_s")) / len(stats), 2),
        "dwell_s_p5_p50_p95": q(pool(stats, "dwell_s")),
        "pauses_per_min": round(len(kinds) / dur_min, 3),
        "pause_kinds": {k: int(np.sum(kinds == k)) for k in ("bracketed", "at_press", "mid_segment")},
        "pause_s_p5_p50_p95": q(pool(stats, "pause_s")),
        "turn_deg_ge10_p5_p50_p95": q(turns),
        "turn_deg_ge10_share_by_size": {f"{a}-{b}": round(float(np.mean((turns >= a) & (turns < b))), 3)
                                        for a, b in ((10, 60), (60, 120), (120, 150), (150, 181))},
        "press_offset_s_p5_p50_p95": q(pool(stats, "press_offset_s")),
        "press_offset_s_std": round(float(np.std(pool(stats, "press_offset_s"))), 3),
        "n_press_offsets": int(len(pool(stats, "press_offset_s"))),
        "step_timing_error_m_p90_per_walk_min_med_max": q([np.percentile(x, 90) for x in e if len(x)],
                                                          (0, 50, 100)),
    }


def ipin(root: Path) -> dict[str, Any]:
    from pocketnav.imu.handheld import handheld_steps
    from pocketnav.readers._ipin2023_files import discover, load

    stats = []
    for info in discover(root):
        s = load(info)
        lm = s.landmarks
        steps = handheld_steps(s.imu)["t_s"]
        o = s.orientation
        stats.append(landmark_walk_statistics(lm.t_s, np.column_stack([lm.x_m, lm.y_m]), steps,
                                              None if o is None else o.t_s,
                                              None if o is None else o.yaw_rad))
    return summary(stats)


def oxford(root: Path) -> dict[str, Any]:
    from pocketnav.readers._oxford_steps_files import discover, load

    out = {}
    for info in discover(root):
        c = cadence_variability(load(info).truth_step_t_s)
        if c["n_intervals"]:
            c["acf"] = [round(float(v), 3) for v in c["acf"][:6]]
            c["acf_lag"] = [int(v) for v in c["acf_lag"][:6]]
        out[info.walk_id.split("/")[-1]] = {k: (round(v, 4) if isinstance(v, float) else v)
                                            for k, v in c.items()}
    return out


def sp_sw_har(root: Path) -> dict[str, Any]:
    from pocketnav.readers._sp_sw_har_files import discover, load

    turn_s = []
    for info in discover(root):
        ex = load(info)
        turn_s += [b - a for lab, a, b in ex.segments() if lab == "TURNING" and b - a > 0.3]
    return {"n_turns": len(turn_s), "turning_label_s_p5_p50_p95": q(turn_s)}


def uturn_durations(t_s: np.ndarray, heading_rad: np.ndarray) -> list[float]:
    """Time from 10 % to 90 % of each turn of more than 150 deg within 6 s (truth heading)."""
    h = np.unwrap(heading_rad)
    out = []
    i = 0
    while i < len(t_s):
        j = np.searchsorted(t_s, t_s[i] + 6.0)
        if j >= len(t_s):
            break
        if abs(h[j] - h[i]) > np.radians(150):
            seg = np.abs(h[i:j] - h[i]) / abs(h[j] - h[i])
            t10 = t_s[i + np.argmax(seg >= 0.1)]
            t90 = t_s[i + np.argmax(seg >= 0.9)]
            out.append(float(t90 - t10))
            i = j
        else:
            i += max(1, (j - i) // 4)
    return out


def replica(n_seeds: int) -> dict[str, Any]:
    sc = load_scenario(REPLICA)
    stats, exact, proxy = [], {p: [] for p in PATHS}, {p: [] for p in PATHS}
    uturns: list[float] = []
    for seed in range(SEED0, SEED0 + n_seeds):
        for p in PATHS:
            s = simulate_session(sc, p, seed)
            lm, tr = s.landmarks, s.truth
            st = landmark_walk_statistics(lm.t_s, np.column_stack([lm.x_m, lm.y_m]),
                                          s.truth_steps.t_s, tr.t_s, tr.heading_rad)
            stats.append(st)
            uturns.extend(uturn_durations(tr.t_s, tr.heading_rad))
            te = np.arange(np.ceil(lm.t_s[0]), lm.t_s[-1], 1.0)
            d = reference_positions(lm, te) - truth_positions(tr, te)
            exact[p].append(round(float(np.percentile(np.hypot(d[:, 0], d[:, 1]), 90)), 2))
            proxy[p].append(round(float(np.percentile(st["step_timing_error_m"], 90)), 2))
    out = summary(stats)
    out["cadence_variability"] = {p: cadence_variability(simulate_session(sc, p, SEED0).truth_steps.t_s)
                                  for p in PATHS}
    for c in out["cadence_variability"].values():
        c["acf"] = [round(float(v), 3) for v in c["acf"][:6]]
        c["acf_lag"] = [int(v) for v in c["acf_lag"][:6]]
    out["uturn_10_90_s"] = q(uturns)
    out["reference_vs_truth_p90_m_per_seed"] = exact
    out["step_timing_error_p90_m_per_seed"] = proxy
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[1].parent / "shared" / "data"))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    data = Path(a.data)
    out: dict[str, Any] = {}
    if (data / "ipin2023").is_dir():
        out["ipin2023"] = ipin(data / "ipin2023")
    if (data / "oxford_steps").is_dir():
        out["oxford_steps"] = oxford(data / "oxford_steps")
    if (data / "sp_sw_har").is_dir():
        out["sp_sw_har"] = sp_sw_har(data / "sp_sw_har")
    out["replica"] = replica(a.seeds)
    text = json.dumps(out, indent=1)
    print(text)
    if a.json:
        Path(a.json).write_text(text + "\n")


if __name__ == "__main__":
    main()
