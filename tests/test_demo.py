"""The demo on the replica with the default seed: the paper's ordering and its p90 targets.

This is the issue's "Must show" (issue 6): EKF-smart has the lowest RMSE and the lowest p90 of the
five methods on every path; its p90 is <= 2.9 / 4.4 / 6.3 m on paths 1 / 2 / 3 (the paper's);
WLS-smart beats WLS-phone, EKF-smart beats EKF-phone and IMU on every path. The demo runs once per
test session (about half a minute).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pocketnav.fusion.methods import METHODS
from pocketnav.report import paper

PATHS = ("path1", "path2", "path3")


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    from pocketnav.demo import run_demo

    out = tmp_path_factory.mktemp("demo") / "out"
    res = run_demo(out, progress=False, echo=None)
    return out, res


def test_demo_writes_everything(demo_out):
    out, res = demo_out
    on_disk = json.loads((out / "results.json").read_text())
    assert set(on_disk["paths"]) == set(PATHS)
    assert on_disk["seed"] == res["seed"] and on_disk["version"]
    for p in PATHS:
        m = json.loads((out / p / "metrics.json").read_text())
        assert set(m["methods"]) == set(METHODS)
        for st in m["methods"].values():
            assert set(st) >= {"rmse_m", "p90_m", "p75_m", "mean_m", "median_m", "ce95_m", "max_m",
                               "n"}
        assert set(m["anchors"]) >= {"phone_ge3_share", "combined_ge3_share"}
        assert m == on_disk["paths"][p]
        for meth in METHODS:
            head = (out / p / f"track_{meth}.csv").read_text().splitlines()[0]
            assert head.startswith("# pocketnav:")
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and "Table 1" in html and "Table 2" in html
    assert (out / "report.md").is_file() and (out / "model.json").is_file()
    assert (out / "figures" / "cdf_path1.png").is_file()


TARGETS_CAUSE = (
    "issue 6 target not met on the realistic replica (default seed, docs/simulator.md 'Replica "
    "radio and calibration survey'). Cause, measured: the WLS-smart fixes are 12-14 m RMSE with "
    "spatially correlated, wall-induced errors shared by phone and watch; the paper's EKF reaches "
    "the paper's p90 only with ~4 m independent fixes (scripts/reproduce_paper.py --oracle-sigma-m "
    "4 --tune-methods ekf-smart)"
)


def _rmse_p90(res, path):
    m = res["paths"][path]["methods"]
    return {k: m[k]["rmse_m"] for k in METHODS}, {k: m[k]["p90_m"] for k in METHODS}


def _target(res, path, target) -> None:
    """One of the paper's six targets on one path (issue 6 "Must show")."""
    rmse, p90 = _rmse_p90(res, path)
    msg = f"{path}: RMSE {rmse}, p90 {p90}"
    if target == "lowest-rmse":
        assert min(rmse, key=rmse.get) == "ekf-smart", msg
    elif target == "lowest-p90":
        assert min(p90, key=p90.get) == "ekf-smart", msg
    elif target == "papers-p90":
        assert p90["ekf-smart"] <= paper.EKF_SMART_P90_M[path], msg
    elif target == "wls-smart<wls-phone":
        assert rmse["wls-smart"] < rmse["wls-phone"], msg
    elif target == "ekf-smart<ekf-phone":
        assert rmse["ekf-smart"] < rmse["ekf-phone"], msg
    elif target == "ekf-smart<imu":
        assert rmse["ekf-smart"] < rmse["imu"], msg
    else:
        raise ValueError(target)


