"""Replica study of the map-aware methods (issue 19, docs/map_aware.md): five seeds.

Runs ``pocketnav demo --map-aware`` (:func:`pocketnav.demo.run_demo` with ``map_aware=True``) for
the replica's seed and the next four, and per path reports ``pf-smart-pl``, its smoother
``pf-smart-pl-smooth`` and ``ekf-smart-pl-tc-rts-map`` against ``ekf-smart-pl-tc`` /
``ekf-smart-pl-tc-rts`` (RMSE and p90 against truth and against the landmark reference) and the
wall crossings of every track (exact segment crossings of the 1 s track polyline with the plan's
walls). Then issue 13's must-show per seed and path (:func:`must_show`): p90 against the
reference and against the truth of the best causal method (``pf-smart-pl``), of its smoothed
track and of the paper's EKF-smart, met / not met against the paper's 2.9 / 4.4 / 6.3 m (the
smoothed track: 0.8 x those); seed 20161116 is the calibration seed, the others are held out.
With ``--before DIR`` (a ``scripts/seeds.py --work`` folder of the default demo, or the ``OUT``
of an earlier run of this script) it also checks that every method DIR's results have keeps
the same numbers in the map-aware run.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/map_aware_study.py --out OUT [--before DIR]

writes ``OUT/map_aware_study.json`` and prints the tables. With ``--rerun-pf DIR`` (the ``OUT``
of an earlier run) it runs no demo: it re-runs only the particle-filter methods (``pf-smart-pl``,
``pf-smart-pl-smooth``) on DIR's simulated sessions with DIR's model files (the particle filter
changed, nothing else did) and reads every other method's tracks and numbers from DIR. With
``--choose-lag DIR`` it runs only the particle smoother on DIR's calibration seed (20161116) for
each candidate lag and writes ``OUT/smoother_lag.json`` (:func:`choose_lag`). With
``--explain-misses`` it runs no demo: for each held-out path run of ``OUT``'s study where a
particle track misses its bar it writes where and how (``OUT/misses.json``,
:func:`explain_misses`). With ``--monte-carlo DIR ...`` (demo folders) it runs the particle methods
with several of their own seeds and particle counts (``--pf-seeds``, ``--particles``) and writes
``OUT/monte_carlo.json`` (:func:`monte_carlo`).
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
SHOWN = ("ekf-smart-pl-tc", "pf-smart-pl", "ekf-smart-pl-tc-rts", "ekf-smart-pl-tc-rts-map",
         "pf-smart-pl-smooth")
PF_METHODS = ("pf-smart-pl", "pf-smart-pl-smooth")
CAUSAL, SMOOTHED, PAPERS = "pf-smart-pl", "pf-smart-pl-smooth", "ekf-smart"
SMOOTH_SHARE = 0.8
"""Issue 13's bar for the smoothed track: this share of the paper's p90."""
CALIBRATION_SEED = 20161116
"""The particle filter's settings and the smoother's lag were checked on this seed only; the
others are held out."""


def _stats(res: dict, path: str, m: str, truth: bool) -> dict:
    r = res["paths"][path]
    key = "methods_vs_truth" if truth else "methods"
    return (r.get(key, {}).get(m) or r.get("beyond_paper", {}).get(key, {}).get(m) or {})


def _rerun_pf(d: Path) -> dict:
    """The particle-filter methods (:data:`PF_METHODS`) on the sessions of the demo folder ``d``
    with its model: per path and method the numbers the study reads (``--rerun-pf``)."""
    from pocketnav.fusion.methods import run_methods
    from pocketnav.model import load_model
    from pocketnav.pipeline import evaluate_run
    from pocketnav.session import read_session

    model = load_model(d / "model.json")
    got = {}
    for p in PATHS:
        s = read_session(d / "sessions" / p)
        r = run_methods(s, model, list(PF_METHODS), model.fusion)
        res = {"paths": {p: evaluate_run(s, r)}}
        space = from_session_plan(s.meta.get("floor_plan"))
        assert space is not None
        got[p] = {m: {"truth": _stats(res, p, m, True), "ref": _stats(res, p, m, False),
                      "wall_crossings": space.wall_crossings(r.tracks[m].xy_m)}
                  for m in PF_METHODS}
    return got


def must_show(res_by_seed: dict[int, dict]) -> tuple[list[dict], list[str]]:
    """Issue 13's third must-show, per seed and path: p90 against the landmark reference and
    against the truth of the best causal method (:data:`CAUSAL`), of its smoothed track
    (:data:`SMOOTHED`) and of the paper's own EKF-smart, each with met / not met against the
    paper's p90 (the smoothed track: :data:`SMOOTH_SHARE` of it). ``res_by_seed``: seed -> path ->
    method -> the study's per-seed entry. Returns the rows and the markdown table."""
    rows = []
    lines = ["| seed | path | paper p90 (m) | pf-smart-pl p90 ref / truth (m) | met (<= paper) "
             f"ref / truth | pf-smart-pl-smooth p90 ref / truth (m) | met (<= {SMOOTH_SHARE} x "
             "paper) ref / truth | ekf-smart p90 ref / truth (m) | met (<= paper) ref / truth |",
             "|---|---|---|---|---|---|---|---|---|"]
    for seed, by_path in res_by_seed.items():
        for p in PATHS:
            bar = paper.EKF_SMART_P90_M[p]
            row: dict = {"seed": seed, "held_out": seed != CALIBRATION_SEED, "path": p,
                         "paper_p90_m": bar}
            cells = []
            for m, lim in ((CAUSAL, bar), (SMOOTHED, SMOOTH_SHARE * bar), (PAPERS, bar)):
                e = by_path[p][m]
                ref, tru = float(e["ref"]["p90_m"]), float(e["truth"]["p90_m"])
                row[m] = {"p90_ref_m": ref, "p90_truth_m": tru, "bar_m": lim,
                          "met_vs_ref": ref <= lim, "met_vs_truth": tru <= lim}
                cells += [f"{ref:.2f} / {tru:.2f}", " / ".join(
                    "met" if v <= lim else "**not met**" for v in (ref, tru))]
            rows.append(row)
            tag = "" if row["held_out"] else " (calibration)"
            lines.append(f"| {seed}{tag} | {p} | {bar} | " + " | ".join(cells) + " |")
    return rows, lines


