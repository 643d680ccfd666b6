"""The planner checked against the simulator (docs/planner.md, "Checked against the simulator").

For each building (the replica, the packaged small office, scripts/planner_scenarios/two-wing.toml):
simulate every walk, calibrate and tune on the calibration walk, run the methods, and compare at the
truth positions of every 1 s epoch:

- the predicted share of epochs with >= 3 anchors heard (phone; phone + watch) with the simulated
  one (:func:`pocketnav.metrics.anchor_stats`);
- the one-epoch position bound with the WLS fixes' errors (Spearman rank correlation over the
  epochs with a fix, and RMSE / RMS bound);
- the filter's posterior bound (white and correlated shadowing) with the tightly-coupled EKF's RMSE.

Then the placement on the replica: 4 transmitters chosen by the planner (greedy, p90 of the
phone + watch bound, wall candidates every 2 m; over the floor, along the walks, along the survey
walk alone, and each walk objective refined by the exchange) against 4 drawn at random from the same
candidates (10 draws, seed 0); each layout is simulated (same seed, the baseline's calibrated and
tuned model) with the scenario's seed and seeds 1, 2 (``--placement-seeds``: adding anchors redraws
every scan's fading, so one seed mixes the layout's effect with a new noise draw) and the best
causal method's p90 error, averaged over the seeds, is compared per path.

Usage: OMP_NUM_THREADS=1 python scripts/planner_check.py --out planner-check.json
       (placement only, on a saved model: --only paper-replica --save-model m.json once, then
       --model m.json --layouts walks ... --draws 0 for the planner's layouts alone)
       (diagnosis: --only paper-replica --skip-placement --variant no-body | no-body-no-shadowing)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

from pocketnav import __version__
from pocketnav.csvio import file_sha256
from pocketnav.fusion.methods import TABLE, run_methods
from pocketnav.metrics import anchor_stats
from pocketnav.pipeline import calibrate_and_tune
from pocketnav.plan.bounds import (
    point_terms,
    posterior_bound,
    shadow_inflation,
    trace_bound,
    walk_bound,
)
from pocketnav.plan.building import from_scenario
from pocketnav.plan.placement import greedy, grid_candidates, new_transmitters
from pocketnav.reference import truth_positions
from pocketnav.sim import REPLICA, load_scenario, simulate_session
from pocketnav.sim.scenario_types import Anchor

HERE = Path(__file__).resolve().parent
BUILDINGS = {"paper-replica": REPLICA,
             "small-office": REPLICA.parent / "small-office.toml",
             "two-wing": HERE / "planner_scenarios" / "two-wing.toml"}
BIN_EPOCHS = 15
CAUSAL = [n for n, s in TABLE.items() if not s.paper and s.smoother == "none"]


def truth_walk(session: Any, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    xy = truth_positions(session.truth, t)
    h = np.interp(t, session.truth.t_s, np.unwrap(session.truth.heading_rad))
    return xy, h


def errors(track: Any, xy: np.ndarray) -> np.ndarray:
    return np.asarray(np.hypot(track.x_m - xy[:, 0], track.y_m - xy[:, 1]))


def rms(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.mean(v ** 2))) if len(v) else float("nan")


def path_check(b: Any, session: Any, res: Any) -> dict[str, Any]:
    t_all = res.tracks["imu"].t_s
    xy_all, h_all = truth_walk(session, t_all)
    ok = np.all(np.isfinite(xy_all), axis=1)
    t, xy, h = t_all[ok], xy_all[ok], h_all[ok]
    out: dict[str, Any] = {"epochs": int(len(t))}
    st = anchor_stats(session)
    infl = shadow_inflation(b, b.speed_mps)
    for key, names, sim_share, wls, tc in (
            ("phone", ("phone",), st["phone_ge3_share"], "wls-phone", "ekf-phone-tc"),
            ("phone+watch", ("phone", "watch"), st["combined_ge3_share"], "wls-smart",
             "ekf-smart-tc")):
        rx = b.receiver_set(names)
        terms = point_terms(b, 0, xy, h, b.transmitters, rx)
        s = terms["heard"].shape[1] - 1
        crlb = trace_bound(terms["info"][:, s], cap=np.inf)
        pc = posterior_bound(xy, h, terms["info"][:, s], b.pdr)
        corr = point_terms(b, 0, xy, h, b.transmitters, rx, infl=infl)
        pcc = posterior_bound(xy, h, corr["info"][:, s], b.pdr)
        e_w = errors(res.tracks[wls], xy_all)[ok]
        fix = np.isfinite(e_w) & np.isfinite(crlb)
        rho = spearmanr(crlb[fix], e_w[fix]).statistic if fix.sum() > 5 else float("nan")
        e_tc = errors(res.tracks[tc], xy_all)[ok]
        # 15-epoch stretches of the walk (about 18 m): RMS bound and RMS error of each, with and
        # without the filter, pooled over the building's walks for the rank correlation
        bins = []
        for i0 in range(0, len(t), BIN_EPOCHS):
            sl = slice(i0, i0 + BIN_EPOCHS)
            f_ = fix[sl]
            bins.append([rms(crlb[sl][f_]) if f_.sum() >= 3 else None,
                         rms(e_w[sl][f_]) if f_.sum() >= 3 else None,
                         rms(pc[sl]), rms(e_tc[sl])])
        out[key] = {
            "ge3_predicted": float(np.mean(terms["p3"][:, s])), "ge3_simulated": sim_share,
            "ge3_diff_points": 100.0 * (float(np.mean(terms["p3"][:, s])) - sim_share),
            "wls": {"method": wls, "fixes": int(fix.sum()), "rmse_m": rms(e_w[fix]),
                    "bound_rms_m": rms(crlb[fix]), "ratio": rms(e_w[fix]) / rms(crlb[fix]),
                    "spearman": float(rho)},
            "tc": {"method": tc, "rmse_m": rms(e_tc), "pcrlb_rms_m": rms(pc),
                   "pcrlb_corr_rms_m": rms(pcc), "ratio_white": rms(e_tc) / rms(pc),
                   "ratio_corr": rms(e_tc) / rms(pcc),
                   "spearman": float(spearmanr(pc, e_tc).statistic)},
            "bins": bins}
    out["methods_rmse_m"] = {n: rms(errors(tr, xy_all)[ok]) for n, tr in res.tracks.items()
                             if n in CAUSAL or n.startswith("wls")}
    return out


def simulate_all(scen: Any, seed: int) -> dict[str, Any]:
    return {n: simulate_session(scen, n, seed) for n in scen.path_names}


VARIANTS = {"none": [], "no-body": [(r"(?m)^body_loss_db = .*$", "body_loss_db = 0.0")],
            "no-body-no-shadowing": [(r"(?m)^body_loss_db = .*$", "body_loss_db = 0.0"),
                                     (r"(?m)^shadowing_sigma_db = .*$", "shadowing_sigma_db = 0.5")],
            "no-walls": [(r"(?m)^loss_db = .*$", "loss_db = 0.0"),
                         (r"(?m)^wall_loss_db = .*$", "wall_loss_db = 0.0")],
            "no-body-no-walls": [(r"(?m)^body_loss_db = .*$", "body_loss_db = 0.0"),
                                 (r"(?m)^loss_db = .*$", "loss_db = 0.0"),
                                 (r"(?m)^wall_loss_db = .*$", "wall_loss_db = 0.0")]}


def load_variant(path: Path, variant: str) -> Any:
    """The scenario, or a copy with the body loss off (and the shadowing at 0.5 dB), or the wall
    losses off: the diagnoses of docs/planner.md."""
    if variant == "none":
        return load_scenario(path)
    text = path.read_text(encoding="utf-8")
    for pat, rep in VARIANTS[variant]:
        text, n = re.subn(pat, rep, text)
        if not n:  # a building without the key gets it in [radio] / each device's wifi table
            raise SystemExit(f"{path}: no {rep.split()[0]} to change for --variant {variant}")
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / path.name
        p.write_text(text, encoding="utf-8")
        return load_scenario(p)


def building_check(name: str, path: Path, seed: int | None, variant: str = "none"
                   ) -> tuple[dict[str, Any], Any, Any]:
    scen = load_variant(path, variant)
    seed = int(scen.seed if seed is None else seed)
    b = from_scenario(scen)
    sessions = simulate_all(scen, seed)
    model, _ = calibrate_and_tune([sessions["calibration"]])
    paths = {}
    for n, s in sessions.items():
        if n == "calibration":
            continue
        res = run_methods(s, model, list(CAUSAL) + ["wls-phone", "wls-smart", "imu"], model.fusion)
        paths[n] = path_check(b, s, res)
    pooled = {}
    for key in ("phone", "phone+watch"):
        rows = [r for p in paths.values() for r in p[key]["bins"]]
        w = np.array([[r[0], r[1]] for r in rows if r[0] is not None], float)
        f = np.array([[r[2], r[3]] for r in rows], float)
        pooled[key] = {"stretches_wls": int(len(w)),
                       "spearman_wls": float(spearmanr(w[:, 0], w[:, 1]).statistic),
                       "stretches_tc": int(len(f)),
                       "spearman_tc": float(spearmanr(f[:, 0], f[:, 1]).statistic)}
    return ({"scenario": str(path), "sha256": scen.sha256, "seed": seed, "paths": paths,
             "stretches": pooled}, scen, model)


def with_anchors(scen: Any, xy: np.ndarray, tag: str) -> Any:
    p0 = float(np.median([a.p0_dbm for a in scen.anchors]))
    miss = float(np.median([a.miss_prob for a in scen.anchors]))
    new = tuple(Anchor(f"{tag}{i + 1:02d}", float(x), float(y), p0, miss, (1, 6, 11)[i % 3])
                for i, (x, y) in enumerate(xy))
    return dataclasses.replace(scen, anchors=scen.anchors + new)


def p90_per_path(scen: Any, model: Any, method: str, seed: int, recalibrate: bool = False
                 ) -> dict[str, float]:
    """p90 error of ``method`` on every evaluation walk; with ``recalibrate`` the RSS models are
    refitted on the layout's own calibration walk (the filter settings stay the baseline's tuned
    ones), as a deployment re-surveys after mounting: the new anchors get their own path-loss
    models instead of the receiver-wide one."""
    if recalibrate:
        fusion = model.fusion
        model, _ = calibrate_and_tune([simulate_session(scen, "calibration", seed)], tune=False)
        model.fusion = fusion
    out = {}
    for n in scen.path_names:
        if n == "calibration":
            continue
        s = simulate_session(scen, n, seed)
        res = run_methods(s, model, [method, "imu"], model.fusion)
        t = res.tracks[method].t_s
        e = errors(res.tracks[method], truth_positions(s.truth, t))
        out[n] = float(np.nanpercentile(e, 90))
    return out


LAYOUTS = ("floor", "walks", "walks+exchange", "survey-walk", "survey-walk+exchange")


def planner_layouts(b: Any, rx: Any, cand: np.ndarray, n_add: int,
                    previous: dict[str, Any] | None, which: list[str] | None = None
                    ) -> tuple[dict[str, Any], dict[str, float]]:
    """The planner's layouts (p90 of the phone + watch bound): over the walkable floor (the
    issue's first objective), along all the building's walks, along the calibration (survey)
    walk alone (the evaluation paths unseen), and the walks' greedy refined by the exchange."""
    out, secs = {}, {}
    survey = dataclasses.replace(b, walks=tuple(w for w in b.walks if w.name == "calibration"))
    for name, bb, over, ex in (("floor", b, "floor", False), ("walks", b, "walks", False),
                               ("walks+exchange", b, "walks", True),
                               ("survey-walk", survey, "walks", False),
                               ("survey-walk+exchange", survey, "walks", True)):
        if which is not None and name not in which:
            continue
        if previous is not None and name in previous:  # deterministic: reuse an earlier run's
            out[name] = previous[name]
            continue
        t0 = time.perf_counter()
        out[name] = greedy(bb, 0, b.transmitters, rx, cand, n_add, "p90", 1.0, over, ex).to_dict()
        secs[name] = round(time.perf_counter() - t0, 2)
    return out, secs