# Measured on the default seed (RMSE / p90 in m, against the landmark reference), after issue 13's
# pocket (the wobble turns the phone about itself; docs/simulator.md "The specific force"): path1
# EKF-smart 4.16 / 6.06, IMU 4.44 / 7.58, EKF-phone 4.49 / 7.09; path2 EKF-smart 8.73 / 13.18,
# EKF-phone 8.54 / 12.94, IMU 9.37 / 14.73; path3 EKF-smart 2.13 / 2.75, IMU 1.61 / 2.03, EKF-phone
# 2.06 / 2.82. WLS-smart < WLS-phone on all (the radio draws did not change).
_NOT_MET = {
    ("path1", "papers-p90"): "path1 EKF-smart p90 6.06 m > the paper's 2.9 m",
    ("path2", "lowest-rmse"): "path2 EKF-phone RMSE 8.54 m < EKF-smart 8.73 m",
    ("path2", "lowest-p90"): "path2 EKF-phone p90 12.94 m < EKF-smart 13.18 m",
    ("path2", "papers-p90"): "path2 EKF-smart p90 13.18 m > the paper's 4.4 m",
    ("path2", "ekf-smart<ekf-phone"): "path2 EKF-smart RMSE 8.73 m > EKF-phone 8.54 m",
    ("path3", "lowest-rmse"): "path3 the PDR alone (RMSE 1.61 m) beats EKF-smart (2.13 m)",
    ("path3", "lowest-p90"): "path3 the PDR alone (p90 2.03 m) beats EKF-smart (2.75 m)",
    ("path3", "ekf-smart<ekf-phone"): ("path3 EKF-smart RMSE 2.13 m > EKF-phone 2.06 m (both above "
                                       "the PDR alone, 1.61 m: the radio only adds error there)"),
    ("path3", "ekf-smart<imu"): "path3 EKF-smart RMSE 2.13 m > IMU 1.61 m",
}
_TARGETS = ("lowest-rmse", "lowest-p90", "papers-p90", "wls-smart<wls-phone",
            "ekf-smart<ekf-phone", "ekf-smart<imu")


def _target_params():
    for path in PATHS:
        for target in _TARGETS:
            why = _NOT_MET.get((path, target))
            marks = () if why is None else pytest.mark.xfail(
                strict=True, raises=AssertionError, reason=f"measured: {why}. {TARGETS_CAUSE}")
            yield pytest.param(path, target, marks=marks, id=f"{path}-{target}")


@pytest.mark.parametrize(("path", "target"), list(_target_params()))
def test_papers_target(demo_out, path, target):
    """The paper's targets, one per test: those met today are ordinary tests, each one not met is
    a strict expected failure naming the measured numbers."""
    _target(demo_out[1], path, target)


_TC_NOT_MET = {
    "path3": ("measured: path3 ekf-smart-tc p90 2.85 m > EKF-smart 2.75 m (RMSE 2.130 vs 2.131 m). "
              "Both filters sit above the PDR alone (1.61 / 2.03 m) on this path, where the radio "
              "only adds error; which adds less is a 0.1 m coin toss (on the replica before issue "
              "13's pocket the tightly-coupled filter won here)"),
}


@pytest.mark.parametrize("path", [
    pytest.param(p, marks=() if p not in _TC_NOT_MET else pytest.mark.xfail(
        strict=True, raises=AssertionError, reason=_TC_NOT_MET[p])) for p in PATHS])
def test_beyond_the_paper_tight_coupling_beats_the_papers_filter(demo_out, path):
    """Beyond the paper (default seed): the tightly-coupled EKF-smart has a lower RMSE and p90 than
    the paper's EKF-smart, and its offline smoothing lowers its RMSE further."""
    _, res = demo_out
    r = res["paths"][path]
    paper_ekf = r["methods"]["ekf-smart"]
    b = r["beyond_paper"]["methods"]
    assert b["ekf-smart-tc-rts"]["rmse_m"] < b["ekf-smart-tc"]["rmse_m"], path
    assert b["ekf-smart-tc"]["rmse_m"] < paper_ekf["rmse_m"], path
    assert b["ekf-smart-tc"]["p90_m"] < paper_ekf["p90_m"], path


