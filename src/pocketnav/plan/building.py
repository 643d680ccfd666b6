"""What the planner knows of a building: floors (outline, walls, walkable cells), transmitters,
receivers, walks and the PDR noise, read from a scenario TOML or a learnt venue file.

From a **scenario** (:mod:`pocketnav.sim`): the floor outline and walls with their losses, the
anchors (position, ``P0``, miss probability), the radio model (exponent, reference and minimum
distance, shadowing std and decorrelation distance) and the receivers' WiFi (offset, sensitivity,
fading, body loss and azimuth, miss probability) are the simulator's own records, used as they
are; the walks are the scenario's paths, walked at the walker's speed; the PDR noise is the
walker's step-model error and the phone IMU's gyro errors. The walkable area is the inside of the
outline minus the rooms marked out of bounds.

From a **venue** (:mod:`pocketnav.venue.model`): the transmitters with a fitted log-distance model
(``P0``, exponent, ``sigma_db`` per transmitter, the 1 m height offset of the fit); no walls (a
venue file has none) and no body loss or fading term (the fitted ``sigma_db`` holds every
deviation); one receiver, the phone, whose sensitivity is the weakest RSS of the survey's map. The
floors are those of the transmitters and corridors; the walkable area of a floor is within
``CORRIDOR_HALF_WIDTH_M`` of its surveyed corridors (the survey walks' straight segments).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.csvio import file_sha256
from pocketnav.errors import InputError
from pocketnav.sim.geometry import WALK_TOLERANCE_M, build_path, outside_distance_m

FloatArray = NDArray[np.float64]

CORRIDOR_HALF_WIDTH_M = 2.0
"""A venue's walkable area: this close to a surveyed corridor segment, m."""
VENUE_MARGIN_M = 5.0
"""A venue floor's grid extends this far beyond its corridors and transmitters, m."""


@dataclass(frozen=True)
class Receiver:
    """One receiver kind's WiFi (the simulator's :class:`pocketnav.sim.scenario.WifiDevice`)."""

    name: str
    offset_db: float
    sensitivity_dbm: float
    fading_sigma_db: float
    body_loss_db: float
    body_azimuth_deg: float
    miss_prob: float


@dataclass(frozen=True)
class Transmitters:
    """Transmitters: ids, floor, position, ``P0``, exponent, shadowing std and miss probability."""

    ids: tuple[str, ...]
    floor: NDArray[np.int64]
    xy_m: FloatArray
    p0_dbm: FloatArray
    exponent: FloatArray
    sigma_db: FloatArray
    miss_prob: FloatArray

    def __len__(self) -> int:
        return len(self.ids)

    def on(self, level: int) -> Transmitters:
        m = self.floor == level
        return Transmitters(tuple(i for i, k in zip(self.ids, m, strict=True) if k), self.floor[m],
                            self.xy_m[m], self.p0_dbm[m], self.exponent[m], self.sigma_db[m],
                            self.miss_prob[m])

    def plus(self, other: Transmitters) -> Transmitters:
        return Transmitters(self.ids + other.ids, np.r_[self.floor, other.floor],
                            np.vstack([self.xy_m, other.xy_m]), np.r_[self.p0_dbm, other.p0_dbm],
                            np.r_[self.exponent, other.exponent], np.r_[self.sigma_db, other.sigma_db],
                            np.r_[self.miss_prob, other.miss_prob])

    def to_dict(self) -> list[dict[str, Any]]:
        return [{"id": i, "floor": int(f), "x_m": round(float(p[0]), 3), "y_m": round(float(p[1]), 3),
                 "p0_dbm": float(a), "exponent": float(n), "sigma_db": float(s), "miss_prob": float(m)}
                for i, f, p, a, n, s, m in zip(self.ids, self.floor, self.xy_m, self.p0_dbm,
                                               self.exponent, self.sigma_db, self.miss_prob,
                                               strict=True)]


