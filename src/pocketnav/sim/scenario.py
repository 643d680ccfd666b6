"""Scenario files: a building, its network, the devices, the walker and the walks (TOML).

A scenario is a plain TOML file (schema in ``docs/scenarios.md``, generated from the tables in this
module by :func:`schema_markdown`, so the documentation cannot drift from the code). Loading
validates every key: an unknown key, a wrong type or a value out of range raises
:class:`~pocketnav.errors.ConfigError` naming the key (``walker.speed_mps``, ``paths[2].waypoints``,
...) and the file.

Everything is stored in frozen dataclasses (:mod:`pocketnav.sim.scenario_types`, re-exported
here); angles and rates are given in degrees in the file (``_deg``, ``_dps``) and converted to
radians by the code that uses them.
"""

from __future__ import annotations

import hashlib
import math
import re
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.errors import ConfigError
from pocketnav.sim.scenario_types import (
    Anchor,
    Device,
    Floor,
    ImuModel,
    RadioModel,
    Scenario,
    Walk,
    Walker,
    Wall,
    WifiDevice,
)

__all__ = ["PLACEMENTS", "MAX_TURN_DEG", "Spec", "SCENARIO_KEYS", "FLOOR_KEYS", "WALL_KEYS",
           "RADIO_KEYS", "ANCHOR_KEYS", "WIFI_KEYS", "IMU_KEYS", "WALKER_KEYS", "PATH_KEYS",
           "parse_scenario", "load_scenario", "schema_markdown",
           # the records, re-exported from pocketnav.sim.scenario_types
           "Wall", "Floor", "Anchor", "RadioModel", "WifiDevice", "ImuModel", "Device", "Walker",
           "Walk", "Scenario"]

PLACEMENTS = ("front", "back", "front_inv", "back_inv")
"""Pocket placements (as in the sp_sw_har dataset): front / back trouser pocket, screen facing out,
phone top up; ``_inv``: upside down."""

MAX_TURN_DEG = 180.0
"""Largest direction change at a waypoint: any turn up to a turn-around is allowed; turns sharper
than :data:`pocketnav.sim.geometry.MAX_FILLET_DEG` are walked as two half turns."""


@dataclass(frozen=True)
class Spec:
    """One scalar key of the schema: default, unit, bounds and meaning."""

    default: Any
    unit: str
    doc: str
    lo: float | None = None
    hi: float | None = None
    kind: type = float

    @property
    def range_text(self) -> str:
        """The bounds as the schema tables print them (``[lo, hi]``, a side left empty when
        open; empty without bounds)."""
        if self.lo is None and self.hi is None:
            return ""
        return f"[{'' if self.lo is None else f'{self.lo:g}'}, {'' if self.hi is None else f'{self.hi:g}'}]"


def _s(default: Any, unit: str, doc: str, lo: float | None = None, hi: float | None = None,
       kind: type = float) -> Spec:
    return Spec(default, unit, doc, lo, hi, kind)


# --------------------------------------------------------------------------------- key tables

SCENARIO_KEYS: dict[str, Spec] = {
    "name": _s(None, "", "Scenario name (recorded in each session's meta.json).", kind=str),
    "description": _s("", "", "Free text.", kind=str),
    "seed": _s(0, "", "Default seed of every random draw (``simulate(seed=None)``).", 0, None, int),
    "latitude_deg": _s(0.0, "deg", "Site latitude: the gyroscope also senses the Earth's rotation "
                       "(15.04 deg/h, vertical part 15.04 sin(lat)).", -90, 90),
}

REQUIRED = "required"
"""The default column of a key the file must give."""

