"""Stop the service half-way through two replayed sessions without closing anything, start a new
one on the same --state-dir: both sessions resume from their checkpoints and their final tracks
equal an uninterrupted run of the same batches.

The first service is dropped, not shut down: what survives is only what each batch wrote before
it was answered, as after a kill. (``scripts/load_test.py --kill-restart`` does the same with a
real ``pocketnav serve`` process and SIGKILL; docs/service.md has its figures.)"""

from __future__ import annotations

import numpy as np
from fastapi.testclient import TestClient

from pocketnav.live import Tracker
from pocketnav.service import create_app
from pocketnav.service.replay import logfile_batches, replay

BATCH_S = 10.0


def test_a_restarted_service_resumes_every_session_from_its_checkpoint(ipin_venue, short_log,
                                                                        tmp_path):
    venue_file = ipin_venue[1]
    state = tmp_path / "state"
    batches = logfile_batches(short_log, BATCH_S)
    half = len(batches) // 2
    first = TestClient(create_app(venue_file, state))
    sessions = []
    for _ in range(2):
        d = first.post("/sessions").json()
        sessions.append((d["id"], d["token"]))
        res = replay(short_log, "http://testserver", speed=0, batch_s=BATCH_S, client=first,
                     session=sessions[-1], stop_after=half, close=False)
        assert res.posted == half and not res.errors
    del first  # no close, no shutdown: only the per-batch checkpoints remain
    assert sorted(p.stem for p in state.glob("*.json")) == sorted(s for s, _ in sessions)
    assert not list(state.glob(".*.tmp-*"))  # every write was completed by its rename
    ref = Tracker.from_file(venue_file, "fused")  # the uninterrupted run
    for _, text in batches:
        ref.feed_lines(text)
    ref.finish()
    want = ref.track()
    with TestClient(create_app(venue_file, state)) as c:
        for sid, token in sessions:
            auth = {"Authorization": f"Bearer {token}"}
            assert c.get(f"/sessions/{sid}/estimate", headers=auth).json()["batches"] == half
            res = replay(short_log, "http://testserver", speed=0, batch_s=BATCH_S, client=c,
                         session=(sid, token))
            assert res.posted == len(batches) - half and not res.errors
            assert res.final["closed"] and res.final["batches"] == len(batches)
            got = c.get(f"/sessions/{sid}/track", headers=auth).json()
            assert not (state / f"{sid}.json").exists()  # a closed session is forgotten
            np.testing.assert_array_equal(got["t_s"], want.t_s)
            np.testing.assert_array_equal(got["x_m"], want.x_m)
            np.testing.assert_array_equal(got["y_m"], want.y_m)
        other = c.post("/sessions").json()  # the restored sessions keep their own tokens
        r = c.get(f"/sessions/{sessions[0][0]}/estimate",
                  headers={"Authorization": f"Bearer {other['token']}"})
        assert r.status_code == 403