@dataclass(frozen=True)
class FloorPlan:
    """One floor: grid extent, outline (None for a venue), walls and the walkable test."""

    level: int
    bbox_m: tuple[float, float, float, float]
    outline_m: FloatArray | None
    segments_m: FloatArray
    segment_loss_db: FloatArray
    corridors: FloatArray  # (M, 4) segments x0, y0, x1, y1 of a venue's surveyed corridors
    out_of_bounds: tuple[tuple[float, float, float, float], ...] = ()

    def walkable(self, xy_m: FloatArray) -> NDArray[np.bool_]:
        """Which points are walkable (module docstring)."""
        p = np.asarray(xy_m, float).reshape(-1, 2)
        if self.outline_m is not None:
            ok = outside_distance_m(p, self.outline_m) <= 0.0
        else:
            ok = segment_distance_m(p, self.corridors) <= CORRIDOR_HALF_WIDTH_M
        return ok & ~self.excluded(p)

    def excluded(self, xy_m: FloatArray) -> NDArray[np.bool_]:
        """Inside a room marked out of bounds."""
        p = np.asarray(xy_m, float).reshape(-1, 2)
        out = np.zeros(len(p), bool)
        for x0, y0, x1, y1 in self.out_of_bounds:
            out |= (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1)
        return out


@dataclass(frozen=True)
class PlanWalk:
    """A walk the bound is computed along: positions and headings on the 1 s epoch grid."""

    name: str
    floor: int
    xy_m: FloatArray
    heading_rad: FloatArray


@dataclass(frozen=True)
class PdrNoise:
    """The PDR's errors the posterior bound uses (per 1 s epoch)."""

    along_m: float  # along-track displacement error std per epoch, m
    heading_rw_rad: float  # heading random walk per epoch (gyro noise), rad
    gyro_bias_radps: float  # prior std of the gyro's constant bias (heading drift rate), rad/s
    bias_rw_radps: float  # random walk of that bias per epoch, rad/s
    p0_xy_m: float  # prior std of the start position, m
    p0_heading_rad: float  # prior std of the start heading, rad
    cross_m: float = 0.0  # cross-track displacement error std per epoch (white heading noise), m


@dataclass(frozen=True)
class Building:
    """Everything the planner reads (module docstring)."""

    name: str
    kind: str  # "scenario" or "venue"
    source: str
    sha256: str
    floors: tuple[FloorPlan, ...]
    transmitters: Transmitters
    receivers: tuple[Receiver, ...]
    ref_distance_m: float
    min_distance_m: float
    height_m: float
    decorrelation_m: float
    walks: tuple[PlanWalk, ...]
    pdr: PdrNoise
    speed_mps: float
    used: tuple[str, ...] = field(default=())

    def floor(self, level: int) -> FloorPlan:
        for f in self.floors:
            if f.level == level:
                return f
        raise InputError(f"{self.source}: no floor {level} (floors {[f.level for f in self.floors]})")

    def receiver_set(self, names: tuple[str, ...]) -> tuple[Receiver, ...]:
        have = {r.name: r for r in self.receivers}
        bad = [n for n in names if n not in have]
        if bad or not 1 <= len(names) <= 2:
            raise InputError(f"{self.source}: receivers {list(names)} not available (it has "
                             f"{sorted(have)}; give one or two)")
        return tuple(have[n] for n in names)


def segment_distance_m(p: FloatArray, seg: FloatArray) -> FloatArray:
    """Distance of each point to the nearest of the segments ``(M, 4)`` (inf without any), m."""
    if len(seg) == 0:
        return np.full(len(p), np.inf)
    a, b = seg[None, :, 0:2], seg[None, :, 2:4]
    d = b - a
    t = np.clip(np.sum((p[:, None, :] - a) * d, axis=2) / np.maximum(np.sum(d * d, axis=2), 1e-12),
                0.0, 1.0)
    q = a + t[..., None] * d
    return np.asarray(np.min(np.hypot(p[:, None, 0] - q[..., 0], p[:, None, 1] - q[..., 1]), axis=1))