def placement_check(scen: Any, model: Any, method: str, n_add: int, draws: int,
                    seeds: list[int], recalibrate: bool, previous: dict[str, Any] | None,
                    which: list[str] | None = None) -> dict[str, Any]:
    b = from_scenario(scen)
    rx = b.receiver_set(("phone", "watch"))
    cand = grid_candidates(b, 0, 2.0)
    layouts, secs = planner_layouts(b, rx, cand, n_add, previous, which)
    rng = np.random.default_rng(0)
    picks = [rng.choice(len(cand), n_add, replace=False) for _ in range(draws)]

    per_seed: list[dict[str, Any]] = []  # every layout's p90 per seed, in the order simulated

    def mean_over_seeds(sc: Any) -> dict[str, float]:
        runs = [p90_per_path(sc, model, method, s, recalibrate) for s in seeds]
        per_seed.append({"added": [a.id for a in sc.anchors[len(scen.anchors):]],
                         "p90_m": dict(zip(map(str, seeds), runs, strict=True))})
        return {n: float(np.mean([r[n] for r in runs])) for n in runs[0]}

    def xy_of(pl: dict[str, Any]) -> np.ndarray:
        return np.array([[a["x_m"], a["y_m"]] for a in pl["added"]], float)

    base = mean_over_seeds(scen)
    planner: dict[str, dict[str, float]] = {}
    done: dict[bytes, dict[str, float]] = {}
    for name, pl in layouts.items():
        key = np.round(np.sort(xy_of(pl), axis=0), 3).tobytes()  # a layout simulated once
        if key not in done:
            done[key] = mean_over_seeds(with_anchors(scen, xy_of(pl), "NEW"))
        planner[name] = done[key]
    rand = [mean_over_seeds(with_anchors(scen, cand[p], "RND")) for p in picks]
    mean_rand = {n: float(np.mean([r[n] for r in rand])) if rand else float("nan") for n in base}
    walks = [w for w in b.walks if w.name != "calibration"]

    def predicted(xy: np.ndarray | None) -> dict[str, float]:
        tx = b.transmitters if xy is None else b.transmitters.plus(
            new_transmitters(b.transmitters, xy, 0))
        return {w.name: walk_bound(b, w, tx, rx).summary()["pcrlb_rms_m"] for w in walks}

    rnd_pred = [predicted(cand[p]) for p in picks]
    pred = {"baseline": predicted(None),
            **{name: predicted(xy_of(pl)) for name, pl in layouts.items()},
            "random_mean": {w.name: float(np.mean([r[w.name] for r in rnd_pred])) if rnd_pred
                            else float("nan") for w in walks}}
    return {"predicted_pcrlb_rms_m": pred, "method": method, "n_add": n_add,
            "random_draws": draws, "seeds": seeds, "candidates": int(len(cand)),
            "recalibrated": recalibrate, "greedy_s": secs, "layouts": layouts,
            "p90_baseline_m": base, "p90_planner_m": planner, "p90_random_mean_m": mean_rand,
            "p90_random_each_m": rand, "random_xy_m": [cand[p].tolist() for p in picks],
            "p90_per_seed_m": per_seed,
            "random_better_count": {name: {n: int(sum(r[n] < v[n] for r in rand)) for n in base}
                                    for name, v in planner.items()},
            "planner_better_on_every_path": {name: all(v[n] < mean_rand[n] for n in base)
                                             for name, v in planner.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="planner-check.json")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--recalibrate", action="store_true",
                    help="refit the RSS models on each layout's own calibration walk")
    ap.add_argument("--placement-from", default=None,
                    help="reuse the planner's layouts of an earlier run's JSON (deterministic)")
    ap.add_argument("--placement-seeds", type=int, default=3,
                    help="simulation seeds per layout (the scenario's seed, then 1, 2, ...)")
    ap.add_argument("--skip-placement", action="store_true")
    ap.add_argument("--only", nargs="*", default=list(BUILDINGS), choices=list(BUILDINGS))
    ap.add_argument("--variant", default="none", choices=list(VARIANTS),
                    help="diagnosis: the buildings with the body loss off (and no shadowing)")
    ap.add_argument("--model", default=None,
                    help="placement only: the replica's calibrated and tuned model file (written "
                         "by an earlier run's --save-model) instead of the building checks; the "
                         "method is then --method")
    ap.add_argument("--save-model", default=None, help="write the replica's model to this file")
    ap.add_argument("--method", default="ekf-smart-pl-tc", help="the method with --model")
    ap.add_argument("--layouts", nargs="*", default=None, choices=LAYOUTS,
                    help="the planner's layouts to simulate (default all)")
    a = ap.parse_args()
    t0 = time.perf_counter()
    doc: dict[str, Any] = {"version": __version__,
                           "config": {"seed": a.seed, "draws": a.draws, "variant": a.variant,
                                      "placement_seeds": a.placement_seeds,
                                      "recalibrate": a.recalibrate, "model": a.model,
                                      "layouts": a.layouts},
                           "buildings": {}}
    rep_scen = rep_model = None
    if a.model is not None:  # placement only, on a model of an earlier run
        from pocketnav.model import load_model

        rep_scen, rep_model = load_variant(REPLICA, a.variant), load_model(a.model)
        doc["inputs"] = {"model": a.model, "model_sha256": file_sha256(a.model)}
        doc["best_causal"] = a.method
    for name, path in BUILDINGS.items():
        if name not in a.only or a.model is not None:
            continue
        r, scen, model = building_check(name, path, a.seed, a.variant)
        doc["buildings"][name] = r
        if name == "paper-replica":
            rep_scen, rep_model = scen, model
            if a.save_model:
                from pocketnav.model import save_model

                save_model(model, a.save_model)
        print(name, json.dumps(r["stretches"]), flush=True)
    if rep_model is None:
        Path(a.out).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        return
    if "best_causal" not in doc:
        rp = doc["buildings"]["paper-replica"]["paths"]
        doc["best_causal"] = min(CAUSAL, key=lambda m: float(np.mean(
            [p["methods_rmse_m"][m] for p in rp.values()])))
    best = doc["best_causal"]
    if not a.skip_placement:
        seed = int(rep_scen.seed if a.seed is None else a.seed)
        seeds = [seed] + list(range(1, a.placement_seeds))
        prev = None if a.placement_from is None else json.loads(
            Path(a.placement_from).read_text(encoding="utf-8"))["placement"]["layouts"]
        doc["placement"] = placement_check(rep_scen, rep_model, best, 4, a.draws, seeds,
                                           a.recalibrate, prev, a.layouts)
        print(json.dumps({k: v for k, v in doc["placement"].items() if k != "p90_random_each_m"},
                         indent=1))
    doc["elapsed_s"] = round(time.perf_counter() - t0, 1)
    Path(a.out).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {a.out} ({doc['elapsed_s']} s)")


if __name__ == "__main__":
    main()