FLOOR_LISTS: dict[str, Spec] = {
    "outline": _s(REQUIRED, "m", "Outline polygon ``[[x_m, y_m], ...]``, at least 3 points, closed "
                  "implicitly; every waypoint and every walked segment must lie inside it.", kind=list),
    "walls": _s("none", "", "Array of tables ``[[floor.walls]]``, one per wall polyline (below).",
                kind=list),
}
WALL_LISTS: dict[str, Spec] = {
    "points": _s(REQUIRED, "m", "The wall polyline ``[[x_m, y_m], ...]``, at least 2 points.",
                 kind=list),
}
PATH_LISTS: dict[str, Spec] = {
    "waypoints": _s(REQUIRED, "m", "``[[x_m, y_m], ...]``, at least two points inside "
                    "``floor.outline``, consecutive points >= 0.5 m apart, direction change <= 135 "
                    "deg (split a U-turn into two turns).", kind=list),
    "landmarks": _s("every waypoint", "", "Waypoint indices where the walker presses the landmark "
                    "button.", kind=list),
    "stops": _s("random", "", "Waypoint indices where the walker pauses (default: "
                "``walker.stop_prob`` at each interior landmark).", kind=list),
}
"""The keys that are lists (not scalars), documented in the same tables."""

FLOOR_KEYS: dict[str, Spec] = {
    "wall_loss_db": _s(5.0, "dB", "Loss of a wall crossed by the anchor-device line, when the wall "
                       "does not give its own ``loss_db``.", 0, 60),
}

WALL_KEYS: dict[str, Spec] = {
    "loss_db": _s(None, "dB", "This wall's loss (default ``floor.wall_loss_db``).", 0, 60),
    "kind": _s("wall", "", "Label (for figures), e.g. ``outer``, ``concrete``, ``partition``.", kind=str),
}

RADIO_KEYS: dict[str, Spec] = {
    "exponent": _s(2.0, "", "Path-loss exponent alpha of P = P0 - 10 alpha log10(d / d0).", 0.5, 6),
    "ref_distance_m": _s(1.0, "m", "Reference distance d0 of P0.", 0.01, 100),
    "min_distance_m": _s(0.5, "m", "Distances below this are clamped (near field).", 0.01, 100),
    "shadowing_sigma_db": _s(4.0, "dB", "Std of the spatially correlated shadowing field (one per "
                             "anchor, the same for both devices at the same place).", 0, 20),
    "shadowing_decorrelation_m": _s(4.0, "m", "Distance where the shadowing correlation falls to 1/e "
                                    "(Gaussian correlation exp(-(d/dc)^2)).", 0.1, 100),
    "shadowing_grid_m": _s(1.0, "m", "Grid spacing of the shadowing fields (bilinear interpolation).",
                           0.1, 10),
}

ANCHOR_KEYS: dict[str, Spec] = {
    "id": _s(None, "", "Anchor id (as written in the WiFi logs, e.g. a BSSID).", kind=str),
    "x_m": _s(None, "m", "Position, floor frame x (east); at most max(50 m, the outline's "
              "bounding-box diagonal) outside ``floor.outline``."),
    "y_m": _s(None, "m", "Position, floor frame y (north)."),
    "p0_dbm": _s(-40.0, "dBm", "RSS at the reference distance (transmit power + antenna gains).",
                 -100, 0),
    "miss_prob": _s(0.2, "", "Probability that a scan misses this anchor although it is above the "
                    "sensitivity (beacon period vs channel dwell).", 0, 1),
    "channel": _s(1, "", "WiFi channel 1-13 (orders the rows within a scan).", 1, 14, int),
}

WIFI_KEYS: dict[str, Spec] = {
    "enabled": _s(True, "", "Whether this device scans WiFi.", kind=bool),
    "offset_db": _s(0.0, "dB", "Per-device RSS offset (antenna, chipset).", -30, 30),
    "sensitivity_dbm": _s(-92.0, "dBm", "Weakest RSS the device reports.", -130, -30),
    "fading_sigma_db": _s(2.5, "dB", "Std of the independent per-scan fading of this device.", 0, 20),
    "body_loss_db": _s(10.0, "dB", "Loss when the body is fully between the device and the anchor "
                       "(scaled by max(0, -cos(angle)) between the device's outward direction and "
                       "the anchor direction).", 0, 40),
    "body_azimuth_deg": _s(0.0, "deg", "Outward direction of the device relative to the walking "
                           "direction, counter-clockwise (phone in a right front pocket ~ -40, "
                           "watch on the left wrist ~ +90).", -180, 180),
    "arm_swing_deg": _s(0.0, "deg", "Amplitude of the outward direction's oscillation at the stride "
                        "frequency (arm swing of a watch).", 0, 90),
    "miss_prob": _s(0.0, "", "Extra per-(scan, anchor) miss probability of this device.", 0, 1),
    "scan_period_s": _s(1.0, "s", "Mean time between scans.", 0.05, 600),
    "scan_jitter_s": _s(0.05, "s", "Std of the scan interval.", 0, 60),
    "scan_duration_s": _s(0.3, "s", "Time a scan takes; rows are time-stamped across it by channel.",
                          0, 10),
}