def walk_epochs(waypoints_m: FloatArray, turn_radius_m: float, speed_mps: float
                ) -> tuple[FloatArray, FloatArray]:
    """Positions and headings every 1 s along a walk (the simulator's path with round turns)."""
    geom = build_path(np.asarray(waypoints_m, float), turn_radius_m)
    s = np.arange(0.0, geom.length_m, speed_mps)
    x, y, h = geom.at(s)
    return np.column_stack([x, y]), h


def _check_inside(source: str, tx: Transmitters, floors: tuple[FloorPlan, ...]) -> None:
    for f in floors:
        if f.outline_m is None:
            continue
        on = np.flatnonzero(tx.floor == f.level)
        d = outside_distance_m(tx.xy_m[on], f.outline_m) if len(on) else np.zeros(0)
        bad = on[d > WALK_TOLERANCE_M]
        if len(bad):
            i = int(bad[0])
            raise InputError(f"transmitter {tx.ids[i]!r} at ({tx.xy_m[i, 0]:g}, {tx.xy_m[i, 1]:g}) m is "
                             f"{float(d[on == i][0]):.1f} m outside the building's outline (the planner "
                             "maps one building: a transmitter must be inside its outline)", source)


def from_scenario(scenario: Any, out_of_bounds: tuple[tuple[float, float, float, float], ...] = ()
                  ) -> Building:
    """The planner's view of a :class:`pocketnav.sim.Scenario` (module docstring)."""
    fl, rm, w = scenario.floor, scenario.radio, scenario.walker
    src = str(scenario.source_path) if scenario.source_path is not None else scenario.name
    floor = FloorPlan(0, fl.bbox_m, np.array(fl.outline_m, float), fl.segments_m, fl.segment_loss_db,
                      np.zeros((0, 4)), tuple(out_of_bounds))
    k = len(scenario.anchors)
    tx = Transmitters(tuple(scenario.anchor_ids), np.zeros(k, np.int64), scenario.anchor_xy_m,
                      np.array([a.p0_dbm for a in scenario.anchors], float), np.full(k, rm.exponent),
                      np.full(k, rm.shadowing_sigma_db),
                      np.array([a.miss_prob for a in scenario.anchors], float))
    rx = tuple(Receiver(name, d.wifi.offset_db, d.wifi.sensitivity_dbm, d.wifi.fading_sigma_db,
                        d.wifi.body_loss_db, d.wifi.body_azimuth_deg, d.wifi.miss_prob)
               for name, d in scenario.devices.items() if d.wifi.enabled)
    walks = []
    for p in scenario.paths:
        xy, h = walk_epochs(p.xy_m, w.turn_radius_m, p.speed_mps or w.speed_mps)
        walks.append(PlanWalk(p.name, 0, xy, h))
    imu = scenario.devices["phone"].imu
    steps_per_s = w.speed_mps / max(w.step_length_m, 1e-3)
    pdr = PdrNoise(
        along_m=float(w.step_model_sigma_m * np.sqrt(steps_per_s)),
        heading_rw_rad=float(np.radians(imu.gyro_noise_dps_rthz)) if imu else 1e-3,
        gyro_bias_radps=float(np.radians(imu.gyro_turn_on_bias_dps)) if imu else 1e-3,
        bias_rw_radps=float(np.radians(imu.gyro_bias_instability_dph / 3600.0)) if imu else 1e-5,
        p0_xy_m=0.5, p0_heading_rad=0.05)
    b = Building(scenario.name, "scenario", src, scenario.sha256, (floor,), tx, rx,
                 rm.ref_distance_m, rm.min_distance_m, 0.0, rm.shadowing_decorrelation_m,
                 tuple(walks), pdr, w.speed_mps,
                 ("outline", "walls and their losses", "anchors (position, P0, miss probability)",
                  "radio model (exponent, shadowing std, decorrelation)",
                  "receivers' WiFi (offset, sensitivity, fading, body loss, miss probability)",
                  "walks (paths at the walker's speed)", "PDR noise (step model, gyro errors)"))
    _check_inside(src, tx, b.floors)
    _check_walkable(b)
    return b


