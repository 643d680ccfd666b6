"""The report: self-contained HTML + Markdown; our numbers come from the results, the paper's are
labelled."""

from __future__ import annotations

import numpy as np

from pocketnav.pipeline import evaluate_tracks
from pocketnav.records import Trajectory
from pocketnav.report import (
    LABEL,
    PathRun,
    anchor_rows,
    best_causal,
    format_tables,
    improvement_rows,
    shown_methods,
    table_rows,
    truth_rows,
    write_report,
)
from pocketnav.report.findings import findings
from test_metrics import _session

METHODS = ("imu", "wls-phone", "ekf-phone", "wls-smart", "ekf-smart")


def _runs():
    s = _session()
    te = s.t_start_s + np.arange(1, 101)
    rng = np.random.default_rng(0)
    tracks = {m: Trajectory(te, te + rng.normal(0, k + 1, te.size), rng.normal(0, k + 1, te.size), m)
              for k, m in enumerate(METHODS)}
    m = evaluate_tracks(s, tracks)
    return s, tracks, m


def test_report_numbers_come_from_the_results(tmp_path):
    s, tracks, m = _runs()
    runs = {p: PathRun(p, s, tracks, m, ["watch missing in epoch 7"]) for p in ("path1", "path2", "path3")}
    res = {"paths": {p: m for p in runs}, "seed": 42, "version": "9.9.9", "config": {"ekf": {"r": 1}},
           "paper_replica": True}
    # a recognisable value in one cell must appear in the tables
    import copy

    res = copy.deepcopy(res)
    res["paths"]["path2"]["methods"]["ekf-phone"]["rmse_m"] = 123.456
    w = write_report(tmp_path, runs, res)
    html = w["html"].read_text()
    md = w["markdown"].read_text()
    for text in (html, md):
        assert "123.46" in text
        assert "seed 42" in text and "9.9.9" in text
        assert "watch missing in epoch 7" in text
        assert "paper" in text
    assert html.count("data:image/png;base64,") == 1 + 2 * 3  # histogram + tracks and CDF per path
    assert "src=\"figures/" not in html  # self-contained
    for k in ("anchors_hist", "tracks_path1", "cdf_path3"):
        assert (tmp_path / "figures" / f"{k}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    hdr, rows = table_rows(res, "p90_m")
    assert "path1 paper" in hdr
    ekf_row = rows[METHODS.index("ekf-smart")]
    assert ekf_row[hdr.index("path1 paper")] == "2.9"  # the paper's published value, labelled
    assert rows[METHODS.index("imu")][hdr.index("path1 paper")] == ""  # not published: left blank
    assert "123.46" in format_tables(res)


def test_beyond_table_rows_come_from_the_results_and_the_paper_row_only_for_its_paths():
    from pocketnav.report import beyond_rows

    _, _, m = _runs()
    extra = {"methods": {"ekf-smart-pl-tc": {"rmse_m": 1.234567, "p90_m": 2.345678}}}
    res = {"paths": {p: {**m, "beyond_paper": extra} for p in ("path1", "path2", "path3")},
           "paper_replica": True}
    header, rows = beyond_rows(res)
    labels = [r[0] for r in rows]
    assert "EKF-smart, tightly coupled, path-loss ranges per receiver (beyond the paper)" in labels
    tc = rows[labels.index("EKF-smart, tightly coupled, path-loss ranges per receiver (beyond the paper)")]
    assert tc[1:3] == ["1.23", "2.35"]
    assert rows[-1] == ["paper, EKF-smart (published p90)", "", "2.90", "", "4.40", "", "6.30"]
    other = {"paths": {"walk_a": {**m, "beyond_paper": extra}}}
    assert not any(r[0].startswith("paper") for r in beyond_rows(other)[1])
    # a user's building whose walks are also called path1..3: no paper row either
    assert not any(r[0].startswith("paper") for r in beyond_rows({**res, "paper_replica": False})[1])


BEST, BEST_RTS = "ekf-smart-pl-tc", "ekf-smart-pl-tc-rts"


def _users_building():
    """Three walks of a user's building named like the paper's paths, with two methods beyond the
    paper (the better one must be chosen) and the smoothed track of the best."""
    s, tracks, _ = _runs()
    te = tracks["imu"].t_s
    rng = np.random.default_rng(1)
    extra = {nm: Trajectory(te, te + rng.normal(0, sd, te.size), rng.normal(0, sd, te.size), nm)
             for nm, sd in ((BEST, 0.3), ("ekf-smart-tc", 0.6), (BEST_RTS, 0.2))}
    from pocketnav.fusion.config import FusionConfig

    m = evaluate_tracks(s, tracks)
    ev = evaluate_tracks(s, extra)  # as pipeline.evaluate_run files the methods beyond the paper
    m["beyond_paper"] = {k: ev[k] for k in ("methods", "methods_vs_truth")}
    runs = {p: PathRun(p, s, {**tracks, **extra}, m) for p in ("path1", "path2", "path3")}
    results = {"paths": {p: m for p in runs}, "seed": 3, "version": "9.9.9",
               "config": FusionConfig().to_dict(), "paper_replica": False,
               "best_causal": best_causal({p: m for p in runs})}
    return runs, results


def test_a_users_building_shows_no_paper_values_and_the_best_causal_method_everywhere(tmp_path):
    """Issue 16 (item 7): the report of another building printed 'paper 44 / 61', empty paper
    columns, and only the paper's five methods."""
    runs, results = _users_building()
    assert results["best_causal"]["method"] == BEST
    assert results["best_causal"]["smoothed"] == BEST_RTS
    for key in ("rmse_m", "p90_m"):
        header, rows = table_rows(results, key)
        assert not any("paper" in h for h in header)
        labels = [r[0] for r in rows]
        assert labels[:5] == [LABEL[m] for m in METHODS]
        assert labels[5:] == [f"{BEST} (best causal beyond the paper)",
                              f"{BEST_RTS} (the same, RTS-smoothed offline)"]
        want = results["paths"]["path1"]["beyond_paper"]["methods"][BEST][key]
        assert rows[5][1] == f"{want:.2f}"
    for rows_of in (anchor_rows, improvement_rows):
        assert not any("paper" in h for h in rows_of(results)[0])
    header, rows = truth_rows(results)
    assert [r[0] for r in rows][5:7] == labels[5:]
    assert all(c != "–" for c in rows[5][1:])  # the best method's errors vs truth are there
    w = write_report(tmp_path, runs, results, floor={"outline": [[0, -20], [110, -20], [110, 20]]})
    for text in (w["html"].read_text(), w["markdown"].read_text()):
        assert "paper Figure" not in text and "| 44 |" not in text and "44 %" not in text
        assert "path1 paper" not in text and "not recoverable" not in text
        assert labels[5] in text and labels[6] in text
    assert labels[5] in format_tables(results) and labels[6] in format_tables(results)
    # the printed tables carry the errors against the truth too (issue 13), the same methods
    printed = format_tables(results)
    truth_part = printed.split("against the exact (simulated) truth")[1].split("improvement")[0]
    assert labels[5] in truth_part and labels[6] in truth_part and LABEL["ekf-smart"] in truth_part
    assert "landmark reference itself" in truth_part
    assert f"{results['paths']['path1']['beyond_paper']['methods_vs_truth'][BEST]['p90_m']:.2f}" in truth_part
    # the replica keeps the paper's values
    assert "path1 paper" in table_rows({**results, "paper_replica": True}, "p90_m")[0]


def test_the_report_says_when_a_filter_ignores_the_radio(tmp_path):
    """Issue 16 (item 7/10): a tuned r_xy_m2 = 2304 m2 made EKF-smart ignore WiFi (NIS/dof 0.11)
    and nothing said so."""
    import copy

    runs, results = _users_building()
    results = copy.deepcopy(results)
    results["config"]["ekf"]["r_xy_m2"] = 2304.0
    for r in results["paths"].values():
        r["methods"]["ekf-smart"]["nis"] = {"mean_per_dof": 0.11, "share_above_chi2_95": 0.0}
        r["methods"]["ekf-phone"]["nis"] = {"mean_per_dof": 0.9, "share_above_chi2_95": 0.05}
    found = findings(results, shown_methods(results, METHODS))
    assert len(found) == 1 and found[0].startswith("ekf-smart all but ignores the radio")
    assert "0.11 (path1)" in found[0] and "r_xy_m2 = 2304 m2 (sigma 48 m)" in found[0]
    w = write_report(tmp_path, runs, results)
    assert "ekf-smart all but ignores the radio" in w["markdown"].read_text()
    assert "ekf-smart all but ignores the radio" in format_tables(results)
    results["paths"]["path2"]["methods"]["ekf-smart"]["nis"]["mean_per_dof"] = 0.5
    assert findings(results, shown_methods(results, METHODS)) == []  # not on every path: no claim



def test_the_smoothed_counterpart_is_the_filters_own_offline_smoother():
    """The report pairs the best causal method with the same spec's offline smoother: RTS for a
    Kalman filter, the fixed-lag smoother for the particle filter (not a ``-rts`` name suffix,
    which the particle filter has not got)."""
    from pocketnav.report.findings import smoothed_counterpart

    assert smoothed_counterpart("ekf-smart-pl-tc") == "ekf-smart-pl-tc-rts"
    assert smoothed_counterpart("pf-smart-pl") == "pf-smart-pl-smooth"
    assert smoothed_counterpart("ekf-phone") is None  # the table has no ekf-phone-rts
    assert smoothed_counterpart("imu") is None
