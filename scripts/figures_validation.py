"""Run `pocketnav validate` on the shared data and refresh docs/figures/validation_*.png.

Usage (from the repository root)::

    .venv/bin/python scripts/figures_validation.py [--data ../shared/data] [--out validation-report]

Prints the per-dataset summary table used in docs/validation.md (Markdown) and the timing.
"""

from __future__ import annotations

import argparse
import re
import shutil
from pathlib import Path

from pocketnav.validate import format_summary, run_validation

REPO = Path(__file__).resolve().parents[1]


HEADLINE = re.compile(r"(rmse_m|p90_m|n_pass|share_pass|all_pass|max_abs_count_error|fix_share|"
                      r"n_executions|n_walks|n_trials|tracks|walks|epochs_with_fix|epochs_total|"
                      r"_worst|all_trials)$")


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def summary_table(doc: dict) -> str:
    """Long-format headline table: dataset, status, units, time, then one row per summary metric."""
    rows = ["| dataset | status | units | time (s) |", "|---|---|---|---|"]
    for name, e in doc["datasets"].items():
        rows.append(f"| {name} | {e['status']} | {len(e.get('units') or {})} | "
                    f"{e.get('elapsed_s') or 0:.1f} |")
    rows += ["", "| dataset | summary metric | value |", "|---|---|---|"]
    for name, e in doc["datasets"].items():
        for k, v in _flat(e.get("summary") or {}).items():
            if "feature_scores" in k or not HEADLINE.search(k.split(".")[-1] if "." in k else k):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                continue
            rows.append(f"| {name} | {k} | {v:.4g} |" if isinstance(v, float)
                        else f"| {name} | {k} | {v} |")
    return "\n".join(rows)


def failures(doc: dict) -> str:
    """Units whose ``pass`` is false, with the checks that failed (any dataset)."""
    rows = ["| dataset | unit | failed checks | details |", "|---|---|---|---|"]
    for name, e in doc["datasets"].items():
        for uid, u in (e.get("units") or {}).items():
            if not isinstance(u, dict) or u.get("pass", True):
                continue
            bad = [k for k, v in u.items() if k.endswith("_ok") and v is False]
            det = {k: v for k, v in u.items() if k in ("placement", "cadence_walking_steps_per_s",
                                                       "n_steps_seated", "count_error", "error")}
            det_s = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
                              for k, v in det.items())
            rows.append(f"| {name} | {uid} | {', '.join(bad) or '-'} | {det_s} |")
    return "\n".join(rows) if len(rows) > 2 else "no failing unit"


def ipin_detail(doc: dict) -> str:
    """Per-trial table of the ipin2023 checks and the beacon identity check."""
    e = doc["datasets"].get("ipin2023")
    if not e or e["status"] != "ok":
        return ""
    rows = ["| trial | phone | level | steps | Weinberg K | PDR RMSE (m) | return-half RMSE (m) | "
            "final error (m, % of length) | net heading change (deg) | BLE alpha | ranging median "
            "abs error (m) | WLS RMSE / p90 (m) | epochs with fix | weighted-centroid RMSE on those "
            "epochs (m) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    beac = ["| trial | beacon (level) | advertisements | corr(RSS, log10 d) at documented "
            "location | best location (corr) |", "|---|---|---|---|---|"]
    for tid, u in e["units"].items():
        if "error" in u:
            rows.append(f"| {tid} | error: {u['error']} |")
            continue
        p, b = u["pdr"], u["ble"]
        w = b.get("wls_test", {})
        wls = (f"{w['rmse_m']:.1f} / {w['p90_m']:.1f}" if w.get("rmse_m") is not None
               else w.get("reason", "-"))
        c = b.get("centroid_test", {}).get("epochs_with_wls_fix", {}).get("rmse_m")
        cen = "-" if c is None else f"{c:.1f}"
        rows.append(
            f"| {tid.replace('IPIN2023_T3_', '')} | {u['phone']} | {u['floor']} | {p['n_steps']} | "
            f"{p['weinberg_k']:.3f} | {p['along_reference']['rmse_m']:.2f} | "
            f"{p['along_reference_return']['rmse_m']:.2f} | {p['final_error_m']:.1f} "
            f"({p['final_error_pct_of_length']:.1f} %) | {p['heading_change_total_deg']:.0f} | "
            f"{b.get('pathloss', {}).get('alpha', float('nan')):.2f} | "
            f"{b.get('ranging_test', {}).get('median_abs_error_m', float('nan')):.1f} | {wls} | "
            f"{w.get('n_epochs_with_fix', 0)} / {w.get('n_epochs_total', 0)} | {cen} |")
        for bid, h in b.get("beacons_heard", {}).items():
            c = h.get("corr_rss_log10d")
            best = (f"{h['best_location']} ({h['best_corr']:.2f}"
                    f"{', ambiguous' if h.get('ambiguous') else ''})" if "best_location" in h
                    else "-")
            beac.append(f"| {tid.replace('IPIN2023_T3_', '')} | {bid} (L{h['floor']}) | {h['n']} | "
                        f"{'-' if c is None else f'{c:.2f}'} | {best} |")
    return "\n".join(rows) + "\n\n" + "\n".join(beac)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=str(REPO / ".." / "shared" / "data"))
    ap.add_argument("--out", default=str(REPO / "validation-report"))
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    doc = run_validation(a.data, a.out, jobs=a.jobs, force=False)
    print(format_summary(doc))
    print(summary_table(doc))
    print()
    print(failures(doc))
    print()
    print(ipin_detail(doc))
    dst = REPO / "docs" / "figures"
    dst.mkdir(parents=True, exist_ok=True)
    for e in doc["datasets"].values():
        for rel in e.get("figures") or []:
            p = Path(a.out) / rel
            name = p.name if p.name.startswith("validation_") else f"validation_{p.name}"
            shutil.copy(p, dst / name)
            print(f"copied {rel} -> docs/figures/{name}")


if __name__ == "__main__":
    main()
