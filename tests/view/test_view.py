"""``pocketnav view`` without a browser: what it recognises and refuses, that the page holds the
run's numbers (tracks, landmark errors equal to ipin.json's), the same bytes for the same inputs,
the output rule, ``plan_of``'s schema, and the POSI-only landmark reader against the full reader."""

from __future__ import annotations

import base64
import json
import re
import shutil

import numpy as np
import pytest

from conftest import data_dir
from pocketnav.cli import main
from pocketnav.errors import InputError
from pocketnav.view import live_page_html, load_run, plan_of, view_html, write_view
from pocketnav.view.runs import read_track_csv


def _figure(html: str) -> list[dict]:
    """The traces plotly.newPlot gets in the page."""
    m = re.search(r'Plotly\.newPlot\(\s*"pocketnav-map",\s*(\[.*?\]),\s*\{"', html, re.S)
    assert m, "no Plotly.newPlot call on the fixed div id"
    return json.loads(m.group(1))


def _f4(spec: dict) -> np.ndarray:
    return np.frombuffer(base64.b64decode(spec["bdata"]), dtype="<f4")


def test_demo_page_holds_every_track_and_the_plan(demo_run, tmp_path):
    out = tmp_path / "view.html"
    info = write_view(demo_run, out)
    assert info["kind"] == "demo" and info["trials"] == 1
    html = out.read_text(encoding="utf-8")
    assert "plotly.js v" in html and "<script src=" not in html  # embedded: opens offline
    traces = _figure(html)
    roles = {}
    for t in traces:
        roles.setdefault(t["meta"]["role"], []).append(t)
    names = {p.name[6:-4] for p in (demo_run / "walk").glob("track_*.csv")}
    assert {t["name"] for t in roles["track"]} == names and len(names) >= 10
    assert {t["name"] for t in roles["plan"]} == {"outline", "walls", "survey landmarks",
                                                  "transmitters"}
    cols = read_track_csv(demo_run / "walk" / "track_ekf-smart.csv")
    tr = next(t for t in roles["track"] if t["name"] == "ekf-smart")
    x = _f4(tr["x"])
    ok = np.isfinite(cols["x_m"])
    np.testing.assert_allclose(x[ok], cols["x_m"][ok], atol=1e-4)
    cd = _f4(tr["customdata"]).reshape(-1, 2)
    np.testing.assert_allclose(cd[:, 0], cols["t_s"], atol=1e-3)
    assert np.nanmax(cd[:, 1]) > 0  # an error along the track against the landmark reference


def test_ipin_page_landmark_errors_are_ipin_jsons(ipin_run):
    scene = load_run(ipin_run)
    res = json.loads((ipin_run / "ipin.json").read_text())
    assert scene.kind == "ipin-eval" and [t.name for t in scene.trials] == list(res["trials"])
    for tr in scene.trials:
        for m, e in tr.lm_errors.items():
            np.testing.assert_allclose(np.round(e["error_m"], 3),
                                       res["trials"][tr.name]["methods"][m]["errors_m"],
                                       atol=1.5e-3)
    stairs = next(t for t in scene.trials if t.name.startswith("stairs"))
    assert set(stairs.landmarks_floor) == {0, -1}
    traces = _figure(view_html(scene))
    floors = {t["meta"]["floor"] for t in traces if t["meta"]["role"] == "track"}
    assert floors == {0, -1}  # one trace per floor: the floor selector shows one at a time
    assert {t["meta"]["floor"] for t in traces if t["meta"]["role"] == "plan"} == {0, -1}


def test_same_inputs_same_bytes(ipin_run, tmp_path):
    a, b = tmp_path / "a.html", tmp_path / "b.html"
    write_view(ipin_run, a)
    write_view(ipin_run, b)
    assert a.read_bytes() == b.read_bytes()
    assert 'id="pocketnav-map"' in a.read_text(encoding="utf-8")