LAGS = (0, 5, 10, 20, 40)
"""Candidate lags of the particle smoother, epochs (``--choose-lag``)."""


def choose_lag(d: Path) -> dict:
    """``pf-smart-pl-smooth`` with each lag of :data:`LAGS` on the calibration seed's sessions
    only (``d`` = ``OUT/seed20161116`` of an earlier run, its model): per lag the p90 against the
    reference and the truth and the wall crossings per path; the choice is the lowest mean p90
    against the reference over the paths."""
    from pocketnav.fusion.methods import prepare_inputs
    from pocketnav.fusion.particle import pf_track
    from pocketnav.model import load_model
    from pocketnav.pipeline import evaluate_tracks
    from pocketnav.session import read_session

    model = load_model(d / "model.json")
    name = "pf-smart-pl-smooth"
    got: dict = {}
    for p in PATHS:
        s = read_session(d / "sessions" / p)
        inputs = prepare_inputs(s, model, [name])
        for lag in LAGS:
            tr, _ = pf_track(inputs, inputs.walkable, name, ranges=inputs.ranges["wls-smart-pl"],
                             smooth=True, lag_epochs=lag)
            ev = evaluate_tracks(s, {name: tr})
            got.setdefault(str(lag), {})[p] = {
                "p90_ref_m": ev["methods"][name]["p90_m"],
                "p90_truth_m": ev["methods_vs_truth"][name]["p90_m"],
                "wall_crossings": inputs.walkable.wall_crossings(tr.xy_m)}
    mean = {k: float(np.mean([v[p]["p90_ref_m"] for p in PATHS])) for k, v in got.items()}
    return {"seed_dir": str(d), "per_lag": got, "mean_p90_ref_m": mean,
            "chosen_lag": int(min(mean, key=lambda k: mean[k]))}