IMU_KEYS: dict[str, Spec] = {
    "rate_hz_claimed": _s(100.0, "Hz", "The rate the app asks for (written to meta.json).", 1, 2000),
    "rate_hz": _s(100.0, "Hz", "Mean actual rate.", 1, 2000),
    "rate_spread_hz": _s(2.0, "Hz", "Half-width of the per-session uniform offset of the mean rate.",
                         0, 500),
    "rate_drift_rel": _s(0.01, "", "Std of the slow relative drift of the rate (Gauss-Markov).", 0, 0.5),
    "rate_drift_tau_s": _s(30.0, "s", "Correlation time of the rate drift.", 0.1, 1e5),
    "jitter_s": _s(0.001, "s", "Std of the per-sample interval jitter.", 0, 0.1),
    "gap_rate_per_min": _s(1.0, "1/min", "Mean number of dropped-sample gaps per minute (Poisson).",
                           0, 600),
    "gap_min_s": _s(0.03, "s", "Shortest gap.", 0, 60),
    "gap_max_s": _s(0.3, "s", "Longest gap (log-uniform between min and max).", 0, 60),
    "gyro_noise_dps_rthz": _s(0.007, "deg/s/sqrt(Hz)", "Gyroscope white-noise density.", 0, 10),
    "gyro_turn_on_bias_dps": _s(0.05, "deg/s", "Std per axis of the turn-on bias (when a walk does "
                                "not configure its own).", 0, 10),
    "gyro_bias_instability_dph": _s(10.0, "deg/h", "Std of the Gauss-Markov in-run bias drift.",
                                    0, 1e4),
    "gyro_bias_tau_s": _s(300.0, "s", "Correlation time of the gyro bias drift.", 0.1, 1e6),
    "gyro_scale_sigma": _s(0.003, "", "Std per axis of the scale-factor error (0.003 = 0.3 %).", 0, 0.2),
    "gyro_cross_axis_sigma": _s(0.001, "rad", "Std of each axis misalignment.", 0, 0.1),
    "acc_noise_ug_rthz": _s(150.0, "ug/sqrt(Hz)", "Accelerometer white-noise density.", 0, 1e5),
    "acc_turn_on_bias_mg": _s(15.0, "mg", "Std per axis of the accelerometer turn-on bias.", 0, 1000),
    "acc_bias_instability_mg": _s(0.5, "mg", "Std of the accelerometer Gauss-Markov bias drift.",
                                  0, 1000),
    "acc_bias_tau_s": _s(300.0, "s", "Correlation time of the accelerometer bias drift.", 0.1, 1e6),
    "acc_scale_sigma": _s(0.005, "", "Std per axis of the accelerometer scale-factor error.", 0, 0.2),
    "time_resolution_s": _s(1e-6, "s", "Time stamps are rounded to this.", 0, 0.01),
}

