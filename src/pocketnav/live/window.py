"""The live venue window's session without re-reading the window's rows (issue 14).

After each batch the incremental venue step (:mod:`pocketnav.live.venue_live`) needs the
session of a trailing window of rows (a slice of the tracker's stored rows). The batch reader
(:func:`pocketnav.readers.getsensordata.session_from_rows`) re-derives it from the window's rows
every time: the IMU's clock statistics and gyro interpolation, each WIFI row's BSSID and each
scan's duplicates, each BLE4 row's fields. :class:`WindowReader` carries, per row, what the
reader derives from that row alone (a WIFI row's BSSID, its field count and whether it is the
first of its scan and BSSID; a BLE4 row's time, RSS and MAC and whether every rule of the reader
holds for it): each row is looked at once, when it first enters a window. The window's session
is then a few vector operations on the window's slices: the same arrays as the reader's.

Exactness: what is built here is the reader's output only for rows that pass the reader's rules.
Whenever a window may hold a row the reader would refuse (a WIFI row of another field count, an
empty BSSID, an RSS out of range, a BLE4 row breaking any rule, too few IMU samples or a median
specific force out of range, WIFI lines of two layouts), or anything raises, the window is read by
the reader itself (:func:`session_from_rows`), which raises its own message or returns its own
session. (A line breaking a rule of its own is refused when it arrives,
:func:`pocketnav.live.records.check_lines`, so only the rules over many rows can still fail
here; the tests on single rows stay, as a guard.) The barometer, the orientation and the landmark presses are read by the reader's own
functions on the window (``_read_posi``, ``_read_pressure``, ``_read_orientation``: few rows,
window-relative checks), in the reader's order after the IMU and the radio. Only what the venue
step reads is built: the IMU without its gyro (the step detector reads the specific force), no
beacon table (the venue knows its transmitters), the meta the step reads (the clock offset, the
phone's model, the landmark floors).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.errors import InputError
from pocketnav.geo import LocalFrame
from pocketnav.readers._getsensordata_env import _read_orientation, _read_pressure
from pocketnav.readers._getsensordata_lines import _Rows
from pocketnav.readers._getsensordata_stream import StreamRows
from pocketnav.readers.getsensordata import (
    ACC_NORM_MPS2,
    _ble_line,
    _ble_minor,
    _read_posi,
    session_from_rows,
)
from pocketnav.records import ImuLog, Landmarks, WifiScans, rss_out_of_range
from pocketnav.session import Session, new_meta


def _sensor_window(rows: StreamRows, bound: tuple[int, int]) -> np.ndarray | None:
    """An IMU type's kept numbers (``AppTs, SensorTs, x, y, z``) in the window's rows ``bound``,
    without the rows that repeat the previous SensorTs (the reader's repair: the first is kept);
    None when the numbers were not kept (the reader reads the window)."""
    a = rows.numbers()
    if a is None:
        return None
    a = a[bound[0]:bound[1]]
    dup = np.concatenate([[False], np.diff(a[:, 1]) == 0])
    return a[~dup] if dup.any() else a


class _PerRow:
    """Values derived from each row of one stored type, from row ``base`` on (lists)."""

    def __init__(self, base: int):
        self.base = base
        self.cols: list[list[Any]] = []
        self.last: Any = None  # the fields of the last row looked at (a rollback check)

    @property
    def end(self) -> int:
        return self.base + (len(self.cols[0]) if self.cols else 0)


def _ble_row(f: Any) -> tuple[float, float, str, bool]:
    """A BLE4 row's AppTs, RSSI and MAC, and whether :func:`_read_ble`'s rules all hold for it
    (the reader's own :func:`_ble_line`; its MinorID an integer for an iBeacon, :func:`_ble_minor`,
    wherever it is in the window)."""
    try:
        kind, tt, rr, m = _ble_line(f, _NOWHERE, 0)
        if kind == "iBeacon":
            _ble_minor(f, _NOWHERE, 0)
    except InputError:
        return 0.0, 0.0, "", False
    return tt, rr, m, True


_NOWHERE = Path("live window")
"""The path of the messages :func:`_ble_row` turns into False (never shown)."""


def _wifi_rows(fields: Any, t: list[float]) -> list[list[Any]]:
    """Per WIFI row: its field count, BSSID (as the reader makes it) and whether it is the
    first row of its scan (its AppTs) with that BSSID (the reader's de-duplication)."""
    nf = [len(f) for f in fields]
    bssid = [f[4].strip().lower() if len(f) > 4 else "" for f in fields]
    seen: set[tuple[float, str]] = set()
    first = []
    for pair in zip(t, bssid, strict=True):
        first.append(pair not in seen)
        seen.add(pair)
    return [nf, bssid, first]


def window_rows(rows: dict[str, StreamRows], bounds: dict[str, tuple[int, int]],
                tags: tuple[str, ...] | None = None) -> dict[str, _Rows]:
    """The window's rows as the reader takes them (slices with their numbers), of ``tags``
    (default: every type in the window)."""
    return {t: rows[t].slice(*b) for t, b in bounds.items() if tags is None or t in tags}


class WindowReader:
    """The venue window's session from carried per-row values (module docstring)."""

    def __init__(self, gyro: bool = False) -> None:
        self.gyro = gyro  # the gyro's values in the window's IMU (a gyro step heading's)
        self.per_row: dict[str, _PerRow] = {}
        self.n_lean = 0  # windows built here
        self.n_reader = 0  # windows read by the reader

    def _rows_of(self, tag: str, full: StreamRows, i0: int, n: int) -> _PerRow:
        """The carried values of ``full``'s rows ``i0:n`` (computed for the rows not seen yet)."""
        pr = self.per_row.get(tag)
        if pr is None or i0 < pr.base or i0 > pr.end or \
                (pr.end > pr.base and (pr.end > len(full.fields)
                                        or full.fields[pr.end - 1] is not pr.last)):
            pr = self.per_row[tag] = _PerRow(i0)  # first, or the store changed under us
        if i0 > pr.base:  # the window moved on: drop what it left
            for c in pr.cols:
                del c[:i0 - pr.base]
            pr.base = i0
        if n > pr.end:
            a, fields = pr.end, full.fields[pr.end:n]
            if tag == "WIFI":
                new = _wifi_rows(fields, full.times(n)[a:n].tolist())
            else:
                new = [list(c) for c in zip(*map(_ble_row, fields), strict=True)]
            if not pr.cols:
                pr.cols = [[] for _ in new]
            for c, v in zip(pr.cols, new, strict=True):
                c += v
            pr.last = full.fields[n - 1]
        return pr

    def session(self, rows: dict[str, StreamRows], bounds: dict[str, tuple[int, int]],
                counts: dict[str, int], header: dict[str, str], path: Path,
                frame: LocalFrame | None) -> Session:
        """The session of the window ``bounds`` (per type, its rows' range in ``rows``; a type
        without rows in the window is not in it): :func:`session_from_rows`'s of those rows, for
        the venue step."""
        try:
            s = self._lean(rows, bounds, header, path, frame)
        except InputError:
            s = None
        if s is None:
            self.n_reader += 1
            return session_from_rows(window_rows(rows, bounds), counts, header, path, frame,
                                     None)
        self.n_lean += 1
        return s

    def _lean(self, rows: dict[str, StreamRows], bounds: dict[str, tuple[int, int]],
              header: dict[str, str], path: Path, frame: LocalFrame | None) -> Session | None:
        win = window_rows(rows, bounds, ("POSI", "PRES", "AHRS"))  # read by the reader's own
        clock: dict[str, Any] = {}
        meta = new_meta(name=path.stem)
        imu = None
        acc_rows = rows.get("ACCE")
        if "ACCE" in bounds and acc_rows is not None:  # _read_imu (the gyro's values if asked)
            a = _sensor_window(acc_rows, bounds["ACCE"])
            if a is None:
                return None
            ts = a[:, 1]
            offset_s = float(np.median(a[:, 0] - ts))
            clock["offset_s"] = offset_s
            acc = a[:, 2:5]
            gyr = None
            g_rows = rows.get("GYRO")
            if "GYRO" in bounds and g_rows is not None:
                gv = _sensor_window(g_rows, bounds["GYRO"])
                if gv is None:
                    return None
                gts = gv[:, 1]
                if len(gts) >= 2:
                    inside = (ts >= gts[0]) & (ts <= gts[-1])
                    if not inside.all():
                        acc, ts = acc[inside], ts[inside]
                    if self.gyro:
                        gyr = np.column_stack([np.interp(ts, gts, gv[:, 2 + k])
                                               for k in range(3)])
            if len(ts) < 2:
                return None
            norm = float(np.median(np.linalg.norm(acc, axis=1)))
            if not ACC_NORM_MPS2[0] <= norm <= ACC_NORM_MPS2[1]:
                return None
            imu = ImuLog(ts + offset_s, acc, gyr, "phone")
        wifi = ble = None
        if "WIFI" in bounds:
            wifi = self._wifi(rows["WIFI"], *bounds["WIFI"])
            if wifi is None:
                return None
        if "BLE4" in bounds:
            ble = self._ble(rows["BLE4"], *bounds["BLE4"])
            if ble is None:
                return None
        repairs: dict[str, int] = {}
        posi = _read_posi(win, path)
        pressure = _read_pressure(win, path, repairs, clock)
        orientation = _read_orientation(win, path, repairs, clock)
        if frame is None and posi is not None:
            frame = LocalFrame(float(posi[0, 1]), float(posi[0, 2]), 0.0, "first POSI")
        s = Session(meta=meta, path=path)
        s.imu, s.pressure, s.orientation = imu, pressure, orientation
        if wifi is not None:
            s.wifi["wifi"] = wifi
        if ble is not None:
            s.wifi["ble"] = ble
        if posi is not None and frame is not None:
            x, y = frame.to_local(posi[:, 1], posi[:, 2])
            s.landmarks = Landmarks(posi[:, 0], x, y)
            meta["landmarks_floor"] = posi[:, 3].astype(int).tolist()
        meta["devices"] = {"phone": {"model": header.get("Model"),
                                     "manufacturer": header.get("Manufacturer"),
                                     "imu_rate_hz_claimed": None}}
        meta["source"] = {"clock": clock}
        s.repairs = repairs
        return s

    def _wifi(self, full: StreamRows, i0: int, n: int) -> WifiScans | None:
        """:func:`_read_wifi`'s scans of rows ``i0:n`` (None: let the reader read them)."""
        v = full.numbers(n)
        pr = self._rows_of("WIFI", full, i0, n)
        nf = np.asarray(pr.cols[0][i0 - pr.base:n - pr.base])
        n0 = int(nf[0])
        if v is None or n0 not in (6, 7) or not (nf == n0).all() or v.shape[1] != n0 - 4:
            return None  # another layout, or lines of two: the reader names them
        v = v[i0:n]
        t, rss = v[:, 0], v[:, -1]
        if rss_out_of_range(rss).any():
            return None
        bssid = pr.cols[1][i0 - pr.base:n - pr.base]
        if "" in bssid:
            return None
        keep = np.asarray(pr.cols[2][i0 - pr.base:n - pr.base], dtype=bool)
        _, sid = np.unique(t, return_inverse=True)
        b = np.array(bssid, dtype=str)
        if not keep.all():
            t, sid, b, rss = t[keep], sid[keep], b[keep], rss[keep]
        return WifiScans(t, sid.astype(np.int64), b, rss, "wifi")

    def _ble(self, full: StreamRows, i0: int, n: int) -> WifiScans | None:
        """:func:`_read_ble`'s readings of rows ``i0:n`` as the session's ``ble`` scans."""
        pr = self._rows_of("BLE4", full, i0, n)
        k0, k1 = i0 - pr.base, n - pr.base
        if not all(pr.cols[3][k0:k1]):
            return None
        ra = np.array(pr.cols[1][k0:k1])
        if rss_out_of_range(ra).any():
            return None
        ta = np.array(pr.cols[0][k0:k1])
        return WifiScans(ta, np.arange(len(ta), dtype=np.int64),
                         np.array(pr.cols[2][k0:k1], dtype=str), ra, "ble")