def monte_carlo(dirs: list[Path], particles: list[int], n_seeds: int,
                paths: tuple[str, ...] = PATHS) -> dict:
    """The particle methods (:data:`PF_METHODS`) re-run on each demo folder of ``dirs`` (a
    ``pocketnav demo --map-aware`` output or an ``OUT/seed<N>`` of this script: its sessions and
    model) with the particle filter's seeds ``0 .. n_seeds - 1`` and each particle count of
    ``particles``: per folder, path, count and method the mean, sample standard deviation, least
    and largest p90 against the reference and against the truth. What a single run's p90 (seed 0,
    1000 particles, the default) owes to the Monte Carlo draw, and whether more particles move
    its mean."""
    from pocketnav.fusion.methods import prepare_inputs
    from pocketnav.fusion.particle import ParticleConfig, pf_track
    from pocketnav.model import load_model
    from pocketnav.pipeline import evaluate_tracks
    from pocketnav.session import read_session

    def summary(v: list[float]) -> dict:
        a = np.asarray(v)
        return {"mean_m": float(a.mean()), "sd_m": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
                "min_m": float(a.min()), "max_m": float(a.max())}

    got: dict = {}
    for d in dirs:
        model = load_model(d / "model.json")
        for p in paths:
            s = read_session(d / "sessions" / p)
            inputs = prepare_inputs(s, model, list(PF_METHODS))
            for n in particles:
                p90: dict = {m: {"ref": [], "truth": []} for m in PF_METHODS}
                for k in range(n_seeds):
                    cfg = ParticleConfig(n_particles=n, seed=k)
                    for m in PF_METHODS:
                        tr, _ = pf_track(inputs, inputs.walkable, m, config=cfg,
                                         ranges=inputs.ranges["wls-smart-pl"],
                                         smooth=m == SMOOTHED)
                        ev = evaluate_tracks(s, {m: tr})
                        p90[m]["ref"].append(ev["methods"][m]["p90_m"])
                        p90[m]["truth"].append(ev["methods_vs_truth"][m]["p90_m"])
                got.setdefault(str(d), {}).setdefault(p, {})[str(n)] = {
                    m: {"ref": summary(v["ref"]), "truth": summary(v["truth"]),
                        "p90_ref_m": v["ref"], "p90_truth_m": v["truth"]}
                    for m, v in p90.items()}
    return {"particles": particles, "pf_seeds": n_seeds, "folders": got, "version": __version__}


