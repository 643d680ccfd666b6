"""The real-venue commands on real IPIN 2023 logfiles: venue build, track LOGFILE --venue (CSV and
the competition's submission format) and ipin-eval on a folder of other routes, with a broken
logfile in it that must not stop the batch."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from conftest import data_dir
from pocketnav.cli import main
from pocketnav.venue.track import METHODS

pytestmark = pytest.mark.realdata  # every test reads ../shared/data/ipin2023 (site)

SURVEY = ["IPIN2023_T3_TrainingTrial23_repetition01.txt",
          "IPIN2023_T3_TrainingTrial23_repetition02.txt",
          "IPIN2023_T3_TrainingTrial27_repetition01.txt"]
OTHER = "IPIN2023_T3_TrainingTrial26_repetition01.txt"  # a route the venue was not built from


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The three survey logfiles and the side files, copied as a user would lay them out."""
    root = data_dir("ipin2023")
    d = tmp_path_factory.mktemp("site")
    (d / "survey").mkdir()
    for name in SURVEY:
        shutil.copy(root / "logfiles" / name, d / "survey" / name)
    for name in ("references.csv", "BLE_Locations.csv"):
        shutil.copy(root / name, d / name)
    return d


@pytest.fixture(scope="module")
def venue(site):
    out = site / "venue.json"
    assert main(["venue", "build", str(site / "survey"), "--out", str(out)]) == 0
    return out


def test_venue_build_writes_a_venue_with_its_survey_and_side_files(venue, site, tmp_path, capsys):
    again = tmp_path / "again.json"
    assert main(["venue", "build", str(site / "survey"), "--out", str(again)]) == 0
    assert again.read_bytes() == venue.read_bytes()  # the same inputs give the same bytes
    v = json.loads(venue.read_text())
    # the summary names the step-length constant (and each phone's where it has one)
    said = capsys.readouterr().out
    assert f"step-length constant {v['pdr']['weinberg_k']:.3f}" in said, said
    for dev, e in v["pdr"]["per_device"].items():
        assert f"{dev} {e['weinberg_k']:.3f}" in said
    assert v["format"] == "pocketnav-venue"
    assert [s["name"] for s in v["survey"]] == [Path(n).stem for n in SURVEY]
    assert {s["route"] for s in v["survey"]} == {"r1", "r2"}  # two repetitions are one route
    assert v["config"]["side_files"]["references"] == str(site / "references.csv")
    assert v["frame"]["origin"] == "references.csv point 9999"
    assert "leave-route-out over 2 routes" in v["cv"]["protocol"]
    docs = [t for t in v["transmitters"].values() if t.get("position_source") == "documented"]
    assert docs and all("documented_vs_estimate_m" in t for t in docs)
    # the pf method's corridor width, learnt from the survey's own stretches (not the 3 m default)
    wk = v["config"]["walkable"]
    assert wk["n_stretches"] > 0 and 1.0 <= wk["width_m"] <= 8.0 and wk["width_m"] != 3.0


def test_track_a_logfile_in_the_venue_and_write_the_submission(venue, site, tmp_path, capsys):
    log = data_dir("ipin2023") / "logfiles" / OTHER
    out, sub = tmp_path / "t.csv", tmp_path / "sub.csv"
    rc = main(["track", str(log), "--venue", str(venue), "--out", str(out),
               "--submission", str(sub)])
    assert rc == 0, capsys.readouterr().err
    text = out.read_text()
    lines = [ln for ln in text.splitlines() if not ln.startswith("#")]
    assert lines[0] == ("t_s,x_m,y_m,floor,lat_deg,lon_deg,cov_xx_m2,cov_xy_m2,cov_yy_m2")
    # the header counts the steps outside walking bouts, which the track leaves out
    steps = json.loads(next(ln for ln in text.splitlines()
                            if ln.startswith("# pocketnav: steps = ")).split(" = ", 1)[1])
    assert steps["detected"] > steps["in_walking_bouts"] > 0.9 * steps["detected"]
    t = np.array([float(ln.split(",")[0]) for ln in lines[1:]])
    assert np.allclose(np.diff(t), 0.5)  # 2 Hz
    rows = [r.split(",") for r in sub.read_text().splitlines()]
    assert len(rows) == len(t) and all(len(r) == 5 for r in rows)
    lon, lat = float(rows[0][1]), float(rows[0][2])
    assert 11.10 < lon < 11.12 and 49.45 < lat < 49.47  # Nuremberg
    assert {r[3] for r in rows} == {"-2"} and {r[4] for r in rows} == {"100"}
    # a method of the paper's table is refused with --venue (exit 2, one line)
    rc = main(["track", str(log), "--venue", str(venue), "--method", "ekf-smart", "--out",
               str(tmp_path / "x.csv")])
    assert rc == 2 and "not a venue method" in capsys.readouterr().err


