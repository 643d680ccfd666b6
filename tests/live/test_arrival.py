"""A GetSensorData line the reader refuses is refused when it arrives, never later (issue 14).

Each case takes 90 s of a real IPIN 2023 logfile in 1 s batches and spoils one line of the batch
at 71 s (a line changed, or one added): that batch is refused whole with the reader's message,
naming the batch and the line within it (the service: a 4xx, never a 500), and the session goes
on tracking on the next good batch; its estimates after the refused batch, and its finished
track, are those of a session that was never sent that batch (1e-9). Before the fix, a line
that passed the arrival check but broke a rule the reader applies when the session is assembled
(an RSS of +5 dBm, a non-finite BLE4 RSSI, ...) was kept, and from then on every batch ended in
"waiting: <the reader's message>" (or was refused) for the rest of the stream.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fastapi.testclient import TestClient

from pocketnav.errors import InputError
from pocketnav.live import Tracker
from pocketnav.service import Limits, create_app
from pocketnav.service.replay import logfile_batches

BAD_AT_S = 71.0
"""The batch that gets the bad line (after the first landmark at 61 s: the session tracks)."""
AFTER = 8
"""Batches streamed after the bad one."""


def _mutate(tag, fn, last=False):
    """Replace the first (or last) ``tag`` line of the batch by ``fn(fields)``."""

    def make(lines, log_lines):
        idx = [i for i, ln in enumerate(lines) if ln.startswith(tag + ";")]
        i = idx[-1] if last else idx[0]
        lines = list(lines)
        lines[i] = fn(lines[i].split(";"), [lines[j].split(";") for j in idx])
        return lines, i + 1

    return make


def _inject(tag, fn):
    """Add a line after the batch's middle line: the log's first ``tag`` line with the AppTs of
    that middle line, changed by ``fn(fields)``."""

    def make(lines, log_lines):
        tpl = next(ln for ln in log_lines if ln.startswith(tag + ";")).split(";")
        mid = len(lines) // 2
        tpl[1] = lines[mid].split(";")[1]
        lines = list(lines)
        lines.insert(mid + 1, fn(tpl, None))
        return lines, mid + 2

    return make


def _set(k, v):
    def fn(f, _):
        f = list(f)
        f[k] = v
        return ";".join(f)

    return fn


def _sensor_ts_back(f, same):
    f = list(f)
    f[2] = repr(float(same[0][2]) - 0.5)  # before the batch's first line of the type
    return ";".join(f)


def _among_held(lines, log_lines):
    """A copy of the batch's first ACCE line 0.5 s earlier (among the lines the window still
    holds from the batch before) with its SensorTs 5 s ahead: after it, in AppTs order, come
    held lines with earlier SensorTs."""
    i = next(j for j, ln in enumerate(lines) if ln.startswith("ACCE;"))
    f = lines[i].split(";")
    f[1], f[2] = repr(float(f[1]) - 0.5), repr(float(f[2]) + 5.0)
    return [*lines[:i], ";".join(f), *lines[i:]], i + 1


def _late(f, _):
    f = list(f)
    f[1] = repr(float(f[1]) - 10.0)  # 10 s back: older than the 2 s window's horizon
    return ";".join(f)


CASES = {  # name: (make the bad batch, a part of the message, the service's status)
    "wifi rss +5 dBm": (_mutate("WIFI", _set(6, "5")), "WIFI: RSS 5.0 dBm outside [-130, 0]",
                        422),
    "wifi rss nan": (_mutate("WIFI", _set(6, "nan")),
                     "WIFI: field 7 (RSS) expected a finite number, found 'nan'", 422),
    "wifi empty bssid": (_mutate("WIFI", _set(4, " ")), "WIFI: empty BSSID (field 5)", 422),
    "wifi 6 fields after 7": (_mutate("WIFI", lambda f, _: ";".join(f[:5] + f[6:])),
                              "WIFI: expected 7 (as the file's first WIFI line) ';'-separated "
                              "fields, found 6", 422),
    "ble4 rssi nan": (_inject("BLE4", _set(4, "nan")), "BLE4: AppTs and RSSI must be finite",
                      422),
    "ble4 rssi -140 dBm": (_inject("BLE4", _set(4, "-140")),
                           "BLE4: RSS -140.0 dBm outside [-130, 0]", 422),
    "ble4 8 fields": (_inject("BLE4", lambda f, _: ";".join(f[:8])),
                      "BLE4 iBeacon: expected 9 ';'-separated fields, found 8", 422),
    "ble4 other kind": (_inject("BLE4", _set(2, "Other")),
                        "BLE4: field 3 expected 'iBeacon' or 'Eddystone', found 'Other'", 422),
    "ble4 minor not an integer": (_inject("BLE4", _set(7, "x")),
                                  "BLE4 iBeacon: MinorID (field 8) expected an integer, found 'x'",
                                  422),
    "posi lat inf": (_inject("POSI", _set(3, "inf")), "POSI: values must be finite", 422),
    "posi lat 95": (_inject("POSI", _set(3, "95")), "POSI: latitude/longitude out of range",
                    422),
    "posi floor 1.5": (_inject("POSI", _set(5, "1.5")), "POSI: floor and building must be "
                       "integers", 422),
    "pres inf": (_mutate("PRES", _set(3, "inf")),
                 "PRES: field 4 (pressure) expected a finite number, found 'inf'", 422),
    "pres 5000 mbar": (_mutate("PRES", _set(3, "5000")),
                       "PRES: pressure 5000.0; expected mbar (hPa) in [300, 1100]", 422),
    "ahrs yaw 400 deg": (_mutate("AHRS", _set(5, "400")),
                         "AHRS: yaw 400.0; expected degrees in [-360, 360]", 422),
    "ahrs rotation vector norm 1.2": (_mutate("AHRS", _set(7, "0.95")),
                                      "AHRS: rotation vector norm", 422),
    "acce nan": (_mutate("ACCE", _set(3, "nan")),
                 "ACCE: field 4 (ax) expected a finite number, found 'nan'", 422),
    "acce 6 fields": (_mutate("ACCE", lambda f, _: ";".join(f[:6])),
                      "ACCE: expected 7 ';'-separated fields, found 6", 422),
    "acce sensor time backwards": (_mutate("ACCE", _sensor_ts_back, last=True),
                                   "ACCE: SensorTs goes backwards", 422),
    "acce sensor time ahead of held lines": (_among_held, "ACCE: SensorTs goes backwards",
                                             422),
    "pres sensor time backwards": (_mutate("PRES", _sensor_ts_back, last=True),
                                   "PRES: SensorTs goes backwards", 422),
    "acce beyond the window": (_inject("ACCE", _late), "time went backwards", 409),
    "not a type tag": (_inject("ACCE", lambda f, _: ";".join(["acce", *f[1:]])),
                       "expected a GetSensorData line 'TYPE;...'", 422),
}


@pytest.fixture(scope="module")
def stream(short_log):
    """The batches (texts, in order), the index of the one spoiled, the log's lines."""
    batches = logfile_batches(short_log, 1.0)
    k = next(i for i, (t, _) in enumerate(batches) if t >= BAD_AT_S)
    assert batches[k][0] == BAD_AT_S
    texts = [text for _, text in batches][:k + 1 + AFTER]
    return texts, k, short_log.read_text(encoding="utf-8").splitlines()


