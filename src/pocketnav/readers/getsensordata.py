"""GetSensorData logfiles (the format of the IPIN smartphone competitions) -> a :class:`Session`.

A GetSensorData logfile is text, one measurement per line, fields separated by ``;``, the first
field a four-letter line type; lines starting with ``%`` are the header / comments. The line types
(from the logfile header of GetSensorData 2.21 and the IPIN 2023 Track 3 technical annex) and what
this reader does with each:

=====  ==========================================================  ==========================
type   fields after the type                                        handling
=====  ==========================================================  ==========================
ACCE   AppTs; SensorTs; ax; ay; az (m/s^2); accuracy                read -> ``ImuLog.acc_b_mps2``
GYRO   AppTs; SensorTs; gx; gy; gz (rad/s); accuracy                read -> ``ImuLog.gyr_b_radps``
WIFI   AppTs; SensorTs; SSID; BSSID; [frequency (MHz);] RSS (dBm)   read -> ``wifi["wifi"]``
BLE4   AppTs; iBeacon; MAC; RSSI; power; major; minor; UUID         read -> ``wifi["ble"]``
BLE4   AppTs; Eddystone; MAC; RSSI; instance id [; telemetry]       read -> ``wifi["ble"]``
POSI   Ts; [counter;] lat; lon (deg); floor; building               read -> ``landmarks``
PRES   AppTs; SensorTs; pressure (mbar = hPa); accuracy               read -> ``pressure``
AHRS   AppTs; SensorTs; pitch; roll; yaw (deg); q2; q3; q4; accuracy  read -> ``orientation`` (yaw)
MAGN, LIGH, PROX, HUMI, TEMP, GNSS, SOUN, BLUE,                     counted, skipped
RFID, IMUX, IMUL, IMUI
other  any other four-character type                                counted as unknown, skipped
=====  ==========================================================  ==========================

The per-type counts (read and skipped) are in ``session.meta["source"]["line_counts"]`` and
``["skipped"]``. A line that is not ``TYPE;...``, or a read line with the wrong number of fields or a
non-number where a number belongs, raises :class:`~pocketnav.errors.InputError` naming the file and
the 1-based line.

Clock
-----
``AppTs`` (seconds since the app started logging) is the one clock every line type carries and it is
common to all sensors, so it is the session's time base ``t_s``: WiFi scans, BLE advertisements and
POSI presses are stamped with it. ``SensorTs`` is the sensor's own clock (Android boot time): its
differences are the true sampling intervals, while ``AppTs`` carries the app's read latency (jitter
of a few ms up to ~60 ms). IMU samples are therefore stamped
``t_s = SensorTs + median(AppTs - SensorTs)`` (median over the ACCE lines): sampling intervals from
the sensor clock, placed on the AppTs time base. The measured drift between the clocks on the
IPIN 2023 files is below 2e-5 s/s (< 5 ms over a 4 min trial), so one offset suffices; the offset
and the drift are reported in ``meta["source"]["clock"]``.

IMU alignment
-------------
:class:`~pocketnav.records.ImuLog` has one time axis for both sensors. ACCE and GYRO lines are
separate samples, possibly at different rates (IPIN 2023: ACCE 50 Hz, GYRO 100 Hz on the SM-A520F,
50 Hz on the SM-G930F). The accelerometer's time stamps are kept and the gyroscope is **linearly
interpolated at the accelerometer times** (on the shared sensor clock). Accelerometer samples before
the first or after the last gyroscope sample are dropped (counted in ``repairs``); gyroscope gaps
longer than ``GYRO_GAP_S`` are counted (``imu_gyro_gaps``) since interpolation bridges them. Repeated
sensor time stamps keep the first sample (``imu_acce_duplicate_t_dropped``).

Radio
-----
WIFI lines become ``wifi["wifi"]`` (anchor id = BSSID, one scan per distinct AppTs); their SSID and
frequency per BSSID are in ``meta["wifi_aps"]``. The access-point positions are unknown, so no
anchors. BLE4 lines become ``wifi["ble"]`` (anchor id = the MAC, one scan per advertisement line).
When a beacon location table (``BLE_Locations.csv``: ``bleID,Lat,Lon,floor``) is given, a beacon
``BLE<k>`` is the iBeacon heard with MinorID ``k`` (IPIN 2023: MAC ``BE:AC:20:23:00:0k``, minor ``k``),
and the session's ``anchors`` hold those beacons with their floor.

Floors
------
The session has one metric floor frame (:class:`~pocketnav.geo.LocalFrame`; x east, y north) shared
by every level of the building. Floors are kept as attributes: ``anchors.floor`` for beacons, and
``meta["landmarks_floor"]`` / ``meta["landmarks_building"]`` (one entry per landmark) for POSI;
``meta["floor"]`` is the landmarks' floor when they all share one, else None.

Origin
------
The caller passes a :class:`~pocketnav.geo.LocalFrame`; without one, :func:`default_frame` uses the
first POSI of the file. :func:`read_getsensordata_file` (the registry's entry point) uses the site's
tie points when a ``references.csv`` (``pointID,Lat,Lon``) sits next to the logfile or one folder up:
point 9999 if present, else the first point, so every trial of a site shares one frame. The site
files (``references.csv``, ``BLE_Locations.csv``) are read by
:mod:`pocketnav.readers.getsensordata_site`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.csvio import read_bytes
from pocketnav.errors import InputError
from pocketnav.geo import LocalFrame
from pocketnav.readers._getsensordata_env import _read_orientation, _read_pressure, offset_until
from pocketnav.readers._getsensordata_lines import (
    FIELDS,
    READ_TYPES,
    SKIPPED_TYPES,
    _check_nfields,
    _floats,
    _monotone,
    _Rows,
    _split_lines,
    gc_paused,
)
from pocketnav.readers.getsensordata_site import (
    companions,
    decode_text,
    frame_from_tie_points,
    read_ble_locations,
    read_tie_points,
)
from pocketnav.records import (
    RSS_RANGE_TEXT,
    Anchors,
    ImuLog,
    Landmarks,
    WifiScans,
    rss_out_of_range,
)
from pocketnav.session import Session, new_meta

__all__ = ["NAME", "READ_TYPES", "SKIPPED_TYPES", "FIELDS", "GYRO_GAP_S", "read_getsensordata",
           "session_from_rows",
           "read_getsensordata_file", "default_frame", "sniff", "READER",
           # re-exported from pocketnav.readers.getsensordata_site (the site files)
           "read_ble_locations", "read_tie_points", "frame_from_tie_points", "companions"]

NAME = "getsensordata"



GYRO_GAP_S = 0.2
"""A gyroscope interval longer than this is a gap bridged by interpolation (counted)."""

ACC_NORM_MPS2 = (4.0, 20.0)
"""An ACCE log's median specific-force norm, m/s^2 (outside: not m/s^2, refused; the live window's)."""

# ------------------------------------------------------------------------------------------ IMU


def _clock_drift(sensor_s: np.ndarray, app_s: np.ndarray) -> float | None:
    """Least-squares slope of AppTs against SensorTs, minus 1 (s/s); None when undefined."""
    with np.errstate(all="ignore"):
        u = sensor_s - sensor_s.mean()
        den = float(np.dot(u, u))
        slope = float(np.dot(u, app_s - app_s.mean())) / den if den > 0 else np.nan
    return slope - 1.0 if np.isfinite(slope) else None


def _read_imu(rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
              clock: dict[str, Any], t_start_s: float | None = None) -> ImuLog | None:
    acc_rows = rows.get("ACCE")
    if acc_rows is None:
        return None
    _check_nfields("ACCE", acc_rows, path)
    a = _floats("ACCE", acc_rows, [1, 2, 3, 4, 5], ["AppTs", "SensorTs", "ax", "ay", "az"], path)
    lines = np.array(acc_rows.lines)
    ts = a[:, 1]
    _monotone("ACCE", ts, acc_rows.lines, path, "SensorTs")
    dup = np.concatenate([[False], np.diff(ts) == 0])
    if dup.any():
        repairs["imu_acce_duplicate_t_dropped"] = int(dup.sum())
        a, ts, lines = a[~dup], ts[~dup], lines[~dup]
    off = a[:, 0] - ts
    offset_s = float(np.median(off))
    clock.update({"imu": "SensorTs + offset_s (sensor clock intervals on the AppTs time base)",
                  "radio_and_posi": "AppTs", "offset_s": offset_s,
                  "offset_spread_s": float(np.subtract(*np.quantile(off, [0.99, 0.01]))),
                  "drift_s_per_s": _clock_drift(ts, a[:, 0])})
    if t_start_s is not None and (o := offset_until(a[:, 0], ts, t_start_s)) is not None:
        clock["offset_at_start_s"] = o  # what a live tracker knows at the first landmark
    acc = a[:, 2:5]
    gyr = None
    g_rows = rows.get("GYRO")
    if g_rows is not None:
        _check_nfields("GYRO", g_rows, path)
        g = _floats("GYRO", g_rows, [1, 2, 3, 4, 5], ["AppTs", "SensorTs", "gx", "gy", "gz"], path)
        gts = g[:, 1]
        _monotone("GYRO", gts, g_rows.lines, path, "SensorTs")
        gdup = np.concatenate([[False], np.diff(gts) == 0])
        if gdup.any():
            repairs["imu_gyro_duplicate_t_dropped"] = int(gdup.sum())
            g, gts = g[~gdup], gts[~gdup]
        if len(gts) >= 2:
            inside = (ts >= gts[0]) & (ts <= gts[-1])
            if not inside.all():
                repairs["imu_acce_outside_gyro_dropped"] = int((~inside).sum())
                acc, ts, lines = acc[inside], ts[inside], lines[inside]
            gyr = np.column_stack([np.interp(ts, gts, g[:, 2 + k]) for k in range(3)])
            repairs["imu_gyro_gaps"] = int(np.sum(np.diff(gts) > GYRO_GAP_S))
            clock["gyro_rate_hz"] = float((len(gts) - 1) / (gts[-1] - gts[0]))
        else:
            repairs["imu_gyro_too_few_samples"] = int(len(gts))
    if len(ts) < 2:
        raise InputError(f"expected at least 2 ACCE samples, found {len(ts)}", path)
    clock["acce_rate_hz"] = float((len(ts) - 1) / (ts[-1] - ts[0]))
    norm = float(np.median(np.linalg.norm(acc, axis=1)))
    if not ACC_NORM_MPS2[0] <= norm <= ACC_NORM_MPS2[1]:
        raise InputError(f"ACCE: median specific-force norm {norm:.3g}; expected m/s^2 near 9.81",
                         path, int(lines[0]))
    return ImuLog(ts + offset_s, acc, gyr, "phone")


# ---------------------------------------------------------------------------------------- radio


def _check_rss(tag: str, rss: np.ndarray, lines: list[int], path: Path) -> None:
    """The reader's RSS rule, naming the first reading out of range (also the live arrival
    check, :func:`pocketnav.readers._getsensordata_stream.arrival_values`)."""
    bad = rss_out_of_range(rss)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"{tag}: RSS {float(rss[i])!r} dBm outside {RSS_RANGE_TEXT}", path,
                         lines[i])


def _dedupe(t: np.ndarray, sid: np.ndarray, aid: np.ndarray, rss: np.ndarray, key: str,
            repairs: dict[str, int]) -> tuple[np.ndarray, ...]:
    if not len(t):
        return t, sid, aid, rss
    keep = np.zeros(len(t), bool)
    seen: set[tuple[int, str]] = set()  # the first row of each (scan, anchor)
    for i, pair in enumerate(zip(sid.tolist(), aid.tolist(), strict=True)):
        if pair not in seen:
            seen.add(pair)
            keep[i] = True
    if not keep.all():
        repairs[key] = int((~keep).sum())
    return t[keep], sid[keep], aid[keep], rss[keep]


def _check_wifi_fields(r: _Rows, path: Path, n0: int | None = None) -> int:
    """The WIFI lines' field count: 7 (or 6, logfiles before the frequency field), the same on
    every line as on the first (``n0``: the first WIFI line's count, default ``r``'s first;
    the live arrival check gives its session's); returns it."""
    n0 = len(r.fields[0]) if n0 is None else n0
    for ln, f in zip(r.lines, r.fields, strict=True):
        if len(f) != n0 or n0 not in (6, 7):
            want = "7" if n0 not in (6, 7) else f"{n0} (as the file's first WIFI line)"
            raise InputError(f"WIFI: expected {want} ';'-separated fields, found {len(f)}", path, ln)
    return n0


def _wifi_bssid(r: _Rows, path: Path) -> np.ndarray:
    """The WIFI lines' BSSIDs (field 5, lower case), none of them empty."""
    bssid = np.array([f[4].strip().lower() for f in r.fields], dtype=str)
    for ln, b in zip(r.lines, bssid.tolist(), strict=True):
        if not b:
            raise InputError("WIFI: empty BSSID (field 5)", path, ln)
    return bssid


def _read_wifi(rows: dict[str, _Rows], path: Path, repairs: dict[str, int],
               meta: dict[str, Any]) -> WifiScans | None:
    r = rows.get("WIFI")
    if r is None:
        return None
    n0 = _check_wifi_fields(r, path)
    if n0 == 7:
        v = _floats("WIFI", r, [1, 5, 6], ["AppTs", "frequency", "RSS"], path)
        t, freq, rss = v[:, 0], v[:, 1], v[:, 2]
    else:  # logfiles before the frequency field was added: WIFI;AppTs;SensorTs;SSID;BSSID;RSS
        v = _floats("WIFI", r, [1, 5], ["AppTs", "RSS"], path)
        t, freq, rss = v[:, 0], np.full(len(v), np.nan), v[:, 1]
    _monotone("WIFI", t, r.lines, path, "AppTs")
    _check_rss("WIFI", rss, r.lines, path)
    bssid = _wifi_bssid(r, path)
    aps: dict[str, dict[str, Any]] = {}
    for f, b, fr in zip(r.fields, bssid.tolist(), freq.tolist(), strict=True):
        if b not in aps:
            aps[b] = {"ssid": f[3], "freq_mhz": fr if np.isfinite(fr) else None}
    meta["wifi_aps"] = aps
    _, sid = np.unique(t, return_inverse=True)
    t, sid, bssid, rss = _dedupe(t, sid.astype(np.int64), bssid, rss, "wifi_duplicate_rows_dropped",
                                 repairs)
    return WifiScans(t, sid, bssid, rss, "wifi")


@dataclass(frozen=True)
class _Ble:
    t_s: np.ndarray
    mac: np.ndarray
    rss_dbm: np.ndarray
    minor: dict[str, int]


def _ble_line(f: Sequence[str], path: Path, ln: int) -> tuple[str, float, float, str]:
    """One BLE4 line's kind (iBeacon or Eddystone, with its field count), AppTs, RSSI (finite
    numbers) and MAC (not empty)."""
    kind = f[2] if len(f) > 2 else ""
    if kind == "iBeacon":
        if len(f) != 9:
            raise InputError(f"BLE4 iBeacon: expected 9 ';'-separated fields, found {len(f)}",
                             path, ln)
    elif kind == "Eddystone":
        if len(f) < 6:
            raise InputError(f"BLE4 Eddystone: expected at least 6 ';'-separated fields, "
                             f"found {len(f)}", path, ln)
    else:
        raise InputError(f"BLE4: field 3 expected 'iBeacon' or 'Eddystone', found "
                         f"{kind[:40]!r}", path, ln)
    try:
        tt, rr = float(f[1]), float(f[4])
    except ValueError:
        raise InputError("BLE4: AppTs (field 2) and RSSI (field 5) must be numbers", path,
                         ln) from None
    if not (np.isfinite(tt) and np.isfinite(rr)):
        raise InputError("BLE4: AppTs and RSSI must be finite", path, ln)
    m = f[3].strip().upper()
    if not m:
        raise InputError("BLE4: empty MAC (field 4)", path, ln)
    return kind, tt, rr, m


def _ble_minor(f: Sequence[str], path: Path, ln: int) -> int:
    """An iBeacon line's MinorID (field 8), an integer. The reader reads it from the first line
    of each MAC; the live arrival check from every iBeacon line (any line may be the first of
    its MAC in the live window)."""
    try:
        return int(f[7])
    except ValueError:
        raise InputError(f"BLE4 iBeacon: MinorID (field 8) expected an integer, found "
                         f"{f[7][:40]!r}", path, ln) from None


def _read_ble(rows: dict[str, _Rows], path: Path) -> _Ble | None:
    r = rows.get("BLE4")
    if r is None:
        return None
    t, rss, mac = [], [], []
    minor: dict[str, int] = {}
    for ln, f in zip(r.lines, r.fields, strict=True):
        kind, tt, rr, m = _ble_line(f, path, ln)
        if kind == "iBeacon" and m not in minor:
            minor[m] = _ble_minor(f, path, ln)
        t.append(tt)
        rss.append(rr)
        mac.append(m)
    ta, ra = np.array(t), np.array(rss)
    _monotone("BLE4", ta, r.lines, path, "AppTs")
    _check_rss("BLE4", ra, r.lines, path)
    return _Ble(ta, np.array(mac, dtype=str), ra, minor)


# ----------------------------------------------------------------------------------------- POSI


def _posi_line(g: Sequence[str], path: Path, ln: int) -> list[float]:
    """One POSI line's Ts, lat, lon (deg, in range), floor and building (integers)."""
    if len(g) == 7:
        vals = [g[1], g[3], g[4], g[5], g[6]]
    elif len(g) == 6:
        vals = [g[1], g[2], g[3], g[4], g[5]]
    else:
        raise InputError(f"POSI: expected 'POSI;Ts;Counter;Lat;Lon;floor;building', found "
                         f"{len(g)} fields", path, ln)
    try:
        out = [float(v) for v in vals]
    except ValueError:
        raise InputError("POSI: Ts, Lat, Lon, floor and building must be numbers", path,
                         ln) from None
    if not np.all(np.isfinite(out)):
        raise InputError("POSI: values must be finite", path, ln)
    if abs(out[1]) > 90 or abs(out[2]) > 360:
        raise InputError(f"POSI: latitude/longitude out of range ({vals[1]}, {vals[2]})", path,
                         ln)
    if out[3] != round(out[3]) or out[4] != round(out[4]):
        raise InputError("POSI: floor and building must be integers", path, ln)
    return out


def _read_posi(rows: dict[str, _Rows], path: Path) -> np.ndarray | None:
    """(L, 5) array: t_s, lat_deg, lon_deg, floor, building."""
    r = rows.get("POSI")
    if r is None:
        return None
    _check_nfields("POSI", r, path)
    out = np.empty((len(r.fields), 5))
    for i, (ln, f) in enumerate(zip(r.lines, r.fields, strict=True)):
        out[i] = _posi_line(f, path, ln)
    d = np.diff(out[:, 0])
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0]) + 1
        raise InputError("POSI: landmark times must be strictly increasing", path, r.lines[i])
    return out


