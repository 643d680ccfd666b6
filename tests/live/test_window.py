"""The live venue window's session from carried per-row values (pocketnav.live.window): the
reader's arrays on every window of a stream, and the reader's own message for a bad line."""

from __future__ import annotations

import numpy as np
import pytest

import pocketnav.live.venue_live as vl
from pocketnav.live.window import window_rows
from pocketnav.readers.getsensordata import session_from_rows


def _same_session(a, b) -> None:
    """The parts of a window's session the venue step reads, equal bit for bit."""
    assert (a.imu is None) == (b.imu is None)
    if a.imu is not None:
        assert np.array_equal(a.imu.t_s, b.imu.t_s)
        assert np.array_equal(a.imu.acc_b_mps2, b.imu.acc_b_mps2)
        if a.imu.gyr_b_radps is not None:  # a gyro venue's window (its step heading's)
            assert np.array_equal(a.imu.gyr_b_radps, b.imu.gyr_b_radps)
    assert list(a.wifi) == list(b.wifi)
    for k in a.wifi:
        x, y = a.wifi[k], b.wifi[k]
        for f in ("t_s", "scan_id", "anchor_id", "rss_dbm"):
            assert np.array_equal(getattr(x, f), getattr(y, f)), (k, f)
    for rec, fs in (("pressure", ("t_s", "p_hpa")),
                    ("orientation", ("t_s", "yaw_rad", "quat_xyz")),
                    ("landmarks", ("t_s", "x_m", "y_m"))):
        x, y = getattr(a, rec), getattr(b, rec)
        assert (x is None) == (y is None), rec
        for f in fs if x is not None else ():
            assert np.array_equal(getattr(x, f), getattr(y, f)), (rec, f)
    assert a.meta.get("landmarks_floor") == b.meta.get("landmarks_floor")
    assert a.meta["source"]["clock"].get("offset_s") == b.meta["source"]["clock"].get("offset_s")
    assert a.meta["devices"]["phone"]["model"] == b.meta["devices"]["phone"]["model"]


@pytest.mark.parametrize("gyro_dps", [0.0, 0.5])
def test_every_window_of_a_stream_is_the_readers_session(monkeypatch, ipin_venue, short_log,
                                                         gyro_dps):
    """90 s of a logfile in 1 s batches: each window's session built from the carried values
    equals the reader's session of the same rows (a gyro venue's with the gyro's values), and
    none of them needed the reader."""
    from dataclasses import replace

    from pocketnav.live import Tracker
    from pocketnav.service.replay import logfile_batches

    seen = []
    real = vl.WindowReader.session

    def check(self, rows, bounds, counts, header, path, frame):
        s = real(self, rows, bounds, counts, header, path, frame)
        _same_session(s, session_from_rows(window_rows(rows, bounds), counts, header, path,
                                           frame, None))
        seen.append(s.imu is not None and s.imu.gyr_b_radps is not None)
        return s

    monkeypatch.setattr(vl.WindowReader, "session", check)
    venue = replace(ipin_venue[0], heading_gyro_dps=gyro_dps)
    tr = Tracker(venue, "fused")
    for _, text in logfile_batches(short_log, 1.0):
        tr.feed_lines(text)
    assert tr.status == "tracking"
    assert tr._inc is not None
    assert len(seen) > 60 and tr._inc.reader.n_reader == 0
    assert all(seen) if gyro_dps else not any(seen)  # the gyro's values if asked
    assert tr._inc.reader.n_lean == len(seen)


def _bad(text: str, tag: str, make) -> str:
    """``text`` with its first ``tag`` line after 70 s replaced by ``make(fields)``."""
    lines = text.splitlines()
    body = [ln for ln in lines if ln and not ln.startswith("%")]
    t0 = float(body[0].split(";")[1])
    for i, ln in enumerate(lines):
        if ln.startswith(tag + ";") and float(ln.split(";")[1]) > t0 + 70.0:
            lines[i] = make(ln.split(";"))
            return "\n".join(lines) + "\n"
    raise AssertionError(f"no {tag} line after 70 s")


@pytest.mark.parametrize("tag,make,want", [
    ("WIFI", lambda f: ";".join(f[:6] + ["5"]), "WIFI: RSS 5.0 dBm outside [-130, 0]"),
    ("WIFI", lambda f: ";".join(f[:4] + [" "] + f[5:]), "WIFI: empty BSSID (field 5)"),
    ("WIFI", lambda f: ";".join(f[:6]), "WIFI: expected 7 (as the file's first WIFI line)"),
    ("BLE4", lambda f: ";".join(f[:2] + ["Other"] + f[3:]), "BLE4: field 3 expected 'iBeacon'"),
    ("BLE4", lambda f: ";".join(f[:4] + ["-140"] + f[5:]), "BLE4: RSS -140.0 dBm outside"),
    ("PRES", lambda f: ";".join(f[:3] + ["5000"] + f[4:]), "PRES: pressure 5000.0; expected mbar"),
])
def test_a_line_the_reader_refuses_never_reaches_the_window(ipin_venue, short_log, tmp_path, tag,
                                                            make, want):
    """A line the reader refuses when it assembles a session is refused when it arrives, with the
    reader's message (issue 14: it used to be kept, and from the batch that released it on the
    status was that message for the rest of the stream): its batch is refused whole, every other
    batch tracks, no window needed the reader, and the finish (the batch reader on everything
    kept) tracks too. ``tests/live/test_arrival.py`` has every kind of bad line."""
    from pocketnav.errors import InputError
    from pocketnav.live import Tracker
    from pocketnav.service.replay import logfile_batches

    venue, _ = ipin_venue
    p = tmp_path / "bad.txt"
    p.write_text(_bad(short_log.read_text(encoding="utf-8"), tag, make), encoding="utf-8")
    tr = Tracker(venue, "fused")
    statuses, refused = [], []
    for k, (_, text) in enumerate(logfile_batches(p, 1.0)):
        try:
            tr.feed_lines(text, f"batch {k + 1}")
        except InputError as exc:
            refused.append((k, str(exc)))
            continue
        statuses.append(tr.status)
    assert len(refused) == 1 and want in refused[0][1], refused
    assert refused[0][1].startswith(f"batch {refused[0][0] + 1}:")
    first = statuses.index("tracking")
    assert first < refused[0][0] and all(s == "tracking" for s in statuses[first:])
    assert tr._inc is not None and tr._inc.reader.n_reader == 0
    tr.finish()
    assert tr.status == "tracking"
