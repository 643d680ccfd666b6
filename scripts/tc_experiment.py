"""The tightly-coupled EKF (``ekf-*-tc``, :mod:`pocketnav.fusion.ekf_tc`) on the simulated replica.

For each seed: simulate the packaged replica (calibration walk + Paths 1-3), calibrate the RSS and
step models on the calibration walk (:func:`pocketnav.calibration.calibrate`), tune the paper's EKF
and the heading-bias EKF (:func:`pocketnav.tuning.tune_fusion`) and the tightly-coupled EKF
(:func:`pocketnav.tuning.tune_filter`, key ``ekf_tc``) on the calibration walk only, run every
method on Paths 1-3 and evaluate against the landmark reference
(:func:`pocketnav.pipeline.evaluate_tracks`). Prints RMSE and p90 per path (mean +- sample std over
the seeds) for ``imu``, ``ekf-smart``, ``ekf-smart-hb``, ``ekf-phone-tc``, ``ekf-smart-tc``,
``ekf-smart-pl-tc`` (and its RTS-smoothed ``ekf-smart-pl-tc-rts``) and the ablations ``ekf-smart-tc3`` (the same filter and configuration, ranges used only in epochs with >= 3
distinct anchors, i.e. where the loosely-coupled filter has a fix) and ``ekf-smart-tc-B`` (only the
case-B rows: the phone-only observations that ``ekf-phone-tc`` also uses, ranged by the case-B GMM
instead of the path-loss model), with the paper's EKF-smart p90.

``--range-bias`` adds the per-anchor range-bias states (``TcEkfConfig.range_bias_sigma_m > 0``):
a second TC configuration is tuned on the calibration walk over :data:`BIAS_GRID` (the biases'
std and time constant, forced on, jointly with ``range_k``, ``gate_chi2`` and ``q_xy_m2ps``; the
other keys from the shared configuration) and the three TC methods run with it as ``*-tc-rb``
(``ekf-smart-pl-tc-rb-rts`` smoothed), beside the same methods without the biases.

Usage::

    .venv/bin/python scripts/tc_experiment.py [--seeds N] [--separate] [--range-bias]
        [--bias-extend] [--grid-check] [--json OUT] [--figures DIR]

``--seeds N``: the replica's seed (20161116) and the next N-1; ``--separate``: tune each TC
method on its own instead of one shared configuration.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.calibration import calibrate
from pocketnav.fusion.ekf_tc import tc_track
from pocketnav.fusion.methods import TABLE, method_names, prepare_inputs, run_methods
from pocketnav.fusion.smoother import rts_smooth
from pocketnav.pipeline import evaluate_tracks
from pocketnav.records import Trajectory
from pocketnav.reference import truth_positions
from pocketnav.report import paper
from pocketnav.rss.pairing import CASE_B
from pocketnav.rss.ranges import EpochRanges, epoch_ranges
from pocketnav.session import read_session
from pocketnav.sim import REPLICA, load_scenario, simulate
from pocketnav.tuning import TC_GRID, tune_filter, tune_fusion

PATHS = ("path1", "path2", "path3")
SHOWN = ("imu", "ekf-smart", "ekf-smart-hb", "ekf-phone-tc", "ekf-smart-tc", "ekf-smart-pl-tc",
         "ekf-smart-pl-tc-rts", "ekf-smart-tc3", "ekf-smart-tc-B")
SHOWN_RB = ("ekf-phone-tc-rb", "ekf-smart-tc-rb", "ekf-smart-pl-tc-rb", "ekf-smart-pl-tc-rb-rts")
TC_METHODS = method_names(filter="tight", smoother="none")
"""The tightly-coupled methods (``ekf-phone-tc``, ``ekf-smart-tc``, ``ekf-smart-pl-tc``)."""
RANGES_OF = {m: TABLE[m].wls for m in TC_METHODS}
"""TC method -> the WLS method whose devices and ranging give its ranges."""

BIAS_GRID: dict[str, tuple[Any, ...]] = {
    "range_bias_sigma_m": (1.0, 2.0, 4.0),
    "range_bias_tau_s": (10.0, 30.0, 120.0),
    "range_k": (1.0, 2.0, 4.0),
    "gate_chi2": (0.0, 3.84, 6.63, 10.83),
    "q_xy_m2ps": (0.003, 0.01, 0.05),
}
"""The ``--range-bias`` search (324 points, the biases forced on; no edge extension unless
``--bias-extend``, which lets it move ``range_bias_sigma_m`` below 1 m and ``range_bias_tau_s``
below 10 s, i.e. towards "off")."""


def subset_ranges(r: EpochRanges, keep: np.ndarray) -> EpochRanges:
    """The ranges in the rows ``keep`` (bool, one per range), same epoch grid (ablations)."""
    ep = np.repeat(np.arange(len(r.t_s)), r.n_per_epoch)
    count = np.bincount(ep[keep], minlength=len(r.t_s))
    return EpochRanges(r.t_s, np.r_[0, np.cumsum(count)].astype(np.int64), r.anchor_xy_m[keep],
                       r.d_m[keep], r.sigma_m[keep], r.anchor[keep], r.case[keep], r.method,
                       list(r.notes), r.n_anchor_table)


def ranges_with_min_anchors(r: EpochRanges, min_anchors: int) -> EpochRanges:
    """The ranges of the epochs with at least ``min_anchors`` distinct anchors (ablation)."""
    return subset_ranges(r, np.repeat(r.n_anchors >= min_anchors, r.n_per_epoch))


LAGS = (3, 10, 30)
"""Lags (epochs) of the per-anchor error autocorrelation in :func:`range_error_stats`."""


def range_error_stats(r: EpochRanges, truth_xy_m: np.ndarray) -> dict[str, float]:
    """Errors of the ranges against the exact truth (m): median |e|, RMSE, mean (bias), median
    |e| / sigma, the lag-1 correlation of the error of the same anchor in consecutive epochs, the
    share of the error variance explained by a constant per-anchor bias (the anchors' mean errors
    on this walk), and the correlation of the per-anchor de-meaned errors at the lags
    :data:`LAGS` (what a Gauss-Markov bias state per anchor could follow)."""
    ep = np.repeat(np.arange(len(r.t_s)), r.n_per_epoch)
    e = r.d_m - np.hypot(*(truth_xy_m[ep] - r.anchor_xy_m).T)
    ok = np.isfinite(e)
    order = np.lexsort((ep, r.anchor))
    a, k, ee = r.anchor[order], ep[order], e[order]
    pair = (a[1:] == a[:-1]) & (k[1:] == k[:-1] + 1) & np.isfinite(ee[1:]) & np.isfinite(ee[:-1])
    out = {"median_abs_m": float(np.median(np.abs(e[ok]))), "rmse_m": float(np.sqrt(np.mean(e[ok] ** 2))),
           "bias_m": float(np.mean(e[ok])), "median_abs_z": float(np.median(np.abs(e[ok] / r.sigma_m[ok]))),
           "lag1_corr": float(np.corrcoef(ee[:-1][pair], ee[1:][pair])[0, 1])}
    an, kk, eo = r.anchor[ok], ep[ok], e[ok]
    n_a = int(an.max()) + 1
    mean_a = np.bincount(an, eo, n_a) / np.maximum(np.bincount(an, minlength=n_a), 1)
    dm = eo - mean_a[an]
    out["anchor_mean_share"] = float(1.0 - np.mean(dm ** 2) / np.var(eo))
    key = an.astype(np.int64) * (len(r.t_s) + 1) + kk
    srt = np.argsort(key, kind="stable")
    ks, ds = key[srt], dm[srt]
    for lag in LAGS:
        j = np.searchsorted(ks, ks + lag)
        hit = (j < len(ks)) & (ks[np.minimum(j, len(ks) - 1)] == ks + lag)
        out[f"lag{lag}_corr_demeaned"] = float(np.corrcoef(ds[hit], ds[j[hit]])[0, 1])
    return out


STUDY_GRID = {**TC_GRID, "huber_c": (0.0, 1.5, 3.0), "order": ("nearest", "given")}
"""The study's grid: the default ``TC_GRID`` plus the robust options it measures (1296 points)."""


