"""The venue file: what pocketnav learnt about a building from its survey walks.

``venue.json`` (format ``pocketnav-venue``, version 1) holds:

``frame``
    The floor frame's georeference (ENU tangent plane: origin latitude/longitude), when known: tracks are
    then also written in WGS84.
``floors``
    ``levels_hpa``: the pressure of each floor relative to the highest surveyed floor (hPa, larger =
    lower), from the barometer at the landmark presses of walks that change floor; ``source``.
``pdr``
    ``weinberg_k`` (the step-length constant), ``heading_offset_rad`` (walking direction = the
    phone's yaw + offset) with its spread over the survey's straight segments, ``per_device``
    (the step-length constant per phone model with enough survey walks: a phone is often walked by
    one person), ``stair_factor`` (a stair step's horizontal length over a level step's of the same
    Weinberg factor, fitted on the survey's floor-changing segments; 1 in a venue file without it),
    ``heading_tau_s`` (the time constant of the step heading's complementary blend of the yaw with
    the gyro, :func:`pocketnav.imu.handheld.complementary_heading`, chosen by the leave-route-out;
    0 = the yaw alone, also in a venue file without it), ``heading_gyro_dps`` (when > 0 the step
    heading is the gyroscope's, anchored at the yaw, with a drift faster than this many deg/s
    taken for the gyro's bias, :func:`pocketnav.imu.handheld.gyro_heading`, chosen by the
    leave-route-out; 0, also in a venue file without it, = the yaw or its blend),
    ``heading_arbiter_steps`` (with the gyro heading: the half-life, in straight steps, of the
    building-direction arbiter between the gyro heading with its hand-over to the yaw and without
    it, :func:`pocketnav.venue.steps.arbitrate_heading`; 0, also in a venue file without it, =
    the hand-over alone) and ``directions_rad`` (the directions the building's corridors run
    along, modulo 180 degrees).
``fingerprint``
    The map, stored sparse: per row the columns heard (``heard``) and their RSS (``rss_dbm``, dBm)
    with the receivers' windows, the reference position and floor where it was measured; the
    transmitter columns; ``k`` and the windows.
``corridors``
    The straight segments between consecutive landmarks of the survey walks (``[a_x, a_y, u_x,
    u_y, length, floor]``: start, unit direction, length, floor), the walkable space the filter's
    corridor measurement matches to (:mod:`pocketnav.fusion.venue_ekf`).
``transmitters``
    Per transmitter: floor and position (an RSS-weighted centroid of where it was heard strongest)
    with its spread, or the documented position of a beacon with the distance to that estimate.
``filter``
    The chosen settings of the fused filter (:class:`pocketnav.fusion.venue_ekf.VenueEkfParams`;
    null = infinite, e.g. a fix sigma that switches the radio off)
    and ``cv``: how they were chosen (leave-route-out over the survey walks).
``survey``
    Every survey walk: file, SHA-256, route, landmarks, floors; plus version and the build's config.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav import __version__
from pocketnav.configdict import is_real
from pocketnav.csvio import atomic_write_text, read_json
from pocketnav.errors import InputError
from pocketnav.fusion.venue_ekf import VenueEkfParams
from pocketnav.geo import LocalFrame
from pocketnav.rss.fingerprint import FingerprintMap

FloatArray = NDArray[np.float64]

FORMAT_NAME = "pocketnav-venue"
FORMAT_VERSION = 1


@dataclass
class Fingerprints:
    """The fingerprint map of a venue (module docstring)."""

    rss_dbm: FloatArray
    xy_m: FloatArray
    floor: NDArray[np.int64]
    transmitters: list[str]
    windows_s: dict[str, float]
    k: int
    _maps: dict[int | None, FingerprintMap] | None = field(default=None, init=False, repr=False,
                                                          compare=False)

    def maps(self) -> dict[int | None, FingerprintMap]:
        """One fitted map per floor, and ``None``: all floors together (fitted on the first call;
        ``dataclasses.replace`` gives a new map set, e.g. for another ``k``)."""
        if self._maps is not None:
            return self._maps
        out: dict[int | None, FingerprintMap] = {}
        for f in [None, *sorted(set(self.floor.tolist()))]:
            m = np.ones(len(self.floor), bool) if f is None else self.floor == f
            rss = self.rss_dbm[m]
            heard = np.isfinite(rss).any(axis=0)
            keep = np.isfinite(rss[:, heard]).any(axis=1)
            if heard.any() and keep.any():
                out[f] = FingerprintMap(k=self.k).fit(
                    rss[:, heard][keep], self.xy_m[m][keep], self.floor[m][keep],
                    [t for t, h in zip(self.transmitters, heard, strict=True) if h])
        self._maps = out
        return out


def _dense(heard: list[list[int]], rss: list[list[float]], n_tx: int) -> FloatArray:
    """The (rows, transmitters) RSS matrix of the file's sparse rows (NaN = not heard)."""
    if len(heard) != len(rss):
        raise ValueError("fingerprint.heard and fingerprint.rss_dbm differ in length")
    out = np.full((len(heard), n_tx), np.nan)
    for i, (cols, vals) in enumerate(zip(heard, rss, strict=True)):
        if len(cols) != len(vals) or any(not 0 <= int(c) < n_tx for c in cols):
            raise ValueError(f"fingerprint row {i}: columns and values disagree")
        out[i, np.asarray(cols, dtype=np.int64)] = np.asarray(vals, dtype=float)
    return out


