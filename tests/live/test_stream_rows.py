"""The streaming line store (readers._getsensordata_stream): each GetSensorData line converted
to numbers once, on arrival, and the stored numbers the batch reader's own."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import pocketnav.readers._getsensordata_env as env
import pocketnav.readers._getsensordata_stream as stream
import pocketnav.readers.getsensordata as gsd
from pocketnav.readers._getsensordata_lines import _floats, _split_lines


def _counting(monkeypatch):
    """Count the rows ``_floats`` converts from strings (not those it takes from a memo)."""
    n: dict[str, int] = {}

    def spy(tag, rows, cols, names, path):
        if rows.memo is None:
            n[tag] = n.get(tag, 0) + len(rows.fields)
        return _floats(tag, rows, cols, names, path)

    for mod in (stream, gsd, env):
        monkeypatch.setattr(mod, "_floats", spy)
    return n


def test_each_line_is_converted_once_over_a_whole_stream(monkeypatch, ipin_venue, short_log):
    """90 s of a logfile in 1 s batches through the incremental venue path and the finish: every
    ACCE, GYRO, PRES, AHRS and WIFI line converted exactly once (the window and the finish read
    the stored numbers). The same lines read by the batch reader are converted once too."""
    from pocketnav.live import Tracker
    from pocketnav.service.replay import logfile_batches

    venue, _ = ipin_venue
    lines = [ln for ln in short_log.read_text(encoding="utf-8").splitlines()
             if ln[:4] in ("ACCE", "GYRO", "PRES", "AHRS", "WIFI")]
    want = {t: sum(ln.startswith(t) for ln in lines) for t in ("ACCE", "GYRO", "PRES", "AHRS",
                                                             "WIFI")}
    n = _counting(monkeypatch)
    tr = Tracker(venue, "fused")
    assert tr._inc is not None
    for _, text in logfile_batches(short_log, 1.0):
        tr.feed_lines(text)
    assert tr.status == "tracking"
    tr.finish()
    tr.track()
    assert {t: n.get(t, 0) for t in want} == want
    n.clear()
    gsd.read_getsensordata(short_log, venue.frame)
    assert {t: n.get(t, 0) for t in want} == want


def test_stored_numbers_are_the_readers_and_out_of_order_lines_land_in_time_order(ipin_venue,
                                                                                short_log):
    """Lines shuffled within 0.5 s chunks (the window is 2 s): the stored rows, their numbers
    and the window's slices equal what the batch reader converts from the sorted file."""
    from pocketnav.live import Tracker

    body = [ln for ln in short_log.read_text(encoding="utf-8").splitlines()
            if ln and not ln.startswith("%")]
    rng = np.random.default_rng(7)
    tr = Tracker(ipin_venue[0], "fused")
    t0 = float(body[0].split(";")[1])
    chunk = [int((float(ln.split(";")[1]) - t0) / 0.5) for ln in body]
    for c in sorted(set(chunk)):
        part = [ln for ln, k in zip(body, chunk, strict=True) if k == c]
        tr.feed_lines("\n".join(rng.permutation(part).tolist()), update=False)
    tr.finish()
    rows, _, _ = _split_lines("\n".join(body), Path("x"))
    for tag, (key, _) in stream.READER_NUMBERS.items():
        got = tr.rows[tag]
        ref = _floats(tag, rows[tag], list(key), ["x"] * len(key), Path("x"))
        num = got.numbers()
        assert num is not None and len(num) == len(ref), tag
        assert np.all(np.diff(got.times()) >= 0), tag  # released in time order
        assert np.array_equal(got.times(), num[:, stream.TIME_COLUMN.get(tag, 0)])
        assert np.array_equal(num[np.lexsort(num.T[::-1])], ref[np.lexsort(ref.T[::-1])]), tag
        assert all(float(f[c]) == v  # each row's numbers are its own fields'
                   for f, row in zip(got.fields, num.tolist(), strict=True)
                   for c, v in zip(key, row, strict=True)), tag
        sl = got.slice(10, 50)
        assert sl.fields == got.fields[10:50] and np.array_equal(sl.memo[key],
                                                                 got.numbers()[10:50])
    assert tr.rows["WIFI"].memo is not None and (1, 5, 6) in tr.rows["WIFI"].memo


def test_a_refused_batch_leaves_the_store_as_it_was(ipin_venue, short_log):
    """A batch whose lines go backwards is refused whole: the stored rows and numbers are cut
    back (truncate), and the next good batch appends after them."""
    import pytest

    from pocketnav.errors import InputError
    from pocketnav.live import Tracker
    from pocketnav.service.replay import logfile_batches

    batches = [t for _, t in logfile_batches(short_log, 5.0)]
    tr = Tracker(ipin_venue[0], "fused", reorder_s=0.0)
    tr.feed_lines(batches[1], update=False)
    n = {k: (len(r), r.numbers()) for k, r in tr.rows.items()}
    acce = [ln for ln in batches[2].splitlines() if ln.startswith("ACCE")]
    a, b = acce[0].split(";"), acce[1].split(";")
    a[2], b[2] = b[2], a[2]  # SensorTs backwards within the batch
    bad = batches[2].replace(acce[0], ";".join(a)).replace(acce[1], ";".join(b))
    with pytest.raises(InputError, match="SensorTs goes backwards"):
        tr.feed_lines(bad, update=False)
    for k, r in tr.rows.items():
        assert len(r) == n[k][0]
        num = r.numbers()
        assert (num is None and n[k][1] is None) or np.array_equal(num, n[k][1])
    tr.feed_lines(batches[2], update=False)
    ref = Tracker(ipin_venue[0], "fused", reorder_s=0.0)
    for t in batches[1:3]:
        ref.feed_lines(t, update=False)
    for k, r in tr.rows.items():
        assert r.fields == ref.rows[k].fields
        num = r.numbers()
        assert num is None or np.array_equal(num, ref.rows[k].numbers())