def robust_table(table: list[dict[str, Any]]) -> dict[str, float]:
    """Best calibration score (m) for each combination of the robust options (gate on/off, Huber
    on/off, order), the best over the other grid axes."""
    out: dict[str, float] = {}
    for row in table:
        if "extended" in row:
            continue
        key = (f"gate {'on' if row['gate_chi2'] > 0 else 'off'}, "
               f"huber {'on' if row['huber_c'] > 0 else 'off'}, {row['order']}")
        out[key] = min(out.get(key, np.inf), row["score_m"])
    return out


def run_seed(seed: int, work: Path, separate: bool, keep: dict[str, Any] | None = None,
             range_bias: bool = False, bias_extend: bool = False) -> dict[str, Any]:
    scenario = load_scenario(REPLICA)
    folders = simulate(scenario, work / f"seed{seed}", seed=seed, overwrite=True)
    sessions = {n: read_session(p) for n, p in folders.items()}
    calib = sessions["calibration"]
    model = calibrate([calib])
    fusion, tuned = tune_fusion(calib, model)
    model.fusion, model.fusion_tuned = fusion, True
    cfg, cfg_hb = tuned["ekf"].config, tuned["ekf_hb"].config
    inp_c = prepare_inputs(calib, model, TC_METHODS, strict=True)  # with the TC methods' ranges
    if separate:
        tc = {m: tune_filter(calib, model, "ekf_tc", inputs=inp_c, grid=STUDY_GRID, methods=(m,))
              for m in RANGES_OF}
    else:
        joint = tune_filter(calib, model, "ekf_tc", inputs=inp_c, grid=STUDY_GRID)
        tc = {m: joint for m in RANGES_OF}
    out: dict[str, Any] = {"seed": seed, "config": {"ekf": cfg.to_dict(), "ekf_hb": cfg_hb.to_dict()},
                           "tc_config": {m: r.config.to_dict() for m, r in tc.items()},
                           "tc_calibration_score_m": {m: r.score_m for m, r in tc.items()},
                           "tc_at_grid_edge": {m: r.at_edge for m, r in tc.items()},
                           "robust": {m: robust_table(r.table) for m, r in tc.items()}, "paths": {}}
    tc_rb = None
    if range_bias:
        t_rb = time.perf_counter()
        tc_rb = tune_filter(calib, model, "ekf_tc", inputs=inp_c, grid=BIAS_GRID,
                            base=tc["ekf-smart-pl-tc"].config, max_extend=3 if bias_extend else 0)
        out["rb_config"] = tc_rb.config.to_dict()
        out["rb_calibration_score_m"] = tc_rb.score_m
        out["rb_at_grid_edge"] = tc_rb.at_edge
        out["rb_tuning_s"] = time.perf_counter() - t_rb
        out["rb_off_calibration_score_m"] = tc["ekf-smart-pl-tc"].score_m
    for p in PATHS:
        s = sessions[p]
        inp = prepare_inputs(s, model, ["imu", "ekf-smart", "ekf-smart-hb"])
        res = run_methods(s, model, ["imu", "ekf-smart", "ekf-smart-hb"],
                          fusion.replace(ekf=cfg, ekf_hb=cfg_hb), inputs=inp)
        tracks = dict(res.tracks)
        info: dict[str, Any] = {}
        for m, w in RANGES_OF.items():
            rg = epoch_ranges(s, model, w)
            tracks[m], run = tc_track(inp, rg, m, tc[m].config)
            if m == "ekf-smart-pl-tc":
                tracks[m + "-rts"] = smoothed_track(run, m + "-rts")
            if tc_rb is not None:
                tracks[m + "-rb"], run_rb = tc_track(inp, rg, m + "-rb", tc_rb.config)
                info[m + "-rb"] = {"gated": int(run_rb.n_ranges_gated.sum()),
                                   "bias_rms_m": float(np.sqrt(np.mean(run_rb.range_bias_m ** 2)))}
                if m == "ekf-smart-pl-tc":
                    tracks[m + "-rb-rts"] = smoothed_track(run_rb, m + "-rb-rts")
            na = rg.n_anchors
            info[m] = {"ranges": len(rg), "gated": int(run.n_ranges_gated.sum()),
                       "epochs_1_2_anchors_share": float(np.mean((na > 0) & (na < 3))),
                       "epochs_ge3_share": float(np.mean(na >= 3))}
            if s.truth is not None:
                info[m]["errors"] = range_error_stats(rg, truth_positions(s.truth, rg.t_s))
            if m == "ekf-smart-tc":
                tracks["ekf-smart-tc3"], _ = tc_track(inp, ranges_with_min_anchors(rg, 3),
                                                      "ekf-smart-tc3", tc[m].config)
                rb = subset_ranges(rg, rg.case == CASE_B)
                tracks["ekf-smart-tc-B"], _ = tc_track(inp, rb, "ekf-smart-tc-B", tc[m].config)
                if s.truth is not None:
                    info["ekf-smart-tc-B"] = {"errors": range_error_stats(
                        rb, truth_positions(s.truth, rb.t_s))}
        ev = evaluate_tracks(s, tracks)
        if keep is not None:
            keep[p] = {"session": s, "tracks": tracks}
        out["paths"][p] = {
            "methods": {m: {k: ev["methods"][m][k] for k in ("rmse_m", "p90_m")} for m in tracks},
            "methods_vs_truth": {m: {k: ev["methods_vs_truth"][m][k] for k in ("rmse_m", "p90_m")}
                                 for m in tracks} if "methods_vs_truth" in ev else None,
            "ranges": info}
    return out


