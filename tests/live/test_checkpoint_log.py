"""The service's incremental checkpoints: an append-only batch log and a small state file.

A batch appends its own line and rewrites only the small state (so a batch costs what it
carries); a line the state never acknowledged (a service killed mid-write) is ignored and cut
off on restore; a log shorter than the state is refused with the file named; a version 1
session file (the whole checkpoint) is still read and continues as version 2."""

from __future__ import annotations

import hashlib
import json

import pytest
from fastapi.testclient import TestClient

from pocketnav.errors import InputError
from pocketnav.live import Tracker
from pocketnav.service import create_app
from pocketnav.service.replay import logfile_batches, replay
from pocketnav.service.sessions import SessionStore

BATCH_S = 15.0


def _post(c, sid, token, text):
    r = c.post(f"/sessions/{sid}/batches", content=text.encode(),
               headers={"Authorization": f"Bearer {token}", "Content-Type": "text/plain"})
    assert r.status_code == 200, r.text
    return r.json()


def _ref_estimate(venue_file, batches, n):
    """The estimate after ``n`` batches of an uninterrupted tracker (run after every batch)."""
    ref = Tracker.from_file(venue_file, "fused")
    for _, text in batches[:n]:
        ref.feed_lines(text)
    return ref.estimate()


def test_batches_are_appended_and_an_unacknowledged_tail_is_dropped(ipin_venue, short_log,
                                                                    tmp_path):
    venue_file = ipin_venue[1]
    state = tmp_path / "state"
    batches = logfile_batches(short_log, BATCH_S)
    assert len(batches) >= 6  # the first landmark (the track start) is in batch 5
    c = TestClient(create_app(venue_file, state))
    d = c.post("/sessions").json()
    sid, token = d["id"], d["token"]
    log, doc = state / f"{sid}.log", state / f"{sid}.json"
    sizes, prev = [], b""
    for k, (_, text) in enumerate(batches[:5], start=1):
        _post(c, sid, token, text)
        now = log.read_bytes()
        assert now.startswith(prev) and now.count(b"\n") == k  # append-only, a line a batch
        assert json.loads(now.splitlines()[-1]) == {"b": k, "lines": text}
        prev = now
        sizes.append(doc.stat().st_size)
    assert max(sizes) - min(sizes) < 16  # the state does not grow with the session
    assert sizes[-1] < 4_000 < len(prev)
    # a killed service: batch 6's line half-written, its state never renamed into place
    with log.open("ab") as f:
        f.write(json.dumps({"b": 6, "lines": batches[5][1]}).encode()[:100])
    del c
    with TestClient(create_app(venue_file, state)) as c2:
        got = c2.get(f"/sessions/{sid}/estimate",
                     headers={"Authorization": f"Bearer {token}"}).json()
        assert got["batches"] == 5 and log.read_bytes() == prev  # the torn tail is cut off
        assert got["estimate"] is not None
        assert got["estimate"] == _ref_estimate(venue_file, batches, 5)
        assert got["estimate"]["final"] is False
        res = replay(short_log, "http://testserver", speed=0, batch_s=BATCH_S, client=c2,
                     session=(sid, token))
        assert not res.errors and res.final["batches"] == len(batches)
        assert res.final["estimate"]["final"] is True
        assert not log.exists() and not doc.exists()  # a closed session is forgotten


def test_a_log_shorter_than_its_state_is_refused_by_name(ipin_venue, short_log, tmp_path):
    venue_file = ipin_venue[1]
    state = tmp_path / "state"
    batches = logfile_batches(short_log, BATCH_S)
    c = TestClient(create_app(venue_file, state))
    d = c.post("/sessions").json()
    for _, text in batches[:2]:
        _post(c, d["id"], d["token"], text)
    del c
    log = state / f"{d['id']}.log"
    log.write_bytes(log.read_bytes()[:-10])
    with pytest.raises(InputError, match="the session file expects 2") as exc:
        SessionStore(venue_file, state)
    assert str(log) in str(exc.value)


def test_a_version_1_session_file_is_read_and_continues_as_version_2(ipin_venue, short_log,
                                                                      tmp_path):
    venue_file = ipin_venue[1]
    state = tmp_path / "state"
    state.mkdir()
    batches = logfile_batches(short_log, BATCH_S)
    tr = Tracker.from_file(venue_file, "fused", name="session 00ff")
    for _, text in batches[:3]:
        tr.feed_lines(text, update=False)
    token = "t" * 32
    doc = {"format": "pocketnav-live-session", "version": 1, "id": "00ff",
           "token_sha256": hashlib.sha256(token.encode()).hexdigest(), "batches": 3,
           "tracker": json.loads(tr.checkpoint())}
    (state / "00ff.json").write_text(json.dumps(doc))
    with TestClient(create_app(venue_file, state)) as c:
        got = _post(c, "00ff", token, batches[3][1])
        assert got["batches"] == 4
    new = json.loads((state / "00ff.json").read_text())
    assert new["version"] == 2 and new["base_batches"] == 4 and new["log_bytes"] == 0
    with TestClient(create_app(venue_file, state)) as c:
        got = _post(c, "00ff", token, batches[4][1])
        assert got["batches"] == 5 and got["estimate"] is not None
        assert got["estimate"] == _ref_estimate(venue_file, batches, 5)
    assert json.loads((state / "00ff.log").read_bytes())["b"] == 5


def test_a_logged_batch_the_arrival_checks_now_refuse_is_left_out_and_named(ipin_venue,
                                                                           short_log, tmp_path):
    """A batch an older pocketnav accepted (here a WIFI line at +5 dBm, which the arrival checks
    of issue 14 refuse) does not stop the service from restoring: the session comes back without
    it, as if it had never been sent, and its state names it."""
    venue_file = ipin_venue[1]
    state = tmp_path / "state"
    batches = logfile_batches(short_log, BATCH_S)
    c = TestClient(create_app(venue_file, state))
    d = c.post("/sessions").json()
    sid, token = d["id"], d["token"]
    for _, text in batches[:5]:
        _post(c, sid, token, text)
    del c
    log, doc = state / f"{sid}.log", state / f"{sid}.json"
    lines = log.read_bytes().splitlines()
    text = batches[2][1].splitlines()
    k = next(i for i, ln in enumerate(text) if ln.startswith("WIFI;"))
    text[k] = ";".join(text[k].split(";")[:-1] + ["5"])  # the RSS field
    lines[2] = json.dumps({"b": 3, "lines": "\n".join(text)}).encode()
    log.write_bytes(b"\n".join(lines) + b"\n")  # as the older service would have logged it
    meta = json.loads(doc.read_text())
    meta["log_bytes"] = log.stat().st_size
    doc.write_text(json.dumps(meta))
    with TestClient(create_app(venue_file, state)) as c2:
        got = c2.get(f"/sessions/{sid}/estimate",
                     headers={"Authorization": f"Bearer {token}"}).json()
    assert got["batches"] == 5
    (msg,) = got["refused_on_restore"]
    assert msg.startswith(f"batch 3:{k + 1}:") and "RSS 5.0 dBm" in msg, msg
    kept = [b for i, b in enumerate(batches[:5]) if i != 2]
    assert got["estimate"] == _ref_estimate(venue_file, kept, 4)
