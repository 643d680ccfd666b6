"""The barometer (``PRES``) and fused-orientation (``AHRS``) lines of GetSensorData logfiles (used by
:mod:`pocketnav.readers.getsensordata`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.errors import InputError
from pocketnav.readers._getsensordata_lines import _check_nfields, _floats, _monotone, _Rows
from pocketnav.records import Orientation, Pressure


def _sensor_times(tag: str, a: np.ndarray, lines: list[int], path: Path,
                  clock: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Time stamps of a sensor line type on the session's time base, and the rows kept: SensorTs
    plus the IMU's clock offset when the IMU was read (the same Android sensor clock), else AppTs.
    Repeated time stamps keep the first row."""
    t = a[:, 1] + clock["offset_s"] if "offset_s" in clock else a[:, 0]
    _monotone(tag, t, lines, path, "SensorTs" if "offset_s" in clock else "AppTs")
    keep = np.concatenate([[True], np.diff(t) > 0])
    return t[keep], keep


def _read_value(tag: str, col: int, name: str, lo: float, hi: float, unit: str,
                rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
                clock: dict[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """Times and one value column of a ``tag`` line type, the value checked against ``[lo, hi]``
    (an out-of-range value names the line and the expected ``unit``); repeated times counted."""
    r = rows.get(tag)
    if r is None:
        return None
    _check_nfields(tag, r, path)
    a = _floats(tag, r, [1, 2, col], ["AppTs", "SensorTs", name], path)
    bad = np.flatnonzero((a[:, 2] < lo) | (a[:, 2] > hi))
    if bad.size:
        raise InputError(f"{tag}: {name} {a[bad[0], 2]!r}; expected {unit} in [{lo:g}, {hi:g}]",
                         path, r.lines[int(bad[0])])
    t, keep = _sensor_times(tag, a, r.lines, path, clock)
    if (~keep).any():
        repairs[f"{tag.lower()}_duplicate_t_dropped"] = int((~keep).sum())
    return t, a[keep, 2]


def _read_pressure(rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
                   clock: dict[str, Any]) -> Pressure | None:
    got = _read_value("PRES", 3, "pressure", 300.0, 1100.0, "mbar (hPa)", rows, path, repairs,
                      clock)
    return None if got is None else Pressure(*got)


def _read_orientation(rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
                      clock: dict[str, Any]) -> Orientation | None:
    got = _read_value("AHRS", 5, "yaw", -360.0, 360.0, "degrees", rows, path, repairs, clock)
    return None if got is None else Orientation(got[0], np.radians(got[1]))