def from_venue(venue: Any, path: str | Path,
               out_of_bounds: tuple[tuple[float, float, float, float], ...] = ()) -> Building:
    """The planner's view of a learnt :class:`pocketnav.venue.model.Venue` (module docstring)."""
    from pocketnav.venue.transmitters import HEIGHT_M

    src = str(path)
    ent = sorted((k, e) for k, e in venue.transmitters.items() if "exponent" in e)
    if not ent:
        raise InputError("the venue has no transmitter with a fitted log-distance model", src)
    k = len(ent)
    tx = Transmitters(tuple(i for i, _ in ent), np.array([int(e["floor"]) for _, e in ent], np.int64),
                      np.array([[e["x_m"], e["y_m"]] for _, e in ent], float),
                      np.array([e["p0_dbm"] for _, e in ent], float),
                      np.array([e["exponent"] for _, e in ent], float),
                      np.array([max(float(e["sigma_db"]), 1.0) for _, e in ent], float), np.zeros(k))
    cor = np.asarray(venue.corridors, float).reshape(-1, 5)
    cfl = np.asarray(venue.corridor_floor, np.int64)
    seg = np.column_stack([cor[:, 0:2], cor[:, 0:2] + cor[:, 2:4] * cor[:, 4:5]])
    floors = []
    for lv in sorted(set(cfl.tolist())):  # a floor without surveyed corridors has no walkable area
        s = seg[cfl == lv]
        pts = np.vstack([s[:, 0:2], s[:, 2:4], tx.xy_m[tx.floor == lv]])
        lo, hi = pts.min(axis=0) - VENUE_MARGIN_M, pts.max(axis=0) + VENUE_MARGIN_M
        floors.append(FloorPlan(lv, (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])), None,
                                np.zeros((0, 4)), np.zeros(0), s, tuple(out_of_bounds)))
    if not floors:
        raise InputError("the venue has no surveyed corridor, so no walkable area to map", src)
    fp = venue.fingerprints
    sens = float(np.nanmin(fp.rss_dbm)) if fp is not None and np.isfinite(fp.rss_dbm).any() else -95.0
    rx = (Receiver("phone", 0.0, sens, 0.0, 0.0, 0.0, 0.0),)
    spread = float(venue.heading_spread_rad) if np.isfinite(venue.heading_spread_rad) else 0.1
    pdr = PdrNoise(along_m=0.05, heading_rw_rad=0.01, gyro_bias_radps=float(np.radians(0.05)),
                   bias_rw_radps=float(np.radians(10.0 / 3600.0)), p0_xy_m=1.0,
                   p0_heading_rad=max(spread, 0.02))
    sha = file_sha256(path) if Path(path).is_file() else ""
    b = Building(Path(path).stem, "venue", src, sha, tuple(floors), tx, rx, 1.0, 0.5, HEIGHT_M, 4.0,
                 (), pdr, 1.2,
                 ("transmitters with a fitted log-distance model (P0, exponent, sigma_db, floor)",
                  "surveyed corridors as the walkable area (within "
                  f"{CORRIDOR_HALF_WIDTH_M:g} m)", "no walls (a venue file has none)",
                  "one receiver (phone); its sensitivity = the weakest RSS of the survey map"))
    _check_walkable(b)
    return b


def _check_walkable(b: Building) -> None:
    for f in b.floors:
        x0, y0, x1, y1 = f.bbox_m
        xs, ys = np.meshgrid(np.linspace(x0, x1, 41), np.linspace(y0, y1, 41))
        if not f.walkable(np.column_stack([xs.ravel(), ys.ravel()])).any():
            raise InputError(f"floor {f.level} has no walkable area (outline minus the rooms "
                             "marked out of bounds is empty)", b.source)
