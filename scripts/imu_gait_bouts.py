"""Steps only inside gait bouts (issue 18): ``.venv/bin/python scripts/imu_gait_bouts.py``.

Chooses the two thresholds of :func:`pocketnav.imu.steps.gait_bouts`
(``ImuConfig.gait_bout_min_cycles`` x ``ImuConfig.gait_bout_edge_max_rel``) leave-subject-out on
``sp_sw_har`` and checks them leave-walk-out on ``oxford_steps``:

1. ``sp_sw_har``: for every grid point, the executions that pass the step checks
   (:func:`pocketnav.datasets.sp_sw_har.step_checks`: steps in every WALKING segment, cadence,
   none while SEATED) per placement, and the steps that fall where the labels say there is no gait
   (SEATED, STANDING_UP, SITTING_DOWN; TURNING is walking). An execution scores ``100 * pass -
   (those steps)``; :func:`pocketnav.imu.cv.plateau_leave_group_out` picks each held-out subject's
   point on the other subjects. The attitude filter runs once per execution
   (:func:`pocketnav.imu.gait.detect_steps` is re-run on its pitch per point).
2. ``oxford_steps``: with the bout rule off and at the default, for the sign the default chain
   gives and for the sign of a 0.5 s held seated posture (``seated_min_s = 0.5``: the sign the
   impact cue and the step phase agree on for the two back walks, ``imu_sign_cues.py
   --seated-hold``): each walk's count, error, error with the step thresholds chosen
   leave-walk-out (:func:`pocketnav.datasets.oxford_steps.validate`), our steps more than 0.3 s
   outside the foot-switch span, and ours minus the truth in the first / last 10 s of the log;
   and whether the strict xfail's assertion (every seated-signed walk's impact cue agrees, at
   least three of them) holds.

Everything is computed here; docs/imu.md quotes this script's output.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
from collections import Counter
from pathlib import Path

import numpy as np

from pocketnav.datasets import oxford_steps, sp_sw_har
from pocketnav.imu import ImuConfig, estimate_placement, run_imu
from pocketnav.imu.cv import plateau_leave_group_out
from pocketnav.imu.gait import detect_steps
from pocketnav.imu.placement import lowpass
from pocketnav.imu.steps import cycles_to_steps

REPO = Path(__file__).resolve().parents[1]
OFF = 1e9
"""``gait_bout_edge_max_rel`` that drops no cycle (the rule off)."""
GRID = tuple(itertools.product((1, 2, 3), (1.5, 2.0, 2.5, 3.0, 4.0, 5.0, OFF)))
NO_GAIT = ("SEATED", "STANDING_UP", "SITTING_DOWN")


def _cfg(base: ImuConfig, n: int, rel: float) -> ImuConfig:
    return dataclasses.replace(base, gait_bout_min_cycles=n, gait_bout_edge_max_rel=rel)


def _name(g: tuple[int, float]) -> str:
    return f"min {g[0]}, edge {'off' if g[1] >= OFF else f'{g[1]:g}'}"


def sp_grid(root: Path) -> None:
    base = ImuConfig()
    score: list[list[float]] = []
    groups: list[str] = []
    per: list[Counter[str]] = [Counter() for _ in GRID]
    for info in sp_sw_har.discover(root):
        ex = sp_sw_har.load(info)
        res = run_imu(ex.imu, (0.0, 0.0, 0.0), config=base)
        t, p = ex.imu.t_s, res.attitude.pitch_rad
        lp = lowpass(t, p, base.pitch_lowpass_hz)
        row = []
        for k, (n, rel) in enumerate(GRID):
            cyc = detect_steps(t, p, res.still, _cfg(base, n, rel), lp)[0]
            ok = bool(sp_sw_har.step_checks(ex, cyc)["_walk_ok"])
            ts = cycles_to_steps(cyc).t_s
            bad = sum(int(np.sum((ts >= a) & (ts < b))) for lab, a, b in ex.segments() if lab in NO_GAIT)
            walk = sum(int(np.sum((ts >= a) & (ts < b))) for lab, a, b in ex.segments()
                       if lab in ("WALKING", "TURNING"))
            per[k].update({f"pass {info.placement}": ok, "no-gait steps": bad, "gait steps": walk})
            row.append(100.0 * ok - bad)
        score.append(row)
        groups.append(info.subject)
    print("sp_sw_har per grid point: passes per placement, steps in WALKING+TURNING, steps in "
          f"{'/'.join(NO_GAIT)}, summed score")
    for k, g in enumerate(GRID):
        c = per[k]
        passes = ", ".join(f"{pl} {c[f'pass {pl}']}" for pl in sp_sw_har.PLACEMENTS)
        print(f"  {_name(g):<22} {passes}; gait {c['gait steps']}, no-gait {c['no-gait steps']}; "
              f"score {sum(r[k] for r in score):.0f}")
    chosen = plateau_leave_group_out(score, groups)
    by_subject = dict(zip(groups, chosen, strict=True))
    print("leave-subject-out choice per held-out subject:",
          ", ".join(f"{s}: {_name(GRID[c])}" for s, c in sorted(by_subject.items())))
    held = [score[u][c] for u, c in enumerate(chosen)]
    print(f"held out: {sum(h > 50 for h in held)}/{len(held)} pass, no-gait steps "
          f"{sum(100.0 * (h > 50) - h for h in held):.0f}")
    tot = np.sum(score, axis=0)
    best = np.flatnonzero(tot == tot.max())
    print(f"all data (middle of the best): {_name(GRID[int(best[(best.size - 1) // 2])])} (the default is {_name((ImuConfig().gait_bout_min_cycles, ImuConfig().gait_bout_edge_max_rel))})")


def oxford(root: Path) -> None:
    base = ImuConfig()
    cases = {"handling sign": base, "0.5 s held seated sign": dataclasses.replace(base, seated_min_s=0.5)}
    for label, sign_cfg in cases.items():
        print(f"\noxford_steps, {label}: steps/truth, error, leave-walk-out error; outside the "
              "foot-switch span, first / last 10 s; bouts off -> default")
        runs = {}
        for tag, c in (("off", dataclasses.replace(sign_cfg, gait_bout_min_cycles=1, gait_bout_edge_max_rel=OFF)),
                       ("on", sign_cfg)):
            runs[tag] = (c, oxford_steps.validate(root, c)["units"])
        for wi in oxford_steps.discover(root):
            walk = oxford_steps.load(wi)
            tt, t = walk.truth_step_t_s, walk.imu.t_s
            cells = []
            left = ""
            for c, units in runs.values():
                u = units[wi.walk_id]
                res = run_imu(walk.imu, (0.0, 0.0, 0.0), config=c)
                ts = np.asarray(res.steps.t_s)
                cy = res.cycles
                amp = np.degrees(cy.delta_pitch_rad)
                far = np.flatnonzero((cy.t_max_s < tt[0] - 0.3) | (cy.t_max_s > tt[-1] + 0.3))
                left = (f"; cycles outside the span (max at s after the log's start: amplitude, median "
                        f"{np.median(amp):.1f} deg): "
                        + ", ".join(f"{cy.t_max_s[k] - t[0]:.2f}: {amp[k]:.1f}" for k in far))
                out = int(np.sum((ts < tt[0] - 0.3) | (ts > tt[-1] + 0.3)))
                first = int(np.sum(ts < t[0] + 10.0) - np.sum(tt < t[0] + 10.0))
                last = int(np.sum(ts > t[-1] - 10.0) - np.sum(tt > t[-1] - 10.0))
                cells.append(f"{u['n_steps']}/{u['n_true_steps']} {u['count_error']:+.2%} "
                             f"(lwo {u['leave_walk_out']['count_error']:+.2%}); out {out}, {first:+d} / {last:+d}")
            print(f"  {wi.walk_id.split('/')[-1]:<36} " + " -> ".join(cells) + left)
        pls = [estimate_placement(oxford_steps.load(w).imu, sign_cfg) for w in oxford_steps.discover(root)]
        seated = [p for p in pls if p.sign_cue == "seated"]
        print(f"  seated-signed walks {len(seated)}, impact cue agrees on all: "
              f"{len(seated) >= 3 and all(p.impact_sign_agrees for p in seated)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=(REPO / ".." / "shared" / "data").resolve())
    ap.add_argument("--oxford-only", action="store_true", help="part 2 only")
    ap.add_argument("--sp-only", action="store_true", help="part 1 only")
    a = ap.parse_args()
    if not a.oxford_only:
        sp_grid(a.data / "sp_sw_har")
    if not a.sp_only:
        oxford(a.data / "oxford_steps")


if __name__ == "__main__":
    main()
