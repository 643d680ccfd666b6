"""Session folder format: round trips, the documented repair rules and refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.records import Steps, Trajectory
from pocketnav.session import read_session, write_session

from helpers import small_session


def _write(tmp_path: Path, **kw) -> Path:
    s = small_session(**kw)
    return write_session(s, tmp_path / "s")


def test_round_trip_is_exact(tmp_path: Path) -> None:
    s = small_session()
    n = len(s.imu)
    s.truth = Trajectory(s.imu.t_s, np.linspace(0, 10, n), np.zeros(n), "truth",
                         heading_rad=np.zeros(n), extra={"pitch_rad": np.sin(np.arange(n))})
    s.truth_steps = Steps([1.0, 2.0], [0.7, 0.71], [0.6, 0.61])
    folder = write_session(s, tmp_path / "s")
    r = read_session(folder)
    assert np.array_equal(r.imu.t_s, s.imu.t_s)
    assert np.array_equal(r.imu.acc_b_mps2, s.imu.acc_b_mps2)
    assert np.array_equal(r.imu.gyr_b_radps, s.imu.gyr_b_radps)
    for dev in ("phone", "watch"):
        a, b = r.wifi[dev], s.wifi[dev]
        assert np.array_equal(a.t_s, b.t_s) and np.array_equal(a.rss_dbm, b.rss_dbm)
        assert np.array_equal(a.anchor_id, b.anchor_id) and np.array_equal(a.scan_id, b.scan_id)
    assert np.array_equal(r.anchors.x_m, s.anchors.x_m)
    assert np.array_equal(r.landmarks.t_s, s.landmarks.t_s)
    assert np.array_equal(r.truth.extra["pitch_rad"], s.truth.extra["pitch_rad"])
    assert np.array_equal(r.truth_steps.delta_pitch_rad, s.truth_steps.delta_pitch_rad)
    assert r.start_pose == (0.0, 0.0, 0.0)
    assert r.meta["format"] == "pocketnav-session"
    # writing what was read gives byte-identical files
    folder2 = write_session(r, tmp_path / "s2")
    for f in sorted(p.relative_to(folder) for p in folder.rglob("*.csv")):
        assert (folder / f).read_bytes() == (folder2 / f).read_bytes()


def test_write_refuses_existing_folder_and_is_atomic(tmp_path: Path) -> None:
    s = small_session()
    write_session(s, tmp_path / "s")
    with pytest.raises(InputError, match="already exists"):
        write_session(s, tmp_path / "s")
    # a failing write leaves nothing behind
    s.truth = Trajectory([0.0], [0.0], [0.0], "truth")  # no heading -> refused mid-write
    with pytest.raises(InputError):
        write_session(s, tmp_path / "bad")
    assert not (tmp_path / "bad").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".bad")]


def _edit_line(path: Path, lineno: int, new: str) -> None:
    lines = path.read_text().splitlines()
    lines[lineno - 1] = new
    path.write_text("\n".join(lines) + "\n")


def test_malformed_line_names_file_and_line(tmp_path: Path) -> None:
    folder = _write(tmp_path)
    p = folder / "imu_phone.csv"
    _edit_line(p, 7, "0.05,1,2")
    with pytest.raises(InputError) as ei:
        read_session(folder)
    assert ei.value.path == str(p) and ei.value.line == 7
    assert "expected 7 comma-separated fields" in str(ei.value)
    _edit_line(p, 7, "0.05,abc,2,3,4,5,6")
    with pytest.raises(InputError, match=r"imu_phone.csv:7: column 'acc_x_mps2': expected a number"):
        read_session(folder)


def test_nan_rows_and_duplicates_are_repaired_and_counted(tmp_path: Path) -> None:
    folder = _write(tmp_path)
    p = folder / "imu_phone.csv"
    lines = p.read_text().splitlines()
    f = lines[10].split(",")
    f[2] = "nan"
    lines[10] = ",".join(f)
    lines.insert(21, lines[20])  # exact duplicate time stamp
    p.write_text("\n".join(lines) + "\n")
    s = read_session(folder)
    assert s.repairs["imu_phone_nan_rows_dropped"] == 1
    assert s.repairs["imu_phone_duplicate_t_dropped"] == 1
    assert len(s.imu) == len(lines) - 1 - 2


def test_backwards_time_is_refused_with_line(tmp_path: Path) -> None:
    folder = _write(tmp_path)
    p = folder / "imu_phone.csv"
    lines = p.read_text().splitlines()
    lines[30], lines[31] = lines[31], lines[30]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match="time goes backwards") as ei:
        read_session(folder)
    assert ei.value.line == 32


def test_gaps_are_counted_not_hidden(tmp_path: Path) -> None:
    folder = _write(tmp_path)
    p = folder / "imu_phone.csv"
    lines = p.read_text().splitlines()
    del lines[100:130]  # a 0.3 s hole
    p.write_text("\n".join(lines) + "\n")
    s = read_session(folder)
    assert s.repairs["imu_phone_gaps"] == 1


@pytest.mark.parametrize(
    "column,scale,match",
    [("gyr", 180 / np.pi * 10, "deg/s"), ("acc", 1 / 9.80665, "looks like g"), ("t", 1000.0, "milliseconds")],
)
def test_implausible_units_are_refused(tmp_path: Path, column: str, scale: float, match: str) -> None:
    s = small_session()
    from pocketnav.records import ImuLog

    imu = s.imu
    if column == "gyr":
        s.imu = ImuLog(imu.t_s, imu.acc_b_mps2, imu.gyr_b_radps * scale)
    elif column == "acc":
        s.imu = ImuLog(imu.t_s, imu.acc_b_mps2 * scale, imu.gyr_b_radps)
    else:
        s.imu = ImuLog(imu.t_s * scale, imu.acc_b_mps2, imu.gyr_b_radps)
    folder = write_session(s, tmp_path / "s")
    with pytest.raises(InputError, match=match):
        read_session(folder)


def test_wifi_rules(tmp_path: Path) -> None:
    folder = _write(tmp_path)
    p = folder / "wifi_phone.csv"
    lines = p.read_text().splitlines()
    n_rows = len(lines) - 1
    f = lines[3].split(",")
    f[2] = "ghost"  # unknown anchor
    lines[3] = ",".join(f)
    f = lines[5].split(",")
    f[3] = "nan"
    lines[5] = ",".join(f)
    p.write_text("\n".join(lines) + "\n")
    s = read_session(folder)
    assert s.repairs["wifi_phone_unknown_anchor_rows_dropped"] == 1
    assert s.repairs["wifi_phone_nan_rows_dropped"] == 1
    assert s.unknown_anchors == {"ghost": 1}
    assert len(s.wifi["phone"]) == n_rows - 2
    f = lines[8].split(",")
    f[3] = "55"
    lines[8] = ",".join(f)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"wifi_phone.csv:9: rss_dbm=55.0: expected dBm"):
        read_session(folder)


def test_empty_and_missing_files(tmp_path: Path) -> None:
    folder = _write(tmp_path)
    (folder / "wifi_watch.csv").write_text("t_s,scan_id,anchor_id,rss_dbm\n")
    s = read_session(folder)
    assert len(s.wifi["watch"]) == 0
    (folder / "imu_phone.csv").write_text("")
    with pytest.raises(InputError, match="empty file"):
        read_session(folder)
    (folder / "imu_phone.csv").write_text("t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2\n")
    with pytest.raises(InputError, match="no data rows"):
        read_session(folder)
    (folder / "meta.json").unlink()
    with pytest.raises(InputError, match="meta.json is missing"):
        read_session(folder)
    with pytest.raises(InputError, match="not found"):
        read_session(tmp_path / "nope")


def test_meta_validation(tmp_path: Path) -> None:
    folder = _write(tmp_path)
    m = folder / "meta.json"
    m.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        read_session(folder)
    m.write_text(json.dumps({"format": "pocketnav-session", "format_version": 99}))
    with pytest.raises(InputError, match="unsupported format_version"):
        read_session(folder)
    m.write_text(json.dumps({"format": "pocketnav-session", "format_version": 1,
                             "start_pose": {"x_m": 1}}))
    with pytest.raises(InputError, match="start_pose"):
        read_session(folder)


def test_columns_in_any_order_and_extra_columns(tmp_path: Path) -> None:
    folder = _write(tmp_path)
    p = folder / "anchors.csv"
    rows = [r.split(",") for r in p.read_text().splitlines()]
    out = [",".join([r[2], r[0], r[1], "zzz"]) for r in rows]
    out[0] = "y_m,anchor_id,x_m,comment"
    p.write_text("\n".join(out) + "\n")
    s = read_session(folder)
    assert s.anchors.anchor_id[0] == rows[1][0]
    assert s.anchors.x_m[0] == float(rows[1][1])


def test_meta_json_with_a_utf8_bom_reads_as_the_csv_files_do(tmp_path):
    """Windows editors write a BOM; the CSV files accept it, and so does meta.json."""
    from pocketnav.session import read_session, write_session

    from helpers import small_session

    folder = write_session(small_session(), tmp_path / "s")
    meta = folder / "meta.json"
    meta.write_bytes(b"\xef\xbb\xbf" + meta.read_bytes())
    assert read_session(folder).name == "small"


def _with_wifi_times(tmp_path, scale: float, offset: float = 0.0):
    from pocketnav.records import WifiScans
    from pocketnav.session import write_session

    from helpers import small_session

    s = small_session()
    w = s.wifi["phone"]
    s.wifi["phone"] = WifiScans(w.t_s * scale + offset, w.scan_id, w.anchor_id, w.rss_dbm, "phone")
    return write_session(s, tmp_path / f"s{scale}-{offset}")


@pytest.mark.parametrize(("scale", "offset", "what"), [
    (1000.0, 0.0, "ms beside the IMU's seconds"),
    (1.0, 1.7e9, "Unix seconds beside the recording's own"),
    (1.0, 7200.0, "two hours after the IMU"),
])
def test_logs_on_different_clocks_are_refused_naming_both_spans(tmp_path, scale, offset, what):
    from pocketnav.errors import InputError
    from pocketnav.session import read_session

    folder = _with_wifi_times(tmp_path, scale, offset)
    with pytest.raises(InputError, match=r"do not share one clock: wifi_phone spans .* imu_phone "
                                         r"spans") as exc:
        read_session(folder)
    assert str(folder) in str(exc.value), what


def test_logs_on_one_clock_with_a_short_lag_are_accepted(tmp_path):
    from pocketnav.session import read_session

    s = read_session(_with_wifi_times(tmp_path, 1.0, 30.0))  # 30 s late: the same clock
    assert s.t_end_s - s.t_start_s < 60.0


def test_a_floor_plan_in_meta_json_is_checked_and_kept(tmp_path: Path) -> None:
    """Issue 16 (item 7): evaluate's floor plot had no outline or walls because a session could not
    carry its floor plan; meta.json's optional 'floor_plan' does (simulated sessions write it)."""
    s = small_session()
    floor = {"outline": [[0, 0], [50, 0], [50, 35], [0, 35]], "walls": [[[0, 10], [20, 10]]]}
    s.meta["floor_plan"] = floor
    write_session(s, tmp_path / "ok")
    got = read_session(tmp_path / "ok").meta["floor_plan"]
    assert got == {"outline": [[0.0, 0.0], [50.0, 0.0], [50.0, 35.0], [0.0, 35.0]],
                   "walls": [[[0.0, 10.0], [20.0, 10.0]]]}
    bad = {"outline": [[0, 0], [50, 0]]}, {"outline": [[0, 0], [1, "x"], [2, 2]]}, \
        {"outline": [[0, 0], [5, 0], [5, 5]], "walls": [[[1, 1]]]}, \
        {"outline": [[0, 0], [5, 0], [5, 5]], "wall": []}
    for i, f in enumerate(bad):
        s.meta["floor_plan"] = f
        write_session(s, tmp_path / f"bad{i}")
        with pytest.raises(InputError, match=r"meta\.json.*floor_plan") as exc:
            read_session(tmp_path / f"bad{i}")
        assert "floor" in str(exc.value)


