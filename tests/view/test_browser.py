"""The map in a real browser (headless Chromium, selenium): ``pocketnav view`` on a demo output and
on an ipin-eval output, and the service's live page fed by a canned Server-Sent Events stream from
a tiny Starlette app on localhost.

Each page: no console error (the browser log), the tracks drawn (the plot's data, and the
screenshot's pixels in the method's colour, which a legend click takes away), the time slider
(moved with the keyboard, as a person would) moving the markers to the positions the tracks
have at that time; a screenshot of each is kept under test-artefacts/view/ (path printed).
Without Chromium these tests FAIL with the install hint (tests/view/conftest.py).
"""

from __future__ import annotations

import asyncio
import io
import json
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from pocketnav.view import live_page_html, plan_of, write_view
from pocketnav.view.figure import PALETTE
from pocketnav.view.runs import read_track_csv
from view.conftest import ARTEFACTS, SHOTS


def _open(d, url: str, timeout_s: float = 30.0) -> None:
    d.get_log("browser")  # drop what an earlier page logged
    d.get(url)
    t_end = time.monotonic() + timeout_s
    while not d.execute_script("return !!(window.pocketnav && window.pocketnav.ready)"):
        if time.monotonic() > t_end:
            raise AssertionError(f"the page did not get ready in {timeout_s} s; browser log: "
                                 f"{d.get_log('browser')}")
        time.sleep(0.05)


def _errors(d) -> list[dict]:
    return [e for e in d.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]


def _shot(d, name: str) -> np.ndarray:
    """Save the plot's screenshot as an artefact and return its RGB pixels (0..255)."""
    from matplotlib.image import imread

    png = d.find_element("id", "pocketnav-map").screenshot_as_png
    path = ARTEFACTS / name
    path.write_bytes(png)
    SHOTS.append(path)
    print(f"screenshot: {path}")
    return np.asarray(imread(io.BytesIO(png), format="png"))[..., :3] * 255.0


def _near(img: np.ndarray, hex_color: str, tol: float = 40.0) -> int:
    rgb = np.array([int(hex_color[i:i + 2], 16) for i in (1, 3, 5)], float)
    return int(np.sum(np.linalg.norm(img - rgb, axis=-1) < tol))


def _visible(d, role: str) -> list[str]:
    return d.execute_script(
        "var role = arguments[0]; return window.pocketnav.gd.data.filter(function (t) { "
        "return t.meta.role === role && t.visible === true; }).map(function (t) { "
        "return t.name; });", role)


def _markers(d) -> dict[str, list]:
    return d.execute_script(
        "var out = {}; window.pocketnav.gd.data.forEach(function (t) { if (t.visible === true && "
        "t.meta.role === 'marker') out[t.name] = [t.x[0], t.y[0]]; }); return out;")


def _slide_to_end(d) -> None:
    from selenium.webdriver.common.keys import Keys

    d.find_element("id", "pn-time").send_keys(Keys.END)
    time.sleep(0.2)


def _at(csv: Path, t_s: float, floor: float | None = None) -> tuple[float, float]:
    """Where a track CSV is at ``t_s`` (its last epoch at or before), when on ``floor``."""
    c = read_track_csv(csv)
    k = np.flatnonzero(c["t_s"] <= t_s)[-1]
    assert np.isfinite(c["x_m"][k]) and (floor is None or round(c["floor"][k]) == floor)
    return float(c["x_m"][k]), float(c["y_m"][k])


def _slider_t(d) -> float:
    return float(d.find_element("id", "pn-time").get_attribute("value"))


