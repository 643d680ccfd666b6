"""The report: self-contained HTML + Markdown; our numbers come from the results, the paper's are
labelled."""

from __future__ import annotations

import numpy as np

from pocketnav.pipeline import evaluate_tracks
from pocketnav.records import Trajectory
from pocketnav.report import PathRun, format_tables, table_rows, write_report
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
    res = {"paths": {p: m for p in runs}, "seed": 42, "version": "9.9.9", "config": {"ekf": {"r": 1}}}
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
    res = {"paths": {p: {**m, "beyond_paper": extra} for p in ("path1", "path2", "path3")}}
    header, rows = beyond_rows(res)
    labels = [r[0] for r in rows]
    assert "EKF-smart, tightly coupled, path-loss ranges per receiver (beyond the paper)" in labels
    tc = rows[labels.index("EKF-smart, tightly coupled, path-loss ranges per receiver (beyond the paper)")]
    assert tc[1:3] == ["1.23", "2.35"]
    assert rows[-1] == ["paper, EKF-smart (published p90)", "", "2.90", "", "4.40", "", "6.30"]
    other = {"paths": {"walk_a": {**m, "beyond_paper": extra}}}
    assert not any(r[0].startswith("paper") for r in beyond_rows(other)[1])
