"""Issue 18: every pocket. Prints the per-placement tables of docs/imu.md ("Every pocket").

    OMP_NUM_THREADS=1 .venv/bin/python scripts/imu_pockets.py [--data ../shared/data] [--before]
    OMP_NUM_THREADS=1 .venv/bin/python scripts/imu_pockets.py --segments   # re-detection check

Runs ``oxford_steps.validate`` and ``sp_sw_har.validate`` (which hold the leave-walk-out /
leave-subject-out choices of the step thresholds, ``pocketnav.imu.cv``) and prints, per placement:
the passes with the default configuration, the passes with the cross-validated choice, and the
detected pocket. ``--before`` switches the issue-18 adaptation off (``swing_rel_amplitude=0``,
``step_harmonic_min_corr=1``) and uses the old 1.4 steps/s cadence floor: the "before" row.
Also prints the all-data choice of the grid (the defaults in ``pocketnav.imu.config``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from pocketnav.datasets import oxford_steps, sp_sw_har
from pocketnav.imu import ImuConfig
from pocketnav.imu.cv import STEP_GRID


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=str(Path(__file__).resolve().parents[1].parent / "shared" / "data"))
    ap.add_argument("--before", action="store_true")
    ap.add_argument("--segments", action="store_true",
                    help="only the re-detection check: pocket segments of every sp_sw_har execution")
    a = ap.parse_args()
    root = Path(a.data)
    if a.segments:
        _segments(root / "sp_sw_har")
        return
    cfg = ImuConfig(swing_rel_amplitude=0.0, step_harmonic_min_corr=1.0) if a.before else ImuConfig()
    if a.before:
        sp_sw_har.CADENCE_MIN_STEPS_PER_S = 1.4
    ox = oxford_steps.validate(root / "oxford_steps", cfg)
    print("| oxford_steps walk | pocket | detected | truth | ours | error | leave-walk-out error (choice) |")
    print("|---|---|---|---|---|---|---|")
    for wid, u in ox["units"].items():
        lwo = u["leave_walk_out"]
        ch = ", ".join(f"{v:g}" for v in lwo["grid"].values())
        print(f"| {wid.split('/')[-1]} | {u['pocket']} | {u['detected_pocket']['label']} | {u['n_true_steps']} "
              f"| {u['n_steps']} | {100 * u['count_error']:+.2f} % | {100 * lwo['count_error']:+.2f} % ({ch}) |")
    sp = sp_sw_har.validate(root / "sp_sw_har", cfg)
    print("\n| sp_sw_har placement | executions | pass (default) | pass (leave-subject-out) | pocket right "
          "| unknown | pocket right, leave-subject-out | unknown, leave-subject-out |")
    print("|---|---|---|---|---|---|---|---|")
    for pl, s in sp["summary"]["per_placement"].items():
        print(f"| {pl} | {s['n']} | {s['n_pass']} ({100 * s['share_pass']:.1f} %) | "
              f"{s['n_pass_leave_subject_out']} ({100 * s['share_pass_leave_subject_out']:.1f} %) | "
              f"{s['n_pocket_right']} | {s['n_pocket_unknown']} | "
              f"{s.get('n_pocket_right_leave_subject_out', '-')} | "
              f"{s.get('n_pocket_unknown_leave_subject_out', '-')} |")
    print("pocket leave-subject-out:", sp["summary"].get("pocket_leave_subject_out"))
    print("\nfailures:", {k: (u["placement"], u["cadence_walking_steps_per_s"], u["n_steps_seated"])
                          for k, u in sp["units"].items() if not u["pass"]})
    print("pocket wrong / unknown:", {k: (u["placement"], u["detected_pocket"]["label"])
                                    for k, u in sp["units"].items() if not u.get("pocket_right")})
    print("oxford choices:", ox["summary"]["leave_walk_out"]["choices"])
    print("sp_sw_har choices:", sp["summary"]["leave_subject_out"]["choices"])
    if not a.before:
        # the all-data choice: passes on both datasets, then the flatness (imu.cv)
        from pocketnav.imu.cv import STEP_NEIGHBOURS, leave_group_out

        ox_err = _grid_errors(root / "oxford_steps")
        sp_ok = _grid_passes(root / "sp_sw_har")
        passed = [[abs(e) <= oxford_steps.MAX_COUNT_ERROR for e in r] for r in ox_err] + sp_ok
        err = [[abs(e) for e in r] for r in ox_err] + [[np.nan] * len(STEP_GRID)] * len(sp_ok)
        i = leave_group_out(passed + [[False] * len(STEP_GRID)], ["all"] * len(passed) + ["none"],
                            err + [[np.nan] * len(STEP_GRID)], STEP_NEIGHBOURS)[-1]
        print("all-data choice:", STEP_GRID[i])


def _segments(root: Path) -> None:
    """Every execution should be one segment (the phone stays in its pocket) with the pocket the
    whole-log detector names."""
    from pocketnav.imu import run_imu
    from pocketnav.imu.segments import pocket_segments

    counts: dict[int, int] = {}
    odd = []
    for info in sp_sw_har.discover(root):
        ex = sp_sw_har.load(info)
        segs = pocket_segments(ex.imu)
        whole = run_imu(ex.imu, (0.0, 0.0, 0.0)).pocket
        counts[len(segs)] = counts.get(len(segs), 0) + 1
        if len(segs) != 1 or whole is None or segs[0].pocket.label != whole.label:
            odd.append((info.execution_id, [s.pocket.label for s in segs]))
    print("segments per execution:", counts, "differing from the whole-log pocket:", odd)


def _grid_errors(root: Path) -> list[list[float]]:
    from pocketnav.imu import run_imu
    from pocketnav.imu.cv import grid_configs
    from pocketnav.imu.gait import detect_steps
    from pocketnav.imu.steps import cycles_to_steps

    out = []
    for w in oxford_steps.discover(root):
        walk = oxford_steps.load(w)
        res = run_imu(walk.imu, (0.0, 0.0, 0.0))
        n = walk.truth_step_t_s.size
        out.append([(len(cycles_to_steps(detect_steps(walk.imu.t_s, res.attitude.pitch_rad, res.still, g)[0]))
                     - n) / n for g in grid_configs()])
    return out


def _grid_passes(root: Path) -> list[list[bool]]:
    from pocketnav.imu import run_imu
    from pocketnav.imu.cv import grid_configs
    from pocketnav.imu.gait import detect_steps

    out = []
    for info in sp_sw_har.discover(root):
        ex = sp_sw_har.load(info)
        res = run_imu(ex.imu, (0.0, 0.0, 0.0))
        out.append([bool(sp_sw_har.step_checks(ex, detect_steps(ex.imu.t_s, res.attitude.pitch_rad,
                                                                 res.still, g)[0])["_walk_ok"])
                    for g in grid_configs()])
    return out


if __name__ == "__main__":
    main()