WALKER_KEYS: dict[str, Spec] = {
    "speed_mps": _s(1.25, "m/s", "Mean walking speed.", 0.2, 3),
    "speed_sigma_rel": _s(0.06, "", "Std of the slow relative speed variation (Gauss-Markov in "
                          "distance).", 0, 0.5),
    "speed_corr_m": _s(25.0, "m", "Correlation distance of the speed variation.", 0.1, 1e4),
    "turn_speed_factor": _s(0.8, "", "Speed factor at the apex of a 90 deg turn.", 0.1, 1),
    "turn_radius_m": _s(0.9, "m", "Radius of the walked arc at a turn (cut by short segments).",
                        0.05, 10),
    "stop_prob": _s(0.25, "", "Probability of pausing at a turn landmark.", 0, 1),
    "stop_two_presses_prob": _s(0.0, "", "Probability that a pause at a landmark is pressed on "
                                "arrival and again on leaving (two presses at the same place), "
                                "otherwise on arrival only.", 0, 1),
    "stop_min_s": _s(1.0, "s", "Shortest pause.", 0, 600),
    "stop_max_s": _s(4.0, "s", "Longest pause.", 0, 600),
    "start_still_s": _s(5.0, "s", "Standing still before the first step.", 0, 600),
    "end_still_s": _s(3.0, "s", "Standing still after the last step.", 0, 600),
    "step_length_m": _s(0.70, "m", "Step length at ``speed_mps``.", 0.2, 1.5),
    "step_length_per_speed_s": _s(0.35, "s", "d(step length)/d(speed): L = L0 + k (v - v0).", 0, 2),
    "step_time_jitter_rel": _s(0.03, "", "Std of each step's time relative to its duration.", 0, 0.2),
    "step_model_a_m_per_rad": _s(0.75, "m/rad", "This walker's a in S = a delta_theta + b: the thigh "
                                 "pitch amplitude follows the true step length through it.", 0.05, 5),
    "step_model_b_m": _s(0.17, "m", "This walker's b in S = a delta_theta + b.", -1, 1),
    "step_model_sigma_m": _s(0.025, "m", "Step-to-step scatter of S around a delta_theta + b.", 0, 0.5),
    "pitch_max_fraction": _s(0.65, "", "Share of the pitch swing above the vertical (hip flexion).",
                             0, 1),
    "swing_fraction": _s(0.40, "", "Share of the stride with the thigh swinging forward.", 0.1, 0.9),
    "pitch_linear_share": _s(0.6, "", "Shape of the pitch between its extremes: 0 = half-cosine "
                             "(smooth), 1 = linear (sharp reversals).", 0, 1),
    "thigh_yaw_per_pitch": _s(0.25, "", "Thigh internal rotation per rad of pitch.", -1, 1),
    "thigh_roll_per_pitch": _s(0.15, "", "Thigh abduction per rad of pitch.", -1, 1),
    "pelvis_yaw_deg": _s(5.0, "deg", "Amplitude of the pelvis rotation at the stride frequency (adds "
                         "to the thigh yaw).", 0, 45),
    "pelvis_roll_deg": _s(4.0, "deg", "Amplitude of the pelvis obliquity at the stride frequency "
                          "(adds to the thigh roll).", 0, 45),
    "wobble_rate_dps": _s(35.0, "deg/s", "Std of the band-limited soft-tissue / loose-pocket wobble "
                          "of the phone's turn rate, per axis, while walking.", 0, 500),
    "wobble_band_hz": _s(None, "Hz", "[low, high] band of the wobble (default [1.5, 6]).", kind=list),
    "impact_rate_dps": _s(110.0, "deg/s", "Peak turn rate of the heel-strike transient on the thigh "
                          "(damped oscillation after each heel strike; 0 = none).", 0, 1000),
    "impact_freq_hz": _s(12.0, "Hz", "Frequency of the heel-strike transient.", 1, 45),
    "impact_tau_s": _s(0.04, "s", "Decay time of the heel-strike transient.", 0.001, 1),
    "bounce_m": _s(0.025, "m", "Vertical excursion of the hip over a step.", 0, 0.2),
    "sway_m": _s(0.02, "m", "Lateral sway amplitude at the stride frequency.", 0, 0.2),
    "surge_m": _s(0.008, "m", "Forward surge amplitude at the step frequency.", 0, 0.1),
    "hip_lateral_m": _s(0.10, "m", "Lateral offset of the instrumented (right) hip from the body "
                        "centre line.", -0.5, 0.5),
    "phone_forward_m": _s(0.06, "m", "Phone offset from the thigh axis, thigh x (forward; negative "
                          "for a back pocket is applied automatically).", 0, 0.3),
    "phone_along_thigh_m": _s(0.30, "m", "Phone distance from the hip along the thigh.", 0.05, 0.6),
    "placement_tilt_deg": _s(4.0, "deg", "Std of the random tilt of the phone in the pocket, per axis.",
                             0, 45),
    "landmark_delay_s": _s(0.15, "s", "Mean delay of a landmark press after passing the landmark.",
                           -5, 5),
    "landmark_sigma_s": _s(0.25, "s", "Std of the landmark press timing error.", 0, 10),
    "landmark_spacing_max_m": _s(0.0, "m", "Longest walk between consecutive landmarks: longer "
                                 "stretches between the path's landmark waypoints get equally "
                                 "spaced landmarks on the walked path (0 = landmarks at the "
                                 "landmark waypoints only).", 0, 1e4),
}

