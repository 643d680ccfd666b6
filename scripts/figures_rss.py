"""Figures and tables of docs/rss.md (RSS block): replica, rtt_hku, ble_tetam.

Usage::

    .venv/bin/python scripts/figures_rss.py [--seeds 1 2] [--no-real] [--out docs/figures]

Simulates the paper replica (default seed, plus ``--seeds`` for the model-selection table),
calibrates on its calibration walk only, evaluates the three WLS methods and the ranging on the
three paths; runs ``rtt_hku.validate`` and ``ble_tetam.validate`` on ``../shared/data``; writes
``docs/figures/rss_*.png`` and replaces the blocks between ``<!-- BEGIN x -->`` / ``<!-- END x -->``
markers in ``docs/rss.md`` with the tables it computed (so every number there is printed by this
script).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
import tempfile
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pocketnav import __version__  # noqa: E402
from pocketnav.calibration import (  # noqa: E402
    CalibrationConfig,
    _concat,
    _rss_rows,
    labelled_observations,
)
from pocketnav.datasets.ranging import markdown_tables, replica_results  # noqa: E402
from pocketnav.rss import GmmRanging  # noqa: E402
from pocketnav.session import read_session  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DATA = (REPO / ".." / "shared" / "data").resolve()
DOC = REPO / "docs" / "rss.md"


def cdf(ax, e, label, **kw):
    e = np.sort(np.asarray(e)[np.isfinite(e)])
    if e.size:
        ax.plot(e, np.arange(1, e.size + 1) / e.size, label=f"{label} (n={e.size})", **kw)


def fmt(v):
    return "-" if v is None else f"{v:.2f}"


def simulate(root: Path, seed: int | None) -> Path:
    from pocketnav.sim import REPLICA, load_scenario
    from pocketnav.sim import simulate as sim

    sim(load_scenario(REPLICA), root, seed=seed, overwrite=True)
    return root


def replica_figures(res, out: Path) -> list[Path]:
    paths = res["paths"]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    pooled = {k: np.concatenate([np.abs(p["_ranging"][k]) for p in paths.values()])
              for k in ("A", "B", "C", "pathloss-phone", "gmm-phone")}
    names = {"A": "GMM case A (phone + watch)", "B": "GMM case B (phone only)",
             "C": "GMM case C (watch only)", "pathloss-phone": "path loss, all phone obs.",
             "gmm-phone": "phone-only GMM, all phone obs."}
    for k, e in pooled.items():
        cdf(ax, e, names[k], ls="--" if k in ("pathloss-phone", "gmm-phone") else "-")
    ax.set_xlabel("absolute distance error, m")
    ax.set_ylabel("CDF")
    ax.set_xlim(0, 40)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Replica: ranging error per case (paths 1-3 pooled)")
    f1 = out / "rss_replica_ranging_cdf.png"
    fig.tight_layout()
    fig.savefig(f1, dpi=110)
    plt.close(fig)
    fig, axs = plt.subplots(1, len(paths), figsize=(4.0 * len(paths), 3.6), sharey=True)
    for ax, (name, p) in zip(np.atleast_1d(axs), paths.items(), strict=True):
        for m, e in p["_errors"].items():
            cdf(ax, e, m)
        ax.set_title(name)
        ax.set_xlabel("position error, m")
        ax.set_xlim(0, 40)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    np.atleast_1d(axs)[0].set_ylabel("CDF")
    fig.suptitle("Replica: WLS fix error CDFs (calibrated on the calibration walk only)")
    f2 = out / "rss_replica_wls_cdf.png"
    fig.tight_layout()
    fig.savefig(f2, dpi=110)
    plt.close(fig)
    return [f1, f2]


def model_selection_table(roots: dict[str, Path]) -> str:
    """WLS RMSE of the three methods per path and seed for a few GMM configurations."""
    configs = {
        "default (auto feature, 1 comp. below 2000 obs.)": CalibrationConfig(fit_step_model=False),
        "BIC components, auto feature": CalibrationConfig(fit_step_model=False, gmm_bic_min_count=0),
        "BIC components, log10 d": CalibrationConfig(fit_step_model=False, gmm_bic_min_count=0,
                                                     feature="log10d"),
        "BIC components, d": CalibrationConfig(fit_step_model=False, gmm_bic_min_count=0,
                                               feature="d"),
        "1 component, d": CalibrationConfig(fit_step_model=False, gmm_components=1, feature="d"),
        "2 components, log10 d": CalibrationConfig(fit_step_model=False, gmm_components=2,
                                                   feature="log10d"),
    }
    meths = ("wls-phone", "wls-smart", "wls-phone-gmm")
    lines = ["| GMM configuration | seed | path1 phone / smart / phone-gmm | path2 | path3 | "
             "smart < phone |", "|---|---|---|---|---|---|"]
    summary = ["| GMM configuration | mean RMSE phone / smart / phone-gmm (paths x seeds) | "
               "smart < phone |", "|---|---|---|"]
    for label, cfg in configs.items():
        allr: dict[str, list[float]] = {m: [] for m in meths}
        total_wins = total = 0
        for seed, root in roots.items():
            res = replica_results(root, cfg)
            cells, wins = [], 0
            for p in res["paths"].values():
                r = {m: p["methods"][m]["rmse_m"] for m in meths}
                for m in meths:
                    allr[m].append(r[m])
                wins += r["wls-smart"] < r["wls-phone"]
                cells.append(" / ".join(fmt(r[m]) for m in meths))
            total_wins += wins
            total += len(cells)
            lines.append(f"| {label} | {seed} | " + " | ".join(cells) + f" | {wins}/{len(cells)} |")
        summary.append(f"| {label} | " + " / ".join(fmt(float(np.mean(allr[m]))) for m in meths)
                       + f" | {total_wins}/{total} |")
    return "\n".join(summary) + "\n\n" + "\n".join(lines) + "\n"


def case_a_table(root: Path, window_s: float = 1.0) -> str:
    """Case A observations: the A model vs the phone-only / watch-only models on the same rows,
    calibrated on the calibration walk, and an 'oracle' A model fitted on the paths themselves."""
    cal = read_session(root / "calibration")
    ev = [read_session(p) for p in sorted(root.iterdir()) if p.is_dir() and p.name != "calibration"]

    def lab(ss, devs):
        return _concat([labelled_observations(s, devs, window_s) for s in ss])

    tr, te = lab([cal], ("phone", "watch")), lab(ev, ("phone", "watch"))
    trp, trw = lab([cal], ("phone",)), lab([cal], ("watch",))
    m, r = _rss_rows(tr.obs, "A")
    mt, rt = _rss_rows(te.obs, "A")
    dt = te.d_m[mt]
    mp, rp = _rss_rows(trp.obs, "phone")
    mw, rw = _rss_rows(trw.obs, "watch")
    rows = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows["A model (phone + watch RSS), calibration walk"] = GmmRanging(n_components=1).fit(
            r, tr.d_m[m]).distance(rt)[0]
        rows["phone-only model on the phone RSS of the same rows"] = GmmRanging(n_components=1).fit(
            rp, trp.d_m[mp]).distance(rt[:, :1])[0]
        rows["watch-only model on the watch RSS of the same rows"] = GmmRanging(n_components=1).fit(
            rw, trw.d_m[mw]).distance(rt[:, 1:])[0]
        for k in (1, 3):
            rows[f"oracle A model, {k} comp., fitted on these rows"] = GmmRanging(
                n_components=k).fit(rt, dt).distance(rt)[0]
            rows[f"oracle phone-only, {k} comp., fitted on these rows"] = GmmRanging(
                n_components=k).fit(rt[:, :1], dt).distance(rt[:, :1])[0]
    res_p = (rt[:, 0] + 20 * np.log10(dt))
    res_w = (rt[:, 1] + 20 * np.log10(dt))
    corr = float(np.corrcoef(res_p, res_w)[0, 1])
    lines = [f"Case A observations on the paths: {mt.sum()} (calibration walk: {m.sum()}); "
             f"correlation of the phone's and the watch's RSS residuals: {corr:.2f}.", "",
             "| distance estimate on the case-A observations | RMSE m | mean abs m |", "|---|---|---|"]
    for k, v in rows.items():
        e = v - dt
        lines.append(f"| {k} | {np.sqrt(np.mean(e ** 2)):.2f} | {np.mean(np.abs(e)):.2f} |")
    return "\n".join(lines) + "\n"


def feature_table(model) -> str:
    fs = model.fit_stats.get("feature_selection", {})
    lines = [f"Chosen: **{fs.get('chosen')}** ({fs.get('criterion')}).", "",
             "| case | n | -ln p(d given rss), log10 d | d | MAE m, log10 d | d |",
             "|---|---|---|---|---|---|"]
    for k, sc in fs.get("per_case", {}).items():
        lines.append(f"| {k} | {sc['log10d']['n']} | {sc['log10d']['nll']:.3f} | {sc['d']['nll']:.3f} | "
                     f"{sc['log10d']['mae_m']:.2f} | {sc['d']['mae_m']:.2f} |")
    if fs.get("pooled_nll"):
        p = fs["pooled_nll"]
        lines.append(f"| pooled | | {p['log10d']:.3f} | {p['d']:.3f} | | |")
    pl = model.fit_stats.get("pathloss", {})
    lines += ["", "| device | P0 dBm | alpha | sigma dB | n |", "|---|---|---|---|---|"]
    for dev, v in pl.items():
        lines.append(f"| {dev} | {v['p0_dbm']:.1f} | {v['alpha']:.2f} | {v['sigma_db']:.1f} | {v['n']} |")
    return "\n".join(lines) + "\n"


def _save_cdf_pair(fig, axs, xmax_m: float, legend_size: int, title: str, path: Path) -> Path:
    """Label, limit and save a (ranging, position) pair of error-CDF axes."""
    axs[0].set_xlabel("absolute distance error, m")
    axs[1].set_xlabel("position error, m")
    for ax in axs:
        ax.set_xlim(0, xmax_m)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=legend_size)
    axs[0].set_ylabel("CDF")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def real_figures(rtt, ble, out: Path) -> list[Path]:
    from pocketnav.datasets import ble_tetam, rtt_hku
    from pocketnav.datasets.ranging import cross_validate, feature_by_groups

    files = []
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    # re-run the cross-validation to get the error arrays for the CDFs
    walks = rtt_hku.discover(DATA / "rtt_hku")
    for scene in sorted({w.scene for w in walks}):
        ws = [w for w in walks if w.scene == scene]
        sessions = {w.walk_id: rtt_hku.load(w) for w in ws}
        groups = {w.walk_id: w.circle for w in ws}
        feat = rtt["summary"]["scenes"][scene]["feature"]
        _, errs = cross_validate(sessions, groups, dataclasses.replace(
            CalibrationConfig(fit_step_model=False), feature=feat))
        for key, ax in (("pathloss", axs[0]), ("gmm", axs[0]), ("wls-phone", axs[1]),
                        ("wls-phone-gmm", axs[1])):
            cdf(ax, np.concatenate([e[key] for e in errs.values()]), f"{scene} {key}")
    files.append(_save_cdf_pair(fig, axs, 25, 7, "rtt_hku (leave-one-circle-out): ranging and WLS "
                                "error CDFs", out / "rss_rtt_hku_cdf.png"))
    tracks = ble_tetam.discover(DATA / "ble_tetam")
    sessions = {t.track_id: ble_tetam.load(t) for t in tracks}
    groups = {t.track_id: t.track_id for t in tracks}
    feat, _ = feature_by_groups(sessions, groups)
    _, errs = cross_validate(sessions, groups, dataclasses.replace(
        CalibrationConfig(fit_step_model=False), feature=feat))
    fig, axs = plt.subplots(1, 2, figsize=(10, 3.8))
    for key, ax in (("pathloss", axs[0]), ("gmm", axs[0]), ("wls-phone", axs[1]),
                    ("wls-phone-gmm", axs[1])):
        cdf(ax, np.concatenate([e[key] for e in errs.values()]), key)
    files.append(_save_cdf_pair(fig, axs, 20, 8, "ble_tetam (leave-one-track-out): ranging and WLS "
                                "error CDFs", out / "rss_ble_tetam_cdf.png"))
    return files


def rtt_table(rtt) -> str:
    lines = ["| scene | walks | feature (CV -ln p: log10 d / d) | ranging RMSE path loss | "
             "ranging RMSE GMM | WLS-phone RMSE / p90 | WLS-phone-gmm RMSE / p90 | fixes / epochs |",
             "|---|---|---|---|---|---|---|---|"]
    for sc, v in rtt["summary"]["scenes"].items():
        if "pooled" not in v:
            lines.append(f"| {sc} | {v['walks']} | {v['note']} | | | | | |")
            continue
        p, fsc = v["pooled"], v["feature_scores"]
        n_fix = sum(m["wls"]["wls-phone"]["epochs_with_fix"] for k, m in rtt["units"].items()
                    if k.startswith(sc + "/"))
        n_ep = sum(m["wls"]["wls-phone"]["epochs"] for k, m in rtt["units"].items()
                   if k.startswith(sc + "/"))
        lines.append(
            f"| {sc} | {v['walks']} | {v['feature']} ({fsc['log10d']['nll']:.3f} / {fsc['d']['nll']:.3f}) | "
            f"{fmt(p['pathloss']['rmse_m'])} | {fmt(p['gmm']['rmse_m'])} | "
            f"{fmt(p['wls-phone']['rmse_m'])} / {fmt(p['wls-phone']['p90_m'])} | "
            f"{fmt(p['wls-phone-gmm']['rmse_m'])} / {fmt(p['wls-phone-gmm']['p90_m'])} | {n_fix} / {n_ep} |")
    lines += ["", "| walk (held out) | ranging RMSE path loss / GMM | WLS-phone RMSE / p90 | "
              "WLS-phone-gmm RMSE / p90 |", "|---|---|---|---|"]
    for u, m in rtt["units"].items():
        w = m["wls"]
        lines.append(f"| {u} | {fmt(m['ranging']['pathloss']['rmse_m'])} / {fmt(m['ranging']['gmm']['rmse_m'])} | "
                     f"{fmt(w['wls-phone']['rmse_m'])} / {fmt(w['wls-phone']['p90_m'])} | "
                     f"{fmt(w['wls-phone-gmm']['rmse_m'])} / {fmt(w['wls-phone-gmm']['p90_m'])} |")
    return "\n".join(lines) + "\n"


def ble_table(ble) -> str:
    s = ble["summary"]
    fsc = s["feature_scores"]
    lines = [f"Feature: **{s['feature']}** (leave-one-track-out -ln p(d given rss): log10 d "
             f"{fsc['log10d']['nll']:.3f}, d {fsc['d']['nll']:.3f}).", "",
             "| track (held out) | fixes / epochs | WLS-phone RMSE / p90 | WLS-phone-gmm RMSE / p90 | "
             "ranging RMSE path loss / GMM |", "|---|---|---|---|---|"]
    for u, m in ble["units"].items():
        w = m["wls"]
        lines.append(f"| {u} | {w['wls-phone']['epochs_with_fix']} / {w['wls-phone']['epochs']} | "
                     f"{fmt(w['wls-phone']['rmse_m'])} / {fmt(w['wls-phone']['p90_m'])} | "
                     f"{fmt(w['wls-phone-gmm']['rmse_m'])} / {fmt(w['wls-phone-gmm']['p90_m'])} | "
                     f"{fmt(m['ranging']['pathloss']['rmse_m'])} / {fmt(m['ranging']['gmm']['rmse_m'])} |")
    p = s["pooled"]
    lines.append(f"| all tracks | | {fmt(p['wls-phone']['rmse_m'])} / {fmt(p['wls-phone']['p90_m'])} | "
                 f"{fmt(p['wls-phone-gmm']['rmse_m'])} / {fmt(p['wls-phone-gmm']['p90_m'])} | "
                 f"{fmt(p['pathloss']['rmse_m'])} / {fmt(p['gmm']['rmse_m'])} |")
    return "\n".join(lines) + "\n"


def bench_table(path: Path) -> str:
    import json

    rows = [r for r in json.loads(path.read_text()) if r["name"].startswith("rss.")]
    lines = [f"_From `{path.name}` written by `benchmarks/run.py -k bench_rss`; fill with "
             f"`scripts/figures_rss.py --bench {path.name}`._", "",
             "| benchmark | ours s | baseline | baseline s | ratio | target | met | notes |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        extra = {k: v for k, v in r.items() if k not in ("name", "ours_s", "baseline", "baseline_s",
                                                          "target", "met", "ratio")}
        notes = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in extra.items())
        lines.append(f"| {r['name']} | {r['ours_s']:.4g} | {r['baseline']} | {r['baseline_s']:.4g} | "
                     f"{r['ratio']:.3g} | {r['target']} | {'yes' if r['met'] else 'no'} | {notes} |")
    return "\n".join(lines) + "\n"


def replace_block(text: str, name: str, body: str) -> str:
    pat = re.compile(rf"(<!-- BEGIN {name} -->\n).*?(<!-- END {name} -->)", re.S)
    if not pat.search(text):
        raise SystemExit(f"docs/rss.md has no <!-- BEGIN {name} --> block")
    return pat.sub(lambda m: m.group(1) + body + m.group(2), text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "figures")
    ap.add_argument("--seeds", type=int, nargs="*", default=[1, 2],
                    help="extra replica seeds for the model-selection table")
    ap.add_argument("--no-real", action="store_true", help="skip rtt_hku and ble_tetam")
    ap.add_argument("--bench", type=Path, default=None,
                    help="only fill the benchmark table from this benchmarks/run.py JSON output")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    blocks: dict[str, str] = {}
    if args.bench is not None:
        text = DOC.read_text(encoding="utf-8")
        body = bench_table(args.bench)
        print(body)
        DOC.write_text(replace_block(text, "bench", body), encoding="utf-8")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        roots = {"default": simulate(Path(tmp) / "default", None)}
        for s in args.seeds:
            roots[str(s)] = simulate(Path(tmp) / f"seed{s}", s)
        res = replica_results(roots["default"])
        files = replica_figures(res, args.out)
        blocks["replica"] = markdown_tables(res)
        blocks["features"] = feature_table(res["model"])
        blocks["case_a"] = case_a_table(roots["default"])
        blocks["selection"] = model_selection_table(roots)
    if not args.no_real:
        from pocketnav.datasets import ble_tetam, rtt_hku

        rtt = rtt_hku.validate(DATA / "rtt_hku")
        ble = ble_tetam.validate(DATA / "ble_tetam")
        blocks["rtt_hku"] = rtt_table(rtt)
        blocks["ble_tetam"] = ble_table(ble)
        files += real_figures(rtt, ble, args.out)
    stamp = f"_Computed by `scripts/figures_rss.py` with pocketnav {__version__}._\n\n"
    text = DOC.read_text(encoding="utf-8")
    for name, body in blocks.items():
        print(f"## {name}\n\n{body}")
        text = replace_block(text, name, stamp + body)
    DOC.write_text(text, encoding="utf-8")
    for f in files:
        print("wrote", f.relative_to(REPO))
    return 0


if __name__ == "__main__":
    sys.exit(main())
