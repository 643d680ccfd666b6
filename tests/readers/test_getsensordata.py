"""GetSensorData reader on real IPIN 2023 excerpts (tests/fixtures/getsensordata, see PROVENANCE.md):
every line type read or counted, clock and gyro alignment, radio, POSI, malformed lines, garbage."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pocketnav.errors import InputError, PocketnavError
from pocketnav.geo import LocalFrame
from pocketnav.readers.getsensordata import (
    READ_TYPES,
    SKIPPED_TYPES,
    read_ble_locations,
    read_getsensordata,
    read_getsensordata_file,
    sniff,
)

FIX = Path(__file__).resolve().parents[1] / "fixtures" / "getsensordata"
FRAME = LocalFrame(49.461141918996, 11.1109429274493, 0.0, "test")


def raw_rows(path: Path) -> dict[str, list[list[str]]]:
    """Independent split of a logfile: type -> list of fields (header excluded)."""
    out: dict[str, list[list[str]]] = {}
    for line in path.read_text(encoding="latin-1").splitlines():
        if line.strip() and not line.startswith("%"):
            f = line.split(";")
            out.setdefault(f[0], []).append(f)
    return out


@pytest.mark.parametrize("name", ["trial21_window.txt", "trial01_window.txt", "trial01_wifi.txt",
                                  "trial01_ble4.txt", "trial01_posi.txt", "trial21_posi.txt"])
def test_every_line_type_is_read_or_counted(name):
    s = read_getsensordata(FIX / name, FRAME)
    rows = raw_rows(FIX / name)
    src = s.meta["source"]
    assert src["line_counts"] == {k: len(v) for k, v in rows.items()}
    for k, v in rows.items():
        assert (k in READ_TYPES) != (k in SKIPPED_TYPES)
        where = "read" if k in READ_TYPES else "skipped"
        assert src[where][k] == len(v)
    assert src["skipped"]["%"] == 37  # the original header: 37 comment lines and a blank one
    assert src["unknown_types"] == []


def test_imu_clock_and_gyro_at_same_rate():
    """SM-G930F: ACCE and GYRO share sensor time stamps, so interpolation must return GYRO exactly."""
    s = read_getsensordata(FIX / "trial21_window.txt", FRAME)
    rows = raw_rows(FIX / "trial21_window.txt")
    acc = np.array([[float(x) for x in f[1:6]] for f in rows["ACCE"]])
    gyr = np.array([[float(x) for x in f[1:6]] for f in rows["GYRO"]])
    inside = (acc[:, 1] >= gyr[0, 1]) & (acc[:, 1] <= gyr[-1, 1])
    assert len(s.imu) == inside.sum()
    assert s.repairs.get("imu_acce_outside_gyro_dropped", 0) == (~inside).sum()
    np.testing.assert_array_equal(s.imu.acc_b_mps2, acc[inside, 2:5])
    common = np.isin(acc[inside, 1], gyr[:, 1])
    assert common.mean() > 0.95
    gmap = {t: g for t, g in zip(gyr[:, 1], gyr[:, 2:5], strict=True)}
    want = np.array([gmap[t] for t in acc[inside, 1][common]])
    np.testing.assert_allclose(s.imu.gyr_b_radps[common], want, atol=1e-12)
    # time base: sensor clock shifted onto AppTs by the median offset
    off = np.median(acc[:, 0] - acc[:, 1])
    np.testing.assert_allclose(s.imu.t_s, acc[inside, 1] + off, atol=1e-9)
    assert np.max(np.abs(s.imu.t_s - acc[inside, 0])) < 0.1
    np.testing.assert_allclose(np.median(np.diff(s.imu.t_s)), 0.02, atol=1e-3)
    assert s.meta["source"]["clock"]["offset_s"] == pytest.approx(off)


def test_gyro_100hz_interpolated_at_accelerometer_times():
    s = read_getsensordata(FIX / "trial01_window.txt", FRAME)
    rows = raw_rows(FIX / "trial01_window.txt")
    acc = np.array([[float(x) for x in f[1:6]] for f in rows["ACCE"]])
    gyr = np.array([[float(x) for x in f[1:6]] for f in rows["GYRO"]])
    assert len(gyr) == 2 * len(acc)
    inside = (acc[:, 1] >= gyr[0, 1]) & (acc[:, 1] <= gyr[-1, 1])
    for k in range(3):
        np.testing.assert_allclose(s.imu.gyr_b_radps[:, k],
                                   np.interp(acc[inside, 1], gyr[:, 1], gyr[:, 2 + k]))
    assert s.meta["source"]["clock"]["gyro_rate_hz"] == pytest.approx(100.0, rel=0.02)
    assert s.meta["source"]["clock"]["acce_rate_hz"] == pytest.approx(50.0, rel=0.02)


def test_wifi_scans_from_real_lines():
    s = read_getsensordata(FIX / "trial01_wifi.txt", FRAME)
    rows = raw_rows(FIX / "trial01_wifi.txt")["WIFI"]
    w = s.wifi["wifi"]
    assert w.device == "wifi" and s.anchors is None  # AP positions unknown
    assert len(w) + s.repairs.get("wifi_duplicate_rows_dropped", 0) == len(rows)
    np.testing.assert_array_equal(np.unique(w.t_s), np.unique([float(f[1]) for f in rows]))
    assert w.n_scans == len({f[1] for f in rows})
    first = rows[0]
    assert w.anchor_id[0] == first[4].lower() and w.rss_dbm[0] == float(first[6])
    ap = s.meta["wifi_aps"][first[4].lower()]
    assert ap == {"ssid": first[3], "freq_mhz": float(first[5])}


def test_ble_with_beacon_locations_and_floors():
    locs = read_ble_locations(FIX / "BLE_Locations.csv")
    s = read_getsensordata(FIX / "trial01_ble4.txt", FRAME, locs)
    rows = raw_rows(FIX / "trial01_ble4.txt")["BLE4"]
    b = s.wifi["ble"]
    assert len(b) == len(rows) == 200 and b.device == "ble"
    np.testing.assert_array_equal(b.rss_dbm, [float(f[4]) for f in rows])
    heard = {f[3]: int(f[7]) for f in rows}
    a = s.anchors
    assert set(a.anchor_id.tolist()) == set(heard)
    for mac, minor in heard.items():
        loc = next(x for x in locs if x["ble_id"] == f"BLE{minor}")
        i = int(a.index_of([mac])[0])
        x, y = FRAME.to_local(loc["lat_deg"], loc["lon_deg"])
        assert a.x_m[i] == pytest.approx(float(x)) and a.y_m[i] == pytest.approx(float(y))
        assert a.floor[i] == loc["floor"]
        assert s.meta["ble_beacons"][mac] == {"minor": minor, "ble_id": f"BLE{minor}"}


@pytest.mark.parametrize("name,floor", [("trial01_posi.txt", 0), ("trial21_posi.txt", -2)])
def test_posi_landmarks_keep_floor(name, floor):
    s = read_getsensordata(FIX / name, FRAME)
    rows = raw_rows(FIX / name)["POSI"]
    np.testing.assert_array_equal(s.landmarks.t_s, [float(f[1]) for f in rows])
    assert s.meta["landmarks_floor"] == [int(f[5]) for f in rows]
    assert s.meta["floor"] == floor
    assert s.meta["landmarks_building"] == [100] * len(rows)
    # walked there and back on the same landmarks: first and last coincide
    assert s.landmarks.x_m[0] == pytest.approx(s.landmarks.x_m[-1])


def test_registry_entry_finds_site_files_next_to_the_logfiles():
    s = read_getsensordata_file(FIX / "trial21_window.txt")
    assert s.meta["source"]["frame"]["origin"] == "references.csv point 9999"
    assert set(s.meta["source"]["site_files"]) == {"ble_locations", "references"}
    assert s.anchors is not None and len(s.landmarks) == 1
    assert s.meta["devices"]["phone"]["model"] == "SM-G930F"
    assert s.meta["source"]["app_version"] == "2.21 July 2021"


def test_sniff():
    for p in FIX.glob("*.txt"):
        assert sniff(p)
    assert not sniff(FIX / "references.csv")
    assert not sniff(FIX)
    assert not sniff(Path(__file__))


# ------------------------------------------------------------------------------ malformed input


def _write(tmp_path: Path, text: str, name: str = "log.txt") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _lines():
    return (FIX / "trial21_window.txt").read_text(encoding="latin-1").splitlines()


def _first(lines, tag):
    return next(i for i, ln in enumerate(lines) if ln.startswith(tag + ";"))


@pytest.mark.parametrize("tag,mutate,expect", [
    ("ACCE", lambda ln: ln + ";7", "ACCE: expected 7"),
    ("GYRO", lambda ln: ln.replace(";", ";x", 3), "expected a number"),
    ("WIFI", lambda ln: ln.rsplit(";", 1)[0] + ";-3x", "expected a number"),
    ("WIFI", lambda ln: ln.rsplit(";", 1)[0] + ";12", "outside [-130, 0]"),
    ("BLE4", lambda ln: ln.replace("iBeacon", "Beacon"), "'iBeacon' or 'Eddystone'"),
    ("BLE4", lambda ln: ln.rsplit(";", 2)[0], "expected 9"),
    ("POSI", lambda ln: ln.replace("49.", "4x9.", 1), "must be numbers"),
    ("POSI", lambda ln: ln.replace(";-2;", ";-2.5;"), "integers"),
    ("ACCE", lambda ln: "acce" + ln[4:], "TYPE;..."),
])
def test_malformed_line_names_file_and_line(tmp_path, tag, mutate, expect):
    lines = _lines()
    i = _first(lines, tag)
    lines[i] = mutate(lines[i])
    p = _write(tmp_path, "\n".join(lines) + "\n")
    with pytest.raises(InputError) as ei:
        read_getsensordata(p, FRAME)
    assert ei.value.path == str(p) and ei.value.line == i + 1
    assert expect in str(ei.value)


def test_time_going_backwards_is_refused_with_the_line(tmp_path):
    lines = _lines()
    idx = [i for i, ln in enumerate(lines) if ln.startswith("ACCE;")]
    lines[idx[10]], lines[idx[11]] = lines[idx[11]], lines[idx[10]]
    p = _write(tmp_path, "\n".join(lines))
    with pytest.raises(InputError, match="goes backwards") as ei:
        read_getsensordata(p, FRAME)
    assert ei.value.line == idx[11] + 1


def test_unknown_type_is_counted_and_skipped(tmp_path):
    lines = _lines() + ["ZZZ9;1.0;2.0;3"]
    s = read_getsensordata(_write(tmp_path, "\n".join(lines)), FRAME)
    assert s.meta["source"]["unknown_types"] == ["ZZZ9"]
    assert s.meta["source"]["skipped"]["ZZZ9"] == 1


def test_empty_and_header_only_files_read_as_empty_sessions(tmp_path):
    header = "\n".join(ln for ln in _lines() if ln.startswith("%"))
    s = read_getsensordata(_write(tmp_path, header), FRAME)
    assert s.imu is None and not s.wifi and s.landmarks is None
    with pytest.raises(InputError, match="NUL"):
        read_getsensordata(_write(tmp_path, "ACCE;\x00"), FRAME)
    with pytest.raises(InputError, match="not found"):
        read_getsensordata(tmp_path / "missing.txt", FRAME)


# -------------------------------------------------------------------------- property: garbage

_TEXT = (FIX / "trial21_window.txt").read_bytes()
_BLE = (FIX / "trial01_ble4.txt").read_bytes()


def _try_read(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "g.txt"
        p.write_bytes(data)
        try:
            read_getsensordata(p)
        except PocketnavError:
            pass
        sniff(p)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cut=st.integers(0, len(_TEXT)))
def test_truncated_files_raise_only_our_errors(cut):
    _try_read(_TEXT[:cut])


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pos=st.lists(st.integers(0, len(_BLE) - 1), min_size=1, max_size=8),
       byte=st.lists(st.sampled_from(b";\n.-e0123456789ABCDEFx %\x00\xff"), min_size=8, max_size=8))
def test_byte_mutations_raise_only_our_errors(pos, byte):
    data = bytearray(_BLE)
    for p, b in zip(pos, byte, strict=False):
        data[p] = b
    _try_read(bytes(data))


_field = st.one_of(st.text(max_size=12), st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.integers(-200, 10**12).map(str))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(lines=st.lists(st.tuples(st.sampled_from(READ_TYPES + SKIPPED_TYPES + ("XXXX", "%", "")),
                                st.lists(_field, max_size=10)), max_size=30))
def test_random_lines_raise_only_our_errors(lines):
    text = "\n".join(t + ";" + ";".join(f) if t not in ("%", "") else t + ";".join(f)
                     for t, f in lines)
    _try_read(text.encode("utf-8", "replace"))


def test_wifi_lines_without_frequency_from_older_logfiles(tmp_path):
    """Before the frequency field (the 2023 annex: "WIFI lines now include the frequency")."""
    lines = (FIX / "trial01_wifi.txt").read_text(encoding="latin-1").splitlines()
    old = [";".join(ln.split(";")[:5] + ln.split(";")[6:]) if ln.startswith("WIFI;") else ln
           for ln in lines]
    s = read_getsensordata(_write(tmp_path, "\n".join(old)), FRAME)
    new = read_getsensordata(FIX / "trial01_wifi.txt", FRAME)
    np.testing.assert_array_equal(s.wifi["wifi"].rss_dbm, new.wifi["wifi"].rss_dbm)
    assert all(ap["freq_mhz"] is None for ap in s.meta["wifi_aps"].values())
    mixed = old[:]
    i = _first(mixed, "WIFI") + 3
    mixed[i] = lines[i]
    with pytest.raises(InputError, match="as the file's first WIFI line") as ei:
        read_getsensordata(_write(tmp_path, "\n".join(mixed), "m.txt"), FRAME)
    assert ei.value.line == i + 1
