"""The live tracker against the batch pipeline: a replica path fed as typed records in shuffled
chunks, and a real IPIN 2023 logfile fed as GetSensorData lines in a venue built from other
logfiles; both equal the batch track at every epoch once finished. Plus the reorder window, the
refusal of smoothed methods, and checkpoint / restore."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.live import Tracker, records_of_session


def _shuffled_chunks(recs, n_chunks, rng, jitter):
    """Chunks of the records, each shuffled within itself (out of order by < ``jitter`` s)."""
    out = []
    for ch in np.array_split(np.arange(len(recs)), n_chunks):
        part = [recs[i] for i in ch]
        key = [r["t_s"] + rng.uniform(0, jitter) for r in part]
        out.append([part[i] for i in np.argsort(key)])
    return out


@pytest.fixture(scope="module")
def replica(replica_dir):
    from pocketnav.calibration import calibrate
    from pocketnav.fusion.methods import run_methods
    from pocketnav.session import read_session

    model = calibrate([read_session(replica_dir / "calibration")])
    s = read_session(replica_dir / "path2")
    recs = json.loads(json.dumps(records_of_session(s)))  # what a client sends
    return model, s, run_methods(s, model, METHODS, strict=True).tracks, recs


METHODS = ["ekf-smart-pl-tc", "ekf-smart"]


@pytest.mark.parametrize("method", METHODS)
def test_a_replica_path_streamed_equals_the_batch_track(replica, method):
    model, s, tracks, recs = replica
    batch = tracks[method]
    tr = Tracker(model, method, anchors=s.anchors, meta={"start_pose": s.meta["start_pose"]})
    rng = np.random.default_rng(1)
    for ch in _shuffled_chunks(recs, 2, rng, jitter=0.5):
        tr.feed(ch)
    est = tr.estimate()
    assert est is not None and tr.status == "tracking"
    assert est["t_s"] <= batch.t_s[-1]
    tr.finish()
    got = tr.track()
    assert tr.rejected_late == 0
    np.testing.assert_array_equal(got.t_s, batch.t_s)
    np.testing.assert_allclose(got.xy_m, batch.xy_m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.cov_m2, batch.cov_m2, rtol=0, atol=1e-9)
    est = tr.estimate()
    assert est["x_m"] == pytest.approx(batch.x_m[-1], abs=1e-9)
    assert est["speed_mps"] == pytest.approx(batch.v_mps[-1], abs=1e-9)
    # a checkpoint restores the same tracker
    back = Tracker.restore(tr.checkpoint(), model)
    np.testing.assert_array_equal(back.track().xy_m, got.xy_m)


def test_smoothed_methods_and_late_records_are_refused(replica):
    model, s, _, recs = replica
    with pytest.raises(InputError, match="not causal"):
        Tracker(model, "ekf-smart-rts")
    tr = Tracker(model, "imu", anchors=s.anchors, meta={"start_pose": s.meta["start_pose"]},
                 reorder_s=1.0)
    recs = [r for r in recs if r["type"] == "imu"][:500]
    assert tr.feed(recs[100:])["rejected_late"] == 0
    late = tr.feed(recs[:3])  # more than 1 s older than the newest: cannot be placed any more
    assert late == {"accepted": 0, "rejected_late": 3} and tr.rejected_late == 3
    with pytest.raises(InputError, match="record 2: 'acc_mps2' expected a list of 3"):
        tr.feed([recs[-1], {"type": "imu", "t_s": 99.0, "acc_mps2": [1, 2]}])
    with pytest.raises(InputError, match="strictly increasing"):  # a duplicate sample time
        tr.feed([recs[-1]] + [dict(recs[-1], t_s=recs[-1]["t_s"] + 5)])
    before = tr.checkpoint()
    with pytest.raises(InputError, match="mixes typed records and GetSensorData"):
        tr.feed([recs[-1], {"type": "ACCE", "fields": [1, 2, 3, 4, 5, 3]}])
    assert tr.checkpoint() == before  # a refused batch leaves nothing behind


def test_a_real_logfile_streamed_in_a_venue_equals_the_batch_track(ipin_venue, other_log):
    from pocketnav.venue.io import read_recording, site
    from pocketnav.venue.track import track_events, track_walk
    from pocketnav.venue.walk import prepare

    venue, _ = ipin_venue
    log = other_log
    _, locs, _ = site([log])
    walk = prepare(read_recording(log, venue.frame, locs))
    batch = track_walk(walk, venue, "fused")
    ev = track_events(walk, venue, "fused")
    lines = log.read_text(encoding="utf-8").splitlines()
    tr = Tracker(venue, "fused", ble_locations=locs, name=log.stem)
    rng = np.random.default_rng(2)
    header = [ln for ln in lines if ln.startswith("%")]
    body = [ln for ln in lines if not ln.startswith("%") and ln.strip()]
    tr.feed_lines("\n".join(header))
    for ch in np.array_split(np.arange(len(body)), 4):
        part = [body[i] for i in ch]  # out of order by up to 0.5 s (the window is 2 s)
        key = [float(ln.split(";")[1]) + rng.uniform(0, 0.5) for ln in part]
        assert tr.feed_lines("\n".join(part[j] for j in np.argsort(key)))["rejected_late"] == 0
    assert tr.status == "tracking" and tr.estimate()["floor"] == -2
    tr.finish()
    got = tr.track()
    np.testing.assert_array_equal(got.t_s, batch.t_s)
    np.testing.assert_allclose(got.xy_m, batch.xy_m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.cov_m2, batch.cov_m2, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got.extra["floor"], batch.extra["floor"])
    e = tr.events()  # every event (step or fix), not only the 2 Hz samples
    np.testing.assert_allclose(e["xy_m"], ev["xy_m"], rtol=0, atol=1e-9)
    est = tr.estimate()
    assert 49.45 < est["lat"] < 49.47 and est["t_last_s"] >= est["t_s"] - 1.0
    with pytest.raises(InputError, match="fused-rts is smoothed"):
        Tracker(venue, "fused-rts")


def test_a_model_session_over_http_takes_typed_records_with_its_anchor_table(replica, tmp_path):
    from fastapi.testclient import TestClient

    from pocketnav.model import save_model
    from pocketnav.service import create_app

    model, s, _, recs = replica
    path = save_model(model, tmp_path / "model.json")
    a = s.anchors
    anchors = [{"id": str(i), "x_m": float(x), "y_m": float(y)}
               for i, x, y in zip(a.anchor_id, a.x_m, a.y_m, strict=True)]
    first = [r for r in recs if r["t_s"] < recs[0]["t_s"] + 20.0]
    with TestClient(create_app(path)) as c:
        warm = c.get("/health").json()["warm_up"]  # the model's warm-up ran its whole path
        assert warm["status"] == "tracking" and warm["estimate"], warm
        plan = c.get("/venue/plan").json()
        assert plan["live"]["source_kind"] == "model" and "ekf-smart" in plan["live"]["methods"]
        assert "ekf-smart-rts" not in plan["live"]["methods"]
        d = c.post("/sessions", json={"method": "ekf-smart", "anchors": anchors,
                                      "meta": {"start_pose": s.meta["start_pose"]}}).json()
        auth = {"Authorization": f"Bearer {d['token']}"}
        r = c.post(f"/sessions/{d['id']}/batches", json={"records": first}, headers=auth)
        assert r.status_code == 200, r.text
        est = r.json()["estimate"]
        assert est is not None and "lat" not in est and set(est) == {
            "t_s", "x_m", "y_m", "floor", "cov", "speed_mps", "heading_rad", "t_last_s",
            "final", "final_until_s"} and est["final"] is False and est["final_until_s"] is None
        tr = Tracker(model, "ekf-smart", anchors=s.anchors,
                     meta={"start_pose": s.meta["start_pose"]})
        tr.feed(first)
        assert est == tr.estimate()
        r = c.post("/sessions", json={"anchors": [{"id": "a", "x_m": "left"}]})
        assert r.status_code == 422 and "anchors: expected id, x_m, y_m" in r.json()["detail"]


def test_the_particle_filter_streamed_equals_the_batch_track(replica):
    """The map-aware particle filter live: given the session's floor plan in the tracker's meta,
    pf-smart-pl fed in shuffled chunks equals its batch track at every epoch once finished (the
    filter's random draws are hashes of the seed, epoch and particle, not a generator's state)."""
    from pocketnav.fusion.methods import run_methods

    model, s, _, recs = replica
    batch = run_methods(s, model, ["pf-smart-pl"], strict=True).tracks["pf-smart-pl"]
    tr = Tracker(model, "pf-smart-pl", anchors=s.anchors,
                 meta={"start_pose": s.meta["start_pose"], "floor_plan": s.meta["floor_plan"]})
    rng = np.random.default_rng(3)
    for ch in _shuffled_chunks(recs, 2, rng, jitter=0.5):
        tr.feed(ch)
    assert tr.estimate() is not None and tr.status == "tracking"
    tr.finish()
    got = tr.track()
    np.testing.assert_array_equal(got.t_s, batch.t_s)
    np.testing.assert_allclose(got.xy_m, batch.xy_m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.cov_m2, batch.cov_m2, rtol=0, atol=1e-9)
    no_plan = Tracker(model, "pf-smart-pl", anchors=s.anchors,
                      meta={"start_pose": s.meta["start_pose"]})
    no_plan.feed(recs[:2000])
    no_plan.finish()  # without a plan: no track, and the status says why
    assert no_plan.estimate() is None and "floor_plan" in no_plan.status
