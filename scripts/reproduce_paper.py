"""Experiment harness for reproducing the paper's experiment on the replica (issue 6 follow-up).

Simulates the packaged replica (optionally with scenario overrides), calibrates on the calibration
walk only, tunes the EKF on the calibration walk only, runs the five methods on the three paths and
prints RMSE / p90 against the landmark reference (and against the exact truth), plus the per-
measurement ranging errors on the calibration walk and on path 1.

Method variants (what the RSS / fusion code would do with the proposed changes) are switched by
flags, so their effect can be measured before the owners' files change:

- ``--per-anchor``: per-anchor path-loss models (``CalibrationConfig.per_anchor``);
- ``--bound-m M``: reject WLS fixes further than M metres outside the anchors' bounding box;
- ``--drop-degenerate``: fixes flagged degenerate are not used (no fix in that epoch);
- ``--chi2-p P``: fixes whose chi-square exceeds the ``P`` quantile of chi2(n - 2) are dropped;
- ``--anchor-offsets N``: per-(device, anchor) RSS offsets (median residual about the pooled
  path-loss model on the calibration walk, anchors with >= N measurements) removed before
  calibration and ranging (a per-anchor P0 that the GMMs see too);
- ``--prior-sigma-m S``: regularised WLS, a Gaussian prior of std S m centred on the epoch's
  1/d^2-weighted anchor centroid (MAP fix, covariance with the prior's information);
- ``--oracle-sigma-m S``: the WLS-smart fixes are replaced by truth + white noise (2-D RMS S m) at
  the same epochs (calibration walk included), to see what the paper's EKF makes of ideal fixes.

Usage::

    .venv/bin/python scripts/reproduce_paper.py [--seed N] [--set radio.exponent=2.5 ...]
        [--per-anchor] [--bound-m 0] [--drop-degenerate] [--chi2-p 0.999] [--json OUT]

Overrides: ``section.key=value`` for tables (``radio.shadowing_sigma_db=4``,
``devices.phone.wifi.body_loss_db=8``), ``anchors.*.miss_prob=x`` for every anchor (``anchors.*.p0_dbm+=5`` adds), ``walls.corridor.loss_db=x`` for every wall of a kind.
"""

from __future__ import annotations

import argparse
import json
import tomllib
import warnings
from typing import Any

import numpy as np
from scipy.stats import chi2

from pocketnav.calibration import CalibrationConfig, calibrate
from pocketnav.datasets.ranging import ranging_errors
from pocketnav.fusion import methods as fm
from pocketnav.fusion.config import EkfConfig, FusionConfig
from pocketnav.pipeline import evaluate_tracks
from pocketnav.records import Trajectory
from pocketnav.reference import truth_positions
from pocketnav.rss.fixes import wls_result
from pocketnav.sim import REPLICA
from pocketnav.sim.engine import simulate_session
from pocketnav.sim.scenario import parse_scenario
from pocketnav.tuning import DEFAULT_GRID, tune_filter

PATHS = ("path1", "path2", "path3")
METHODS = ("imu", "wls-phone", "ekf-phone", "wls-smart", "ekf-smart")


def _value(v: str) -> Any:
    try:
        return json.loads(v)
    except json.JSONDecodeError:
        return v


def apply_overrides(data: dict[str, Any], sets: list[str]) -> dict[str, Any]:
    for s in sets:
        key, v = s.split("=", 1)
        parts = key.split(".")
        if parts[0] == "anchors":
            add = parts[2].endswith("+")
            k2 = parts[2].rstrip("+")
            for a in data["anchors"]:
                if parts[1] in ("*", a["id"]):
                    a[k2] = a[k2] + _value(v) if add else _value(v)
            continue
        if parts[0] == "walls":
            for w in data["floor"]["walls"]:
                if parts[1] in ("*", w["kind"]):
                    w[parts[2]] = _value(v)
            continue
        if parts[0] == "paths":
            for p in data["paths"]:
                if parts[1] in ("*", p["name"]):
                    p[parts[2]] = _value(v)
            continue
        d = data
        for p in parts[:-1]:
            d = d[p]
        if parts[-1] not in d:
            raise KeyError(key)
        d[parts[-1]] = _value(v)
    return data


