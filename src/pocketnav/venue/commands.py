"""What ``pocketnav venue build`` and ``pocketnav track LOGFILE --venue`` run (the CLI only parses).

``venue build`` reads every recording (the ones that cannot be read are listed, not fatal while at
least one survey walk remains), learns the venue (:func:`pocketnav.venue.build.build_venue`) and
writes it atomically.

``track --venue`` writes the 2 Hz track as a self-describing CSV (``# pocketnav:`` header lines,
then ``t_s, x_m, y_m, floor, lat_deg, lon_deg, cov_xx_m2, cov_xy_m2, cov_yy_m2``) and, with
``--submission``, the competition's format: ``timestamp,longitude,latitude,floor,building`` per
line (timestamp in the logfile's AppTs seconds, 3 decimals; longitude/latitude in degrees, 9
decimals; needs the venue's georeference).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.csvio import atomic_write_text, file_sha256, format_table
from pocketnav.errors import InputError
from pocketnav.records import Trajectory
from pocketnav.venue.build import build_venue
from pocketnav.venue.io import documented_beacons, expand, read_recording, read_recordings
from pocketnav.venue.io import site as site_files
from pocketnav.venue.model import Venue
from pocketnav.venue.track import METHODS, track_walk
from pocketnav.venue.walk import prepare
from pocketnav.venue.walkable_learn import attach_walkable


def venue_build(paths: Sequence[Path], out: Path, references: Path | None = None,
                ble_locations: Path | None = None) -> tuple[Venue, list[dict[str, str]]]:
    """Build and write a venue; returns it and the recordings that could not be read."""
    recs = expand(paths)
    frame, locs, side = site_files(recs, references, ble_locations)
    read, failed = read_recordings(recs, frame, locs)
    if not read:
        raise InputError("venue build: no recording could be read (" +
                         "; ".join(f"{f['file']}: {f['error']}" for f in failed[:3]) + ")")
    walks = [prepare(s) for _, s in read]
    documented: dict[str, dict[str, Any]] = {}
    for _, s in read:
        documented.update(documented_beacons(s))
    info = [{"name": w.name, "file": str(p), "sha256": file_sha256(p),
             "n_landmarks": 0 if w.landmarks is None else len(w.landmarks),
             "floors": [] if w.landmarks_floor is None else sorted(set(w.landmarks_floor.tolist()))}
            for (p, _), w in zip(read, walks, strict=True)
            if w.landmarks is not None and len(w.landmarks) >= 2 and w.landmarks_floor is not None]
    v = build_venue(walks, frame, documented, survey_info=info)
    attach_walkable(v, walks)  # the pf method's corridor width and stairs, from the same survey
    v.config.update({"side_files": side, "unreadable": failed})
    v.notes += [f"{f['file']}: not read ({f['error']})" for f in failed]
    building = sorted({int(b) for _, s in read for b in s.meta.get("landmarks_building") or []})
    v.config["building"] = building[0] if len(building) == 1 else None
    v.save(out)
    return v, failed


def _latlon(venue: Venue, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    if venue.frame is None:
        return None
    lat, lon, _ = venue.frame.to_geodetic(xy[:, 0], xy[:, 1])
    return np.asarray(lat), np.asarray(lon)


def track_text(tr: Trajectory, venue: Venue, header: dict[str, Any]) -> str:
    """The CSV of a venue track (module docstring)."""
    cov = tr.cov_m2 if tr.cov_m2 is not None else np.full((len(tr), 2, 2), np.nan)
    cols: dict[str, np.ndarray] = {"t_s": tr.t_s, "x_m": tr.x_m, "y_m": tr.y_m,
                                   "floor": tr.extra["floor"].astype(np.int64)}
    ll = _latlon(venue, tr.xy_m)
    if ll is not None:
        cols["lat_deg"], cols["lon_deg"] = ll
    cols.update({"cov_xx_m2": cov[:, 0, 0], "cov_xy_m2": cov[:, 0, 1], "cov_yy_m2": cov[:, 1, 1]})
    head = "".join(f"# pocketnav: {k} = {json.dumps(v, sort_keys=True)}\n"
                   for k, v in header.items())
    return head + format_table(cols)


def submission_text(tr: Trajectory, venue: Venue) -> str:
    """The competition's submission lines (module docstring)."""
    ll = _latlon(venue, tr.xy_m)
    if ll is None:
        raise InputError("--submission needs a georeferenced venue (build it with the site's "
                         "references.csv, or from logfiles with POSI latitude/longitude)")
    b = venue.config.get("building")
    b = 0 if b is None else int(b)
    return "".join(f"{t:.3f},{lon:.9f},{lat:.9f},{int(f)},{b}\n"
                   for t, lat, lon, f in zip(tr.t_s, ll[0], ll[1], tr.extra["floor"], strict=True))


def track_with_venue(path: Path, venue_path: Path, method: str, out: Path,
                     submission: Path | None = None) -> tuple[Trajectory, list[str]]:
    """Track one recording in a venue and write the CSV (and the submission)."""
    if method not in METHODS:
        raise InputError(f"--method {method!r} is not a venue method; with --venue use one of "
                         f"{', '.join(METHODS)}")
    venue = Venue.load(venue_path)
    _, locs, _ = site_files([path])
    walk = prepare(read_recording(path, venue.frame, locs))
    tr = track_walk(walk, venue, method)
    header = {"version": __version__, "method": method, "input": str(path),
              "input_sha256": file_sha256(path), "venue": str(venue_path),
              "venue_sha256": file_sha256(venue_path), "notes": walk.notes,
              "placement": walk.carry, "steps": walk.step_counts()}
    atomic_write_text(out, track_text(tr, venue, header))
    if submission is not None:
        atomic_write_text(submission, submission_text(tr, venue))
    return tr, walk.notes
