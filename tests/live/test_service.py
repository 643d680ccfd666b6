"""The positioning service through starlette's TestClient: the OpenAPI schema, a session fed
GetSensorData lines and their JSON form with its event stream, hostile input (4xx with the
reason, never a 500), a fuzz run, the live page's route and the venue plan."""

from __future__ import annotations

import json
import sys
import types

import numpy as np
import pytest
from fastapi.testclient import TestClient

from pocketnav.service import Limits, create_app

ESTIMATE_KEYS = {"t_s", "x_m", "y_m", "floor", "cov", "speed_mps", "heading_rad", "t_last_s",
                 "final", "final_until_s", "lat", "lon"}


def _batches(log, batch_s):
    from pocketnav.service.replay import logfile_batches

    return [text for _, text in logfile_batches(log, batch_s)]


@pytest.fixture()
def client(ipin_venue):
    with TestClient(create_app(ipin_venue[1], limits=Limits(max_body_bytes=3_000_000,
                                                            max_records=30_000))) as c:
        yield c


def _session(client, **body):
    r = client.post("/sessions", json=body)
    assert r.status_code == 201, r.text
    d = r.json()
    return d["id"], {"Authorization": f"Bearer {d['token']}"}


def test_the_openapi_schema_lists_every_route(client):
    paths = client.get("/openapi.json").json()["paths"]
    want = {"/sessions": {"post"}, "/sessions/{sid}/batches": {"post"},
            "/sessions/{sid}/estimate": {"get"}, "/sessions/{sid}/events": {"get"},
            "/sessions/{sid}": {"delete"}, "/venue/plan": {"get"}, "/sessions/{sid}/view": {"get"},
            "/sessions/{sid}/track": {"get"}, "/health": {"get"}}
    assert {p: set(m) for p, m in paths.items()} == want
    body = paths["/sessions/{sid}/batches"]["post"]["requestBody"]["content"]
    assert set(body) == {"text/plain", "application/json"}
    plan = client.get("/venue/plan").json()
    assert plan["kind"] == "venue" and plan["frame"]["lat0_deg"] > 49
    live = plan["live"]
    assert live["source_kind"] == "venue" and live["default_method"] == "fused"
    assert "fused" in live["methods"] and "fused-rts" not in live["methods"]


def test_the_plan_is_the_maps_own_when_pocketnav_view_is_there(client, monkeypatch):
    monkeypatch.setitem(sys.modules, "pocketnav.view", None)  # not installed
    plan = client.get("/venue/plan").json()
    assert plan["floors"] == [] and "pocketnav.view.plan_of is not installed" in plan["note"]
    fake = types.ModuleType("pocketnav.view")
    fake.plan_of = lambda p: {"format": "pocketnav-plan", "kind": "venue", "source": str(p),
                              "frame": None, "floors": [{"floor": -2, "corridors": []}]}
    monkeypatch.setitem(sys.modules, "pocketnav.view", fake)
    plan = client.get("/venue/plan").json()
    assert plan["format"] == "pocketnav-plan" and plan["floors"] == [{"floor": -2,
                                                                      "corridors": []}]
    assert plan["source"] == str(client.app.state.store.source_path)
    assert plan["live"]["methods"][0] == "pdr"


def test_a_session_takes_lines_and_json_and_streams_its_estimates(client, short_log):
    sid, auth = _session(client)
    batches = _batches(short_log, 10.0)
    seen = []
    for k, text in enumerate(batches):
        if k % 2:  # every other batch in the JSON form of its lines
            recs = [{"type": ln[:4], "fields": ln.split(";")[1:]} for ln in text.splitlines()
                    if not ln.startswith("%")]
            r = client.post(f"/sessions/{sid}/batches", json={"records": recs}, headers=auth)
        else:
            r = client.post(f"/sessions/{sid}/batches", content=text,
                            headers=auth | {"Content-Type": "text/plain"})
        assert r.status_code == 200, r.text
        if r.json()["estimate"] is not None:
            seen.append(r.json()["estimate"])
    assert seen and set(seen[-1]) == ESTIMATE_KEYS
    assert seen[-1]["t_s"] > seen[0]["t_s"] and seen[-1]["floor"] == -2
    assert np.array(seen[-1]["cov"]).shape == (2, 2)
    got = client.get(f"/sessions/{sid}/estimate", headers=auth).json()
    assert got["batches"] == len(batches) and got["estimate"] == seen[-1]
    closed = client.delete(f"/sessions/{sid}", headers=auth).json()
    assert closed["closed"] and closed["estimate"]["t_s"] >= seen[-1]["t_s"]
    token = auth["Authorization"].split()[1]
    with client.stream("GET", f"/sessions/{sid}/events?token={token}") as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        text = "".join(r.iter_text())
    data = [json.loads(ln[6:]) for ln in text.splitlines() if ln.startswith("data: {\"")]
    assert data[-1] == closed["estimate"] and "event: closed" in text
    # the same lines through the library give the same track
    from pocketnav.live import Tracker

    tr = Tracker.from_file(client.app.state.store.source_path, "fused")
    for text in batches:
        tr.feed_lines(text)
    tr.finish()
    trk = client.get(f"/sessions/{sid}/track", headers=auth).json()
    np.testing.assert_array_equal(trk["x_m"], tr.track().x_m)