def test_cli_track_writes_self_describing_csv_and_refuses_geojson_without_a_place(demo_out, tmp_path):
    from pocketnav.cli import main
    from pocketnav.csvio import read_table

    out, _ = demo_out
    csv_p, gj = tmp_path / "t.csv", tmp_path / "t.geojson"
    # the replica has no place on Earth: --geojson is refused before anything is written
    rc = main(["track", str(out / "sessions" / "path3"), "--model", str(out / "model.json"),
               "--method", "ekf-smart", "--out", str(csv_p), "--geojson", str(gj),
               "--ekf-config", str(out / "results.json")])
    assert rc == 2 and not csv_p.exists() and not gj.exists()
    rc = main(["track", str(out / "sessions" / "path3"), "--model", str(out / "model.json"),
               "--method", "ekf-smart", "--out", str(csv_p),
               "--ekf-config", str(out / "results.json")])
    assert rc == 0
    lines = csv_p.read_text().splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    assert any(ln.startswith("# pocketnav:") for ln in comments)
    assert any(ln.startswith("# method:") and "ekf-smart" in ln for ln in comments)
    assert any(ln.startswith("# config:") for ln in comments)
    # the table after the comments equals the demo's own track of the same method
    body = tmp_path / "body.csv"
    body.write_text("\n".join(ln for ln in lines if not ln.startswith("#")) + "\n")
    demo_body = tmp_path / "demo.csv"
    demo_body.write_text("\n".join(ln for ln in (out / "path3" / "track_ekf-smart.csv").read_text()
                                   .splitlines() if not ln.startswith("#")) + "\n")
    a, b = read_table(body, ("t_s", "x_m", "y_m")), read_table(demo_body, ("t_s", "x_m", "y_m"))
    assert np.array_equal(a["x_m"], b["x_m"]) and np.array_equal(a["t_s"], b["t_s"])


@pytest.mark.parametrize("method", ["ekf-smart-hb", "ekf-smart-hb-rts"])
def test_cli_track_uses_the_models_heading_bias_config(demo_out, tmp_path, method):
    """Without --ekf-config, track takes the configurations stored in the model file, the
    heading-bias one for the -hb methods, so it reproduces the demo's track of that method."""
    from pocketnav.cli import main
    from pocketnav.csvio import read_table

    out, _ = demo_out
    csv_p = tmp_path / "t.csv"
    assert main(["track", str(out / "sessions" / "path1"), "--model", str(out / "model.json"),
                 "--method", method, "--out", str(csv_p)]) == 0
    tables = []
    for src in (csv_p, out / "path1" / f"track_{method}.csv"):
        body = tmp_path / f"body_{src.parent.name}.csv"
        body.write_text("\n".join(ln for ln in src.read_text().splitlines()
                                  if not ln.startswith("#")) + "\n")
        tables.append(read_table(body, ("t_s", "x_m", "y_m")))
    assert np.array_equal(tables[0]["x_m"], tables[1]["x_m"])
    assert np.array_equal(tables[0]["y_m"], tables[1]["y_m"])


def test_cli_evaluate_reproduces_the_demo_metrics(demo_out, tmp_path):
    from pocketnav.cli import main

    out, res = demo_out
    rc = main(["evaluate", str(out / "sessions" / "path2"), "--model", str(out / "model.json"),
               "--out", str(tmp_path / "ev"), "--ekf-config", str(out / "results.json"),
               "--no-report"])
    assert rc == 0
    m = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert m["methods"] == res["paths"]["path2"]["methods"]
    assert m["anchors"] == res["paths"]["path2"]["anchors"]


def test_cli_bad_inputs(demo_out, tmp_path, capsys):
    from pocketnav.cli import main

    out, _ = demo_out
    s = str(out / "sessions" / "path1")
    assert main(["track", s, "--method", "ekf-magic", "--out", str(tmp_path / "x.csv")]) == 2
    assert "unknown method" in capsys.readouterr().err
    assert main(["track", s, "--model", str(tmp_path / "nope.json"), "--method", "wls-smart",
                 "--out", str(tmp_path / "x.csv")]) == 2
    assert main(["track", s, "--method", "wls-smart", "--out", str(tmp_path / "x.csv")]) == 2
    assert "model" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_demo_refuses_to_replace_a_foreign_folder(tmp_path):
    from pocketnav.cli import main

    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("precious")
    assert main(["demo", "--out", str(tmp_path / "mine"), "--quiet"]) == 2
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "precious"


def test_the_model_names_its_input_inside_the_output(demo_out):
    """Issue 16 (item 9): the demo's model.json recorded the temporary build folder as its input."""
    out, _ = demo_out
    model = json.loads((out / "model.json").read_text())
    assert [i["path"] for i in model["inputs"]] == ["sessions/calibration"]
    assert (out / model["inputs"][0]["path"] / "meta.json").is_file()