CANDIDATE_BIAS_AXES: dict[str, tuple[Any, ...]] = {"range_bias_sigma_m": (0.0, 2.0, 4.0),
                                                   "range_bias_tau_s": (30.0, 120.0)}
"""The two axes that ``--grid-check`` tries adding to :data:`TC_GRID` (0 = off)."""


def grid_check(seed: int, work: Path) -> None:
    """Would the default tuning pick the range-bias states? Time :func:`pocketnav.tuning.tune_filter`
    (key ``ekf_tc``) over :data:`TC_GRID` and over ``TC_GRID`` x :data:`CANDIDATE_BIAS_AXES` on the calibration
    walk of ``seed`` and print both choices and the best point with the biases on."""
    folders = simulate(load_scenario(REPLICA), work / f"check{seed}", seed=seed, overwrite=True)
    calib = read_session(folders["calibration"])
    model = calibrate([calib])
    inp = prepare_inputs(calib, model, TC_METHODS, strict=True)  # with the TC methods' ranges
    rng = {m: inp.ranges[w] for m, w in RANGES_OF.items()}
    tune_filter(calib, model, "ekf_tc", inputs=inp, grid={"range_k": (2.0,)})  # compile
    chosen = None
    for name, g in (("TC_GRID", TC_GRID), ("TC_GRID x range_bias_sigma_m {0, 2, 4} x "
                                           "range_bias_tau_s {30, 120}",
                                           {**TC_GRID, **CANDIDATE_BIAS_AXES})):
        t0 = time.perf_counter()
        r = tune_filter(calib, model, "ekf_tc", inputs=inp, grid=g)
        dt = time.perf_counter() - t0
        chosen = r.config if chosen is None else chosen
        print(f"- seed {seed}, {name}: {dt:.1f} s, {len(r.table)} points, best calibration RMSE "
              f"{r.score_m:.3f} m with range_bias_sigma_m={r.config.range_bias_sigma_m}")
        on = [row for row in r.table if row.get("range_bias_sigma_m", 0) > 0]
        if on:
            b = min(on, key=lambda row: row["score_m"])
            print("  best with the biases on: " + ", ".join(
                f"{k}={b[k]}" for k in (*CANDIDATE_BIAS_AXES, "range_k", "gate_chi2", "q_xy_m2ps"))
                + f": {b['score_m']:.3f} m")
    # sensitivity: ekf-smart-pl-tc on the same walk, TC_GRID's choice, biases of growing std
    m = "ekf-smart-pl-tc"
    ref = truth_positions(calib.truth, inp.t_s)
    q = np.percentile(rng[m].sigma_m, [5, 50, 95])
    print(f"- {m} ranging std on the walk: 5th / 50th / 95th percentile {q[0]:.2f} / {q[1]:.2f} / "
          f"{q[2]:.2f} m")
    for sig in (0.0, 0.1, 0.5, 1.0, 2.0):
        cfg = chosen.replace(range_bias_sigma_m=sig, range_bias_tau_s=10.0)
        tr, run = tc_track(inp, rng[m], m, cfg)
        e = tr.xy_m - ref
        rmse = float(np.sqrt(np.nanmean(np.sum(e * e, axis=1))))
        print(f"  range_bias_sigma_m={sig}, tau 10 s: calibration RMSE {rmse:.3f} m, "
              f"{int(run.n_ranges_gated.sum())} ranges gated, bias RMS "
              f"{float(np.sqrt(np.mean(run.range_bias_m ** 2))) if sig else 0.0:.3f} m")


