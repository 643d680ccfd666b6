"""Writing tracks: self-describing CSV and GeoJSON.

Track CSV: comment lines starting with ``#`` (``# key: <JSON value>``: pocketnav version, method,
configuration, inputs, notes), then a headed table ``t_s,x_m,y_m[,cov_xx_m2,cov_xy_m2,cov_yy_m2]
[,v_mps][,heading_rad][,extra columns]`` in the floor frame. Written atomically.

GeoJSON: one ``LineString`` feature of the positions (epochs without a position are skipped) and the
session's anchors as ``Point`` features. When the session's metadata carries a geodetic floor frame
(``meta["source"]["frame"]`` with ``lat0_deg`` / ``lon0_deg``, see :class:`pocketnav.geo.LocalFrame`)
the coordinates are WGS84 longitude/latitude as RFC 7946 requires; otherwise they are the local floor
frame in metres and the collection says so in ``properties.coordinates`` (not RFC 7946: a viewer
must be told; a simulated building has no place on Earth).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.csvio import atomic_write_text, format_table
from pocketnav.geo import LocalFrame
from pocketnav.records import Trajectory


def track_csv_text(track: Trajectory, header: dict[str, Any]) -> str:
    """CSV text of a track with ``# key: value`` comment lines first."""
    lines = [f"# {k}: {json.dumps(v, default=str, sort_keys=True)}" for k, v in header.items()]
    return "\n".join(lines) + "\n" + format_table(track.to_columns())


def write_track_csv(path: str | Path, track: Trajectory, header: dict[str, Any]) -> Path:
    """Write :func:`track_csv_text` atomically; returns the path."""
    p = Path(path)
    atomic_write_text(p, track_csv_text(track, header))
    return p


def _frame_of(session: Any) -> LocalFrame | None:
    fr = (getattr(session, "meta", None) or {}).get("source") or {}
    fr = fr.get("frame") if isinstance(fr, dict) else None
    if isinstance(fr, dict) and "lat0_deg" in fr and "lon0_deg" in fr:
        return LocalFrame(float(fr["lat0_deg"]), float(fr["lon0_deg"]), float(fr.get("h0_m", 0.0)),
                          str(fr.get("origin", "")))
    return None


def track_geojson(track: Trajectory, session: Any = None, properties: dict[str, Any] | None = None,
                  ) -> dict[str, Any]:
    """GeoJSON FeatureCollection of a track (and the session's anchors); see the module docstring."""
    frame = _frame_of(session) if session is not None else None
    ok = track.has_fix

    def coords(x: np.ndarray, y: np.ndarray) -> list[list[float]]:
        if frame is None:
            return [[float(a), float(b)] for a, b in zip(x, y, strict=True)]
        lat, lon, _ = frame.to_geodetic(x, y)
        return [[float(a), float(b)] for a, b in zip(np.atleast_1d(lon), np.atleast_1d(lat), strict=True)]

    feats: list[dict[str, Any]] = [{
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": coords(track.x_m[ok], track.y_m[ok])},
        "properties": {"method": track.method, "t_s": track.t_s[ok].tolist(), **(properties or {})},
    }]
    anchors = getattr(session, "anchors", None)
    if anchors is not None:
        for i, c in enumerate(coords(anchors.x_m, anchors.y_m)):
            feats.append({"type": "Feature", "geometry": {"type": "Point", "coordinates": c},
                          "properties": {"anchor_id": str(anchors.anchor_id[i])}})
    fc: dict[str, Any] = {"type": "FeatureCollection", "features": feats}
    fc["properties"] = {"coordinates": "WGS84 lon/lat (RFC 7946)" if frame is not None else
                        "local floor frame x_m (east), y_m (north), metres: NOT WGS84"}
    return fc


def write_track_geojson(path: str | Path, track: Trajectory, session: Any = None,
                        properties: dict[str, Any] | None = None) -> Path:
    p = Path(path)
    atomic_write_text(p, json.dumps(track_geojson(track, session, properties)) + "\n")
    return p
