"""The barometer (``PRES``) and fused-orientation (``AHRS``) lines of GetSensorData logfiles (used by
:mod:`pocketnav.readers.getsensordata`)."""

from __future__ import annotations

from collections.abc import Callable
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


def offset_until(app_s: np.ndarray, sensor_s: np.ndarray, t_s: float) -> float | None:
    """The median of ``AppTs - SensorTs`` over the ACCE lines with AppTs up to ``t_s`` (a
    repeated SensorTs dropped, as the reader drops it); None without any: the clock offset a
    live tracker knows at ``t_s`` (the reader's ``clock["offset_at_start_s"]`` at the first
    POSI press, :func:`pocketnav.live.venue_live.VenueIncremental` at the track's start)."""
    keep = np.concatenate([[True], np.diff(sensor_s) != 0]) & (app_s <= t_s)
    return float(np.median(app_s[keep] - sensor_s[keep])) if keep.any() else None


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


def _check_quat(q: np.ndarray, lines: list[int], path: Path) -> None:
    """``AHRS`` rotation-vector parts ``q`` (n, 3) of norm at most
    :data:`~pocketnav.records.QUAT_NORM_MAX` (else the first other line is named)."""
    bad = np.flatnonzero(np.sum(q ** 2, axis=1) > QUAT_NORM_MAX ** 2)
    if bad.size:
        raise InputError(f"AHRS: rotation vector norm {float(np.linalg.norm(q[bad[0]])):.4f}; "
                         f"expected Quat(2..4) of a unit quaternion, norm <= {QUAT_NORM_MAX:g}",
                         path, lines[int(bad[0])])


MORE: dict[str, tuple[list[int], list[str], Callable[[np.ndarray, list[int], Path], None]]] = {
    "AHRS": ([6, 7, 8], ["q2", "q3", "q4"], _check_quat)}
"""What the reader takes of a :data:`VALUES` type beside its value: the fields, their names and
their check (the ``AHRS`` rotation vector's ``x, y, z``, ``Quat(2..4)``;
:class:`~pocketnav.records.Orientation`)."""


def value_columns(tag: str) -> list[int]:
    """The fields of a :data:`VALUES` type the reader checks: its value's, then :data:`MORE`'s."""
    return [VALUES[tag][0], *(MORE[tag][0] if tag in MORE else [])]


def _check_values(tag: str, a: np.ndarray, lines: list[int], path: Path) -> None:
    """The columns :func:`value_columns` of a ``tag`` type's lines: the value in range
    (:func:`_check_value`), then :data:`MORE`'s check (also the live arrival check,
    :func:`pocketnav.readers._getsensordata_stream.arrival_values`)."""
    _check_value(tag, a[:, 0], lines, path)
    if tag in MORE:
        MORE[tag][2](a[:, 1:], lines, path)


def _read_value(tag: str, rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
                clock: dict[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """Times and the :func:`value_columns` of a ``tag`` line type (:data:`VALUES`, :data:`MORE`),
    checked (:func:`_check_values`); repeated times counted."""
    r = rows.get(tag)
    if r is None:
        return None
    more_names = MORE[tag][1] if tag in MORE else []
    _check_nfields(tag, r, path)
    a = _floats(tag, r, [1, 2, *value_columns(tag)],
                ["AppTs", "SensorTs", VALUES[tag][1], *more_names], path)
    _check_values(tag, a[:, 2:], r.lines, path)
    t, keep = _sensor_times(tag, a, r.lines, path, clock)
    if (~keep).any():
        repairs[f"{tag.lower()}_duplicate_t_dropped"] = int((~keep).sum())
    return t, a[keep, 2:]


def _read_pressure(rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
                   clock: dict[str, Any]) -> Pressure | None:
    got = _read_value("PRES", rows, path, repairs, clock)
    return None if got is None else Pressure(got[0], got[1][:, 0])


def _read_orientation(rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
                      clock: dict[str, Any]) -> Orientation | None:
    """The yaw and the rotation vector of the ``AHRS`` lines (a vector part of norm above
    :data:`~pocketnav.records.QUAT_NORM_MAX` names its line)."""
    got = _read_value("AHRS", rows, path, repairs, clock)
    return None if got is None else Orientation(got[0], np.radians(got[1][:, 0]), got[1][:, 1:])