def _bad_batch(stream, name):
    texts, k, log_lines = stream
    lines, line_no = CASES[name][0](texts[k].splitlines(), log_lines)
    return "\n".join(lines), line_no


def _feed(tr, texts, skip=None):
    """Feed every batch but ``skip`` as the service does; the estimate and status after each."""
    out = []
    for i, text in enumerate(texts):
        if i != skip:
            tr.feed_lines(text, f"batch {i + 1}", refuse_late=True)
        out.append((tr.status, tr.estimate()))
    return out


def _same_estimate(a, b):
    assert a is not None and b is not None
    assert set(a) == set(b)
    for key, va in a.items():
        vb = b[key]
        if key == "cov":
            np.testing.assert_allclose(np.array(va, float), np.array(vb, float), rtol=0,
                                       atol=1e-9)
        elif isinstance(va, float) and isinstance(vb, float):
            assert math.isclose(va, vb, rel_tol=0, abs_tol=1e-9), key
        else:
            assert va == vb, key


@pytest.fixture(scope="module")
def reference(ipin_venue, stream):
    """A session never sent the spoiled batch: its status and estimate after each batch, and its
    finished track."""
    texts, k, _ = stream
    tr = Tracker(ipin_venue[0], "fused")
    states = _feed(tr, texts, skip=k)
    tr.finish()
    return states, tr.track()