def default_frame(path: str | Path) -> LocalFrame:
    """A frame at the first POSI of a logfile (InputError if it has none)."""
    path = Path(path)
    rows, _, _ = _split_lines(_read_text(path), path)
    posi = _read_posi(rows, path)
    if posi is None:
        raise InputError("no POSI line to anchor the local frame: pass an origin", path)
    return LocalFrame(float(posi[0, 1]), float(posi[0, 2]), 0.0, "first POSI")


def _read_text(path: Path) -> str:
    return decode_text(read_bytes(path, "a GetSensorData text logfile"))


def read_landmarks(path: str | Path, frame: LocalFrame | None = None
                   ) -> tuple[Landmarks | None, list[int] | None]:
    """Only the landmark presses of a logfile (its POSI lines, checked as
    :func:`read_getsensordata` checks them) in ``frame`` (default: :func:`default_frame`), and
    their floors: the same as that reader's ``session.landmarks`` and ``meta["landmarks_floor"]``,
    at a fraction of the cost (a map of many trials needs nothing else). ``(None, None)`` when the
    file has no POSI line."""
    path = Path(path)
    text = _read_text(path)
    rows = _Rows([], [])
    pos, lineno, i = 0, 1, text.find("POSI;")
    while i >= 0:
        start = text.rfind("\n", 0, i) + 1
        end = text.find("\n", i)
        end = len(text) if end < 0 else end
        if not text[start:i].strip():  # a POSI line (not the text inside another line)
            lineno += text.count("\n", pos, start)
            pos = start
            f = text[start:end].strip().split(";")
            if len(f) > 1 and f[-1] == "":
                f.pop()
            rows.lines.append(lineno)
            rows.fields.append(f)
        i = text.find("POSI;", end)
    posi = _read_posi({"POSI": rows} if rows.lines else {}, path)
    if posi is None:
        return None, None
    if frame is None:
        frame = LocalFrame(float(posi[0, 1]), float(posi[0, 2]), 0.0, "first POSI")
    x, y = frame.to_local(posi[:, 1], posi[:, 2])
    return Landmarks(posi[:, 0], x, y), posi[:, 3].astype(int).tolist()