def test_hostile_input_gets_a_4xx_with_the_reason(ipin_venue, short_log):
    app = create_app(ipin_venue[1], limits=Limits(max_body_bytes=200_000, max_records=2000))
    with TestClient(app, raise_server_exceptions=False) as c:
        sid, auth = _session(c)
        other_sid, other = _session(c)
        url = f"/sessions/{sid}/batches"
        text = {"Content-Type": "text/plain"}
        cases = [
            (c.post(url, content=b'{"records": [{"type": "imu", "t_s": 1.0', headers=auth
                    | {"Content-Type": "application/json"}), 400, "not valid JSON"),
            (c.post(url, json={"records": [{"type": "imu", "t_s": "soon", "acc_mps2": [0, 0, 9]}]},
                    headers=auth), 422, "'t_s' expected a number"),
            (c.post(url, json={"records": [{"type": "ACCE", "fields": [1.0, 2.0, "x", 0, 0, 3]}]},
                    headers=auth), 422, "field 4 (ax) expected a number, found 'x'"),
            (c.post(url, json={"records": 7}, headers=auth), 422, "expected {\"records\""),
            (c.post(url, content=b"A" * 300_000, headers=auth | text), 413, "the limit is 200000 bytes"),
            (c.post(url, content="\n".join(["ACCE;1;1;0;0;9.8;3"] * 2500), headers=auth | text),
             413, "limit is 2000"),
            (c.post(url, content=b"ACCE;1;2;3\n", headers=auth | text), 422,
             "batch 1:1: ACCE: expected 7 ';'-separated fields, found 4"),
            (c.post(url, content=b"\xff\xfe", headers=auth | text), 400, "UTF-8"),
            (c.post(url, content=b"x", headers=auth | {"Content-Type": "image/png"}), 415,
             "text/plain"),
            (c.post("/sessions/nosuch/batches", content=b"", headers=auth), 404, "no session"),
            (c.post(url, content=b"", headers=other | text), 403, "not the one of this session"),
            (c.post(url, content=b"", headers=text), 401, "needs its token"),
            (c.get(f"/sessions/{other_sid}/estimate", headers=auth), 403, "kept apart"),
            (c.post("/sessions", json={"method": "fused-rts"}), 422, "not causal"),
            (c.post("/sessions", content=b"[1, 2"), 400, "not valid JSON"),
        ]
        for r, status, reason in cases:
            assert r.status_code == status, (r.status_code, r.text, reason)
            assert reason in r.json()["detail"], (r.json(), reason)
        later = _batches(short_log, 1.0)
        assert c.post(url, content=later[0] + "\n" + later[15], headers=auth | text
                      ).status_code == 200
        r = c.post(url, content=later[5], headers=auth | text)  # 10 s back: beyond the window
        assert r.status_code == 409 and "time went backwards" in r.json()["detail"]
        est = c.get(f"/sessions/{sid}/estimate", headers=auth).json()
        assert est["batches"] == 1 and est["rejected_late"] > 0  # counted, nothing kept
        c.delete(f"/sessions/{sid}", headers=auth)
        r = c.post(url, content=later[16], headers=auth | text)
        assert r.status_code == 409 and "closed" in r.json()["detail"]


def test_a_session_over_its_batch_rate_gets_429_and_its_neighbour_does_not(ipin_venue, short_log):
    good = _batches(short_log, 5.0)[:3]
    slow = Limits(batches_per_s=1e-6, burst=2)  # two batches, then none for days
    with TestClient(create_app(ipin_venue[1], limits=slow)) as c:
        (sid, auth), (other, oauth) = _session(c), _session(c)
        text = {"Content-Type": "text/plain"}
        codes = [c.post(f"/sessions/{sid}/batches", content=b, headers=auth | text).status_code
                 for b in good]
        assert codes[:2] == [200, 200] and codes[2] == 429
        r = c.post(f"/sessions/{other}/batches", content=good[0], headers=oauth | text)
        assert r.status_code == 200


