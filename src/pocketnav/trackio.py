"""Writing tracks: self-describing CSV and GeoJSON.

Track CSV: comment lines starting with ``#`` (``# key: <JSON value>``: pocketnav version, method,
configuration, inputs, notes), then a headed table ``t_s,x_m,y_m[,cov_xx_m2,cov_xy_m2,cov_yy_m2]
[,v_mps][,heading_rad][,extra columns]`` in the floor frame. Written atomically.

GeoJSON (RFC 7946: WGS84 longitude/latitude, nothing else): one ``LineString`` feature of the
positions (epochs without a position are skipped) and the session's anchors as ``Point`` features.
It needs the session's georeference, a geodetic origin of the floor frame
(``meta["source"]["frame"]`` with ``lat0_deg``, ``lon0_deg`` and optionally ``h0_m``, see
``docs/format.md`` and :class:`pocketnav.geo.LocalFrame`; the GetSensorData reader sets it from
the logfile's positions). Without one, :func:`track_geojson` refuses and says why: floor metres
written as longitude/latitude would put the building in the Gulf of Guinea. The CSV is always in
metres.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.csvio import atomic_write_text, format_table
from pocketnav.errors import InputError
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


def require_georeference(session: Any) -> LocalFrame:
    """The session's georeference, or an :class:`InputError` saying why GeoJSON cannot be written."""
    frame = _frame_of(session) if session is not None else None
    if frame is None:
        raise InputError("GeoJSON needs the session's georeference (meta.json source.frame with "
                         "lat0_deg and lon0_deg, docs/format.md): it is WGS84 only (RFC 7946), and "
                         "this session's positions are floor-frame metres; the CSV has them",
                         getattr(session, "path", None))
    return frame


def track_geojson(track: Trajectory, session: Any = None, properties: dict[str, Any] | None = None,
                  ) -> dict[str, Any]:
    """GeoJSON FeatureCollection of a track (and the session's anchors); see the module docstring."""
    frame = require_georeference(session)
    ok = track.has_fix

    def coords(x: np.ndarray, y: np.ndarray) -> list[list[float]]:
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
    fc["properties"] = {"coordinates": "WGS84 lon/lat (RFC 7946)"}
    return fc


def write_track_geojson(path: str | Path, track: Trajectory, session: Any = None,
                        properties: dict[str, Any] | None = None) -> Path:
    p = Path(path)
    atomic_write_text(p, json.dumps(track_geojson(track, session, properties)) + "\n")
    return p