def test_ipin_eval_on_other_routes_scores_every_method_and_survives_a_broken_logfile(
        venue, tmp_path, capsys):
    data = tmp_path / "data"
    (data / "logfiles").mkdir(parents=True)
    src = data_dir("ipin2023") / "logfiles" / OTHER
    shutil.copy(src, data / "logfiles" / OTHER)
    lines = src.read_text(encoding="latin-1").splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("ACCE;"))
    lines[i + 5] = "ACCE;1.0;oops;0;0;9.8;3"
    (data / "logfiles" / "broken.txt").write_text("\n".join(lines) + "\n", encoding="latin-1")
    out = tmp_path / "ev"
    rc = main(["ipin-eval", "--venue", str(venue), "--data", str(data), "--out", str(out)])
    assert rc == 1  # a trial could not be read: a check failed, the others were still scored
    res = json.loads((out / "ipin.json").read_text())
    assert set(res) >= {"trials", "pooled", "venue", "version"}
    t = res["trials"][Path(OTHER).stem]
    assert set(t["methods"]) == set(METHODS)
    assert t["steps"]["detected"] >= t["steps"]["in_walking_bouts"] > 0
    for m in METHODS:
        s = t["methods"][m]
        assert set(s) >= {"p75_m", "cep50_m", "cep95_m", "floor_hit", "n_points"}
        assert s["n_points"] == 13  # every landmark but the first
    note = res["trials"]["broken"]["notes"][0]
    assert res["trials"]["broken"]["error"] and f"broken.txt:{i + 6}: ACCE" in note
    assert res["pooled"]["pdr"]["p75_m"] == t["methods"]["pdr"]["p75_m"]
    assert (out / "report.md").is_file() and (out / "cdf.png").is_file()
    assert len(list((out / "tracks").glob("*.csv"))) == len(METHODS)


def test_venue_build_survives_garbage_and_truncated_logfiles(site, tmp_path, capsys):
    d = tmp_path / "survey"
    shutil.copytree(site / "survey", d)
    lines = (d / SURVEY[0]).read_text(encoding="latin-1").splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("WIFI;"))
    (d / "garbage.txt").write_text("\n".join(lines[:i] + ["WIFI;1.0;x"]) + "\n",
                                   encoding="latin-1")
    (d / "truncated.txt").write_text("\n".join(lines[:i]) + "\n", encoding="latin-1")
    out = tmp_path / "v.json"
    assert main(["venue", "build", str(d), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "garbage.txt" in err and "not read" in err
    v = json.loads(out.read_text())
    assert [s["name"] for s in v["survey"]] == [Path(n).stem for n in SURVEY]
    # nothing readable at all: one clear line, exit 2, no file
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "garbage.txt").write_text("\n".join(lines[:i] + ["WIFI;1.0;x"]) + "\n",
                                     encoding="latin-1")
    assert main(["venue", "build", str(bad), "--out", str(tmp_path / "w.json")]) == 2
    assert "no recording could be read" in capsys.readouterr().err
    assert not (tmp_path / "w.json").exists()


def test_a_logfile_missing_sensors_is_tracked_with_notes(venue, tmp_path):
    """No WiFi/BLE, no barometer: a note for each and the steps still tracked; no landmarks: a
    note that it cannot start, and the other trials are unaffected."""
    from pocketnav.ipin_eval import evaluate_folder

    src = (data_dir("ipin2023") / "logfiles" / OTHER).read_text(encoding="latin-1").splitlines()
    data = tmp_path / "d"
    data.mkdir()
    (data / "no_radio_no_baro.txt").write_text(
        "\n".join(ln for ln in src if not ln.startswith(("WIFI;", "BLE4;", "PRES;"))) + "\n",
        encoding="latin-1")
    (data / "no_landmarks.txt").write_text(
        "\n".join(ln for ln in src if not ln.startswith("POSI;")) + "\n", encoding="latin-1")
    res, _ = evaluate_folder(venue, data)
    t = res["trials"]["no_radio_no_baro"]
    assert any("no barometer" in n for n in t["notes"])
    assert any("no WiFi or BLE" in n for n in t["notes"])
    assert t["methods"]["pdr"]["n_points"] == 13 and t["methods"]["fused"]["floor_hit"] == 1.0
    u = res["trials"]["no_landmarks"]
    assert not u.get("error") and not u["methods"]
    assert any("no landmarks" in n for n in u["notes"])
    assert any("not tracked" in n and "first landmark" in n for n in u["notes"])


def test_venue_info_summarises_the_venue_file(venue, capsys):
    """``pocketnav venue info`` (and ``pocketnav info`` given a venue file) reads the venue alone
    and prints its survey, floors, step model, heading, radio, documented beacons and chosen
    filter settings; ``--json`` gives the same as one object; a file of another kind is refused
    with exit 2, naming it."""
    v = json.loads(venue.read_text())
    assert main(["venue", "info", str(venue)]) == 0
    text = capsys.readouterr().out
    assert main(["info", str(venue)]) == 0
    assert capsys.readouterr().out == text
    assert f"survey: {len(SURVEY)} walks, 2 routes" in text, text
    assert f"Weinberg constant {v['pdr']['weinberg_k']:.3f}" in text
    assert f"{len(v['transmitters'])} transmitters" in text
    own = v["filter"]["own_path_gate_m"]
    assert ("own path off" if not own else f"own path {own:g} m") in text
    assert f"leave-route-out: p75 {v['cv']['chosen']['p75_m']:.2f} m" in text
    assert main(["venue", "info", str(venue), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["survey"]["walks"] == len(SURVEY) and s["format"] == "pocketnav-venue"
    assert s["radio"]["transmitters"] == len(v["transmitters"])
    assert sum(s["radio"]["by_kind"].values()) == len(v["transmitters"])
    assert s["floors"]["levels_hpa"] == v["floors"]["levels_hpa"]  # JSON keys: strings
    beacons = s["radio"]["documented_beacons"]
    assert len(beacons) == sum(e.get("position_source") == "documented"
                               for e in v["transmitters"].values())
    assert all(b["disagrees"] == (b["estimate_floor"] != b["floor"] or
                                  b["documented_vs_estimate_m"] > 3 * b["sigma_m"])
               for b in beacons)
    bad = venue.parent / "not-a-venue.json"
    bad.write_text('{"format": "pocketnav-model"}\n')
    assert main(["venue", "info", str(bad)]) == 2
    assert "not-a-venue.json" in capsys.readouterr().err