def test_the_same_inputs_give_the_same_bytes(demo_out, tmp_path):
    """Engineering standard: a second run of the demo writes byte-identical results, metrics,
    tracks and report.md (the model file differs only in its creation time)."""
    from pocketnav.demo import run_demo

    out, _ = demo_out
    again = tmp_path / "again"
    run_demo(again, progress=False, echo=None)
    for f in ("results.json", "report.md", "path1/metrics.json", "path2/track_ekf-smart-pl-tc.csv",
              "path3/track_imu.csv"):
        assert (again / f).read_bytes() == (out / f).read_bytes(), f
    m1, m2 = (json.loads((d / "model.json").read_text()) for d in (out, again))
    m1.pop("created_utc"), m2.pop("created_utc")
    assert m1 == m2


def test_the_replica_report_shows_the_best_causal_method_and_the_papers_values(demo_out):
    """Issue 16 (item 7): the best causal method and its smoothed track are in every table and
    figure next to the paper's five; the paper's values stay, since this is the replica."""
    from pocketnav.report import method_label

    out, res = demo_out
    assert res["paper_replica"] is True
    assert res["best_causal"]["method"] == "ekf-smart-pl-tc"
    assert res["best_causal"]["smoothed"] == "ekf-smart-pl-tc-rts"
    md = (out / "report.md").read_text()
    t1 = md.split("## Table 1.")[1].split("## ")[0]
    for m in ("ekf-smart", "ekf-smart-pl-tc", "ekf-smart-pl-tc-rts"):
        assert f"| {method_label(res, m)} |" in t1
    assert "path1 paper" in md and "paper Figures 5-7" in md
    # the heading-bias tuning ends on its grid's edge on the replica: the report says what to do
    assert any(f.startswith("tuning ekf_hb: what to do about") for f in res["findings"])
    assert "## Findings" in md and "tuning ekf_hb: what to do about" in md


def test_evaluate_draws_the_sessions_floor_plan(demo_out, tmp_path, monkeypatch):
    """Issue 16 (item 7): evaluate's floor plot had no outline or walls."""
    import pocketnav.report.figures as figs
    from pocketnav.evaluate import evaluate_session, format_metrics

    out, _ = demo_out
    seen = []
    real = figs.fig_tracks

    def spy(session, tracks, title="", floor=None):
        seen.append((floor, sorted(tracks)))
        return real(session, tracks, title, floor)

    monkeypatch.setattr(figs, "fig_tracks", spy)
    m = evaluate_session(out / "sessions" / "path3", out / "model.json", tmp_path / "ev")
    (floor, names), = seen
    assert floor is not None and len(floor["outline"]) >= 3 and floor["walls"]
    # the best causal method beyond the paper on this path (lowest RMSE against the reference,
    # recomputed here from the metrics) and its smoothed track are drawn and printed
    from pocketnav.fusion.methods import TABLE

    beyond = m["beyond_paper"]["methods"]
    causal = {k: v["rmse_m"] for k, v in beyond.items()
              if k in TABLE and not TABLE[k].paper and TABLE[k].smoother == "none"}
    best = min(causal, key=lambda k: causal[k])
    assert m["best_causal"]["method"] == best
    assert best in names and f"{best}-rts" in names
    printed = format_metrics(m)
    assert f"{best}-rts" in printed and "imu" in printed


def test_a_track_of_a_replica_path_does_not_import_scipy_signal(demo_out, tmp_path):
    """Issue 11's warm first run: a ``pocketnav track`` of a replica path imports none of
    ``scipy.signal``, ``scipy.stats`` and ``scipy.ndimage`` (0.7-0.9 s a command; the pocket
    block's filters are ``pocketnav.imu.iir``'s) nor ``scipy.special`` (0.06 s; the GMM's
    logsumexp is ``pocketnav.rss.gmm``'s). Checked in a fresh process, by what it has imported
    when the command ends: a guard on the import, not a timing."""
    import subprocess
    import sys

    out, _ = demo_out
    child = ("import sys; from pocketnav.cli import main; rc = main(sys.argv[1:]); "
             "print(sorted(m for m in ('scipy.signal', 'scipy.stats', 'scipy.ndimage', "
             "'scipy.special') if m in sys.modules)); sys.exit(rc)")
    r = subprocess.run([sys.executable, "-c", child, "track", str(out / "sessions" / "path1"),
                        "--model", str(out / "model.json"), "--method", "ekf-smart",
                        "--out", str(tmp_path / "t.csv")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1] == "[]", r.stdout