def test_fuzzed_bodies_never_break_the_service(ipin_venue, short_log):
    rng = np.random.default_rng(7)
    good = _batches(short_log, 5.0)[:3]
    # the rate limit has its own test: here 150 bodies may come as fast as the machine posts them
    fast = Limits(batches_per_s=1e9, burst=10**9)
    with TestClient(create_app(ipin_venue[1], limits=fast), raise_server_exceptions=False) as c:
        sid, auth = _session(c)
        ref_sid, ref = _session(c)
        lines = good[1].splitlines()
        statuses = set()
        for i in range(150):
            kind = i % 5
            if kind == 0:
                body = rng.bytes(int(rng.integers(1, 400)))
            elif kind == 1:  # a real line with random characters replaced
                ln = list(lines[int(rng.integers(len(lines)))])
                for j in rng.integers(0, len(ln), 3):
                    ln[j] = chr(int(rng.integers(32, 127)))
                body = "".join(ln).encode()
            elif kind == 2:  # fields dropped or duplicated
                f = lines[int(rng.integers(len(lines)))].split(";")
                body = ";".join(f[: int(rng.integers(1, len(f) + 2))] * 2).encode()
            elif kind == 3:
                body = json.dumps({"records": [{"type": str(rng.choice(["imu", "rss", "ACCE",
                                                                         "POSI", "zz"])),
                                                "t_s": float(rng.normal(0, 1e6))}]}).encode()
            else:
                body = json.dumps([[None, {"t_s": []}], "x"]).encode()
            ct = "application/json" if kind >= 3 else "text/plain"
            r = c.post(f"/sessions/{sid}/batches", content=body,
                       headers=auth | {"Content-Type": ct})
            statuses.add(r.status_code)
            assert r.status_code < 500, (body[:80], r.text)
            assert r.status_code == 200 or r.json()["detail"]
        assert statuses - {200} and c.get("/health").json()["ok"]
        # the fuzzed session still works, and its neighbour never saw any of it
        for text in good:
            for s_id, h in ((sid, auth), (ref_sid, ref)):
                r = c.post(f"/sessions/{s_id}/batches", content=text,
                           headers=h | {"Content-Type": "text/plain"})
                assert r.status_code in (200, 409), r.text
        assert c.get(f"/sessions/{ref_sid}/estimate", headers=ref).json()["batches"] == 3


def test_the_live_page_route_calls_pocketnav_view_or_says_why_not(client, monkeypatch):
    sid, auth = _session(client)
    token = auth["Authorization"].split()[1]
    monkeypatch.setitem(sys.modules, "pocketnav.view", None)  # not installed
    r = client.get(f"/sessions/{sid}/view?token={token}")
    assert r.status_code == 501 and "pocketnav.view.live_page_html" in r.json()["detail"]
    calls = []
    fake = types.ModuleType("pocketnav.view")
    fake.live_page_html = lambda plan, events_url: calls.append((plan, events_url)) or "<p>map"
    monkeypatch.setitem(sys.modules, "pocketnav.view", fake)
    r = client.get(f"/sessions/{sid}/view?token={token}")
    assert r.status_code == 200 and r.text == "<p>map"
    assert calls[0][0]["kind"] == "venue" and calls[0][1] == f"/sessions/{sid}/events?token={token}"
    assert client.get(f"/sessions/{sid}/view").status_code == 401


def test_replay_and_serve_commands_fail_in_one_line(tmp_path, capsys, short_log):
    from pocketnav.cli import main

    rc = main(["replay", str(tmp_path / "none.txt"), "--to", "http://127.0.0.1:9"])
    assert rc == 2 and "none.txt" in capsys.readouterr().err
    rc = main(["replay", str(short_log), "--to", "http://127.0.0.1:9", "--speed", "-1"])
    assert rc == 2 and "--speed must be >= 0" in capsys.readouterr().err
    rc = main(["replay", str(short_log), "--to", "http://127.0.0.1:9", "--speed", "0"])
    err = capsys.readouterr().err
    assert rc == 2 and "http://127.0.0.1:9: ConnectError" in err  # nothing listens there
    rc = main(["serve", "--venue", str(tmp_path / "none.json")])
    assert rc == 2 and "none.json" in capsys.readouterr().err


def test_the_service_warms_up_its_default_method_before_taking_sessions(client, ipin_venue):
    """The warm-up ran the default method's whole path (steps, kNN fixes, the venue EKF, the
    finish) on synthetic lines before the first session, and /health says so; a second app
    skips it when asked."""
    w = client.get("/health").json()["warm_up"]
    assert w["status"] == "tracking" and w["estimate"], w
    assert w["steps"] > 0 and w["fixes"] > 0, w
    with TestClient(create_app(ipin_venue[1], warm=False)) as c:
        assert c.get("/health").json()["warm_up"] is None
