"""The site files that come with GetSensorData logfiles (IPIN competitions): beacons and tie points.

``BLE_Locations.csv``
    ``bleID,Lat,Lon,floor``: one row per deployed iBeacon (:func:`read_ble_locations`).
``references.csv``
    ``pointID,Lat,Lon``: map tie points; point 9999, when present, is the site's frame origin
    (:func:`read_tie_points`, :func:`frame_from_tie_points`).

Both sit next to the logfiles or one folder up (:func:`companions`). Text is UTF-8 (with or without
a byte-order mark), else Latin-1 (:func:`decode_text`, shared with the logfile reader
:mod:`pocketnav.readers.getsensordata`).
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from pocketnav.errors import InputError
from pocketnav.geo import LocalFrame


def decode_text(raw: bytes) -> str:
    """UTF-8 (a leading byte-order mark dropped), else Latin-1 (every byte decodes)."""
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        # SSIDs and header comments may be Latin-1 (the IPIN README is); every byte decodes.
        return raw.decode("latin-1")


def _csv_rows(path: Path, want: list[str]) -> Iterator[tuple[int, list[str]]]:
    """``(line, fields)`` of every non-blank row of a small CSV whose header starts with ``want``
    and whose rows have ``len(want)`` fields (InputError naming the file and line otherwise)."""
    try:
        text = decode_text(path.read_bytes())
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path) from None
    rd = csv.reader(text.splitlines())
    header = next(rd, None)
    n = len(want)
    if header is None or [h.strip() for h in header][:n] != want:
        raise InputError(f"expected the header {','.join(want)}, found {header}", path, 1)
    for ln, row in enumerate(rd, start=2):
        if not row or not "".join(row).strip():
            continue
        if len(row) != n:
            raise InputError(f"expected {n} comma-separated fields, found {len(row)}", path, ln)
        yield ln, row


def read_ble_locations(path: str | Path) -> list[dict[str, Any]]:
    """Read a ``BLE_Locations.csv`` (``bleID,Lat,Lon,floor``) into dicts.

    Returns
    -------
    list of dict
        ``{"ble_id", "lat_deg", "lon_deg", "floor", "line"}`` per beacon.
    """
    path = Path(path)
    out = []
    for ln, row in _csv_rows(path, ["bleID", "Lat", "Lon", "floor"]):
        try:
            lat, lon, fl = float(row[1]), float(row[2]), int(row[3])
        except ValueError:
            raise InputError("expected numbers Lat, Lon and an integer floor", path, ln) from None
        out.append({"ble_id": row[0].strip(), "lat_deg": lat, "lon_deg": lon, "floor": fl,
                    "line": ln})
    return out


def read_tie_points(path: str | Path) -> list[dict[str, Any]]:
    """Read a ``references.csv`` of map tie points (``pointID,Lat,Lon``)."""
    path = Path(path)
    out = []
    for ln, row in _csv_rows(path, ["pointID", "Lat", "Lon"]):
        try:
            out.append({"point_id": row[0].strip(), "lat_deg": float(row[1]),
                        "lon_deg": float(row[2]), "line": ln})
        except ValueError:
            raise InputError("expected numbers Lat, Lon", path, ln) from None
    if not out:
        raise InputError("no tie points", path, 2)
    return out


def frame_from_tie_points(path: str | Path) -> LocalFrame:
    """The site frame: origin at tie point 9999 if present, else the file's first point."""
    pts = read_tie_points(path)
    p = next((q for q in pts if q["point_id"] == "9999"), pts[0])
    return LocalFrame(p["lat_deg"], p["lon_deg"], 0.0, f"{Path(path).name} point {p['point_id']}")


def companions(path: str | Path) -> dict[str, Path]:
    """Site files next to a logfile or one folder up: ``ble_locations``, ``references``."""
    path = Path(path)
    out: dict[str, Path] = {}
    for d in (path.parent, path.parent.parent):
        for key, name in (("ble_locations", "BLE_Locations.csv"), ("references", "references.csv")):
            if key not in out and (d / name).is_file():
                out[key] = d / name
    return out
