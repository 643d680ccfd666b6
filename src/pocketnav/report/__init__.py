"""The experiment report: a self-contained HTML page (figures embedded as base64 PNG) and Markdown
(figures alongside in ``figures/``).

Content: Tables 1 and 2 (RMSE and p90 per path and method), the improvement percentages, the anchor
statistics (Figure 4), per path the floor plan (outline and walls) with anchors, reference path and
tracks (Figures 5-7) and the error CDFs (Figures 8-10), truth-based errors when the sessions are
simulated, the findings (:mod:`pocketnav.report.findings`: a filter that ignores the radio, a tuning
on the edge of its search), the notes of the run, and its configuration, seed and version.

Every table and figure shows the paper's five methods and the best causal method beyond them with
its smoothed track (``results["best_causal"]``). The paper's published values
(:mod:`pocketnav.report.paper`, the only typed-in numbers, labelled) appear only when the run is the
paper's replica (``results["paper_replica"]``); every other number is read from the run's results.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pocketnav.records import Trajectory
from pocketnav.report import paper, render
from pocketnav.report.findings import best_causal, findings, is_paper_replica, shown_methods
from pocketnav.report.render import Block
from pocketnav.session import Session

METHODS = ("imu", "wls-phone", "ekf-phone", "wls-smart", "ekf-smart")
LABEL = {"imu": "IMU", "wls-phone": "WLS-phone", "ekf-phone": "EKF-phone", "wls-smart": "WLS-smart",
         "ekf-smart": "EKF-smart", "ekf-phone-hb": "EKF-phone + heading bias (beyond the paper)",
         "ekf-smart-hb": "EKF-smart + heading bias (beyond the paper)",
         "ekf-phone-tc": "EKF-phone, tightly coupled (beyond the paper)",
         "ekf-smart-tc": "EKF-smart, tightly coupled (beyond the paper)",
         "ekf-smart-pl-tc": "EKF-smart, tightly coupled, path-loss ranges per receiver (beyond the paper)",
         "ekf-smart-rts": "EKF-smart, RTS-smoothed (offline, beyond the paper)",
         "ekf-smart-hb-rts": "EKF-smart + heading bias, RTS-smoothed (offline, beyond the paper)",
         "ekf-phone-tc-rts": "EKF-phone, tightly coupled, RTS-smoothed (offline, beyond the paper)",
         "ekf-smart-tc-rts": "EKF-smart, tightly coupled, RTS-smoothed (offline, beyond the paper)",
         "ekf-smart-pl-tc-rts": "EKF-smart, tightly coupled, path-loss ranges per receiver, "
                                "RTS-smoothed (offline, beyond the paper)"}

__all__ = ["LABEL", "METHODS", "PathRun", "anchor_rows", "best_causal", "beyond_rows",
           "format_tables", "improvement_rows", "is_paper_replica", "md_table", "method_label",
           "method_stats", "nis_rows", "shown_methods", "table_rows", "text_table", "truth_rows",
           "write_report"]


def _paper(results: Mapping[str, Any]) -> bool:
    """Whether the paper's published values belong in this report (the replica only)."""
    return bool(results.get("paper_replica"))


def _shown(results: Mapping[str, Any]) -> list[str]:
    return shown_methods(results, METHODS)


def method_label(results: Mapping[str, Any], method: str) -> str:
    """A method's row label: the paper's five by their names in the paper, the best causal method
    and its smoothed track by name and role."""
    b = results.get("best_causal") or {}
    if method in METHODS:
        return LABEL[method]
    if method == b.get("method"):
        return f"{method} (best causal beyond the paper)"
    if method == b.get("smoothed"):
        return f"{method} (the same, RTS-smoothed offline)"
    return LABEL.get(method, method)


def method_stats(path_result: Mapping[str, Any], method: str, block: str = "methods"
                 ) -> Mapping[str, Any]:
    """A method's statistics in one path's results: the paper's five under ``block``, the others
    under ``beyond_paper``'s ``block``."""
    return (path_result.get(block, {}).get(method)
            or path_result.get("beyond_paper", {}).get(block, {}).get(method) or {})


@dataclass
class PathRun:
    """One evaluated session: its records, the methods' tracks and its metrics dict."""

    name: str
    session: Session
    tracks: dict[str, Trajectory]
    metrics: dict[str, Any]
    notes: list[str] = field(default_factory=list)