# --------------------------------------------------------------------------------------- public


def read_getsensordata(
    path: str | Path,
    frame: LocalFrame | None = None,
    ble_locations: list[dict[str, Any]] | None = None,
) -> Session:
    """Read a GetSensorData logfile into a :class:`~pocketnav.session.Session`.

    Parameters
    ----------
    path : path
        The ``.txt`` logfile.
    frame : LocalFrame, optional
        The floor frame; default: origin at the file's first POSI (see :func:`default_frame`).
        Without POSI and without a frame, landmarks and anchors cannot be placed and an
        InputError is raised only if they are needed (a file without POSI and without beacon
        locations reads fine).
    ble_locations : list of dict, optional
        Beacon table from :func:`read_ble_locations`; gives ``session.anchors``.

    Returns
    -------
    Session
        ``imu`` (ACCE + GYRO interpolated at ACCE times), ``wifi["wifi"]``, ``wifi["ble"]``,
        ``anchors`` (beacons with known location and floor), ``landmarks`` (POSI in the frame),
        ``meta`` with ``source`` (line counts, clock, frame), ``landmarks_floor``, ``wifi_aps``,
        ``ble_beacons``.

    Raises
    ------
    InputError
        Naming the file and line of a malformed line.
    """
    path = Path(path)
    text = _read_text(path)
    with gc_paused():  # the lines' fields: many objects, no cycle (gc_paused)
        rows, counts, header = _split_lines(text, path)
        return session_from_rows(rows, counts, header, path, frame, ble_locations)


