"""Five-seed study of the paper's experiment: mean +- std of every Table 1 / Table 2 cell.

Runs the replica's own seed and the next four as one ``pocketnav batch`` (``docs/batch.md``:
each seed as ``pocketnav demo --seed N`` runs it, the seeds and their walks in parallel on a Dask
LocalCluster of ``--workers`` processes; a ``--work`` folder of an earlier run is continued), then
writes ``docs/results.md`` (tables of mean +- std, the per-seed values, whether the
paper's ordering holds for the mean and for each seed) and ``docs/figures/results_rmse.png`` /
``docs/figures/results_p90.png``.

Usage::

    .venv/bin/python scripts/seeds.py [--n 5] [--out docs] [--work /tmp/pocketnav-seeds] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pocketnav import __version__
from pocketnav.batch import parse_spec, run_batch
from pocketnav.fusion.methods import METHODS, method_names, method_spec
from pocketnav.report import LABEL, md_table, paper
from pocketnav.sim import REPLICA, load_scenario

PATHS = ("path1", "path2", "path3")
EXTRA_METHODS = tuple(m for m in method_names(paper=False) if not method_spec(m).needs_plan)
"""The default demo's methods beyond the paper (the map-aware ones run only with --map-aware)."""


def ordering_checks(paths: dict) -> dict[str, bool]:
    """The issue's ordering claims on one set of per-path metrics (``{path: {method: {...}}}``)."""
    out = {}
    for p, m in paths.items():
        r = {k: m[k]["rmse_m"] for k in METHODS}
        q = {k: m[k]["p90_m"] for k in METHODS}
        out[f"{p}: EKF-smart lowest RMSE"] = min(r, key=r.get) == "ekf-smart"
        out[f"{p}: EKF-smart lowest p90"] = min(q, key=q.get) == "ekf-smart"
        out[f"{p}: EKF-smart p90 <= paper ({paper.EKF_SMART_P90_M[p]} m)"] = \
            q["ekf-smart"] <= paper.EKF_SMART_P90_M[p]
        out[f"{p}: WLS-smart < WLS-phone (RMSE)"] = r["wls-smart"] < r["wls-phone"]
        out[f"{p}: EKF-smart < EKF-phone (RMSE)"] = r["ekf-smart"] < r["ekf-phone"]
        out[f"{p}: EKF-smart < IMU (RMSE)"] = r["ekf-smart"] < r["imu"]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5)
    ap.add_argument("--out", default="docs")
    ap.add_argument("--work", default=None,
                    help="the batch's output folder (an earlier run's is continued: complete "
                         "seeds are not run again)")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    args = ap.parse_args(argv)
    scenario = load_scenario(REPLICA)
    seeds = [scenario.seed + i for i in range(args.n)]
    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="pocketnav-seeds-"))
    spec = parse_spec({"batch": {"name": "seeds", "figures": True},
                       "inputs": [{"scenario": "paper-replica", "seeds": seeds}]}, "seeds.py")
    t0 = time.perf_counter()
    doc = run_batch(spec, work, workers=args.workers)
    elapsed = time.perf_counter() - t0
    if doc["counts"]["failed"]:
        print(open(work / "report.md", encoding="utf-8").read(), file=sys.stderr)
        return 2
    rec = {s: work / f"{scenario.name}-seed{s}" for s in seeds}
    runs = {s: json.loads((rec[s] / "results.json").read_text(encoding="utf-8")) for s in seeds}
    vals = {key: {p: {m: np.array([runs[s]["paths"][p]["methods"][m][key] for s in seeds], float)
                      for m in METHODS} for p in PATHS} for key in ("rmse_m", "p90_m")}
    mean_paths = {p: {m: {k: float(vals[k][p][m].mean()) for k in ("rmse_m", "p90_m")}
                      for m in METHODS} for p in PATHS}
    checks_mean = ordering_checks(mean_paths)
    checks_seed = {s: ordering_checks({p: runs[s]["paths"][p]["methods"] for p in PATHS})
                   for s in seeds}

    out = Path(args.out)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for key, title in (("rmse_m", "RMSE"), ("p90_m", "90th percentile")):
        fig, ax = plt.subplots(figsize=(8, 4))
        w = 0.15
        for j, m in enumerate(METHODS):
            mu = [vals[key][p][m].mean() for p in PATHS]
            sd = [vals[key][p][m].std(ddof=1) if len(seeds) > 1 else 0.0 for p in PATHS]
            ax.bar(np.arange(3) + (j - 2) * w, mu, w, yerr=sd, capsize=3, label=LABEL[m])
        if key == "p90_m":
            ax.plot(np.arange(3) + 2 * w, [paper.EKF_SMART_P90_M[p] for p in PATHS], "kx", ms=9,
                    label="paper EKF-smart p90")
        ax.set_xticks(np.arange(3), PATHS)
        ax.set_ylabel(f"{title} (m)")
        ax.set_title(f"{title} per path and method, mean +- std over {len(seeds)} seeds")
        ax.legend(fontsize=8, ncol=3)
        ax.grid(alpha=0.3, axis="y")
        fig.tight_layout()
        fig.savefig(figdir / f"results_{key.split('_')[0]}.png", dpi=110)
        plt.close(fig)

    # the default seed's report figures, for docs/results.md and docs/fusion.md
    import shutil

    for f in sorted((rec[seeds[0]] / "figures").glob("*.png")):
        shutil.copyfile(f, figdir / f"results_seed{seeds[0]}_{f.name}")

    def cell(a: np.ndarray) -> str:
        return f"{a.mean():.2f} ± {a.std(ddof=1):.2f}" if a.size > 1 else f"{a.mean():.2f}"

    import subprocess

    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             check=True, cwd=Path(__file__).resolve().parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        rev = "unknown"
    lines = [
        "# Results: the paper's experiment on the simulated replica, over seeds",
        "",
        f"Generated by `.venv/bin/python scripts/seeds.py --n {args.n}` at commit {rev} "
        f"(pocketnav {__version__}, "
        f"seeds {seeds}, {elapsed:.0f} s). Each seed simulates the replica (calibration walk + "
        "Paths 1-3), calibrates the RSS models, the step model and the EKF Q/R on the calibration "
        "walk only, runs the five methods and evaluates them against the landmark reference path "
        "(`pocketnav demo --seed N`). Cells: mean ± sample std over the seeds. "
        "Paper values: the published EKF-smart p90 (Table 2 is otherwise lost).",
        "",
    ]
    for key, title in (("rmse_m", "Table 1. RMSE (m)"), ("p90_m", "Table 2. 90th percentile (m)")):
        hdr = ["method"] + list(PATHS)
        rows = [[LABEL[m]] + [cell(vals[key][p][m]) for p in PATHS] for m in METHODS]
        if key == "p90_m":
            rows.append(["paper EKF-smart"] + [f"{paper.EKF_SMART_P90_M[p]}" for p in PATHS])
        lines += [f"## {title}", "", md_table(hdr, rows), "",
                  f"![{title}](figures/results_{key.split('_')[0]}.png)", ""]
    # beyond the paper: the heading-bias EKF variants, beside the paper's EKF
    extra = [m for m in EXTRA_METHODS
             if all("beyond_paper" in runs[s]["paths"][p] for s in seeds for p in PATHS)]
    if extra:
        hdr = ["method"] + [f"{p} {k}" for p in PATHS for k in ("RMSE", "p90")]
        rows = []
        for m in ["ekf-phone", "ekf-smart"] + extra:
            row = [LABEL.get(m, m)]
            for p in PATHS:
                for key in ("rmse_m", "p90_m"):
                    a = np.array([(runs[s]["paths"][p]["methods"].get(m)
                                   or runs[s]["paths"][p]["beyond_paper"]["methods"][m])[key]
                                  for s in seeds], float)
                    row.append(cell(a))
            rows.append(row)
        lines += ["## Beyond the paper: EKF with a PDR heading-bias state, offline RTS smoothing "
                  "(mean ± std, m)", "",
                  md_table(hdr, rows), ""]
    imp_keys = list(paper.IMPROVEMENT_PCT)
    hdr = ["RMSE improvement, %"] + [f"{p} ours" for p in PATHS] + [f"{p} paper" for p in PATHS]
    rows = []
    for k in imp_keys:
        a, b = k.split("_vs_")
        row = [k.replace("_vs_", " vs ")]
        for p in PATHS:
            row.append(cell(100 * (1 - vals["rmse_m"][p][a] / vals["rmse_m"][p][b])))
        row += [f"{paper.IMPROVEMENT_PCT[k][p]}" for p in PATHS]
        rows.append(row)
    lines += ["## Improvement percentages (RMSE-based, per seed then mean ± std)", "",
              md_table(hdr, rows), ""]
    anc = {p: np.array([[runs[s]["paths"][p]["anchors"]["phone_ge3_share"],
                         runs[s]["paths"][p]["anchors"]["combined_ge3_share"]] for s in seeds])
           for p in PATHS}
    rows = [[p, cell(100 * anc[p][:, 0]), cell(100 * anc[p][:, 1])] for p in PATHS]
    rows.append(["paper (all paths)", f"{100 * paper.GE3_SHARE['phone']:.0f}",
                 f"{100 * paper.GE3_SHARE['combined']:.0f}"])
    lines += ["## Epochs with >= 3 distinct anchors, %", "",
              md_table(["path", "phone", "phone + watch"], rows), ""]
    lines += ["## Does the paper's ordering hold?", "",
              md_table(["claim", "mean over seeds"] + [f"seed {s}" for s in seeds],
                       [[c, "yes" if v else "**NO**"] + ["yes" if checks_seed[s][c] else "**NO**"
                                                         for s in seeds]
                        for c, v in checks_mean.items()]), ""]
    lines += [f"## Figures of the default seed ({seeds[0]})", ""]
    for p in PATHS:
        lines += [f"![{p} tracks](figures/results_seed{seeds[0]}_tracks_{p}.png)",
                  f"![{p} CDF](figures/results_seed{seeds[0]}_cdf_{p}.png)", ""]
    lines += [f"![anchors](figures/results_seed{seeds[0]}_anchors_hist.png)", ""]
    lines += ["## Per-seed values", ""]
    for key in ("rmse_m", "p90_m"):
        hdr = ["method / path"] + [f"seed {s}" for s in seeds]
        rows = [[f"{LABEL[m]} {p}"] + [f"{v:.2f}" for v in vals[key][p][m]] for p in PATHS
                for m in METHODS]
        lines += [f"### {key}", "", md_table(hdr, rows), ""]
    (out / "results.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    (work / "seeds.json").write_text(json.dumps({"seeds": seeds, "checks_mean": checks_mean},
                                                indent=2) + "\n")
    print(f"wrote {out / 'results.md'} ({elapsed:.0f} s); runs in {work}")
    return 0 if all(checks_mean.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