PATH_KEYS: dict[str, Spec] = {
    "name": _s(None, "", "Session folder name (letters, digits, ``-``, ``_``).", kind=str),
    "role": _s("evaluation", "", "``evaluation`` or ``calibration``.", kind=str),
    "nominal_length_m": _s(None, "m", "If given, the walked length (with the turn arcs) must be within "
                           "1 % of it (checked at load).", 0, 1e6),
    "placement": _s("front", "", "Pocket placement: " + ", ".join(PLACEMENTS) + ".", kind=str),
    "gyro_turn_on_bias_dps": _s(None, "deg/s", "This walk's gyro turn-on bias [x, y, z] in the phone "
                                "frame (default: drawn with ``gyro_turn_on_bias_dps``).", kind=list),
    "gyro_scale_error": _s(None, "", "This walk's gyro scale-factor error [x, y, z] (default: drawn).",
                           kind=list),
    "speed_mps": _s(None, "m/s", "This walk's mean speed (default ``walker.speed_mps``).", 0.2, 3),
}


# --------------------------------------------------------------------------------- validation


class _Ctx:
    def __init__(self, source: str):
        self.source = source

    def err(self, key: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.source}: {key}: {msg}")


def _scalar(ctx: _Ctx, key: str, value: Any, spec: Spec) -> Any:
    if spec.kind is str:
        if not isinstance(value, str):
            raise ctx.err(key, f"expected a string, got {value!r}")
        return value
    if spec.kind is bool:
        if not isinstance(value, bool):
            raise ctx.err(key, f"expected true or false, got {value!r}")
        return value
    if spec.kind is list:
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ctx.err(key, f"expected a number{f' ({spec.unit})' if spec.unit else ''}, got {value!r}")
    if spec.kind is int and (not float(value).is_integer()):
        raise ctx.err(key, f"expected an integer, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ctx.err(key, f"expected a finite number, got {value!r}")
    if spec.lo is not None and v < spec.lo:
        raise ctx.err(key, f"expected >= {spec.lo:g}{' ' + spec.unit if spec.unit else ''}, got {v:g}")
    if spec.hi is not None and v > spec.hi:
        raise ctx.err(key, f"expected <= {spec.hi:g}{' ' + spec.unit if spec.unit else ''}, got {v:g}")
    return int(v) if spec.kind is int else v


def _table(ctx: _Ctx, prefix: str, data: Any, keys: dict[str, Spec], extra: tuple[str, ...] = (),
           defaults: dict[str, Any] | None = None) -> dict[str, Any]:
    """Validate one TOML table against a key table; return values with defaults filled in."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ctx.err(prefix, f"expected a table, got {type(data).__name__}")
    unknown = sorted(set(data) - set(keys) - set(extra))
    if unknown:
        raise ctx.err(f"{prefix}.{unknown[0]}" if prefix else unknown[0],
                      f"unknown key (known: {', '.join(sorted(set(keys) | set(extra)))})")
    out: dict[str, Any] = {}
    for k, spec in keys.items():
        full = f"{prefix}.{k}" if prefix else k
        if k in data:
            out[k] = _scalar(ctx, full, data[k], spec)
        else:
            d = (defaults or {}).get(k, spec.default)
            out[k] = d
    return out


def _table_list(ctx: _Ctx, data: dict[str, Any], name: str) -> list[tuple[str, Any]]:
    """The non-empty array of tables ``[[name]]`` as ``(key, table)`` pairs, key ``name[i]``."""
    raw = data.get(name)
    if not isinstance(raw, list) or not raw:
        raise ctx.err(name, f"expected at least one [[{name}]] table")
    return [(f"{name}[{i}]", t) for i, t in enumerate(raw)]


def _required(ctx: _Ctx, key: str, value: Any) -> Any:
    if value is None:
        raise ctx.err(key, "required key is missing")
    return value


def _points(ctx: _Ctx, key: str, value: Any, min_n: int) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, list) or len(value) < min_n:
        raise ctx.err(key, f"expected a list of at least {min_n} [x_m, y_m] points")
    pts = []
    for i, p in enumerate(value):
        if (not isinstance(p, list) or len(p) != 2
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in p)
                or not all(math.isfinite(float(c)) for c in p)):
            raise ctx.err(f"{key}[{i}]", f"expected [x_m, y_m] (two finite numbers), got {p!r}")
        pts.append((float(p[0]), float(p[1])))
    return tuple(pts)


def _vec3(ctx: _Ctx, key: str, value: Any) -> tuple[float, float, float] | None:
    if value is None:
        return None
    if (not isinstance(value, list) or len(value) != 3
            or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in value)):
        raise ctx.err(key, f"expected three numbers [x, y, z], got {value!r}")
    return (float(value[0]), float(value[1]), float(value[2]))


def _index_list(ctx: _Ctx, key: str, value: Any, n: int) -> tuple[int, ...]:
    if not isinstance(value, list) or not all(isinstance(i, int) and not isinstance(i, bool)
                                              for i in value):
        raise ctx.err(key, "expected a list of waypoint indices (integers)")
    for i in value:
        if not 0 <= i < n:
            raise ctx.err(key, f"waypoint index {i} out of range 0..{n - 1}")
    if list(value) != sorted(set(value)):
        raise ctx.err(key, "expected strictly increasing waypoint indices")
    return tuple(value)


_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]*$")


def _check_walk_geometry(ctx: _Ctx, key: str, pts: tuple[tuple[float, float], ...]) -> None:
    p = np.array(pts)
    d = np.diff(p, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    if np.any(seg < 0.5):
        i = int(np.flatnonzero(seg < 0.5)[0])
        raise ctx.err(key, f"waypoints {i} and {i + 1} are {seg[i]:.2f} m apart (expected >= 0.5 m)")


def parse_scenario(data: dict[str, Any], source: str = "<scenario>") -> Scenario:
    """Validate a parsed TOML document and build the :class:`Scenario`.

    Raises
    ------
    ConfigError
        Naming the key and what was expected.
    """
    # geometry needs no scenario types
    from pocketnav.sim.geometry import anchor_too_far, walk_outside, walked_length_m

    ctx = _Ctx(source)
    top = set(data) - {"scenario", "floor", "radio", "anchors", "devices", "walker", "paths"}
    if top:
        raise ctx.err(sorted(top)[0], "unknown top-level table (known: scenario, floor, radio, "
                      "anchors, devices, walker, paths)")
    sc = _table(ctx, "scenario", data.get("scenario"), SCENARIO_KEYS)
    _required(ctx, "scenario.name", sc["name"])

    fl_raw = data.get("floor")
    if not isinstance(fl_raw, dict):
        raise ctx.err("floor", "required table is missing")
    fl = _table(ctx, "floor", fl_raw, FLOOR_KEYS, extra=tuple(FLOOR_LISTS))
    outline = _points(ctx, "floor.outline", fl_raw.get("outline"), 3)
    walls_raw = fl_raw.get("walls", [])
    if not isinstance(walls_raw, list):
        raise ctx.err("floor.walls", "expected an array of tables [[floor.walls]]")
    walls = []
    for i, w in enumerate(walls_raw):
        key = f"floor.walls[{i}]"
        wv = _table(ctx, key, w, WALL_KEYS, extra=tuple(WALL_LISTS))
        pts = _points(ctx, f"{key}.points", w.get("points"), 2)
        loss = fl["wall_loss_db"] if wv["loss_db"] is None else wv["loss_db"]
        walls.append(Wall(pts, float(loss), wv["kind"]))
    floor = Floor(outline, tuple(walls))
    if floor.area_m2 <= 0:
        raise ctx.err("floor.outline", "polygon has zero area")

    radio = RadioModel(**_table(ctx, "radio", data.get("radio"), RADIO_KEYS))

    anchors = []
    seen: set[str] = set()
    for key, a in _table_list(ctx, data, "anchors"):
        av = _table(ctx, key, a, ANCHOR_KEYS)
        for k in ("id", "x_m", "y_m"):
            _required(ctx, f"{key}.{k}", av[k])
        if av["id"] in seen:
            raise ctx.err(f"{key}.id", f"duplicate anchor id {av['id']!r}")
        if "," in av["id"] or not av["id"].strip():
            raise ctx.err(f"{key}.id", f"expected a non-empty id without commas, got {av['id']!r}")
        seen.add(av["id"])
        anchors.append(Anchor(av["id"], av["x_m"], av["y_m"], av["p0_dbm"], av["miss_prob"],
                              av["channel"]))
        far = anchor_too_far(av["x_m"], av["y_m"], outline)
        if far:
            raise ctx.err(f"{key}.x_m", far)

    dev_raw = data.get("devices")
    if not isinstance(dev_raw, dict) or "phone" not in dev_raw:
        raise ctx.err("devices.phone", "required table is missing (the phone carries the IMU)")
    devices: dict[str, Device] = {}
    for name, d in dev_raw.items():
        key = f"devices.{name}"
        if not _NAME_RE.match(name):
            raise ctx.err(key, "expected a device name of letters, digits, - and _")
        if not isinstance(d, dict):
            raise ctx.err(key, "expected a table")
        bad = sorted(set(d) - {"wifi", "imu"})
        if bad:
            raise ctx.err(f"{key}.{bad[0]}", "unknown key (known: wifi, imu)")
        wifi = WifiDevice(**_table(ctx, f"{key}.wifi", d.get("wifi"), WIFI_KEYS))
        imu = None
        if "imu" in d:
            if name != "phone":
                raise ctx.err(f"{key}.imu", "only the phone carries the simulated IMU")
            imu = ImuModel(**_table(ctx, f"{key}.imu", d.get("imu"), IMU_KEYS))
            if imu.gap_min_s > imu.gap_max_s:
                raise ctx.err(f"{key}.imu.gap_min_s", "expected gap_min_s <= gap_max_s")
        elif name == "phone":
            imu = ImuModel(**_table(ctx, f"{key}.imu", {}, IMU_KEYS))
        devices[name] = Device(name, wifi, imu)

    wv = _table(ctx, "walker", data.get("walker"), WALKER_KEYS)
    band = wv["wobble_band_hz"] if wv["wobble_band_hz"] is not None else [1.5, 6.0]
    if (not isinstance(band, list) or len(band) != 2
            or not all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in band)
            or not 0 < band[0] < band[1] < 50):
        raise ctx.err("walker.wobble_band_hz", f"expected [low, high] with 0 < low < high < 50 Hz, "
                      f"got {band!r}")
    wv["wobble_band_hz"] = (float(band[0]), float(band[1]))
    walker = Walker(**wv)
    if walker.stop_min_s > walker.stop_max_s:
        raise ctx.err("walker.stop_min_s", "expected stop_min_s <= stop_max_s")

    walks = []
    names: set[str] = set()
    for key, p in _table_list(ctx, data, "paths"):
        pv = _table(ctx, key, p, PATH_KEYS, extra=tuple(PATH_LISTS))
        name = _required(ctx, f"{key}.name", pv["name"])
        if not _NAME_RE.match(name):
            raise ctx.err(f"{key}.name", f"expected letters, digits, - and _ (a folder name), got {name!r}")
        if name in names:
            raise ctx.err(f"{key}.name", f"duplicate path name {name!r}")
        names.add(name)
        if pv["role"] not in ("evaluation", "calibration"):
            raise ctx.err(f"{key}.role", f"expected 'evaluation' or 'calibration', got {pv['role']!r}")
        if pv["placement"] not in PLACEMENTS:
            raise ctx.err(f"{key}.placement", f"expected one of {PLACEMENTS}, got {pv['placement']!r}")
        pts = _points(ctx, f"{key}.waypoints", p.get("waypoints"), 2)
        _check_walk_geometry(ctx, f"{key}.waypoints", pts)
        where, msg = walk_outside(pts, outline)
        if msg:
            raise ctx.err(f"{key}.waypoints{where}", msg)
        n = len(pts)
        lms = _index_list(ctx, f"{key}.landmarks", p["landmarks"], n) if "landmarks" in p \
            else tuple(range(n))
        stops = _index_list(ctx, f"{key}.stops", p["stops"], n) if "stops" in p else None
        gb = _vec3(ctx, f"{key}.gyro_turn_on_bias_dps", pv["gyro_turn_on_bias_dps"])
        gs = _vec3(ctx, f"{key}.gyro_scale_error", pv["gyro_scale_error"])
        walk = Walk(name, pv["role"], pts, lms, stops, pv["placement"], pv["nominal_length_m"], gb, gs,
                    pv["speed_mps"])
        if walk.nominal_length_m is not None:
            got = walked_length_m(walk.xy_m, walker.turn_radius_m)
            if abs(got - walk.nominal_length_m) > 0.01 * walk.nominal_length_m:
                raise ctx.err(f"{key}.nominal_length_m", f"{walk.nominal_length_m:g} m but the waypoints "
                              f"(with {walker.turn_radius_m:g} m turn arcs) give {got:.1f} m (> 1 % off)")
        walks.append(walk)

    return Scenario(sc["name"], sc["description"], sc["seed"], sc["latitude_deg"], floor, radio,
                    tuple(anchors), devices, walker, tuple(walks), raw=data)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Parameters
    ----------
    path : str or Path
        The ``.toml`` file (e.g. :data:`pocketnav.sim.REPLICA`).

    Raises
    ------
    ConfigError
        Missing / unreadable file, TOML syntax error (with line), or an invalid key (named).
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{path}: scenario file not found") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: expected UTF-8 TOML text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: TOML syntax error: {exc}") from None
    sc = parse_scenario(data, str(path))
    return Scenario(**{**sc.__dict__, "source_path": path, "sha256": hashlib.sha256(raw).hexdigest()})


SCHEMA_GROUPS: tuple[tuple[str, str, dict[str, Spec]], ...] = (
    ("[scenario]", "required: name", SCENARIO_KEYS),
    ("[floor]", "required", {**FLOOR_LISTS, **FLOOR_KEYS}),
    ("[[floor.walls]]", "", {**WALL_LISTS, **WALL_KEYS}),
    ("[radio]", "", RADIO_KEYS),
    ("[[anchors]]", "at least one required", ANCHOR_KEYS),
    ("[devices.NAME.wifi]", "[devices.phone] required: it carries the IMU", WIFI_KEYS),
    ("[devices.phone.imu]", "", IMU_KEYS),
    ("[walker]", "", WALKER_KEYS),
    ("[[paths]]", "at least one required", {**PATH_KEYS, **PATH_LISTS}),
)
"""The schema's tables: title, what is required, and every key (scalars and lists)."""


def schema_tables(groups: Sequence[tuple[str, str, dict[str, Spec]]], column: str,
                  cells: Callable[[str, Spec], tuple[str, str]]) -> str:
    """Markdown key tables of a TOML schema: per group (title, what is required, keys) a heading
    and a row per key: the key, ``column`` and the default (``cells(key, spec)``), the range and
    the meaning. The scenario schema's here and the batch spec's
    (:func:`pocketnav.batch.spec.schema_markdown`) are made by it."""
    out = []
    for title, need, keys in groups:
        out.append(f"### `{title}`{f' ({need})' if need else ''}\n\n"
                   f"| key | {column} | default | range | meaning |\n|---|---|---|---|---|")
        for k, s in keys.items():
            c, d = cells(k, s)
            out.append(f"| `{k}` | {c} | {d} | {s.range_text} | {s.doc} |")
        out.append("")
    return "\n".join(out)


def schema_markdown() -> str:
    """The key tables of the schema as Markdown (pasted into ``docs/scenarios.md``)."""
    def cells(k: str, s: Spec) -> tuple[str, str]:
        d = REQUIRED if s.default is REQUIRED or (
            s.default is None and k in ("name", "id", "x_m", "y_m")) else (
            "-" if s.default is None else f"`{str(s.default).lower() if isinstance(s.default, bool) else s.default}`")
        return s.unit, d

    return schema_tables(SCHEMA_GROUPS, "unit", cells)
