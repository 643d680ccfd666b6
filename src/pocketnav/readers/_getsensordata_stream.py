"""GetSensorData lines as a stream (the live tracker, :mod:`pocketnav.live`): each line is split
and converted to numbers once, on arrival, with the reader's own code
(:mod:`pocketnav.readers._getsensordata_lines`: ``_split_lines``, ``_check_nfields``,
``_floats``: the same rules and messages), and the numbers are kept in growing per-type arrays
(:class:`StreamRows`, amortised appends). A slice of them (:meth:`StreamRows.slice`, the live
venue window) is a ``_Rows`` whose ``memo`` already holds the numbers the batch reader asks
for (:data:`READER_NUMBERS`), so :func:`pocketnav.readers.getsensordata.session_from_rows`
assembles the session without converting a string again.

What is converted on arrival, per line type (:data:`ARRIVAL_NUMBERS`): the columns the batch
reader converts with ``_floats`` (ACCE, GYRO, PRES: the same columns; AHRS: the reader's
AppTs, SensorTs and yaw, plus the pitch and roll that the arrival check has always checked;
WIFI: AppTs, frequency and RSS of a 7-field line, AppTs and RSS of a 6-field one), and the AppTs
of BLE4 and POSI lines (their remaining fields are read by ``_read_ble`` / ``_read_posi``, a
few lines a second).

The rest of the reader's rules on a line's own values (:func:`arrival_values`) run on arrival
too, with the reader's own functions, so that no line is kept that the reader would refuse when
it assembles the session (the live tracker would otherwise be stuck on it, issue 14).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pocketnav.errors import InputError
from pocketnav.readers._getsensordata_env import VALUES, _check_values, value_columns
from pocketnav.readers._getsensordata_lines import FIELDS, _check_nfields, _floats, _Rows
from pocketnav.readers.getsensordata import (
    _ble_line,
    _ble_minor,
    _check_rss,
    _check_wifi_fields,
    _posi_line,
    _wifi_bssid,
)

IMU_NAMES = ["AppTs", "SensorTs", "ax", "ay", "az"]
GYRO_NAMES = ["AppTs", "SensorTs", "gx", "gy", "gz"]

ARRIVAL_NUMBERS: dict[str, tuple[list[int], list[str]]] = {
    "ACCE": ([1, 2, 3, 4, 5], IMU_NAMES),
    "GYRO": ([1, 2, 3, 4, 5], GYRO_NAMES),
    "PRES": ([1, 2, 3], ["AppTs", "SensorTs", "pressure"]),
    "AHRS": ([1, 2, 3, 4, 5, 6, 7, 8], ["AppTs", "SensorTs", "pitch", "roll", "yaw", "q2", "q3",
                                        "q4"]),
    "BLE4": ([1], ["AppTs"]), "POSI": ([1], ["AppTs"])}
"""The fields converted when a line arrives, per type (0-based, the type is field 0). WIFI lines
take :data:`WIFI_NUMBERS` by their field count."""

WIFI_NUMBERS: dict[int, tuple[list[int], list[str]]] = {
    7: ([1, 5, 6], ["AppTs", "frequency", "RSS"]), 6: ([1, 5], ["AppTs", "RSS"])}
"""A WIFI line's numbers by its field count (the reader's two layouts); a line of another count
gets its AppTs converted and the reader names the count when the session is assembled."""

READER_NUMBERS: dict[str, tuple[tuple[int, ...], list[int]]] = {
    "ACCE": ((1, 2, 3, 4, 5), [0, 1, 2, 3, 4]), "GYRO": ((1, 2, 3, 4, 5), [0, 1, 2, 3, 4]),
    "PRES": ((1, 2, 3), [0, 1, 2]), "AHRS": ((1, 2, 5, 6, 7, 8), [0, 1, 4, 5, 6, 7])}
"""Per type: the columns the batch reader converts (its ``_floats`` memo key) and where they are
in the arrival numbers."""

TIME_COLUMN = {"ACCE": 1, "GYRO": 1}
"""The time a type is ordered by, as an index into its arrival numbers: SensorTs for the IMU,
AppTs (0) for the rest."""


def arrival_numbers(tag: str, rows: _Rows, path: Path) -> tuple[np.ndarray, tuple[int, ...]]:
    """The arrival check of one type's lines (field count where the reader fixes it, the numbers
    of :data:`ARRIVAL_NUMBERS`), with the reader's messages; returns the numbers and their
    columns (the key of a WIFI batch depends on its lines' field count)."""
    n_f = set(map(len, rows.fields))
    if tag in FIELDS and not n_f <= set(FIELDS[tag]):
        _check_nfields(tag, rows, path)  # raises, naming the first line of another count
    if tag == "WIFI":
        cols, names = WIFI_NUMBERS.get(n_f.pop(), ([1], ["AppTs"])) if len(n_f) == 1 \
            else ([1], ["AppTs"])
    else:
        cols, names = ARRIVAL_NUMBERS[tag]
    if n_f and min(n_f) < 2:
        for ln, f in zip(rows.lines, rows.fields, strict=True):
            if len(f) < 2:
                raise InputError(f"{tag}: expected AppTs in field 2, found no field", path, ln)
    return _floats(tag, rows, cols, names, path), tuple(cols)


def arrival_values(tag: str, rows: _Rows, nums: np.ndarray, cols: tuple[int, ...], path: Path,
                   wifi_fields: int | None = None) -> None:
    """The reader's rules on each line's own values that :func:`arrival_numbers` does not
    apply, by the reader's own functions and messages (after it, on its numbers ``nums`` over
    ``cols``): a WIFI line's field count (``wifi_fields``: the session's first WIFI line's, else
    the batch's first), RSS in [-130, 0] dBm and BSSID; every rule of a BLE4 line, its MinorID
    an integer on every iBeacon line (the reader reads it from the first line of each MAC, but
    a live window may start at any line), its RSSI in range; every rule of a POSI line; the
    pressure and the yaw in range, the rotation vector's norm. What compares lines (time order) is the tracker's."""
    if tag == "WIFI":
        _check_wifi_fields(rows, path, wifi_fields)
        _check_rss(tag, nums[:, -1], rows.lines, path)  # one layout: the RSS is the last number
        _wifi_bssid(rows, path)
    elif tag == "BLE4":
        rss = []
        for ln, f in zip(rows.lines, rows.fields, strict=True):
            kind, _, rr, _ = _ble_line(f, path, ln)
            if kind == "iBeacon":
                _ble_minor(f, path, ln)
            rss.append(rr)
        _check_rss(tag, np.array(rss), rows.lines, path)
    elif tag == "POSI":
        for ln, f in zip(rows.lines, rows.fields, strict=True):
            _posi_line(f, path, ln)
    elif tag in VALUES:
        _check_values(tag, nums[:, [cols.index(c) for c in value_columns(tag)]], rows.lines, path)


class _Grow:
    """A 2-D float array that grows by amortised doubling."""

    def __init__(self, width: int):
        self.buf = np.empty((16, width))
        self.n = 0

    def append(self, a: np.ndarray) -> None:
        k = len(a)
        if self.n + k > len(self.buf):
            new = np.empty((max(2 * len(self.buf), self.n + k), self.buf.shape[1]))
            new[:self.n] = self.buf[:self.n]
            self.buf = new
        self.buf[self.n:self.n + k] = a
        self.n += k

    def view(self, i0: int = 0, i1: int | None = None) -> np.ndarray:
        v = self.buf[i0:self.n if i1 is None else i1]
        v.flags.writeable = False
        return v


class StreamRows(_Rows):
    """The released lines of one type, their numbers kept as they arrived (module docstring).

    ``memo`` holds the reader's columns (:data:`READER_NUMBERS`, and a WIFI layout while every
    line has it) over all rows, so the batch reader run on these rows converts nothing."""

    def __init__(self, tag: str):
        super().__init__([], [], {})
        self.tag = tag
        self.time_col = TIME_COLUMN.get(tag, 0)
        self._t = _Grow(1)
        self._nums: _Grow | None = None
        self._key: tuple[int, ...] | None = None  # the reader's memo key the numbers are for
        self._pick: list[int] = []
        self._lost = False  # WIFI lines of two layouts: not kept, the reader converts them

    def append(self, lines: list[int], fields: Sequence[Sequence[str]], nums: np.ndarray,
               cols: tuple[int, ...]) -> None:
        """Append rows (in order) with their arrival numbers over ``cols``."""
        if not fields:
            return
        self.lines += lines
        self.fields += fields
        self._t.append(nums[:, self.time_col:self.time_col + 1])
        key, pick = READER_NUMBERS.get(self.tag, (None, []))
        if self.tag == "WIFI":  # the layout of these lines, if they have one
            key, pick = (cols, list(range(len(cols)))) if len(cols) > 1 else (None, [])
        fresh = self._nums is None and len(self.fields) == len(fields) and not self._lost
        if key is not None and (fresh or key == self._key) and not self._lost:
            if self._nums is None:
                self._nums, self._key, self._pick = _Grow(len(pick)), key, pick
            self._nums.append(nums[:, pick])
        else:  # rows of two layouts (WIFI): the reader converts them, and names the mismatch
            self._lost = self._lost or key is not None or self._key is not None
            self._nums, self._key = None, None
        self._refresh_memo()

    def _refresh_memo(self) -> None:
        self.memo = {} if self._key is None or self._nums is None else \
            {self._key: self._nums.view()}

    def __len__(self) -> int:
        return len(self.fields)

    def times(self, n: int | None = None) -> np.ndarray:
        """Each row's time (SensorTs for the IMU, else AppTs), the first ``n`` rows."""
        return self._t.view(0, n)[:, 0]

    def numbers(self, n: int | None = None) -> np.ndarray | None:
        """The reader's columns of the first ``n`` rows (None when not kept)."""
        return None if self._nums is None else self._nums.view(0, n)

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` rows (a refused batch's rollback)."""
        del self.lines[n:]
        del self.fields[n:]
        self._t.n = min(self._t.n, n)
        if self._nums is not None:
            self._nums.n = min(self._nums.n, n)
        self._refresh_memo()

    def slice(self, i0: int, i1: int) -> _Rows:
        """Rows ``i0:i1`` as ``_Rows`` whose memo holds their numbers (checked on arrival)."""
        memo: dict[tuple[int, ...], np.ndarray] = {(): np.zeros(i1 - i0, bool)}
        if self._key is not None and self._nums is not None:
            memo[self._key] = self._nums.view(i0, i1)
        return _Rows(self.lines[i0:i1], self.fields[i0:i1], memo)