@pytest.mark.parametrize("name", list(CASES))
def test_a_bad_line_is_refused_on_arrival_and_the_tracker_goes_on(ipin_venue, stream, reference,
                                                                   name):
    texts, k, _ = stream
    bad, line_no = _bad_batch(stream, name)
    want = CASES[name][1]
    tr = Tracker(ipin_venue[0], "fused")
    _feed(tr, texts[:k])
    assert tr.status == "tracking"
    before = tr.checkpoint()
    with pytest.raises(InputError) as err:
        tr.feed_lines(bad, f"batch {k + 1}", refuse_late=True)
    assert want in str(err.value)
    assert str(err.value).startswith(f"batch {k + 1}:{line_no}: "), str(err.value)
    assert json_without_late(tr.checkpoint()) == json_without_late(before)  # nothing kept
    states = _feed(tr, texts[k + 1:])
    ref_states, ref_track = reference
    for (status, est), (ref_status, ref_est) in zip(states, ref_states[k + 1:], strict=True):
        assert status == ref_status == "tracking", status
        _same_estimate(est, ref_est)
    tr.finish()
    got = tr.track()
    np.testing.assert_array_equal(got.t_s, ref_track.t_s)
    np.testing.assert_allclose(got.xy_m, ref_track.xy_m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.cov_m2, ref_track.cov_m2, rtol=0, atol=1e-9)


def json_without_late(blob):
    """A checkpoint without its late-record count (a batch refused as late is counted)."""
    import json

    doc = json.loads(blob)
    doc.pop("rejected_late")
    return doc


@pytest.fixture(scope="module")
def service(ipin_venue, stream):
    """One service; a reference session there that was never sent the spoiled batch, with its
    answer to each batch."""
    texts, k, _ = stream
    fast = Limits(batches_per_s=1e9, burst=10**9)
    with TestClient(create_app(ipin_venue[1], limits=fast, warm=False),
                    raise_server_exceptions=False) as c:
        sid, auth = _session(c)
        answers = [None if i == k else _post(c, sid, auth, text).json()
                   for i, text in enumerate(texts)]
        yield c, answers


def _session(c):
    r = c.post("/sessions")
    assert r.status_code == 201, r.text
    d = r.json()
    return d["id"], {"Authorization": f"Bearer {d['token']}"}


def _post(c, sid, auth, body, json_records=False):
    if json_records:
        return c.post(f"/sessions/{sid}/batches", json={"records": body}, headers=auth)
    return c.post(f"/sessions/{sid}/batches", content=body,
                  headers=auth | {"Content-Type": "text/plain"})


@pytest.mark.parametrize("name", list(CASES))
def test_the_service_answers_a_bad_line_with_a_4xx_and_the_session_goes_on(stream, service,
                                                                            name):
    texts, k, _ = stream
    c, ref = service
    bad, line_no = _bad_batch(stream, name)
    sid, auth = _session(c)
    for text in texts[:k]:
        assert _post(c, sid, auth, text).status_code == 200
    r = _post(c, sid, auth, bad)
    assert r.status_code == CASES[name][2], r.text
    detail = r.json()["detail"]
    assert CASES[name][1] in detail and detail.startswith(f"batch {k + 1}:{line_no}: "), detail
    for i in range(k + 1, len(texts)):
        r = _post(c, sid, auth, texts[i])
        assert r.status_code == 200, r.text
        got = r.json()
        assert got["status"] == ref[i]["status"] == "tracking", got["status"]
        assert got["batches"] == ref[i]["batches"] == i  # the refused batch is not counted
        _same_estimate(got["estimate"], ref[i]["estimate"])


def test_a_bad_json_line_record_is_named_by_its_record_number(stream, service):
    """The JSON form of the lines: the bad record is named by its number in the batch."""
    texts, k, _ = stream
    c, ref = service
    sid, auth = _session(c)
    for text in texts[:k]:
        assert _post(c, sid, auth, text).status_code == 200

    def records(text):
        return [{"type": ln[:4], "fields": ln.split(";")[1:]} for ln in text.splitlines()
                if not ln.startswith("%")]

    recs = records(texts[k])
    i = next(j for j, rec in enumerate(recs) if rec["type"] == "WIFI")
    recs[i]["fields"][5] = 5  # RSS +5 dBm, as a JSON number
    r = _post(c, sid, auth, recs, json_records=True)
    assert r.status_code == 422, r.text
    assert r.json()["detail"] == f"batch {k + 1}:{i + 1}: WIFI: RSS 5.0 dBm outside [-130, 0]"
    for j in range(k + 1, len(texts)):
        r = _post(c, sid, auth, records(texts[j]), json_records=True)
        assert r.status_code == 200, r.text
        assert r.json()["status"] == "tracking"
        _same_estimate(r.json()["estimate"], ref[j]["estimate"])