def test_demo_view_in_chromium(browser, demo_run, tmp_path):
    d = browser
    out = tmp_path / "demo.html"
    write_view(demo_run, out)
    _open(d, out.as_uri())
    assert _errors(d) == []
    tracks = _visible(d, "track")
    assert "ekf-smart" in tracks and "imu" in tracks and len(tracks) >= 5
    assert set(_visible(d, "plan")) >= {"outline", "walls", "transmitters"}
    # the error at each landmark, per method, in the table under the map
    from pocketnav.view import load_run

    trial = load_run(demo_run).trials[0]
    rows = [[c.text for c in r.find_elements("css selector", "td")]
            for r in d.find_elements("css selector", "#pn-stats tr")]
    assert [r[0] for r in rows] == list(trial.lm_errors)
    e = trial.lm_errors["ekf-smart"]["error_m"]
    row = next(r for r in rows if r[0] == "ekf-smart")
    assert row[1] == str(len(e)) and float(row[3]) == pytest.approx(
        np.percentile(e, 75, method="hazen"), abs=0.006)
    before = _markers(d)
    start = _shot(d, "demo-start.png")
    imu_color = PALETTE[0]  # the first method in the demo's table order
    assert _visible(d, "track")[0] == "imu"
    n_imu = _near(start, imu_color)
    assert n_imu > 300, f"only {n_imu} pixels in the imu track's colour: the track is not drawn"
    _slide_to_end(d)
    after = _markers(d)
    assert d.find_element("id", "pn-time-label").text.startswith("t = ")
    for m in ("imu", "ekf-smart"):
        assert after[m] != before[m], f"the {m} marker did not move with the slider"
        np.testing.assert_allclose(after[m], _at(demo_run / "walk" / f"track_{m}.csv",
                                                 _slider_t(d)), atol=1e-3)
    end = _shot(d, "demo-end.png")
    assert np.abs(end - start).sum(axis=-1).astype(bool).sum() > 50  # the markers moved on screen
    # a legend click hides the method: its colour leaves the plot
    d.execute_script("var g = window.pocketnav.gd; var i = g.data.findIndex(function (t) { "
                     "return t.meta.role === 'track' && t.name === 'imu'; }); "
                     "g.emit('plotly_legendclick', {curveNumber: i});")
    time.sleep(0.3)
    assert "imu" not in _visible(d, "track")
    assert _near(_shot(d, "demo-imu-hidden.png"), imu_color) < n_imu / 4
    assert _errors(d) == []


def test_ipin_eval_view_in_chromium_with_the_floor_selector(browser, ipin_run, tmp_path):
    from selenium.webdriver.support.ui import Select

    d = browser
    out = tmp_path / "ipin.html"
    write_view(ipin_run, out)
    _open(d, out.as_uri())
    assert _errors(d) == []
    trials = [o.text for o in Select(d.find_element("id", "pn-trial")).options]
    assert trials == ["ell_99", "stairs_8"]
    Select(d.find_element("id", "pn-trial")).select_by_visible_text("stairs_8")
    time.sleep(0.3)
    floors = Select(d.find_element("id", "pn-floor"))
    assert [o.text for o in floors.options] == ["floor -1", "floor 0"]
    assert floors.first_selected_option.text == "floor 0"  # where the walk starts
    res = json.loads((ipin_run / "ipin.json").read_text())
    p75 = {m: s["p75_m"] for m, s in res["pooled"].items()}
    shown = _visible(d, "track")  # the page opens with the methods within 2x of the best p75
    assert shown == [m for m in p75 if p75[m] <= 2 * min(p75.values())] and "fused" in shown
    f0 = _shot(d, "ipin-stairs-floor0.png")
    drawn = {m: _near(f0, PALETTE[list(p75).index(m)]) for m in shown}
    assert sum(drawn.values()) > 300, f"pixels in the shown tracks' colours: {drawn}"
    _slide_to_end(d)
    t_end = _slider_t(d)
    np.testing.assert_allclose(_markers(d)["fused"],
                               _at(ipin_run / "tracks" / "stairs_8.fused.csv", t_end, 0),
                               atol=1e-3)
    # at the stairs walk's second-last press the walker (the reference) is on floor -1
    lm = d.execute_script("return window.pocketnav.state && JSON.parse(document.getElementById("
                          "'pn-scene').textContent).trials[1].lm")
    assert lm["f"][-2] == -1
    d.execute_script("var s = document.getElementById('pn-time'); s.value = arguments[0]; "
                     "s.dispatchEvent(new Event('input'));", lm["t"][-2])
    time.sleep(0.2)
    ref = "return window.pocketnav.gd.data.filter(function (t) { return t.visible === true && " \
          "t.meta.role === 'refmarker'; })[0].x[0]"
    assert d.execute_script(ref) is None  # not on this floor
    floors.select_by_visible_text("floor -1")
    time.sleep(0.3)
    # session folders carry no barometer, so every track stays on its start floor (ipin.json's
    # notes): on floor -1 the reference and the landmark errors are drawn, no track marker
    assert _markers(d)["fused"] == [None, None]
    t_mid = _slider_t(d)  # the slider's step puts it within 0.5 s of the press
    assert abs(t_mid - lm["t"][-2]) <= 0.5
    assert d.execute_script(ref) == pytest.approx(np.interp(t_mid, lm["t"], lm["x"]), abs=1e-6)
    assert _visible(d, "ref") == ["reference"] and _visible(d, "lmerr")
    f1 = _shot(d, "ipin-stairs-floor-1.png")
    assert np.abs(f1 - f0).sum(axis=-1).astype(bool).sum() > 500  # another floor is drawn
    assert _errors(d) == []