def explain_misses(out: Path) -> list[dict]:
    """For every held-out path run of ``out``'s study (``OUT/map_aware_study.json``) where the
    causal or the smoothed particle track misses its bar against the reference or the truth:
    both tracks re-run on the stored session with its model, and per track the epochs beyond the
    bar (against the truth and the reference) in stretches, each with its largest error along and
    across the walker's direction (the truth's, over +- 1 s); also the reference's own error
    against the truth."""
    from pocketnav.fusion.methods import run_methods
    from pocketnav.metrics import track_errors
    from pocketnav.model import load_model
    from pocketnav.reference import reference_positions, truth_positions
    from pocketnav.session import read_session

    doc = json.loads((out / "map_aware_study.json").read_text())
    got = []
    for row in doc["must_show_per_seed"]:
        if not row["held_out"] or all(row[m][k] for m in PF_METHODS
                                      for k in ("met_vs_ref", "met_vs_truth")):
            continue
        d = out / f"seed{row['seed']}"
        s = read_session(d / "sessions" / row["path"])
        model = load_model(d / "model.json")
        res = run_methods(s, model, list(PF_METHODS), model.fusion)
        lm = s.landmarks
        t = res.tracks[PF_METHODS[0]].t_s
        inside = (t >= lm.t_s[0]) & (t <= lm.t_s[-1])
        tp = truth_positions(s.truth, t)
        u = truth_positions(s.truth, t + 1.0) - truth_positions(s.truth, t - 1.0)
        u /= np.maximum(np.hypot(u[:, 0], u[:, 1]), 1e-9)[:, None]
        ref = reference_positions(lm, t)
        entry: dict = {"seed": row["seed"], "path": row["path"],
                       "reference_vs_truth_max_m": float(np.hypot(*(ref - tp)[inside].T).max())}
        for m in PF_METHODS:
            tr = res.tracks[m]
            bar = row[m]["bar_m"]
            et, er = track_errors(tr, tp), track_errors(tr, ref)
            e = tr.xy_m - tp
            along = np.abs(e[:, 0] * u[:, 0] + e[:, 1] * u[:, 1])
            cross = np.abs(e[:, 0] * u[:, 1] - e[:, 1] * u[:, 0])
            bad_t = np.where(inside & (et > bar))[0]
            bad_r = np.where(inside & (er > bar))[0]

            def runs(ix: np.ndarray, along: np.ndarray = along, cross: np.ndarray = cross
                     ) -> list[dict]:
                """Stretches of consecutive epochs: first, last, largest error along and across."""
                return [{"epochs": [int(g[0]), int(g[-1])],
                         "max_along_m": round(float(along[g].max()), 3),
                         "max_cross_m": round(float(cross[g].max()), 3)}
                        for g in np.split(ix, np.where(np.diff(ix) > 1)[0] + 1) if len(g)]

            entry[m] = {"bar_m": bar, "n_epochs": int(inside.sum()),
                        "beyond_vs_truth": runs(bad_t), "beyond_vs_ref": runs(bad_r),
                        "share_beyond_truth": float(len(bad_t) / inside.sum()),
                        "share_beyond_ref": float(len(bad_r) / inside.sum())}
        got.append(entry)
    (out / "misses.json").write_text(json.dumps(got, indent=2) + "\n", encoding="utf-8")
    return got


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5)
    ap.add_argument("--out", required=True)
    ap.add_argument("--before", default=None)
    ap.add_argument("--rerun-pf", default=None, help="an earlier OUT: re-run the pf methods only")
    ap.add_argument("--choose-lag", default=None,
                    help="an earlier OUT: the smoother's lag on its calibration seed only")
    ap.add_argument("--explain-misses", action="store_true",
                    help="no demo: explain the held-out misses of OUT's study (OUT/misses.json)")
    ap.add_argument("--monte-carlo", nargs="+", default=None, metavar="DIR",
                    help="no demo: the particle methods on these demo folders with PF seeds 0.. "
                    "--pf-seeds - 1 and each of --particles (OUT/monte_carlo.json)")
    ap.add_argument("--particles", type=int, nargs="+", default=[1000])
    ap.add_argument("--pf-seeds", type=int, default=10)
    ap.add_argument("--paths", nargs="+", default=list(PATHS), choices=PATHS)
    args = ap.parse_args(argv)
    if args.monte_carlo:
        got = monte_carlo([Path(d) for d in args.monte_carlo], args.particles, args.pf_seeds,
                          tuple(args.paths))
        Path(args.out).mkdir(parents=True, exist_ok=True)
        (Path(args.out) / "monte_carlo.json").write_text(json.dumps(got, indent=1) + "\n")
        for d, by_path in got["folders"].items():
            for p, by_n in by_path.items():
                for n, by_m in by_n.items():
                    print(f"{Path(d).name} {p} n={n}: " + "; ".join(
                        f"{m} p90 ref {v['ref']['mean_m']:.2f} +- {v['ref']['sd_m']:.2f} "
                        f"({v['ref']['min_m']:.2f}-{v['ref']['max_m']:.2f}), truth "
                        f"{v['truth']['mean_m']:.2f} +- {v['truth']['sd_m']:.2f}"
                        for m, v in by_m.items()))
        return 0
    if args.explain_misses:
        print(json.dumps(explain_misses(Path(args.out)), indent=1))
        return 0
    if args.choose_lag:
        got = choose_lag(Path(args.choose_lag) / f"seed{CALIBRATION_SEED}")
        Path(args.out).mkdir(parents=True, exist_ok=True)
        (Path(args.out) / "smoother_lag.json").write_text(json.dumps(got, indent=2) + "\n")
        for lag, v in got["per_lag"].items():
            print(f"lag {lag:>3} s: p90 ref " + " / ".join(f"{v[p]['p90_ref_m']:.2f}" for p in PATHS)
                  + f" (mean {got['mean_p90_ref_m'][lag]:.3f}), truth "
                  + " / ".join(f"{v[p]['p90_truth_m']:.2f}" for p in PATHS) + ", crossings "
                  + " / ".join(str(v[p]["wall_crossings"]) for p in PATHS))
        print("chosen lag:", got["chosen_lag"])
        return 0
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
            for m in (*SHOWN, PAPERS):
                if args.rerun_pf and m in PF_METHODS:
                    rows.setdefault(p, {}).setdefault(m, []).append({"seed": seed, **pf[p][m]})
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
    by_seed: dict[int, dict] = {}
    for p in PATHS:
        for m, entries in rows[p].items():
            for e in entries:
                by_seed.setdefault(e["seed"], {}).setdefault(p, {})[m] = e
    ms_rows, ms_lines = must_show(by_seed)
    doc = {"version": __version__, "seeds": [scen.seed + i for i in range(args.n)],
           "scenario_sha256": scen.sha256, "summary": summary, "per_seed": rows,
           "must_show_per_seed": ms_rows, "calibration_seed": CALIBRATION_SEED,
           "rerun_pf_from": args.rerun_pf,
           "existing_methods_changed": same if args.before else None}
    (out / "map_aware_study.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print("\n".join(lines))
    print()
    print("\n".join(ms_lines))
    if args.before:
        print("existing methods changed:", {k: v for k, v in same.items() if v} or "none")
    return 0


if __name__ == "__main__":
    sys.exit(main())
