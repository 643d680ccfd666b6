"""Writing tracks: self-describing CSV and GeoJSON; reading an EKF configuration file.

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
from pocketnav.errors import ConfigError, InputError
from pocketnav.fusion.ekf import EkfConfig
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


def _frame_of(session: Any):  # noqa: ANN202 - LocalFrame | None
    fr = (getattr(session, "meta", None) or {}).get("source") or {}
    fr = fr.get("frame") if isinstance(fr, dict) else None
    if isinstance(fr, dict) and "lat0_deg" in fr and "lon0_deg" in fr:
        from pocketnav.geo import LocalFrame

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


def _read_config_json(p: Path) -> Any:
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError("EKF configuration file not found", p) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"malformed JSON ({exc.msg})", p, exc.lineno) from None


def load_ekf_configs(path: str | Path | None) -> tuple[EkfConfig, EkfConfig]:
    """The paper's EKF configuration and the heading-bias variant's, from a JSON file: an object
    of EkfConfig values (used for both), or a ``results.json`` / ``metrics.json`` whose ``config``
    block has ``ekf`` and optionally ``ekf_hb``. None -> the defaults."""
    if path is None:
        return EkfConfig(), EkfConfig()
    p = Path(path)
    d = _read_config_json(p)
    if isinstance(d, dict) and isinstance(d.get("config"), dict) and "ekf" in d["config"]:
        d = d["config"]  # a results.json / metrics.json: take its "config" block
    d_hb = None
    if isinstance(d, dict) and isinstance(d.get("ekf"), dict):
        d_hb = d.get("ekf_hb") if isinstance(d.get("ekf_hb"), dict) else None
        d = d["ekf"]
    if not isinstance(d, dict):
        raise InputError("expected a JSON object of EkfConfig values", p, 1)
    try:
        cfg = EkfConfig.from_dict(d)
        return cfg, (EkfConfig.from_dict(d_hb) if d_hb is not None else cfg)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None


def load_tc_config(path: str | Path | None) -> Any:
    """The tightly-coupled EKF's configuration (``TcEkfConfig``) from the ``config.ekf_tc`` block
    of a ``results.json`` / ``metrics.json`` / model file, or None when the file (or ``path``) has
    none (the caller then uses the model's, :func:`pocketnav.fusion.methods.tc_config_of`)."""
    if path is None:
        return None
    from pocketnav.fusion.ekf_tc import TcEkfConfig

    p = Path(path)
    d = _read_config_json(p)
    block = d.get("config") if isinstance(d, dict) else None
    tc = block.get("ekf_tc") if isinstance(block, dict) else None
    if not isinstance(tc, dict):
        return None
    try:
        return TcEkfConfig.from_dict(tc)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None


def ekf_config_source(ekf_config: str | Path | None, model: str | Path | None) -> Path | None:
    """Where the EKF configuration comes from: ``--ekf-config`` when given, else the model file
    when ``pocketnav calibrate`` tuned and stored one in it (``config.ekf``), else None (defaults)."""
    if ekf_config is not None:
        return Path(ekf_config)
    if model is None:
        return None
    try:
        d = json.loads(Path(model).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None  # the model loader reports unreadable files itself
    cfg = d.get("config") if isinstance(d, dict) else None
    return Path(model) if isinstance(cfg, dict) and isinstance(cfg.get("ekf"), dict) else None
