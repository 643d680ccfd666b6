"""Finding and reading a venue's recordings and side files.

Inputs are GetSensorData logfiles, session folders, or folders holding either (searched
recursively, sorted). Side files are found beside the recordings when present, or given:

``references.csv``
    Map tie points; point 9999 is the floor frame's origin. Without it the frame's origin is the
    first landmark of the first survey walk, and every other recording is read in that same frame.
``BLE_Locations.csv``
    The documented beacons (id, latitude, longitude, floor): priors of the venue's transmitter
    table, checked against the data (:func:`pocketnav.venue.build.transmitter_table`).

A recording that cannot be read is reported with its reason; the others are still read
(:func:`read_recordings` returns both).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pocketnav.errors import InputError, PocketnavError
from pocketnav.geo import LocalFrame
from pocketnav.readers.getsensordata import default_frame, read_getsensordata, sniff
from pocketnav.readers.getsensordata_site import frame_from_tie_points, read_ble_locations
from pocketnav.session import Session, read_session

SIDE_FILES = ("references.csv", "BLE_Locations.csv")


def expand(paths: Sequence[str | Path]) -> list[Path]:
    """Recordings named by ``paths``: logfiles, session folders, and those found in folders."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir() and (p / "meta.json").is_file():
            out.append(p)
        elif p.is_dir():
            found = sorted({q.parent for q in p.rglob("meta.json")} |
                           {q for q in p.rglob("*.txt") if q.name != "ZZ_README.txt" and sniff(q)})
            if not found:
                raise InputError("folder holds no GetSensorData logfile and no session folder", p)
            out += found
        elif p.is_file():
            out.append(p)
        else:
            raise InputError("no such file or folder", p)
    return sorted(dict.fromkeys(out))


def find_side_file(name: str, recordings: Sequence[Path]) -> Path | None:
    """``name`` beside the first recording or in up to two folders above it."""
    if not recordings:
        return None
    d = recordings[0] if recordings[0].is_dir() else recordings[0].parent
    for q in (d, d.parent, d.parent.parent):
        if (q / name).is_file():
            return q / name
    return None


def site(recordings: Sequence[Path], references: Path | None = None,
         ble_locations: Path | None = None) -> tuple[LocalFrame | None, list[dict[str, Any]] | None,
                                                     dict[str, str | None]]:
    """The frame and documented beacons of a set of recordings, and where they came from."""
    ref = references or find_side_file("references.csv", recordings)
    ble = ble_locations or find_side_file("BLE_Locations.csv", recordings)
    frame = frame_from_tie_points(ref) if ref is not None else None
    if frame is None:
        for r in recordings:
            if r.is_file():
                try:
                    frame = default_frame(r)
                    break
                except PocketnavError:
                    continue
    locs = read_ble_locations(ble) if ble is not None else None
    return frame, locs, {"references": None if ref is None else str(ref),
                         "ble_locations": None if ble is None else str(ble)}


def read_recording(path: Path, frame: LocalFrame | None,
                   ble_locations: list[dict[str, Any]] | None) -> Session:
    """One recording in the venue's frame; a session folder without its exact truth, which no
    venue step uses (scored by its landmarks)."""
    if path.is_dir():
        return read_session(path, truth=False)
    s = read_getsensordata(path, frame, ble_locations)
    s.meta["name"] = path.stem
    return s


def read_recordings(paths: Sequence[Path], frame: LocalFrame | None,
                    ble_locations: list[dict[str, Any]] | None
                    ) -> tuple[list[tuple[Path, Session]], list[dict[str, str]]]:
    """Read every recording; the ones that fail are returned as ``{"file", "error"}``."""
    ok, failed = [], []
    for p in paths:
        try:
            ok.append((p, read_recording(p, frame, ble_locations)))
        except PocketnavError as exc:
            failed.append({"file": str(p), "error": str(exc)})
    return ok, failed


def documented_beacons(session: Session) -> dict[str, dict[str, Any]]:
    """The session's documented anchors as venue transmitter ids (``ble:<id>``)."""
    a = session.anchors
    if a is None:
        return {}
    fl = a.floor if a.floor is not None else [0] * len(a)
    return {f"ble:{i}": {"x_m": float(x), "y_m": float(y), "floor": int(f)}
            for i, x, y, f in zip(a.anchor_id, a.x_m, a.y_m, fl, strict=True)}
