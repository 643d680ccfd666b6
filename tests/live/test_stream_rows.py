"""The streaming line store (readers._getsensordata_stream): each GetSensorData line converted
to numbers once, on arrival, and the stored numbers the batch reader's own."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import pocketnav.readers._getsensordata_env as env
import pocketnav.readers._getsensordata_stream as stream
import pocketnav.readers.getsensordata as gsd
from pocketnav.readers._getsensordata_lines import _floats, _split_lines


def _counting(monkeypatch):
    """Count the rows ``_floats`` converts from strings (not those it takes from a memo): the
    arrival check's (its rows have no memo) and the readers'."""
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


def test_a_logfiles_batches_are_split_as_the_line_by_line_loop_splits_them(short_log):
    """The live feed splits each batch with the reader's ``_split_lines`` (``check_lines``): on a
    logfile's 1 s batches and on batches with headers, blank lines, bad tags, final ';', its rows,
    counts (in their order) and header, or its error, are the line-by-line loop's
    (``tests/readers/test_split_lines.py``)."""
    from pocketnav.service.replay import logfile_batches
    from readers.test_split_lines import _outcome, _reference

    batches = [t for _, t in logfile_batches(short_log, 1.0)]
    assert len(batches) > 80
    a = batches[70].splitlines()
    odd = ["\n".join(a[:3] + ["", "% Version 2.1"] + a[3:]),
           "\n".join(a[:5] + ["acce;1;2;3"] + a[5:]),
           "\n".join(a[:5] + ["ACCE"] + a[5:]),
           "\n".join(a[:5] + ["ACCE,1,2"] + a[5:]),
           "\n".join(x + ";" for x in a),
           "\n".join(["  " + x + "  " for x in a]),
           "\n".join(a[:7] + ["XYZW;1;2", "MAGN;5"] + a[7:]),
           "ACCE;1;2;3;4;5;6", "ACCE;1;2;3;4;5;6;", "", "\n\n", ";;;;;", "MAGN;1"]
    for text in batches + odd:
        assert _outcome(_split_lines, text) == _outcome(_reference, text)


@pytest.mark.parametrize("line", [
    "ACCE;1.0;2.0;x;4;5;3", "ACCE;1.0;2.0;3;4;5", "ACCE;1.0;2.0;nan;4;5;3", "WIFI;inf;2;a;b;1;-50",
    "BLE4;zz;iBeacon;m;-50;1;2;3;4", "PRES;1;2;3;4;5", "AHRS;1;2;3;4;5;6;7;8;9;10", "POSI;1.5",
    "WIFI;1;2;a;b;1;-50", "WIFI;1"])
def test_the_arrival_check_at_once_gives_the_readers_numbers_and_messages(line):
    """arrival_numbers on a batch (a good line of each type and one odd line): the numbers of
    the reader's _floats, or the same error message as the line by line check."""
    good = ["ACCE;1.0;2.0;0.1;0.2;9.8;3", "GYRO;1.0;2.0;0.1;0.2;0.3;3",
            "WIFI;1.5;2;ssid;aa:bb;2412;-60", "PRES;1;2;1000.5;3",
            "AHRS;1;2;3;4;5;6;7;8;9", "BLE4;1.2;iBeacon;MAC;-70;1;2;3;4", "POSI;2;1;40.3;-3.7;0;0"]
    for text in ("\n".join(good), "\n".join([*good, line]), "\n".join([line, *good])):
        rows, _, _ = _split_lines(text, Path("b"))
        for tag, r in rows.items():
            got = _numbers_or_error(lambda t=tag, rr=r: stream.arrival_numbers(t, rr, Path("b")))
            assert got == _numbers_or_error(lambda t=tag, rr=r: _line_by_line(t, rr, Path("b")))


def _line_by_line(tag, rows, path):
    """The arrival check as it was, line by line (the reader's _check_nfields and _floats)."""
    from pocketnav.errors import InputError
    from pocketnav.readers._getsensordata_lines import FIELDS, _check_nfields

    if tag in FIELDS:
        _check_nfields(tag, rows, path)
    if tag == "WIFI":
        n_f = {len(f) for f in rows.fields}
        cols, names = stream.WIFI_NUMBERS.get(n_f.pop(), ([1], ["AppTs"])) if len(n_f) == 1 \
            else ([1], ["AppTs"])
    else:
        cols, names = stream.ARRIVAL_NUMBERS[tag]
    for ln, f in zip(rows.lines, rows.fields, strict=True):
        if len(f) < 2:
            raise InputError(f"{tag}: expected AppTs in field 2, found no field", path, ln)
    return _floats(tag, rows, cols, names, path), tuple(cols)


def _numbers_or_error(fn):
    try:
        a, cols = fn()
    except Exception as exc:  # noqa: BLE001 - the error itself is what is compared
        return type(exc).__name__, str(exc)
    return a.tolist(), cols