def test_a_line_of_a_type_the_reader_skips_is_counted_in_the_status(ipin_venue, stream,
                                                                     service):
    """An unknown four-character type is what the reader counts and skips (it repairs nothing
    and refuses nothing): the live session takes the batch, counts the line in its state
    (``skipped_lines``) and tracks as if the line had not been there."""
    texts, k, _ = stream
    c, ref = service
    sid, auth = _session(c)
    for text in texts[:k + 1]:
        lines = text.splitlines()
        odd = lines[:3] + ["XYZW;1.5;2;3"] + lines[3:]
        r = _post(c, sid, auth, "\n".join(odd))
        assert r.status_code == 200, r.text
    got = r.json()
    assert got["skipped_lines"]["XYZW"] == k + 1
    assert got["skipped_lines"]["MAGN"] > 0  # the reader's skipped types are counted too
    assert got["status"] == "tracking"
    tr = Tracker.from_file(ipin_venue[1], "fused")  # the service's venue, read from its file
    for text in texts[:k + 1]:
        tr.feed_lines(text)
    _same_estimate(got["estimate"], tr.estimate())


def _typed_batches():
    """10 s of typed records in 1 s batches: IMU at 50 Hz with its gyro, a WiFi scan of two
    anchors every second, a landmark at 0.5 s."""
    out = []
    for b in range(10):
        recs = [{"type": "imu", "t_s": b + i / 50, "acc_mps2": [0.1, 0.2, 9.8],
                 "gyr_radps": [0.0, 0.01 * i, 0.0]} for i in range(50)]
        recs += [{"type": "rss", "t_s": b + 0.3, "receiver": "phone", "scan": b, "anchor": a,
                  "rss_dbm": -60.0 - k} for k, a in enumerate(("ap1", "ap2"))]
        if b == 0:
            recs.append({"type": "landmark", "t_s": 0.5, "x_m": 1.0, "y_m": 2.0})
        out.append(recs)
    return out


def _imu_again(recs):  # the batch's last IMU time once more (held: released by a later batch)
    return [*recs, dict(recs[49], acc_mps2=[0.0, 0.0, 9.7])], 53, \
        "imu record at t_s=5.98 after 5.98: expected strictly increasing times"


def _scan_back(recs):  # a row of the batch's scan time with an earlier scan id
    return [*recs, dict(recs[50], scan=1, anchor="ap3")], 53, \
        "rss:phone record at t_s=5.3 after 5.3: expected strictly increasing times (and " \
        "non-decreasing scan ids)"


def _no_gyro(recs):  # an IMU record without the gyro in a session whose IMU records have it
    r = {k: v for k, v in recs[10].items() if k != "gyr_radps"}
    return [*recs[:10], r, *recs[11:]], 11, "'gyr_radps' must be given in every imu record " \
        "or none (this session's have it)"


def _landmark_again(recs):
    return [*recs, {"type": "landmark", "t_s": 0.5, "x_m": 3.0, "y_m": 2.0}], 54, \
        "landmark record at t_s=0.5 after 0.5"


@pytest.mark.parametrize("spoil", [_imu_again, _scan_back, _no_gyro, _landmark_again])
def test_a_typed_record_the_session_would_refuse_later_is_refused_on_arrival(ipin_venue, spoil):
    """Typed records (the session-folder form): a record that would only break a rule once
    released (a repeated IMU or landmark time, a scan id going back at one time) or once the
    session is assembled (the gyro in some IMU records only) is refused with its batch, named by
    its record; the later batches are taken, and the session ends as one never sent that batch
    (its records, released and held, the same)."""
    batches = _typed_batches()
    k = 0 if spoil is _landmark_again else 5
    bad, rec_no, want = spoil(batches[k])
    tr, ref = Tracker(ipin_venue[0], "knn"), Tracker(ipin_venue[0], "knn")
    for i, recs in enumerate(batches):
        if i == k:
            with pytest.raises(InputError) as err:
                tr.feed(bad, f"batch {i + 1}", refuse_late=True, update=False)
            assert str(err.value).startswith(f"batch {i + 1} record {rec_no}: "), str(err.value)
            assert want in str(err.value), str(err.value)
            continue
        tr.feed(recs, f"batch {i + 1}", refuse_late=True, update=False)
        ref.feed(recs, f"batch {i + 1}", refuse_late=True, update=False)
    tr.finish()
    ref.finish()
    assert json_without_late(tr.checkpoint()) == json_without_late(ref.checkpoint())
