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


def _read_pressure(rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
                   clock: dict[str, Any]) -> Pressure | None:
    r = rows.get("PRES")
    if r is None:
        return None
    _check_nfields("PRES", r, path)
    a = _floats("PRES", r, [1, 2, 3], ["AppTs", "SensorTs", "pressure"], path)
    bad = np.flatnonzero((a[:, 2] < 300.0) | (a[:, 2] > 1100.0))
    if bad.size:
        raise InputError(f"PRES: pressure {a[bad[0], 2]!r}; expected mbar (hPa) in [300, 1100]",
                         path, r.lines[int(bad[0])])
    t, keep = _sensor_times("PRES", a, r.lines, path, clock)
    if (~keep).any():
        repairs["pres_duplicate_t_dropped"] = int((~keep).sum())
    return Pressure(t, a[keep, 2])


def _read_orientation(rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
                      clock: dict[str, Any]) -> Orientation | None:
    r = rows.get("AHRS")
    if r is None:
        return None
    _check_nfields("AHRS", r, path)
    a = _floats("AHRS", r, [1, 2, 5], ["AppTs", "SensorTs", "yaw"], path)
    bad = np.flatnonzero(np.abs(a[:, 2]) > 360.0)
    if bad.size:
        raise InputError(f"AHRS: yaw {a[bad[0], 2]!r}; expected degrees in [-360, 360]", path,
                         r.lines[int(bad[0])])
    t, keep = _sensor_times("AHRS", a, r.lines, path, clock)
    if (~keep).any():
        repairs["ahrs_duplicate_t_dropped"] = int((~keep).sum())
    return Orientation(t, np.radians(a[keep, 2]))
