"""The venue path's incremental tracker (pocketnav.live.venue_live): streamed in 1 s batches, every
event older than the estimate's ``final_until_s`` equals the batch track's (position and
covariance to 1e-9; its time stamp within the clock-offset re-stamp), the finished track is the
batch track, and the venue EKF continued from a carried state is the one run."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.fusion.venue_ekf import FIX, STEP, VenueEkfParams, run_venue_ekf
from pocketnav.live import Tracker
from pocketnav.live.venue_live import LAG_S

RESTAMP_S = 2e-3
"""How far a final event's time may lie from the batch's: the reader's clock offset is the
median over the whole file, the live one over the lines received (``docs/service.md``)."""


@pytest.fixture(scope="module")
def streamed(ipin_venue, other_log):
    from pocketnav.service.replay import logfile_batches
    from pocketnav.venue.io import read_recording, site
    from pocketnav.venue.track import track_events, track_walk
    from pocketnav.venue.walk import prepare

    venue, _ = ipin_venue
    _, locs, _ = site([other_log])
    walk = prepare(read_recording(other_log, venue.frame, locs))
    ref = track_events(walk, venue, "fused")
    tr = Tracker(venue, "fused", ble_locations=locs, name=other_log.stem)
    snaps = []
    for _, text in logfile_batches(other_log, 1.0):
        tr.feed_lines(text)
        if tr.status == "tracking":
            snaps.append((tr.estimate(), tr.events()))
    tr.finish()
    return tr, snaps, ref, track_walk(walk, venue, "fused")


def test_every_final_event_equals_the_batch_track_while_streaming(streamed):
    tr, snaps, ref, _ = streamed
    assert len(snaps) > 60
    n_final = []
    for est, ev in snaps:
        assert est["final"] is False and est["final_until_s"] == ev["final_until_s"]
        assert est["final_until_s"] == pytest.approx(est["t_last_s"] - LAG_S)
        n = int(np.sum(ev["t_s"] <= ev["final_until_s"]))
        n_final.append(n)
        np.testing.assert_array_equal(ev["kind"][:n], ref["kind"][:n])
        np.testing.assert_allclose(ev["xy_m"][:n], ref["xy_m"][:n], rtol=0, atol=1e-9)
        np.testing.assert_allclose(ev["cov_m2"][:n], ref["cov_m2"][:n], rtol=0, atol=1e-9)
        np.testing.assert_allclose(ev["t_s"][:n], ref["t_s"][:n], rtol=0, atol=RESTAMP_S)
        np.testing.assert_array_equal(ev["floor"][:n], ref["floor"][:n])
        # the estimate is the newest event (final or provisional)
        assert est["t_s"] == ev["t_s"][-1] and est["x_m"] == ev["xy_m"][-1, 0]
    assert n_final[-1] > 0.9 * len(ref["t_s"])  # nearly every event was made final live
    assert np.all(np.diff(n_final) >= 0)


def test_the_finished_track_is_the_batch_track(streamed):
    tr, _, ref, batch = streamed
    est = tr.estimate()
    assert est["final"] is True and est["final_until_s"] == est["t_last_s"]
    got = tr.track()
    np.testing.assert_array_equal(got.t_s, batch.t_s)
    np.testing.assert_array_equal(got.xy_m, batch.xy_m)
    np.testing.assert_array_equal(tr.events()["t_s"], ref["t_s"])


def test_the_venue_ekf_continued_from_a_carried_state_is_the_one_run():
    rng = np.random.default_rng(3)
    n = 200
    kind = np.where(rng.uniform(size=n) < 0.2, FIX, STEP).astype(np.int64)
    t = np.cumsum(rng.uniform(0.3, 0.6, n))
    length = np.where(kind == STEP, rng.uniform(0.5, 0.8, n), 0.0)
    psi = np.cumsum(rng.normal(0, 0.1, n))
    xy = np.cumsum(rng.normal(0, 0.5, (n, 2)), axis=0)
    prm = VenueEkfParams(fix_sigma_m=3.0, fix_gate_chi2=1e6)
    dirs = np.array([0.0, np.pi / 2])
    x0 = np.array([0.0, 0.0, 0.0])
    one = run_venue_ekf(t, kind, length, psi, xy, x0, dirs, params=prm)
    a = run_venue_ekf(t[:77], kind[:77], length[:77], psi[:77], xy[:77], x0, dirs, params=prm)
    b = run_venue_ekf(t[77:], kind[77:], length[77:], psi[77:], xy[77:], a.x[-1], dirs,
                      params=prm, P0=a.P[-1])
    np.testing.assert_array_equal(np.vstack([a.x, b.x]), one.x)  # bit-identical
    np.testing.assert_array_equal(np.concatenate([a.P, b.P]), one.P)
    assert one.used.sum() == np.sum(kind == FIX) > 20
    # the default start covariance is not the carried one: a run restarted from it differs
    c = run_venue_ekf(t[77:], kind[77:], length[77:], psi[77:], xy[77:], a.x[-1], dirs,
                      params=prm)
    assert not np.allclose(c.P, one.P[77:])
    with pytest.raises(ValueError, match=r"P0 must be \(3, 3\)"):
        run_venue_ekf(t, kind, length, psi, xy, x0, dirs, params=prm, P0=np.eye(2))


def test_batches_fed_without_an_update_then_refreshed_give_the_per_batch_state(ipin_venue,
                                                                               short_log):
    """The service's restore feeds its batch log with ``update=False`` and refreshes once: the
    incremental steps run at each batch's end, so the estimate is the uninterrupted one (the
    first batch, the header, releases nothing)."""
    from pocketnav.service.replay import logfile_batches

    venue, _ = ipin_venue
    batches = logfile_batches(short_log, 1.0)
    ref, back = Tracker(venue, "fused"), Tracker(venue, "fused")
    for _, text in batches[:75]:
        ref.feed_lines(text, refuse_late=True)
        back.feed_lines(text, refuse_late=True, update=False)
    back.refresh()
    assert ref.estimate() is not None and ref.estimate()["final_until_s"] > 62.0
    assert back.estimate() == ref.estimate()
    np.testing.assert_array_equal(back.events()["xy_m"], ref.events()["xy_m"])



def test_a_venue_with_a_blended_heading_is_not_run_incrementally(ipin_venue):
    """The window does not carry the heading blend's filter state, so such a venue re-runs the
    batch pipeline (whose streamed track equals the batch one: tests/live/test_tracker.py)
    instead of giving a wrong incremental step; the gyro heading's state is carried, so a gyro
    venue runs incrementally (below)."""
    from dataclasses import replace

    from pocketnav.live.venue_live import incremental_ok

    venue, _ = ipin_venue
    assert incremental_ok(venue, "fused") and incremental_ok(venue, "pdr")
    changed = replace(venue, heading_tau_s=5.0)
    assert not incremental_ok(changed, "fused") and not incremental_ok(changed, "pdr-hde")
    assert Tracker(changed, "fused")._inc is None
    assert Tracker(venue, "fused")._inc is not None
    gyro = replace(venue, heading_gyro_dps=1.0)
    assert incremental_ok(gyro, "fused") and Tracker(gyro, "pdr")._inc is not None


def _streamed_final(venue, log, locs, n_ref, method="pdr-hde"):
    """``log`` streamed into an incremental ``method`` tracker in 5 s batches: the tracker, its
    last events while tracking and how many of them are final (more than 90 % of the batch
    track's ``n_ref``)."""
    from pocketnav.service.replay import logfile_batches

    tr = Tracker(venue, method, ble_locations=locs, name=log.stem)
    assert tr._inc is not None
    ev = None
    for _, text in logfile_batches(log, 5.0):
        tr.feed_lines(text)
        if tr.status == "tracking":
            ev = tr.events()
    assert ev is not None
    n = int(np.sum(ev["t_s"] <= ev["final_until_s"]))
    assert n > 0.9 * n_ref
    return tr, ev, n


def test_a_gyro_venue_streams_incrementally_as_the_batch_track(ipin_venue):
    """Issue 14 with issue 12's gyro step heading: route 25's fourth walk (a gyro that drifts
    3 deg/s against the yaw: the bias estimate takes it out and the hand-over to the yaw fires)
    streamed in 5 s batches gives every final event of the batch track to 1e-9 m (and its step
    heading to 1e-9 rad), where the yaw's track differs by decimetres."""
    from dataclasses import replace

    from conftest import data_dir
    from pocketnav.imu.handheld import gyro_heading
    from pocketnav.venue.io import read_recording, site
    from pocketnav.venue.track import track_events
    from pocketnav.venue.walk import prepare

    log = data_dir("ipin2023") / "logfiles" / "IPIN2023_T3_TrainingTrial25_repetition04.txt"
    venue = replace(ipin_venue[0], heading_gyro_dps=0.5)
    _, locs, _ = site([log])
    walk = prepare(read_recording(log, venue.frame, locs))
    ori = walk.session.orientation
    free = gyro_heading(walk.session.imu, ori, ori.t_s, walk.t_start_s, 0.5, float("inf"))
    kept = gyro_heading(walk.session.imu, ori, ori.t_s, walk.t_start_s, float("inf"),
                        float("inf"))
    assert np.abs(free - kept).max() > 1.0  # the bias estimate acts (rad)
    assert not np.array_equal(walk._gyro_series(0.5), free)  # and the hand-over fires
    ref = track_events(walk, venue, "pdr-hde")
    plain = track_events(walk, ipin_venue[0], "pdr-hde")
    tr, ev, n = _streamed_final(venue, log, locs, len(ref["t_s"]))
    assert tr._inc.gyro is not None
    np.testing.assert_array_equal(ev["kind"][:n], ref["kind"][:n])
    np.testing.assert_allclose(ev["xy_m"][:n], ref["xy_m"][:n], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ev["step_psi_rad"][:n], ref["step_psi_rad"][:n], rtol=0,
                               atol=1e-9)
    # the yaw's track is another one (its step headings differ by up to 0.5 rad)
    assert np.nanmax(np.abs(plain["step_psi_rad"][:n] - ref["step_psi_rad"][:n])) > 0.1
    assert np.abs(plain["xy_m"][:n] - ref["xy_m"][:n]).max() > 0.5


def test_the_stair_step_factor_is_applied_in_the_window(ipin_venue):
    """A venue with a stair-step length factor (issue 12) streams incrementally: the window keeps
    the stair test's reach of pressure before each step, so the final events equal the batch's
    with the factor (and differ from the batch's without it, where a step is flagged)."""
    from dataclasses import replace

    from conftest import data_dir
    from pocketnav.venue.io import read_recording, site
    from pocketnav.venue.track import track_events
    from pocketnav.venue.walk import prepare

    log = data_dir("ipin2023") / "logfiles" / "IPIN2023_T3_TrainingTrial51_repetition02.txt"
    venue = replace(ipin_venue[0], stair_factor=0.3)
    _, locs, _ = site([log])
    walk = prepare(read_recording(log, venue.frame, locs))
    assert walk.stair_steps().sum() > 20  # a stair walk
    ref = track_events(walk, venue, "pdr-hde")
    plain = track_events(walk, ipin_venue[0], "pdr-hde")
    _, ev, n = _streamed_final(venue, log, locs, len(ref["t_s"]))
    np.testing.assert_allclose(ev["xy_m"][:n], ref["xy_m"][:n], rtol=0, atol=1e-9)
    assert np.abs(plain["xy_m"][:n] - ref["xy_m"][:n]).max() > 0.1


def test_a_gyro_venue_tracker_restored_from_its_checkpoint_goes_on_as_the_uninterrupted(
        ipin_venue, short_log):
    """A checkpoint holds the records, not the gyro heading's stream: the restored tracker
    feeds its stream everything at once (one step), then batch by batch; its final events
    equal the uninterrupted tracker's to 1e-9 m at the restore and at the end."""
    from dataclasses import replace

    from pocketnav.service.replay import logfile_batches

    venue = replace(ipin_venue[0], heading_gyro_dps=0.5)
    batches = logfile_batches(short_log, 1.0)
    ref = Tracker(venue, "pdr-hde")
    for _, text in batches[:75]:
        ref.feed_lines(text)
    back = Tracker.restore(ref.checkpoint(), venue)
    assert back._inc is not None and back._inc.gyro is not None
    assert back._inc.gyro.anchor is not None and len(back._inc._gyro_out[0])  # the gyro's
    for stage in ("restored", "end"):
        a, b = ref.events(), back.events()
        n = int(np.sum(a["t_s"] <= a["final_until_s"]))
        assert n > 10 and b["final_until_s"] == a["final_until_s"], stage
        np.testing.assert_allclose(b["xy_m"][:n], a["xy_m"][:n], rtol=0, atol=1e-9)
        np.testing.assert_allclose(b["step_psi_rad"][:n], a["step_psi_rad"][:n], rtol=0,
                                   atol=1e-9)
        if stage == "restored":
            for _, text in batches[75:]:
                ref.feed_lines(text)
                back.feed_lines(text)


def test_a_venue_with_the_own_path_streams_as_the_batch_track(ipin_venue, other_log):
    """The own-path measurement (``VenueEkfParams.own_path_gate_m``) reads every earlier step of
    the walk: the live tracker carries that path from batch to batch, so each final event of a
    ``fused`` stream in 5 s batches is the batch track's to 1e-9 m, where the track without it
    differs by decimetres (route 26 walks back along its way out)."""
    from dataclasses import replace

    from pocketnav.venue.io import read_recording, site
    from pocketnav.venue.track import track_events
    from pocketnav.venue.walk import prepare

    base = ipin_venue[0]
    venue = replace(base, params=replace(base.params, own_path_gate_m=3.0))
    _, locs, _ = site([other_log])
    walk = prepare(read_recording(other_log, venue.frame, locs))
    ref = track_events(walk, venue, "fused")
    plain = track_events(walk, base, "fused")
    tr, ev, n = _streamed_final(venue, other_log, locs, len(ref["t_s"]), "fused")
    np.testing.assert_array_equal(ev["kind"][:n], ref["kind"][:n])
    np.testing.assert_allclose(ev["xy_m"][:n], ref["xy_m"][:n], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ev["cov_m2"][:n], ref["cov_m2"][:n], rtol=0, atol=1e-9)
    assert np.abs(plain["xy_m"][:n] - ref["xy_m"][:n]).max() > 0.3
    tr.finish()
    np.testing.assert_array_equal(tr.events()["xy_m"], ref["xy_m"])


def test_a_venue_with_the_radio_off_streams_without_radio_rows(ipin_venue, other_log):
    """The fixture's venue keeps the radio on (kNN fixes, ``fix_sigma_m`` 10 m: its window holds
    the WIFI rows, as the streaming tests above use it). With the radio switched off, as the
    38-logfile venue's every fold chooses, the window holds no radio rows at all and every final
    event is still the batch track's to 1e-9 m."""
    from dataclasses import replace

    from pocketnav.venue.io import read_recording, site
    from pocketnav.venue.track import track_events
    from pocketnav.venue.walk import prepare

    base = ipin_venue[0]
    assert np.isfinite(base.params.fix_sigma_m)
    venue = replace(base, params=replace(base.params, fix_sigma_m=float("inf")))
    bounded = replace(base, params=replace(base.params, knn_radius_m=12.0))
    assert Tracker(bounded, "fused")._inc is None  # a bounded search re-runs the batch pipeline
    assert Tracker(replace(bounded, params=replace(bounded.params, fix_sigma_m=float("inf"))),
                   "fused")._inc is not None  # unless the radio is off
    _, locs, _ = site([other_log])
    walk = prepare(read_recording(other_log, venue.frame, locs))
    on, _, _ = _streamed_final(base, other_log, locs, len(track_events(walk, base, "fused")["t_s"]),
                               "fused")
    assert on._inc is not None and "WIFI" in on._inc.win
    ref = track_events(walk, venue, "fused")
    tr, ev, n = _streamed_final(venue, other_log, locs, len(ref["t_s"]), "fused")
    assert tr._inc is not None and not set(tr._inc.win) & {"WIFI", "BLE4"}
    np.testing.assert_array_equal(ev["kind"][:n], ref["kind"][:n])
    np.testing.assert_allclose(ev["xy_m"][:n], ref["xy_m"][:n], rtol=0, atol=1e-9)
    np.testing.assert_allclose(ev["cov_m2"][:n], ref["cov_m2"][:n], rtol=0, atol=1e-9)
    tr.finish()
    np.testing.assert_array_equal(tr.events()["xy_m"], ref["xy_m"])


def test_with_the_radio_off_its_fixes_would_change_nothing(ipin_venue, other_log):
    """``track_events`` skips the kNN search when the venue's radio is off (``fix_sigma_m``
    infinite): run with those fixes as events, every one is gated with no update, and the 2 Hz
    track, its covariance and floors are the same as without them."""
    from dataclasses import replace

    from pocketnav.venue import track as T
    from pocketnav.venue.io import read_recording, site
    from pocketnav.venue.walk import prepare

    base = ipin_venue[0]
    venue = replace(base, params=replace(base.params, fix_sigma_m=float("inf")))
    _, locs, _ = site([other_log])
    walk = prepare(read_recording(other_log, venue.frame, locs))
    t0, p0, _ = T.start_of(walk)
    ft, fxy, _ = T.knn_fixes(walk, venue, venue.fingerprints.maps(), t0, floors="baro")
    assert len(ft) > 20
    ev = T._events(walk, venue, t0, ft, fxy, venue.params.hde_gate_rad > 0)
    fl = T.baro_floors(walk, venue, np.concatenate([[t0], ev[0]]))
    grid = T.output_grid(walk)
    with_fixes = T.sample(T.filter_events(venue, t0, p0, ev, fl, venue.params), grid)
    without = T.sample(T.track_events(walk, venue, "fused"), grid)
    for k in ("t_s", "xy_m", "cov_m2", "floor"):
        np.testing.assert_array_equal(with_fixes[k], without[k])
    radio = T.sample(T.track_events(walk, base, "fused"), grid)
    assert np.abs(radio["xy_m"] - without["xy_m"]).max() > 0.3