def _fmt(v: Any, nd: int = 2) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def table_rows(results: Mapping[str, Any], key: str) -> tuple[list[str], list[list[str]]]:
    """Header and rows of a methods x paths table of ``key`` (``rmse_m`` or ``p90_m``): the shown
    methods (:func:`shown_methods`), with the paper's value beside ours where it is published
    (the replica only)."""
    paths = list(results["paths"])
    with_paper = key == "p90_m" and _paper(results)
    header = ["method"]
    for p in paths:
        header += [f"{p} ours"] + ([f"{p} paper"] if with_paper else [])
    rows = []
    for m in _shown(results):
        row = [method_label(results, m)]
        for p in paths:
            row.append(_fmt(method_stats(results["paths"][p], m).get(key)))
            if with_paper:
                pv = paper.EKF_SMART_P90_M.get(p) if m == "ekf-smart" else None
                row.append(_fmt(pv, 1) if pv is not None else "")
        rows.append(row)
    return header, rows


def improvement_rows(results: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    paths = list(results["paths"])
    cols = ("ours", "paper") if _paper(results) else ("ours",)
    header = ["improvement (RMSE), %"] + [f"{p} {w}" for p in paths for w in cols]
    rows = []
    for key in paper.IMPROVEMENT_PCT:
        row = [key.replace("_vs_", " vs ")]
        for p in paths:
            v = results["paths"][p].get("improvements_pct", {}).get(key, {}).get("rmse")
            row += [_fmt(v, 1)] + ([_fmt(paper.IMPROVEMENT_PCT[key].get(p), 1)]
                                   if _paper(results) else [])
        rows.append(row)
    return header, rows


def anchor_rows(results: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    with_paper = _paper(results)
    cols = [(">=3 anchors phone", "phone_ge3_share", 100, paper.GE3_SHARE["phone"] * 100),
            (">=3 phone+watch", "combined_ge3_share", 100, paper.GE3_SHARE["combined"] * 100),
            ("extra measurements %", "extra_measurements_pct", 1, None)]
    header = ["path"]
    for name, *_ in cols:
        header += [name] + (["paper"] if with_paper else [])
    rows = []
    for p, r in results["paths"].items():
        a = r["anchors"]
        row = [p]
        for _, k, scale, pv in cols:
            v = a.get(k)
            row.append(_fmt(None if v is None else scale * v, 1))
            if with_paper:
                pub = pv if pv is not None else paper.EXTRA_MEASUREMENTS_PCT.get(p)
                row.append(_fmt(pub, 0))
        rows.append(row)
    return header, rows


def truth_rows(results: Mapping[str, Any]) -> tuple[list[str], list[list[str]]] | None:
    paths = [p for p, r in results["paths"].items() if "methods_vs_truth" in r]
    if not paths:
        return None
    header = ["method (vs exact truth)"] + [f"{p} {k}" for p in paths for k in ("RMSE", "p90")]
    rows = []
    for m in _shown(results):
        row = [method_label(results, m)]
        for p in paths:
            st = method_stats(results["paths"][p], m, "methods_vs_truth")
            row += [_fmt(st.get("rmse_m")), _fmt(st.get("p90_m"))]
        rows.append(row)
    row = ["landmark reference itself"]
    for p in paths:
        st = results["paths"][p].get("reference_vs_truth", {})
        row += [_fmt(st.get("rmse_m")), _fmt(st.get("p90_m"))]
    rows.append(row)
    return header, rows


def beyond_rows(results: Mapping[str, Any]) -> tuple[list[str], list[list[str]]] | None:
    """RMSE / p90 of the beyond-the-paper methods, beside the paper's EKF-smart, per path."""
    paths = [p for p, r in results["paths"].items() if "beyond_paper" in r]
    if not paths:
        return None
    names = list(results["paths"][paths[0]]["beyond_paper"]["methods"])
    header = ["method"] + [f"{p} {k}" for p in paths for k in ("RMSE", "p90")]
    rows: list[list[str]] = []
    for m in ["ekf-phone", "ekf-smart"] + names:
        row: list[str] = [str(LABEL.get(m, m))]
        for p in paths:
            r = results["paths"][p]
            st = r["methods"].get(m) or r["beyond_paper"]["methods"].get(m, {})
            row += [_fmt(st.get("rmse_m")), _fmt(st.get("p90_m"))]
        rows.append(row)
    if _paper(results) and all(p in paper.EKF_SMART_P90_M for p in paths):
        rows.append(["paper, EKF-smart (published p90)"]
                    + [c for p in paths for c in ("", _fmt(paper.EKF_SMART_P90_M[p]))])
    return header, rows


def nis_rows(results: Mapping[str, Any]) -> tuple[list[str], list[list[str]]] | None:
    """EKF consistency per path: sum(NIS)/sum(dof) and the share above the chi2 95 % point."""
    paths = list(results["paths"])
    rows = []
    best = (results.get("best_causal") or {}).get("method")
    for m in ("ekf-phone", "ekf-smart", *([best] if best else [])):
        row = [method_label(results, m)]
        for p in paths:
            n = method_stats(results["paths"][p], m).get("nis") or {}
            row += [_fmt(n.get("mean_per_dof")), _fmt(n.get("share_above_chi2_95"), 3)]
        rows.append(row)
    if all(c == "–" for r in rows for c in r[1:]):
        return None
    header = ["EKF consistency"] + [f"{p} {k}" for p in paths for k in ("NIS/dof", "> chi2 95%")]
    return header, rows


def text_table(header: list[str], rows: list[list[str]]) -> str:
    """Fixed-width text table (what the demo prints)."""
    w = [max(len(str(c)) for c in col) for col in zip(header, *rows, strict=True)]
    line = "  ".join(h.ljust(w[i]) if i == 0 else h.rjust(w[i]) for i, h in enumerate(header))
    out = [line, "-" * len(line)]
    for r in rows:
        out.append("  ".join(c.ljust(w[i]) if i == 0 else c.rjust(w[i]) for i, c in enumerate(r)))
    return "\n".join(out)


def md_table(header: list[str], rows: list[list[str]]) -> str:
    """A Markdown table (the studies' documents use it too)."""
    return render.markdown([("table", header, rows)]).rstrip("\n")


def format_tables(results: Mapping[str, Any]) -> str:
    """Tables 1 and 2 (against the landmark reference), the same methods against the exact truth
    when the sessions have it, and the improvements, as text."""
    parts = ["Table 1. RMSE (m) vs the landmark reference",
             text_table(*table_rows(results, "rmse_m")), "",
             "Table 2. 90th percentile of the error (m)"
             + ("; paper: the published EKF-smart values" if _paper(results) else ""),
             text_table(*table_rows(results, "p90_m")), ""]
    truth = truth_rows(results)
    if truth is not None:
        parts += ["The same methods against the exact (simulated) truth (m); the last row is the "
                  "landmark reference's own error", text_table(*truth), ""]
    parts.append(text_table(*improvement_rows(results)))
    found = findings(results, _shown(results))
    if found:
        parts += ["", "Findings:", *[f"- {f}" for f in found]]
    return "\n".join(parts)


def _png(fig: Any) -> bytes:
    import matplotlib.pyplot as plt  # present: figures.py checked it

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def write_report(out_dir: str | Path, runs: Mapping[str, PathRun], results: Mapping[str, Any],
                 floor: Mapping[str, Any] | None = None, title: str = "pocketnav experiment report",
                 ) -> dict[str, Path]:
    """Write ``report.html`` (self-contained), ``report.md`` and ``figures/*.png`` into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Existing (or new) folder.
    runs : mapping path name -> PathRun
        Sessions, tracks and metrics.
    results : mapping
        The run's results (``{"paths": {...}, "seed", "version", "config", ...}``).
    floor : mapping, optional
        Floor plan for the track figures (``{"outline": ..., "walls": [...]}``, floor-frame m).

    Returns
    -------
    dict name -> Path
        ``html``, ``markdown`` and one entry per figure.
    """
    from pocketnav.report.figures import _plt, fig_anchor_hist, fig_cdf, fig_tracks, method_errors

    _plt()  # a clear ConfigError before any work when matplotlib is missing
    out = Path(out_dir)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    with_paper = _paper(results)
    shown = _shown(results)
    figs: dict[str, bytes] = {}
    figs["anchors_hist"] = _png(fig_anchor_hist([r.metrics["anchors"] for r in runs.values()],
                                                "Distinct anchors per epoch (all paths)",
                                                paper.GE3_SHARE if with_paper else None))
    for p, r in runs.items():
        tracks = {m: r.tracks[m] for m in shown if m in r.tracks}
        figs[f"tracks_{p}"] = _png(fig_tracks(r.session, tracks, p, floor))
        figs[f"cdf_{p}"] = _png(fig_cdf(method_errors(r.session, tracks), f"Error CDF, {p}",
                                        paper.EKF_SMART_P90_M.get(p) if with_paper else None))
    written: dict[str, Path] = {}
    for k, b in figs.items():
        fp = figdir / f"{k}.png"
        fp.write_bytes(b)
        written[k] = fp

    cfg_json = json.dumps({k: results.get(k) for k in ("version", "seed", "config", "inputs")},
                          indent=2, default=str)
    notes = [f"{p}: {n}" for p, r in runs.items() for n in r.notes]
    found = findings(results, shown)
    best = results.get("best_causal") or {}

    def img(k: str, alt: str) -> Block:
        return ("img", f"figures/{k}.png", alt)

    fig_ref = " (paper Figures 5-7)" if with_paper else ""
    cdf_ref = " (paper Figures 8-10)" if with_paper else ""
    intro = f"pocketnav {results.get('version')}, seed {results.get('seed')}. "
    intro += ("All numbers are computed by this run, except the columns and lines marked 'paper' "
              "(published values of Correa et al. 2016, Sensors 16(11):1903)." if with_paper else
              "All numbers are computed by this run. The paper's methods are run as in Correa et "
              "al. 2016; its published values belong to its own building and are not shown.")
    if best.get("method"):
        intro += (f" Next to the paper's five methods every table and figure shows the best causal "
                  f"method beyond them, {best['method']} ({best.get('chosen_by', '')})"
                  + (f", and its offline smoothed track {best['smoothed']}"
                     if best.get("smoothed") else "") + ".")
    blocks: list[Block] = [
        ("h", 1, title), ("p", intro),
        ("h", 2, "Table 1. RMSE (m) per path and method, vs the landmark reference"),
        ("table", *table_rows(results, "rmse_m"))]
    if with_paper:
        blocks.append(("p", f"Paper: Table 1 values were not recoverable (image); the text gives "
                            f"the best RMSE as {paper.BEST_RMSE_M} m (path not stated)."))
    blocks += [
        ("h", 2, "Table 2. 90th percentile of the error (m) per path and method"),
        ("table", *table_rows(results, "p90_m")),
        ("h", 2, "Findings"), ("list", found),
        ("h", 2, "Improvement percentages (RMSE-based)"),
        ("table", *improvement_rows(results)),
        ("h", 2, "Anchors per epoch" + (" (Figure 4)" if with_paper else "")),
        ("table", *anchor_rows(results)),
        img("anchors_hist", "distinct anchors per 1 s epoch, phone vs phone + watch"
            + (" (paper Figure 4)" if with_paper else ""))]
    # optional sections: heading, explanation, the rows (None: the results have nothing to show)
    optional = [
        ("Errors against the exact (simulated) truth",
         "The landmark reference assumes constant speed between presses; its own error against the "
         "truth is the last row.",
         truth_rows),
        ("Beyond the paper: heading-bias state, tight coupling, smoothing",
         "The paper's EKF takes the PDR heading as a direct measurement, so gyro heading drift "
         "passes into the filter. The heading-bias variant (-hb) adds the PDR heading bias to the "
         "state (psi_pdr = psi + b), made observable by the WLS fixes. The tightly-coupled filter "
         "(-tc) has the same state but takes each range to an anchor as its own measurement "
         "instead of the WLS fix, so it also corrects with one or two anchors. Each is tuned "
         "separately on the same calibration walk. The -rts tracks are the filters' runs smoothed "
         "backwards (Rauch-Tung-Striebel): offline results, since an epoch then also uses later "
         "measurements. Errors vs the landmark reference, m.",
         beyond_rows),
        ("EKF consistency (normalised innovations)",
         "NIS/dof is 1 and the share above the chi-square 95 % point is 0.05 when Q and R match "
         "the actual errors; larger values mean the filter is over-confident.",
         nis_rows),
    ]
    for heading, text, rows_of in optional:
        rows = rows_of(results)
        if rows is not None:
            blocks += [("h", 2, heading), ("p", text), ("table", *rows)]
    for p in runs:
        blocks += [("h", 2, f"{p}"),
                   img(f"tracks_{p}", f"{p}: floor plan, anchors, reference path and tracks"
                       + (fig_ref if floor else f"{fig_ref}; no floor plan given (a session's "
                          "meta.json 'floor_plan', docs/format.md)")),
                   img(f"cdf_{p}", f"{p}: error CDFs{cdf_ref}")]
    blocks += [("h", 2, "Notes"), ("list", notes), ("h", 2, "Configuration, seed and version"),
               ("code", cfg_json)]

    from pocketnav.csvio import atomic_write_text

    atomic_write_text(out / "report.md", render.markdown(blocks))
    atomic_write_text(out / "report.html", render.html_page(blocks, title, out))
    written["markdown"] = out / "report.md"
    written["html"] = out / "report.html"
    return written