def map_fixes(res, obs, d: np.ndarray, sd: np.ndarray, anchors_xy: np.ndarray,
              prior_sigma_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Proposal: regularised WLS (MAP with an isotropic Gaussian prior of std ``prior_sigma_m``
    centred on the epoch's 1/d^2-weighted anchor centroid), from the WLS fix; returns fixes and
    covariances ``(J^T W J + I / s^2)^-1`` for the epochs where the WLS had a fix."""
    from scipy.optimize import least_squares

    xy = res.xy_m.copy()
    cov = res.cov_m2.copy()
    a_all = anchors_xy[obs.anchor]
    for k in np.flatnonzero(np.isfinite(res.xy_m[:, 0])):
        m = obs.epoch == k
        a, dk, sk = a_all[m], d[m], sd[m]
        w = 1.0 / np.maximum(dk, 1.0) ** 2
        c = (a * w[:, None]).sum(axis=0) / w.sum()

        def resid(p, a=a, dk=dk, sk=sk, c=c):
            return np.concatenate([(np.hypot(*(p - a).T) - dk) / sk, (p - c) / prior_sigma_m])

        sol = least_squares(resid, res.xy_m[k], method="lm")
        xy[k] = sol.x
        J = sol.jac
        cov[k] = np.linalg.inv(J.T @ J)
    return xy, cov


def make_fix_filter(anchors_xy: np.ndarray, bound_m: float | None, drop_degenerate: bool,
                    chi2_p: float | None, prior_sigma_m: float | None = None):
    """Replacement for :func:`pocketnav.rss.wls_fixes` applying the proposed fix rules."""
    lo = anchors_xy.min(axis=0)
    hi = anchors_xy.max(axis=0)

    def wls_fixes(session, model, method, config=None):
        t, res, obs, _ = wls_result(session, model, method, config)
        xy = res.xy_m.copy()
        cov = res.cov_m2.copy()
        if prior_sigma_m is not None:
            from pocketnav.rss.fixes import METHODS as WM
            from pocketnav.rss.fixes import estimate_ranges

            devices, ranging = WM[method]
            d, sd = estimate_ranges(obs, session.anchors, model.rss, ranging,
                                    phone_only=(devices == ("phone",)))
            xy, cov = map_fixes(res, obs, d, sd, session.anchors.xy_m, prior_sigma_m)
        bad = np.zeros(len(t), bool)
        if bound_m is not None:
            bad |= np.any(xy < lo - bound_m, axis=1) | np.any(xy > hi + bound_m, axis=1)
        if drop_degenerate:
            bad |= res.degenerate
        if chi2_p is not None:
            dof = np.maximum(res.n_anchors - 2, 1)
            bad |= (res.n_anchors > 2) & (res.cost > chi2.ppf(chi2_p, dof))
        xy[bad] = np.nan
        cov[bad] = np.nan
        return Trajectory(t, xy[:, 0], xy[:, 1], method, cov_m2=cov,
                          extra={"n_anchors": res.n_anchors.astype(float),
                                 "degenerate": res.degenerate.astype(float),
                                 "converged": res.converged.astype(float)})

    return wls_fixes


def anchor_offsets(calib, model, min_count: int = 30) -> dict[str, dict[str, float]]:
    """Per (device, anchor) median RSS residual about the device's pooled path-loss model on the
    calibration walk (with truth), dB; anchors with fewer than ``min_count`` measurements get 0."""
    from pocketnav.sim.realism import session_radio_pairs

    out: dict[str, dict[str, float]] = {}
    for dev, pl in model.rss.pathloss.items():
        out[dev] = {}
        for aid in calib.anchors.anchor_id:
            d, r = session_radio_pairs(calib, dev, [str(aid)])
            if len(d) >= min_count:
                out[dev][str(aid)] = float(np.median(r - pl.predict_rss(d)))
    return out


def normalised(session, offsets: dict[str, dict[str, float]]):
    """The session with each RSS reduced by its (device, anchor) offset (proposal: per-anchor
    RSS normalisation before path-loss and GMM ranging)."""
    import dataclasses

    from pocketnav.records import WifiScans

    wifi = {}
    for dev, w in session.wifi.items():
        off = offsets.get(dev, {})
        o = np.array([off.get(str(a), 0.0) for a in w.anchor_id])
        wifi[dev] = WifiScans(w.t_s, w.scan_id, w.anchor_id, w.rss_dbm - o, w.device)
    return dataclasses.replace(session, wifi=wifi)


def run(seed: int | None = None, sets: list[str] | None = None, base: str | None = None,
        cal: CalibrationConfig | None = None, bound_m: float | None = None,
        drop_degenerate: bool = False, chi2_p: float | None = None, tune: bool = True,
        verbose: bool = True, ekf_base: dict[str, Any] | None = None,
        grid: dict[str, tuple[float, ...]] | None = None, oracle_sigma_m: float | None = None,
        tune_methods: tuple[str, ...] = ("ekf-phone", "ekf-smart"),
        anchor_offsets_min: int | None = None, prior_sigma_m: float | None = None) -> dict[str, Any]:
    data = apply_overrides(tomllib.loads(open(base or REPLICA).read()), sets or [])
    scen = parse_scenario(data, "replica+overrides")
    seed = scen.seed if seed is None else seed
    sessions = {n: simulate_session(scen, n, seed) for n in scen.path_names}
    calib = sessions["calibration"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = calibrate([calib], cal or CalibrationConfig())
        if anchor_offsets_min is not None:
            offs = anchor_offsets(calib, model, anchor_offsets_min)
            sessions = {n: normalised(x, offs) for n, x in sessions.items()}
            calib = sessions["calibration"]
            model = calibrate([calib], cal or CalibrationConfig())
    import pocketnav.rss as prss

    orig = prss.wls_fixes
    prss.wls_fixes = make_fix_filter(calib.anchors.xy_m, bound_m, drop_degenerate, chi2_p,
                                     prior_sigma_m)
    try:
        def inputs_of(sess):
            inp = fm.prepare_inputs(sess, model, METHODS)
            if oracle_sigma_m is not None:  # WLS-smart fixes replaced by truth + white noise
                fx = inp.fixes["wls-smart"]
                tru = truth_positions(sess.truth, inp.t_s)
                rng = np.random.default_rng(0)
                xy = tru + rng.normal(0.0, oracle_sigma_m / np.sqrt(2.0), tru.shape)
                xy[~fx.has_fix] = np.nan
                inp.fixes["wls-smart"] = Trajectory(fx.t_s, xy[:, 0], xy[:, 1], "wls-smart",
                                                    cov_m2=fx.cov_m2, extra=fx.extra)
            return inp

        inp_cal = inputs_of(calib)
        base_cfg = EkfConfig().replace(**(ekf_base or {}))
        if tune:
            g = dict(DEFAULT_GRID, **(grid or {}))
            config = tune_filter(calib, model, "ekf", inputs=inp_cal, grid=g, base=base_cfg,
                                 methods=tune_methods).config
        else:
            config = base_cfg
        out: dict[str, Any] = {"seed": seed, "sets": sets, "ekf": config.to_dict(), "paths": {}}
        for p in PATHS:
            res = fm.run_methods(sessions[p], model, METHODS, FusionConfig(ekf=config),
                                 inputs=inputs_of(sessions[p]))
            m = evaluate_tracks(sessions[p], res.tracks)
            out["paths"][p] = {
                "ref": {k: (m["methods"][k]["rmse_m"], m["methods"][k]["p90_m"]) for k in METHODS},
                "truth": {k: (m["methods_vs_truth"][k]["rmse_m"], m["methods_vs_truth"][k]["p90_m"])
                          for k in METHODS},
                "fix_share": {k: m["methods"][k]["fix_share"] for k in ("wls-phone", "wls-smart")},
                "anchors": {k: m["anchors"][k] for k in ("phone_ge3_share", "combined_ge3_share",
                                                         "extra_measurements_pct", "n_epochs",
                                                         "rss_rows")},
            }
    finally:
        prss.wls_fixes = orig
    rng_err = {}
    for p in ("calibration", "path1"):
        e = ranging_errors(sessions[p], model)
        rng_err[p] = {k: (len(v), float(np.nanmedian(np.abs(v))), float(np.sqrt(np.nanmean(v**2))))
                      for k, v in e.items()}
    out["ranging"] = rng_err
    out["pathloss"] = {d: {k: model.fit_stats["pathloss"][d][k] for k in ("p0_dbm", "alpha", "sigma_db")}
                       for d in model.fit_stats["pathloss"]}
    n = sum(r["anchors"]["n_epochs"] for r in out["paths"].values())
    out["figure4"] = {
        "phone_ge3": sum(r["anchors"]["phone_ge3_share"] * r["anchors"]["n_epochs"]
                         for r in out["paths"].values()) / n,
        "combined_ge3": sum(r["anchors"]["combined_ge3_share"] * r["anchors"]["n_epochs"]
                            for r in out["paths"].values()) / n,
        "watch_over_phone_rows": sum(r["anchors"]["rss_rows"]["watch"] for r in out["paths"].values())
        / sum(r["anchors"]["rss_rows"]["phone"] for r in out["paths"].values()),
    }
    if verbose:
        print_result(out)
    return out


def print_result(out: dict[str, Any]) -> None:
    print(f"seed {out['seed']} sets {out['sets']}")
    print("  pathloss", {d: {k: round(v, 2) for k, v in s.items()} for d, s in out["pathloss"].items()})
    for p, r in out["ranging"].items():
        print(f"  ranging {p}", {k: (n, round(a, 1), round(b, 1)) for k, (n, a, b) in r.items()})
    f = out["figure4"]
    print(f"  figure4 phone>=3 {f['phone_ge3']:.3f} (0.44+-0.05) combined>=3 {f['combined_ge3']:.3f} "
          f"(0.61+-0.05) watch/phone rows {f['watch_over_phone_rows']:.3f} (0.25-0.35)")
    e = out["ekf"]
    print("  ekf", {k: e[k] for k in ("r_xy_m2", "q_xy_m2ps", "r_psi_rad2", "q_psi_rad2ps")})
    for p, r in out["paths"].items():
        row = "  ".join(f"{k}={r['ref'][k][0]:.1f}/{r['ref'][k][1]:.1f}" for k in METHODS)
        tru = "  ".join(f"{r['truth'][k][0]:.1f}/{r['truth'][k][1]:.1f}" for k in METHODS)
        a = r["anchors"]
        print(f"  {p} ref {row}\n         truth {tru}  fix {r['fix_share']}  "
              f"ge3 {a['phone_ge3_share']:.2f}/{a['combined_ge3_share']:.2f} "
              f"+{a['extra_measurements_pct']:.0f}%")


def markdown(outs: list[dict[str, Any]], metric: int = 0, against: str = "ref") -> str:
    """Markdown table of mean +- std over the runs (metric 0: RMSE, 1: p90), m."""
    head = "| path | " + " | ".join(METHODS) + " |\n|---|" + "---|" * len(METHODS) + "\n"
    rows = []
    for p in PATHS:
        cells = []
        for k in METHODS:
            v = np.array([o["paths"][p][against][k][metric] for o in outs])
            cells.append(f"{v[0]:.1f}" if len(v) == 1 else f"{v.mean():.1f} +- {v.std():.1f}")
        rows.append(f"| {p} | " + " | ".join(cells) + " |")
    return head + "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--seeds", type=int, default=1, help="run this many seeds from --seed")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--base", default=None, help="scenario TOML (default: the packaged replica)")
    ap.add_argument("--per-anchor", action="store_true")
    ap.add_argument("--per-anchor-min-count", type=int, default=60)
    ap.add_argument("--bound-m", type=float, default=None)
    ap.add_argument("--drop-degenerate", action="store_true")
    ap.add_argument("--chi2-p", type=float, default=None)
    ap.add_argument("--no-tune", action="store_true")
    ap.add_argument("--prior-sigma-m", type=float, default=None,
                    help="regularised WLS: Gaussian prior of this std (m) on the weighted centroid")
    ap.add_argument("--anchor-offsets", type=int, default=None, metavar="MIN_COUNT",
                    help="normalise each (device, anchor) RSS by its median residual on the "
                         "calibration walk (anchors with >= MIN_COUNT measurements), then calibrate")
    ap.add_argument("--tune-methods", default="ekf-phone,ekf-smart",
                    help="EKF methods whose mean calibration-walk RMSE the tuning minimises")
    ap.add_argument("--oracle-sigma-m", type=float, default=None,
                    help="replace the WLS-smart fixes by truth + white noise of this 2-D RMS (m) at "
                         "the same epochs: what the paper's EKF makes of ideal fixes")
    ap.add_argument("--json", default=None)
    ap.add_argument("--table", default=None, help="print markdown tables of a --json file and exit")
    ap.add_argument("--ekf", action="append", default=[], help="EkfConfig key=value (base of the tuning)")
    ap.add_argument("--grid", action="append", default=[], help="tuning grid key=v1,v2,...")
    a = ap.parse_args(argv)
    if a.table:
        with open(a.table) as f:
            outs = json.load(f)
        for name, met in (("RMSE", 0), ("p90", 1)):
            print(f"{name} (m) vs the landmark reference, {len(outs)} seed(s)\n")
            print(markdown(outs, met))
        return 0
    cal = CalibrationConfig(per_anchor=a.per_anchor, per_anchor_min_count=a.per_anchor_min_count)
    outs = []
    seed0 = a.seed
    for i in range(a.seeds):
        s = None if seed0 is None and i == 0 else (seed0 if seed0 is not None else 20161116) + i
        ekf = {k: _value(v) for k, v in (e.split("=", 1) for e in a.ekf)}
        grid = {k: tuple(float(x) for x in v.split(",")) for k, v in (g.split("=", 1) for g in a.grid)}
        outs.append(run(s, a.set, a.base, cal, a.bound_m, a.drop_degenerate, a.chi2_p, not a.no_tune,
                        ekf_base=ekf, grid=grid, oracle_sigma_m=a.oracle_sigma_m,
                        tune_methods=tuple(a.tune_methods.split(",")),
                        anchor_offsets_min=a.anchor_offsets, prior_sigma_m=a.prior_sigma_m))
    if a.seeds > 1:
        print("mean over seeds (ref RMSE / p90):")
        for p in PATHS:
            cells = []
            for k in METHODS:
                r = np.array([o["paths"][p]["ref"][k] for o in outs])
                cells.append(f"{k}={r[:, 0].mean():.1f}+-{r[:, 0].std():.1f}/{r[:, 1].mean():.1f}")
            print(f"  {p} " + "  ".join(cells))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(outs, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