def test_refuses_what_it_does_not_know_in_one_line(tmp_path, capsys, demo_run):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["view", str(empty), "--out", str(tmp_path / "v.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "expected a pocketnav demo output" in err
    assert "ipin-eval output" in err
    other = tmp_path / "other"
    other.mkdir()
    (other / "results.json").write_text('{"something": 1}')
    assert main(["view", str(other), "--out", str(tmp_path / "v.html")]) == 2
    assert "results.json is not a pocketnav demo result" in capsys.readouterr().err
    (other / "results.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_run(other)
    broken = tmp_path / "broken"
    shutil.copytree(demo_run, broken)
    (broken / "walk" / "track_imu.csv").write_text("# pocketnav: x\nt_s,x_m,y_m\n1,2\n")
    with pytest.raises(InputError, match=r"track_imu.csv:3: expected 3 comma-separated"):
        load_run(broken)
    assert not (tmp_path / "v.html").exists()


def test_the_output_rule(demo_run, tmp_path, capsys):
    out = tmp_path / "view.html"
    out.write_text("my notes")
    assert main(["view", str(demo_run), "--out", str(out)]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err and out.read_text() == "my notes"
    assert main(["view", str(demo_run), "--out", str(out), "--force"]) == 0
    assert main(["view", str(demo_run), "--out", str(out)]) == 0  # its own output: replaced
    assert main(["view", str(demo_run), "--out", str(demo_run / "v.html")]) == 2  # inside input


def test_plan_of_a_venue_a_model_and_a_wrong_file(ipin_run, demo_run, tmp_path):
    p = plan_of(ipin_run.parent / "venue.json")
    assert p["format"] == "pocketnav-plan" and p["kind"] == "venue"
    assert [f["floor"] for f in p["floors"]] == [-1, 0]
    f0 = p["floors"][1]
    assert f0["outline"] is None and f0["corridors"] and f0["landmarks"] and f0["transmitters"]
    assert {t["id"] for fl in p["floors"] for t in fl["transmitters"]} <= {f"wifi:{c}" for c in "abcdefgh"}
    json.dumps(p, allow_nan=False)
    m = plan_of(demo_run / "model.json")
    assert m["kind"] == "simulated" and m["floors"][0]["outline"] == [[0.0, 0.0], [30.0, 0.0],
                                                                      [30.0, 20.0], [0.0, 20.0]]
    assert len(m["floors"][0]["transmitters"]) == 4 and m == plan_of(demo_run)
    bad = tmp_path / "x.json"
    bad.write_text('{"format": "pocketnav-step-model"}')
    with pytest.raises(InputError, match="expected a venue file"):
        plan_of(bad)
    page = live_page_html(p, "/events?session=</script>")
    assert "</script>\"" not in page and 'new EventSource(url)' in page


def test_read_landmarks_equals_the_full_reader():
    from pocketnav.readers.getsensordata import read_getsensordata, read_landmarks

    log = data_dir("ipin2023") / "logfiles" / "IPIN2023_T3_TrainingTrial26_repetition01.txt"
    s = read_getsensordata(log)
    lm, fl = read_landmarks(log)
    assert lm is not None and s.landmarks is not None
    np.testing.assert_array_equal(lm.t_s, s.landmarks.t_s)
    np.testing.assert_array_equal(lm.x_m, s.landmarks.x_m)
    assert fl == s.meta["landmarks_floor"]


def test_read_landmarks_names_the_line_of_a_bad_press(tmp_path):
    from pocketnav.readers.getsensordata import read_landmarks

    log = tmp_path / "x.txt"
    log.write_text("% GetSensorData\nACCE;1.0;1.0;0;0;9.8;3\nPOSI;2.0;1;49.46;11.11;0;1\r\n"
                   "ACCE;2.5;2.5;0;0;9.8;3 POSI;x\n  POSI;3.0;2;49.46;abc;0;1\n")
    with pytest.raises(InputError, match=r"x\.txt:5: POSI: Ts, Lat, Lon, floor and building"):
        read_landmarks(log)
    log.write_text("ACCE;1.0;1.0;0;0;9.8;3\n")
    assert read_landmarks(log) == (None, None)
