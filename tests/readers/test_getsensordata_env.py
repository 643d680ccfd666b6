"""PRES (barometer) and AHRS (fused orientation) lines of GetSensorData logfiles: read on the
session's time base, values as written, bad units and bad lines refused naming file and line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.readers.getsensordata import read_getsensordata
from readers.test_getsensordata import FIX, FRAME, _first, _lines, _write, raw_rows


def test_pressure_and_yaw_are_read_as_written_on_the_imu_time_base():
    p = FIX / "trial21_window.txt"
    s = read_getsensordata(p, FRAME)
    rows = raw_rows(p)
    pres = np.array([[float(f[2]), float(f[3])] for f in rows["PRES"]])
    ahrs = np.array([[float(f[2]), float(f[5])] for f in rows["AHRS"]])
    acce = np.array([[float(f[1]), float(f[2])] for f in rows["ACCE"]])
    offset = float(np.median(acce[:, 0] - acce[:, 1]))  # the IMU's AppTs - SensorTs
    assert s.pressure is not None and s.orientation is not None
    np.testing.assert_array_equal(s.pressure.p_hpa, pres[:, 1])
    np.testing.assert_allclose(s.pressure.t_s, pres[:, 0] + offset, atol=1e-9)
    np.testing.assert_allclose(s.orientation.yaw_rad, np.radians(ahrs[:, 1]), atol=1e-12)
    np.testing.assert_allclose(s.orientation.t_s, ahrs[:, 0] + offset, atol=1e-9)
    quat = np.array([[float(v) for v in f[6:9]] for f in rows["AHRS"]])
    assert s.orientation.quat_xyz is not None
    np.testing.assert_array_equal(s.orientation.quat_xyz, quat)  # the rotation vector's x, y, z
    assert s.meta["source"]["read"]["PRES"] == len(pres)


@pytest.mark.parametrize("tag,mutate,expect", [
    ("PRES", lambda f: f[:3] + ["97727.0"] + f[4:], "expected mbar (hPa)"),
    ("PRES", lambda f: f[:3] + ["nan"] + f[4:], "expected a finite number"),
    ("PRES", lambda f: f[:3], "PRES: expected 5"),
    ("AHRS", lambda f: f[:5] + ["543.0"] + f[6:], "expected degrees"),
    ("AHRS", lambda f: f[:5] + ["north"] + f[6:], "expected a number"),
    ("AHRS", lambda f: f[:6] + ["0.9", "0.5", "0.1"] + f[9:], "rotation vector norm 1.0344"),
    ("AHRS", lambda f: f[:7] + ["nan"] + f[8:], "expected a finite number"),
])
def test_bad_pressure_or_orientation_line_names_file_and_line(tmp_path: Path, tag, mutate, expect):
    lines = _lines()
    i = _first(lines, tag)
    lines[i] = ";".join(mutate(lines[i].split(";")))
    p = _write(tmp_path, "\n".join(lines) + "\n")
    with pytest.raises(InputError) as ei:
        read_getsensordata(p, FRAME)
    assert ei.value.path == str(p) and ei.value.line == i + 1
    assert expect in str(ei.value)


def test_pressure_going_backwards_is_refused_with_the_line(tmp_path: Path):
    lines = _lines()
    idx = [i for i, ln in enumerate(lines) if ln.startswith("PRES;")]
    lines[idx[2]], lines[idx[3]] = lines[idx[3]], lines[idx[2]]
    p = _write(tmp_path, "\n".join(lines) + "\n")
    with pytest.raises(InputError, match="goes backwards") as ei:
        read_getsensordata(p, FRAME)
    assert ei.value.line == idx[3] + 1


def test_a_logfile_without_them_reads_with_none(tmp_path: Path):
    lines = [ln for ln in _lines() if not ln.startswith(("PRES;", "AHRS;"))]
    s = read_getsensordata(_write(tmp_path, "\n".join(lines) + "\n"), FRAME)
    assert s.pressure is None and s.orientation is None and s.imu is not None