def _filter_params(d: dict[str, Any]) -> VenueEkfParams:
    """The venue file's ``filter`` block: each value a number, or null for infinite (a gate or
    sigma switched off); a boolean or a string is refused (ValueError naming the key), not
    converted."""
    out = {}
    for k, v in d.items():
        if v is not None and not is_real(v):
            raise ValueError(f"filter.{k}: expected a number or null, got {v!r}")
        out[k] = float("inf") if v is None else float(v)
    return VenueEkfParams(**out)


@dataclass
class Venue:
    """A venue (module docstring)."""

    frame: LocalFrame | None
    levels_hpa: dict[int, float]
    levels_source: str
    weinberg_k: float
    heading_offset_rad: float
    heading_spread_rad: float
    directions_rad: list[float]
    fingerprints: Fingerprints | None
    params: VenueEkfParams
    corridors: FloatArray = field(default_factory=lambda: np.zeros((0, 5)))
    corridor_floor: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    per_device: dict[str, dict[str, float]] = field(default_factory=dict)
    stair_factor: float = 1.0
    heading_tau_s: float = 0.0
    heading_gyro_dps: float = 0.0
    transmitters: dict[str, dict[str, Any]] = field(default_factory=dict)
    cv: dict[str, Any] = field(default_factory=dict)
    survey: list[dict[str, Any]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    config: dict[str, Any] = field(default_factory=dict)
    heading_arbiter_steps: float = 0.0

    def pdr_for(self, device: str | None) -> tuple[float, float]:
        """``(weinberg_k, heading_offset_rad)`` of a phone model: its own step-length constant
        when the survey had enough of its walks, else the venue's; the venue's heading offset (a
        per-phone offset was measured worse, docs/real_venue.md)."""
        d = self.per_device.get(device or "")
        return (self.weinberg_k if d is None else d["weinberg_k"]), self.heading_offset_rad

    def floor_of(self, p_hpa: FloatArray, p0_hpa: float, floor0: int) -> NDArray[np.int64]:
        """Floor at pressures ``p_hpa`` of a walk that was at ``p0_hpa`` on ``floor0``: the floor
        whose level is nearest to ``level(floor0) + p - p0`` (the start floor when it has no level
        or the venue only one floor)."""
        p = np.asarray(p_hpa, dtype=float)
        if floor0 not in self.levels_hpa or len(self.levels_hpa) < 2:
            return np.full(len(p), floor0, dtype=np.int64)
        fl = np.array(sorted(self.levels_hpa))
        lv = np.array([self.levels_hpa[int(f)] for f in fl])
        rel = self.levels_hpa[floor0] + (p - p0_hpa)
        return np.asarray(fl[np.abs(rel[:, None] - lv[None, :]).argmin(axis=1)], dtype=np.int64)

    # ------------------------------------------------------------------------------------ I/O
    def to_dict(self) -> dict[str, Any]:
        fp = self.fingerprints
        return {
            "format": FORMAT_NAME, "version": FORMAT_VERSION, "pocketnav_version": __version__,
            "frame": None if self.frame is None else self.frame.to_dict(),
            "floors": {"levels_hpa": {str(k): v for k, v in sorted(self.levels_hpa.items())},
                       "source": self.levels_source},
            "pdr": {"weinberg_k": self.weinberg_k, "heading_offset_rad": self.heading_offset_rad,
                    "heading_spread_rad": self.heading_spread_rad,
                    "directions_rad": self.directions_rad, "per_device": self.per_device,
                    "stair_factor": self.stair_factor, "heading_tau_s": self.heading_tau_s,
                    "heading_gyro_dps": self.heading_gyro_dps,
                    "heading_arbiter_steps": self.heading_arbiter_steps},
            "fingerprint": None if fp is None else {
                "k": fp.k, "windows_s": fp.windows_s, "transmitters": fp.transmitters,
                "heard": [np.flatnonzero(np.isfinite(row)).tolist() for row in fp.rss_dbm],
                "rss_dbm": [[round(float(v), 2) for v in row[np.isfinite(row)]]
                            for row in fp.rss_dbm],
                "xy_m": [[round(float(a), 3), round(float(b), 3)] for a, b in fp.xy_m],
                "floor": [int(f) for f in fp.floor]},
            "corridors": [[round(float(v), 3) for v in row] + [int(f)]
                          for row, f in zip(self.corridors, self.corridor_floor, strict=True)],
            "transmitters": self.transmitters,
            "filter": {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
                       for k, v in asdict(self.params).items()}, "cv": self.cv, "survey": self.survey,
            "notes": self.notes, "config": self.config,
        }

    def save(self, path: str | Path) -> None:
        """Write atomically (a half-written venue is never left behind)."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")

    @classmethod
    def from_dict(cls, d: dict[str, Any], path: str | Path | None = None) -> Venue:
        if not isinstance(d, dict) or d.get("format") != FORMAT_NAME:
            raise InputError(f"not a venue file (expected \"format\": \"{FORMAT_NAME}\")", path)
        if d.get("version") != FORMAT_VERSION:
            raise InputError(f"venue format version {d.get('version')!r}; this pocketnav reads "
                             f"version {FORMAT_VERSION}", path)
        try:
            fr = d["frame"]
            frame = None if fr is None else LocalFrame(float(fr["lat0_deg"]),
                                                       float(fr["lon0_deg"]),
                                                       float(fr.get("h0_m", 0.0)),
                                                       str(fr.get("origin", "")))
            f = d["fingerprint"]
            fp = None if f is None else Fingerprints(
                _dense(f["heard"], f["rss_dbm"], len(f["transmitters"])),
                np.array(f["xy_m"], dtype=float).reshape(-1, 2),
                np.array(f["floor"], dtype=np.int64), [str(t) for t in f["transmitters"]],
                {str(k): float(v) for k, v in f["windows_s"].items()}, int(f["k"]))
            pdr = d["pdr"]
            return cls(frame, {int(k): float(v) for k, v in d["floors"]["levels_hpa"].items()},
                       str(d["floors"]["source"]), float(pdr["weinberg_k"]),
                       float(pdr["heading_offset_rad"]), float(pdr["heading_spread_rad"]),
                       [float(a) for a in pdr["directions_rad"]], fp, _filter_params(d["filter"]),
                       np.array([r[:5] for r in d["corridors"]], dtype=float).reshape(-1, 5),
                       np.array([r[5] for r in d["corridors"]], dtype=np.int64),
                       {str(k): {kk: float(vv) for kk, vv in v.items()}
                        for k, v in pdr.get("per_device", {}).items()},
                       float(pdr.get("stair_factor", 1.0)), float(pdr.get("heading_tau_s", 0.0)),
                       float(pdr.get("heading_gyro_dps", 0.0)),
                       dict(d.get("transmitters", {})), dict(d.get("cv", {})),
                       list(d.get("survey", [])), list(d.get("notes", [])),
                       dict(d.get("config", {})),
                       heading_arbiter_steps=float(pdr.get("heading_arbiter_steps", 0.0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"venue file is incomplete or malformed ({type(exc).__name__}: "
                             f"{exc})", path) from None

    @classmethod
    def load(cls, path: str | Path) -> Venue:
        p = Path(path)
        return cls.from_dict(read_json(p, "a venue JSON file"), p)