def test_simulated_sessions_carry_their_floor_plan(replica_dir: Path) -> None:
    from pocketnav.sim import REPLICA, load_scenario

    sc = load_scenario(REPLICA)
    floor = read_session(replica_dir / "path1").meta["floor_plan"]
    assert floor["outline"] == [list(p) for p in sc.floor.outline_m]
    assert len(floor["walls"]) == len(sc.floor.walls)


def test_the_floor_level_key_of_logfile_sessions_is_not_the_floor_plan(tmp_path: Path) -> None:
    """meta.json 'floor' is the GetSensorData reader's floor level (an integer); the plan is
    'floor_plan' (the first name collided with it and refused every logfile session)."""
    s = small_session()
    s.meta["floor"] = 2
    write_session(s, tmp_path / "lvl")
    assert read_session(tmp_path / "lvl").meta["floor"] == 2


@pytest.mark.parametrize("name", ["imu_phone.csv", "wifi_phone.csv", "anchors.csv",
                                  "landmarks.csv"])
def test_a_session_file_that_is_a_directory_is_an_error_not_absent(tmp_path: Path, name) -> None:
    """Issue 16 (item 10): imu_phone.csv being a directory read as "no IMU"."""
    folder = _write(tmp_path)
    p = folder / name
    if p.exists():
        p.unlink()
    p.mkdir()
    with pytest.raises(InputError, match="expected a CSV file, found a directory") as ei:
        read_session(folder)
    assert ei.value.path == str(p)