def _serve(app) -> tuple[str, object, threading.Thread]:
    import uvicorn

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="off"))
    th = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    th.start()
    t_end = time.monotonic() + 10
    while not server.started:
        assert time.monotonic() < t_end, "the test server did not start"
        time.sleep(0.02)
    return f"http://127.0.0.1:{sock.getsockname()[1]}", server, th


EVENTS = [{"t_s": 10.0 + k, "x_m": 2.0 + k, "y_m": 1.0 + 0.5 * k, "floor": 0,
           "cov": [[0.5 + 0.1 * k, 0.1], [0.1, 0.3]], "speed_mps": 1.1, "heading_rad": 0.46,
           "t_last_s": 9.5 + k} for k in range(12)] + \
         [{"t_s": 22.0 + k, "x_m": 14.0, "y_m": 7.0 - k, "floor": -1, "cov": [[1.0, 0.0],
           [0.0, 1.0]], "speed_mps": 0.9, "heading_rad": -1.57, "t_last_s": 21.0 + k}
          for k in range(4)]


def test_live_page_moves_with_the_event_stream(browser, ipin_run):
    from selenium.webdriver.support.ui import Select
    from starlette.applications import Starlette
    from starlette.responses import HTMLResponse, StreamingResponse
    from starlette.routing import Route

    plan = plan_of(ipin_run.parent / "venue.json")
    gate = threading.Event()

    async def page(request):
        return HTMLResponse(live_page_html(plan, "/events"))

    async def events(request):
        async def stream():
            yield "retry: 3600000\n\n"  # no reconnection during the test
            while not gate.is_set():
                await asyncio.sleep(0.02)
            yield "data: {not json\n\n"  # ignored by the page, counted
            for e in EVENTS:
                yield f"data: {json.dumps(e)}\n\n"
                await asyncio.sleep(0.01)
        return StreamingResponse(stream(), media_type="text/event-stream")

    app = Starlette(routes=[Route("/", page), Route("/events", events)])
    url, server, th = _serve(app)
    d = browser
    try:
        _open(d, url + "/")
        assert d.execute_script("return window.pocketnav.state.n") == 0
        empty = _shot(d, "live-empty.png")
        gate.set()
        t_end = time.monotonic() + 10
        while d.execute_script("return window.pocketnav.state.n") < len(EVENTS):
            assert time.monotonic() < t_end, "the page did not receive every event"
            time.sleep(0.05)
        time.sleep(0.2)
        st = d.execute_script("return window.pocketnav.state")
        assert st["errors"] == 1 and st["floor"] == -1  # it followed the estimate downstairs
        assert Select(d.find_element("id", "pn-floor")).first_selected_option.text == "floor -1"
        live = d.execute_script("var g = window.pocketnav.gd; return g.data.filter(function (t) "
                                "{ return t.meta.role !== 'plan'; }).map(function (t) { "
                                "return [t.meta.role, t.x.length, t.x[0], t.y[0]]; });")
        by = {r[0]: r[1:] for r in live}
        assert by["live"] == [1, EVENTS[-1]["x_m"], EVENTS[-1]["y_m"]]
        assert by["cov"][0] == 49 and by["trail"][0] == len(EVENTS)
        assert "floor -1" in d.find_element("id", "pn-status").text
        down = _shot(d, "live-floor-1.png")
        plot = slice(0, 1000)  # the plot area, left of the legend
        assert _near(down[:, plot], "#d62728") > 50  # the estimate and its ellipse are drawn
        assert _near(empty[:, plot], "#d62728") < 10
        Select(d.find_element("id", "pn-floor")).select_by_visible_text("floor 0")
        time.sleep(0.3)
        assert d.execute_script("return window.pocketnav.gd.data.filter(function (t) { "
                                "return t.meta.role === 'live'; })[0].x[0]") is None
        assert _errors(d) == []
    finally:
        server.should_exit = True
        th.join(timeout=10)


@pytest.mark.parametrize("page", ["view", "live"])
def test_the_pages_fetch_nothing(page, demo_run, tmp_path):
    """Self-contained: no src/href to another host or file (the live page's only request is its
    event stream, given as a path)."""
    import re

    if page == "view":
        out = tmp_path / "v.html"
        write_view(demo_run, out)
        text = out.read_text(encoding="utf-8")
    else:
        text = live_page_html(plan_of(demo_run), "/events")
    refs = re.findall(r'<(?:script|link|img|iframe)[^>]*(?:src|href)="([^"]*)"', text)
    assert refs == ["data:,"]
