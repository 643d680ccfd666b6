"""The barometer (``PRES``) and fused-orientation (``AHRS``) lines of GetSensorData logfiles (used by
:mod:`pocketnav.readers.getsensordata`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.errors import InputError
from pocketnav.readers._getsensordata_lines import _check_nfields, _floats, _monotone, _Rows
from pocketnav.records import QUAT_NORM_MAX, Orientation, Pressure


def _sensor_times(tag: str, a: np.ndarray, lines: list[int], path: Path,
                  clock: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Time stamps of a sensor line type on the session's time base, and the rows kept: SensorTs
    plus the IMU's clock offset when the IMU was read (the same Android sensor clock), else AppTs.
    Repeated time stamps keep the first row."""
    t = a[:, 1] + clock["offset_s"] if "offset_s" in clock else a[:, 0]
    _monotone(tag, t, lines, path, "SensorTs" if "offset_s" in clock else "AppTs")
    keep = np.concatenate([[True], np.diff(t) > 0])
    return t[keep], keep


VALUES: dict[str, tuple[int, str, float, float, str]] = {
    "PRES": (3, "pressure", 300.0, 1100.0, "mbar (hPa)"),
    "AHRS": (5, "yaw", -360.0, 360.0, "degrees")}
"""The one value the reader takes of a line type: its field (0-based, the type is field 0), its
name, the range it must be in and its unit."""


def _check_value(tag: str, v: np.ndarray, lines: list[int], path: Path) -> None:
    """The values ``v`` of a ``tag`` type's lines in :data:`VALUES`' range (an out-of-range value
    names its line and the expected unit; also the live arrival check,
    :func:`pocketnav.readers._getsensordata_stream.arrival_values`)."""
    _, name, lo, hi, unit = VALUES[tag]
    bad = np.flatnonzero((v < lo) | (v > hi))
    if bad.size:
        raise InputError(f"{tag}: {name} {float(v[bad[0]])!r}; expected {unit} in "
                         f"[{lo:g}, {hi:g}]", path, lines[int(bad[0])])


def _read_value(tag: str, rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
                clock: dict[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """Times and the value column of a ``tag`` line type (:data:`VALUES`), the value checked
    against its range (:func:`_check_value`); repeated times counted."""
    r = rows.get(tag)
    if r is None:
        return None
    col, name = VALUES[tag][:2]
    _check_nfields(tag, r, path)
    a = _floats(tag, r, [1, 2, col], ["AppTs", "SensorTs", name], path)
    _check_value(tag, a[:, 2], r.lines, path)
    t, keep = _sensor_times(tag, a, r.lines, path, clock)
    if (~keep).any():
        repairs[f"{tag.lower()}_duplicate_t_dropped"] = int((~keep).sum())
    return t, a[keep, 2]


def _read_pressure(rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
                   clock: dict[str, Any]) -> Pressure | None:
    got = _read_value("PRES", rows, path, repairs, clock)
    return None if got is None else Pressure(*got)


def _check_quat(q: np.ndarray, lines: list[int], path: Path) -> None:
    """``AHRS`` rotation-vector parts ``q`` (n, 3) of norm at most
    :data:`~pocketnav.records.QUAT_NORM_MAX` (else the first other line is named; also the live
    arrival check)."""
    bad = np.flatnonzero(np.sum(q ** 2, axis=1) > QUAT_NORM_MAX ** 2)
    if bad.size:
        raise InputError(f"AHRS: rotation vector norm {float(np.linalg.norm(q[bad[0]])):.4f}; "
                         f"expected Quat(2..4) of a unit quaternion, norm <= {QUAT_NORM_MAX:g}",
                         path, lines[int(bad[0])])


AHRS_COLUMNS = ([1, 2, 5, 6, 7, 8], ["AppTs", "SensorTs", "yaw", "q2", "q3", "q4"])
"""The fields of an ``AHRS`` line the reader converts: the times, the yaw and the rotation vector's
``x, y, z`` (``Quat(2..4)``; :class:`~pocketnav.records.Orientation`)."""


def _read_orientation(rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
                      clock: dict[str, Any]) -> Orientation | None:
    """The yaw and the rotation vector of the ``AHRS`` lines (a vector part of norm above
    :data:`~pocketnav.records.QUAT_NORM_MAX` names its line)."""
    r = rows.get("AHRS")
    if r is None:
        return None
    _check_nfields("AHRS", r, path)
    a = _floats("AHRS", r, *AHRS_COLUMNS, path)
    _check_value("AHRS", a[:, 2], r.lines, path)
    _check_quat(a[:, 3:6], r.lines, path)
    t, keep = _sensor_times("AHRS", a, r.lines, path, clock)
    if (~keep).any():
        repairs["ahrs_duplicate_t_dropped"] = int((~keep).sum())
    return Orientation(t, np.radians(a[keep, 2]), a[keep, 3:6])
