"""Replica study of the map-aware methods (issue 19, docs/map_aware.md): five seeds.

Runs ``pocketnav demo --map-aware`` (:func:`pocketnav.demo.run_demo` with ``map_aware=True``) for
the replica's seed and the next four, and per path reports ``pf-smart-pl`` and
``ekf-smart-pl-tc-rts-map`` against ``ekf-smart-pl-tc`` / ``ekf-smart-pl-tc-rts`` (RMSE and p90
against truth and against the landmark reference) and the wall crossings of every track (exact
segment crossings of the 1 s track polyline with the plan's walls). With ``--before DIR`` (a
``scripts/seeds.py --work`` folder of the default demo) it also checks that every method the
default demo runs has the same numbers in the map-aware run.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/map_aware_study.py --out OUT [--before DIR]

writes ``OUT/map_aware_study.json`` and prints the tables. With ``--rerun-pf DIR`` (the ``OUT``
of an earlier run) it runs no demo: it re-runs only ``pf-smart-pl`` on DIR's simulated sessions
with DIR's model files (the particle filter changed, nothing else did) and reads every other
method's tracks and numbers from DIR.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from pocketnav import __version__
from pocketnav.demo import floor_of, run_demo
from pocketnav.report import paper
from pocketnav.sim import REPLICA, load_scenario
from pocketnav.walkable import from_session_plan

PATHS = ("path1", "path2", "path3")
SHOWN = ("ekf-smart-pl-tc", "pf-smart-pl", "ekf-smart-pl-tc-rts", "ekf-smart-pl-tc-rts-map")


def _stats(res: dict, path: str, m: str, truth: bool) -> dict:
    r = res["paths"][path]
    key = "methods_vs_truth" if truth else "methods"
    return (r.get(key, {}).get(m) or r.get("beyond_paper", {}).get(key, {}).get(m) or {})


def _rerun_pf(d: Path) -> dict:
    """``pf-smart-pl`` on the sessions of the demo folder ``d`` with its model: per path the
    numbers the study reads (``--rerun-pf``)."""
    from pocketnav.fusion.methods import run_methods
    from pocketnav.model import load_model
    from pocketnav.pipeline import evaluate_run
    from pocketnav.session import read_session

    model = load_model(d / "model.json")
    got = {}
    for p in PATHS:
        s = read_session(d / "sessions" / p)
        r = run_methods(s, model, ["pf-smart-pl"], model.fusion)
        res = {"paths": {p: evaluate_run(s, r)}}
        space = from_session_plan(s.meta.get("floor_plan"))
        assert space is not None
        got[p] = {"truth": _stats(res, p, "pf-smart-pl", True),
                  "ref": _stats(res, p, "pf-smart-pl", False),
                  "wall_crossings": space.wall_crossings(r.tracks["pf-smart-pl"].xy_m)}
    return got


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5)
    ap.add_argument("--out", required=True)
    ap.add_argument("--before", default=None)
    ap.add_argument("--rerun-pf", default=None, help="an earlier OUT: re-run pf-smart-pl only")
    args = ap.parse_args(argv)
    scen = load_scenario(REPLICA)
    space = from_session_plan(floor_of(scen))
    assert space is not None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows: dict = {}
    same: dict = {}
    for i in range(args.n):
        seed = scen.seed + i
        if args.rerun_pf:
            d = Path(args.rerun_pf) / f"seed{seed}"
            res = json.loads((d / "results.json").read_text())
            pf = _rerun_pf(d)
        else:
            d = out / f"seed{seed}"
            res = run_demo(d, seed=seed, progress=False, echo=None, force=True, map_aware=True)
        for p in PATHS:
            for m in SHOWN:
                if args.rerun_pf and m == "pf-smart-pl":
                    rows.setdefault(p, {}).setdefault(m, []).append({"seed": seed, **pf[p]})
                    continue
                lines = [ln for ln in (d / p / f"track_{m}.csv").read_text().splitlines()
                         if not ln.startswith("#")]
                tr = np.genfromtxt(lines, delimiter=",", names=True)
                rows.setdefault(p, {}).setdefault(m, []).append({
                    "seed": seed, "truth": _stats(res, p, m, True), "ref": _stats(res, p, m, False),
                    "wall_crossings": space.wall_crossings(np.column_stack([tr["x_m"], tr["y_m"]]))})
        if args.before:
            b = json.loads((Path(args.before) / f"seed{seed}" / "results.json").read_text())
            diff = []
            for p in PATHS:
                for key in ("methods", "methods_vs_truth"):
                    for src in (b["paths"][p], b["paths"][p].get("beyond_paper", {})):
                        for m, st in src.get(key, {}).items():
                            new = _stats(res, p, m, key == "methods_vs_truth")
                            if new != st:
                                diff.append(f"{p}/{key}/{m}")
            same[str(seed)] = diff
        print(f"seed {seed} done", file=sys.stderr)
    lines = ["| path | method | RMSE truth (m) | p90 truth (m) | p90 reference (m) | paper p90 (m) "
             "| wall crossings (sum of 5 seeds) |", "|---|---|---|---|---|---|---|"]
    summary: dict = {}
    for p in PATHS:
        for m in SHOWN:
            r = rows[p][m]
            def f(k: str, w: str, r: list = r) -> np.ndarray:
                return np.array([x[w][k] for x in r], float)

            s = {"rmse_truth_m": [float(f("rmse_m", "truth").mean()), float(f("rmse_m", "truth").std())],
                 "p90_truth_m": [float(f("p90_m", "truth").mean()), float(f("p90_m", "truth").std())],
                 "p90_ref_m": [float(f("p90_m", "ref").mean()), float(f("p90_m", "ref").std())],
                 "wall_crossings": int(sum(x["wall_crossings"] for x in r))}
            summary.setdefault(p, {})[m] = s
            lines.append(f"| {p} | {m} | {s['rmse_truth_m'][0]:.2f} ± {s['rmse_truth_m'][1]:.2f} | "
                         f"{s['p90_truth_m'][0]:.2f} ± {s['p90_truth_m'][1]:.2f} | "
                         f"{s['p90_ref_m'][0]:.2f} ± {s['p90_ref_m'][1]:.2f} | "
                         f"{paper.EKF_SMART_P90_M[p]} | {s['wall_crossings']} |")
    doc = {"version": __version__, "seeds": [scen.seed + i for i in range(args.n)],
           "scenario_sha256": scen.sha256, "summary": summary, "per_seed": rows,
           "rerun_pf_from": args.rerun_pf,
           "existing_methods_changed": same if args.before else None}
    (out / "map_aware_study.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print("\n".join(lines))
    if args.before:
        print("existing methods changed:", {k: v for k, v in same.items() if v} or "none")
    return 0


if __name__ == "__main__":
    sys.exit(main())