def session_from_rows(rows: dict[str, _Rows], counts: dict[str, int], header: dict[str, str],
                      path: Path, frame: LocalFrame | None = None,
                      ble_locations: list[dict[str, Any]] | None = None) -> Session:
    """The :class:`~pocketnav.session.Session` of already split lines (``_split_lines``'s
    output): what :func:`read_getsensordata` does after splitting, and what the live tracker
    (:mod:`pocketnav.live`) runs on the lines received so far; ``path`` names the source."""
    repairs: dict[str, int] = {}
    clock: dict[str, Any] = {}
    meta = new_meta(name=path.stem)
    posi = _read_posi(rows, path)
    imu = _read_imu(rows, path, repairs, clock, None if posi is None else float(posi[0, 0]))
    wifi = _read_wifi(rows, path, repairs, meta)
    ble = _read_ble(rows, path)
    pressure = _read_pressure(rows, path, repairs, clock)
    orientation = _read_orientation(rows, path, repairs, clock)
    if frame is None and (posi is not None or ble_locations):
        if posi is not None:
            frame = LocalFrame(float(posi[0, 1]), float(posi[0, 2]), 0.0, "first POSI")
        else:
            b0 = ble_locations[0]  # type: ignore[index]
            frame = LocalFrame(b0["lat_deg"], b0["lon_deg"], 0.0, f"beacon {b0['ble_id']}")
    s = Session(meta=meta, path=path)
    s.imu = imu
    s.pressure = pressure
    s.orientation = orientation
    if wifi is not None:
        s.wifi["wifi"] = wifi
    if ble is not None:
        scan = np.arange(len(ble.t_s), dtype=np.int64)
        s.wifi["ble"] = WifiScans(ble.t_s, scan, ble.mac, ble.rss_dbm, "ble")
    beacons: dict[str, dict[str, Any]] = {}
    if ble is not None:
        for m, mi in ble.minor.items():
            beacons[m] = {"minor": mi, "ble_id": None}
    if ble_locations and frame is not None:
        by_minor = {mi: m for m, mi in (ble.minor.items() if ble is not None else [])}
        ids, xs, ys, fl = [], [], [], []
        for b in ble_locations:
            hit = re.fullmatch(r"BLE(\d+)", b["ble_id"])
            mac = by_minor.get(int(hit.group(1))) if hit else None
            if mac is None:
                continue
            x, y = frame.to_local(b["lat_deg"], b["lon_deg"])
            ids.append(mac)
            xs.append(float(x))
            ys.append(float(y))
            fl.append(b["floor"])
            beacons[mac]["ble_id"] = b["ble_id"]
        if ids:
            s.anchors = Anchors(np.array(ids), np.array(xs), np.array(ys), np.array(fl))
    if posi is not None and frame is not None:
        x, y = frame.to_local(posi[:, 1], posi[:, 2])
        s.landmarks = Landmarks(posi[:, 0], x, y)
        floors = posi[:, 3].astype(int).tolist()
        meta["landmarks_floor"] = floors
        meta["landmarks_building"] = posi[:, 4].astype(int).tolist()
        meta["landmarks_latlon_deg"] = posi[:, 1:3].tolist()
        meta["floor"] = floors[0] if len(set(floors)) == 1 else None
    skipped = {k: v for k, v in counts.items() if k not in READ_TYPES}
    meta["ble_beacons"] = beacons
    meta["devices"] = {"phone": {"model": header.get("Model"), "manufacturer":
                                 header.get("Manufacturer"),
                                 "imu_rate_hz_claimed": None}}
    meta["source"] = {
        "format": NAME,
        "file": str(path),
        "app_version": header.get("Version"),
        "line_counts": {k: v for k, v in sorted(counts.items()) if k != "%"},
        "read": {k: counts.get(k, 0) for k in READ_TYPES},
        "skipped": dict(sorted(skipped.items())),
        "unknown_types": sorted(k for k in counts if k not in READ_TYPES + SKIPPED_TYPES
                                and k != "%"),
        "clock": clock,
        "frame": None if frame is None else frame.to_dict(),
        "imu_alignment": "gyro linearly interpolated at accelerometer sensor times",
    }
    s.repairs = repairs
    return s