def smoothed_track(run: Any, name: str) -> Trajectory:
    """The RTS-smoothed track of a TC run (:func:`pocketnav.fusion.smoother.rts_smooth` with the
    run's own process model)."""
    sm = rts_smooth(run)
    return Trajectory(sm.t_s, sm.x[:, 0], sm.x[:, 1], name, cov_m2=sm.P[:, :2, :2],
                      v_mps=sm.x[:, 2], heading_rad=sm.x[:, 3])


def figures(keep: dict[str, Any], out: Path, seed: int) -> None:
    """Tracks and error CDFs of the first seed (``docs/figures/tc_tracks.png``, ``tc_cdf.png``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pocketnav.metrics import error_cdf, track_errors
    from pocketnav.reference import reference_positions

    out.mkdir(parents=True, exist_ok=True)
    shown = ("ekf-smart", "ekf-smart-hb", "ekf-phone-tc", "ekf-smart-tc")
    fig, axes = plt.subplots(1, len(PATHS), figsize=(15, 4.8))
    fig2, axes2 = plt.subplots(1, len(PATHS), figsize=(15, 4))
    for ax, ax2, p in zip(axes, axes2, PATHS, strict=True):
        s, tracks = keep[p]["session"], keep[p]["tracks"]
        lm = s.landmarks
        t = tracks["ekf-smart"].t_s
        inside = (t >= lm.t_s[0]) & (t <= lm.t_s[-1])
        ref = reference_positions(lm, t)
        ax.plot(s.anchors.xy_m[:, 0], s.anchors.xy_m[:, 1], "k^", ms=5, label="anchors")
        ax.plot(ref[inside, 0], ref[inside, 1], "k-", lw=2.5, alpha=0.35, label="landmark reference")
        for m in shown:
            ax.plot(tracks[m].xy_m[inside, 0], tracks[m].xy_m[inside, 1], lw=1, label=m)
            ax2.plot(*error_cdf(track_errors(tracks[m], ref)[inside]), label=m)
        ax.set_aspect("equal")
        ax.set_title(f"{p} (seed {seed})")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax2.set_title(f"{p}: error CDF against the landmark reference")
        ax2.set_xlabel("error (m)")
        ax2.set_ylabel("share of epochs")
        ax2.grid(alpha=0.3)
        ax2.axvline(paper.EKF_SMART_P90_M[p], color="k", ls=":", label="paper EKF-smart p90")
    axes[0].legend(fontsize=7)
    axes2[0].legend(fontsize=7)
    fig.tight_layout()
    fig2.tight_layout()
    fig.savefig(out / "tc_tracks.png", dpi=100)
    fig2.savefig(out / "tc_cdf.png", dpi=100)
    plt.close(fig)
    plt.close(fig2)


def cell(a: np.ndarray) -> str:
    return f"{a.mean():.2f} ± {a.std(ddof=1):.2f}" if a.size > 1 else f"{a.mean():.2f}"


def tables(runs: list[dict[str, Any]], key: str = "methods") -> str:
    lines = []
    shown = [*SHOWN, *(m for m in SHOWN_RB if m in runs[0]["paths"][PATHS[0]][key])]
    hdr = "| method | " + " | ".join(f"{p} RMSE | {p} p90" for p in PATHS) + " |"
    lines += [hdr, "|" + "---|" * (1 + 2 * len(PATHS))]
    for m in shown:
        row = [m]
        for p in PATHS:
            for k in ("rmse_m", "p90_m"):
                row.append(cell(np.array([r["paths"][p][key][m][k] for r in runs], float)))
        lines.append("| " + " | ".join(row) + " |")
    if key == "methods":
        lines.append("| paper EKF-smart p90 | " + " | ".join(
            f" | {paper.EKF_SMART_P90_M[p]}" for p in PATHS) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--separate", action="store_true")
    ap.add_argument("--range-bias", action="store_true",
                    help="also tune and run the TC methods with per-anchor range-bias states")
    ap.add_argument("--bias-extend", action="store_true",
                    help="let the --range-bias search extend its axes beyond BIAS_GRID's edges")
    ap.add_argument("--grid-check", action="store_true",
                    help="only time the default tuning with and without the range-bias axes on "
                         "the first seed's calibration walk (would it pick them?)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--figures", default=None, help="write the first seed's tc_tracks.png / "
                    "tc_cdf.png into this folder (e.g. docs/figures)")
    args = ap.parse_args(argv)
    seed0 = load_scenario(REPLICA).seed
    seeds = [seed0 + i for i in range(args.seeds)]
    if args.grid_check:
        with tempfile.TemporaryDirectory(prefix="pocketnav-tc-") as tmp, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            grid_check(seeds[0], Path(tmp))
        return 0
    t0 = time.perf_counter()
    runs = []
    with tempfile.TemporaryDirectory(prefix="pocketnav-tc-") as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for s in seeds:
            print(f"seed {s} ...", file=sys.stderr, flush=True)
            keep: dict[str, Any] | None = {} if (args.figures and s == seeds[0]) else None
            runs.append(run_seed(s, Path(tmp), args.separate, keep, args.range_bias,
                                 args.bias_extend))
            if keep is not None:
                figures(keep, Path(args.figures), s)
    elapsed = time.perf_counter() - t0
    print(f"# tightly-coupled EKF on the replica, seeds {seeds} (pocketnav {__version__}, "
          f"{'separate' if args.separate else 'shared'} TC tuning, {elapsed:.0f} s)\n")
    print("## against the landmark reference (m)\n")
    print(tables(runs))
    if all(r["paths"][p]["methods_vs_truth"] for r in runs for p in PATHS):
        print("\n## against the exact truth (m)\n")
        print(tables(runs, "methods_vs_truth"))
    print("\n## ranges (mean over seeds)\n")
    print("| path | method | ranges | gated | epochs with 1-2 anchors | epochs with >= 3 |")
    print("|---|---|---|---|---|---|")
    for p in PATHS:
        for m in RANGES_OF:
            v = {k: np.mean([r["paths"][p]["ranges"][m][k] for r in runs])
                 for k in ("ranges", "gated", "epochs_1_2_anchors_share", "epochs_ge3_share")}
            print(f"| {p} | {m} | {v['ranges']:.0f} | {v['gated']:.1f} | "
                  f"{100 * v['epochs_1_2_anchors_share']:.0f} % | {100 * v['epochs_ge3_share']:.0f} % |")
    if all("errors" in r["paths"][p]["ranges"][m] for r in runs for p in PATHS
           for m in (*RANGES_OF, "ekf-smart-tc-B")):
        print("\n## range errors against the exact truth, Paths 1-3 (mean over paths and seeds)\n")
        print("| ranges of | median abs (m) | RMSE (m) | bias (m) | median abs / sigma | "
              "lag-1 corr (same anchor) |")
        print("|---|---|---|---|---|---|")
        for m in (*RANGES_OF, "ekf-smart-tc-B"):
            st = {k: np.mean([r["paths"][p]["ranges"][m]["errors"][k] for r in runs for p in PATHS])
                  for k in ("median_abs_m", "rmse_m", "bias_m", "median_abs_z", "lag1_corr")}
            print(f"| {m} | {st['median_abs_m']:.2f} | {st['rmse_m']:.2f} | {st['bias_m']:+.2f} | "
                  f"{st['median_abs_z']:.2f} | {st['lag1_corr']:.2f} |")
        print("\n## structure of the range errors (mean over paths and seeds): share of the error "
              "variance in constant per-anchor biases, correlation of the per-anchor de-meaned "
              "errors at lags of 3 / 10 / 30 epochs\n")
        print("| ranges of | per-anchor mean share | " + " | ".join(f"lag {g}" for g in LAGS) + " |")
        print("|---|---|" + "---|" * len(LAGS))
        for m in (*RANGES_OF, "ekf-smart-tc-B"):
            st = {k: np.mean([r["paths"][p]["ranges"][m]["errors"][k] for r in runs for p in PATHS])
                  for k in ("anchor_mean_share", *(f"lag{g}_corr_demeaned" for g in LAGS))}
            print(f"| {m} | {st['anchor_mean_share']:.2f} | "
                  + " | ".join(f"{st[f'lag{g}_corr_demeaned']:.2f}" for g in LAGS) + " |")
    print("\n## robust options: best calibration-walk score (m, mean over seeds; the other axes at "
          "their best)\n")
    for m in (RANGES_OF if args.separate else list(RANGES_OF)[:1]):
        label = m if args.separate else "shared"
        for k in sorted(runs[0]["robust"][m]):
            print(f"- {label}: {k}: {np.mean([r['robust'][m][k] for r in runs]):.3f}")
    print("\n## TC configuration chosen on each seed's calibration walk\n")
    for r in runs:
        for m, c in r["tc_config"].items():
            keys = ("range_k", "range_r0_m2", "gate_chi2", "huber_c", "order", "q_xy_m2ps",
                    "q_bias_rad2ps")
            print(f"seed {r['seed']} {m if args.separate else 'shared'}: " + ", ".join(f"{k}={c[k]}" for k in keys)
                  + f"; calibration RMSE {r['tc_calibration_score_m'][m]:.2f} m; at edge "
                  + f"{r['tc_at_grid_edge'][m]}")
            if not args.separate:
                break
    if args.range_bias:
        print("\n## range-bias states: configuration chosen on each seed's calibration walk "
              "(BIAS_GRID, forced on)\n")
        for r in runs:
            c = r["rb_config"]
            keys = ("range_bias_sigma_m", "range_bias_tau_s", "range_k", "gate_chi2", "q_xy_m2ps")
            print(f"seed {r['seed']}: " + ", ".join(f"{k}={c[k]}" for k in keys)
                  + f"; calibration RMSE {r['rb_calibration_score_m']:.3f} m with the biases, "
                  + f"{r['rb_off_calibration_score_m']:.3f} m without; at edge {r['rb_at_grid_edge']}"
                  + f"; tuning {r['rb_tuning_s']:.1f} s")
        for p in PATHS:
            print(f"- {p}: bias RMS (mean over seeds) "
                  + ", ".join(f"{m}-rb {np.mean([r['paths'][p]['ranges'][m + '-rb']['bias_rms_m'] for r in runs]):.2f} m"
                              for m in RANGES_OF))
    if args.json:
        Path(args.json).write_text(json.dumps({"version": __version__, "seeds": seeds,
                                               "separate": args.separate, "runs": runs},
                                              indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
