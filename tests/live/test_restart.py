"""Kill the service half-way through two replayed sessions (SIGKILL, no shutdown), restart it on
the same --state-dir: both sessions resume from their checkpoints and their final tracks equal
an uninterrupted run of the same batches."""

from __future__ import annotations

import httpx
import numpy as np

from pocketnav.live import Tracker
from pocketnav.service.replay import free_port, logfile_batches, replay, start_server

BATCH_S = 10.0


def test_a_killed_service_resumes_every_session_from_its_checkpoint(ipin_venue, short_log,
                                                                      tmp_path):
    venue_file = ipin_venue[1]
    state = tmp_path / "state"
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    batches = logfile_batches(short_log, BATCH_S)
    half = len(batches) // 2
    proc = start_server(venue_file, port, state)
    try:
        sessions = []
        with httpx.Client(base_url=url, timeout=60) as c:
            for _ in range(2):
                d = c.post("/sessions").json()
                sessions.append((d["id"], d["token"]))
                res = replay(short_log, url, speed=0, batch_s=BATCH_S, client=c,
                             session=sessions[-1], stop_after=half, close=False)
                assert res.posted == half and not res.errors
    finally:
        proc.kill()  # SIGKILL: nothing is flushed at exit
        proc.wait()
    assert sorted(p.stem for p in state.glob("*.json")) == sorted(s for s, _ in sessions)
    ref = Tracker.from_file(venue_file, "fused")  # the uninterrupted run
    for _, text in batches:
        ref.feed_lines(text)
    ref.finish()
    want = ref.track()
    proc = start_server(venue_file, port, state)
    try:
        with httpx.Client(base_url=url, timeout=60) as c:
            for sid, token in sessions:
                auth = {"Authorization": f"Bearer {token}"}
                assert c.get(f"/sessions/{sid}/estimate", headers=auth).json()["batches"] == half
                res = replay(short_log, url, speed=0, batch_s=BATCH_S, client=c,
                             session=(sid, token))
                assert res.posted == len(batches) - half and not res.errors
                assert res.final["closed"] and res.final["batches"] == len(batches)
                tracks = c.get(f"/sessions/{sid}/track", headers=auth).json()
                assert not (state / f"{sid}.json").exists()  # a closed session is forgotten
                np.testing.assert_array_equal(tracks["t_s"], want.t_s)
                np.testing.assert_array_equal(tracks["x_m"], want.x_m)
                np.testing.assert_array_equal(tracks["y_m"], want.y_m)
    finally:
        proc.kill()
        proc.wait()