def read_getsensordata_file(path: str | Path) -> Session:
    """Read a logfile with its site files (see :func:`companions`): the registry's entry point."""
    path = Path(path)
    comp = companions(path)
    frame = frame_from_tie_points(comp["references"]) if "references" in comp else None
    locs = read_ble_locations(comp["ble_locations"]) if "ble_locations" in comp else None
    s = read_getsensordata(path, frame, locs)
    s.meta["source"]["site_files"] = {k: str(v) for k, v in comp.items()}
    return s


def sniff(path: str | Path) -> bool:
    """True for a text file whose first 4 kB look like a GetSensorData logfile.

    Either the file opens with the app's ``%`` header naming GetSensorData, or its first 20 data
    lines (after any ``%`` lines) all start with a known line type and ``;``.
    """
    path = Path(path)
    if not path.is_file():
        return False
    try:
        with path.open("rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    if b"\x00" in head:
        return False
    text = head.decode("latin-1")
    lines = [ln.strip() for ln in text.splitlines()[:-1] if ln.strip()]
    if lines and lines[0].startswith("%") and any(
            ln.startswith("%") and "GetSensorData" in ln for ln in lines[:5]):
        return True
    data = [ln for ln in lines if not ln.startswith("%")][:20]
    if not data:
        return False
    known = set(READ_TYPES + SKIPPED_TYPES)
    return all(len(ln) > 5 and ln[4] == ";" and ln[:4] in known for ln in data)


def _registry_entry() -> Any:
    from pocketnav.readers import Reader

    return Reader(NAME, sniff, read_getsensordata_file,
                  "GetSensorData logfile .txt: 'ACCE;AppTs;SensorTs;...' lines, '%' header")


READER = _registry_entry()
