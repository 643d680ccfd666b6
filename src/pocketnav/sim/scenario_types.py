"""The scenario's records: building, radio, devices, walker and walks, as frozen dataclasses.

Built and validated from a TOML file by :mod:`pocketnav.sim.scenario` (which re-exports these
names); the simulator's parts (:mod:`pocketnav.sim.walker`, :mod:`pocketnav.sim.imu`,
:mod:`pocketnav.sim.radio`, :mod:`pocketnav.sim.engine`) only read them. The meaning and unit of
every field is the schema's (``docs/scenarios.md``); angles and rates stay in degrees as in the file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.errors import ConfigError


@dataclass(frozen=True)
class Wall:
    """A wall polyline, ``(P, 2)`` points in the floor frame, m."""

    points_m: tuple[tuple[float, float], ...]
    loss_db: float
    kind: str = "wall"


@dataclass(frozen=True)
class Floor:
    """The floor plan: outline polygon and walls (segments with a loss each)."""

    outline_m: tuple[tuple[float, float], ...]
    walls: tuple[Wall, ...]

    @property
    def segments_m(self) -> np.ndarray:
        """(W, 4) wall segments ``x0, y0, x1, y1``, m."""
        segs = []
        for w in self.walls:
            p = w.points_m
            segs += [(p[i][0], p[i][1], p[i + 1][0], p[i + 1][1]) for i in range(len(p) - 1)]
        return np.array(segs, float).reshape(-1, 4)

    @property
    def segment_loss_db(self) -> np.ndarray:
        """(W,) loss of each segment of :attr:`segments_m`, dB."""
        out: list[float] = []
        for w in self.walls:
            out += [w.loss_db] * (len(w.points_m) - 1)
        return np.array(out, float)

    @property
    def area_m2(self) -> float:
        p = np.array(self.outline_m)
        x, y = p[:, 0], p[:, 1]
        return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))

    @property
    def bbox_m(self) -> tuple[float, float, float, float]:
        p = np.array(self.outline_m)
        return float(p[:, 0].min()), float(p[:, 1].min()), float(p[:, 0].max()), float(p[:, 1].max())


@dataclass(frozen=True)
class Anchor:
    id: str
    x_m: float
    y_m: float
    p0_dbm: float
    miss_prob: float
    channel: int


@dataclass(frozen=True)
class RadioModel:
    exponent: float
    ref_distance_m: float
    min_distance_m: float
    shadowing_sigma_db: float
    shadowing_decorrelation_m: float
    shadowing_grid_m: float


@dataclass(frozen=True)
class WifiDevice:
    enabled: bool
    offset_db: float
    sensitivity_dbm: float
    fading_sigma_db: float
    body_loss_db: float
    body_azimuth_deg: float
    arm_swing_deg: float
    miss_prob: float
    scan_period_s: float
    scan_jitter_s: float
    scan_duration_s: float


@dataclass(frozen=True)
class ImuModel:
    rate_hz_claimed: float
    rate_hz: float
    rate_spread_hz: float
    rate_drift_rel: float
    rate_drift_tau_s: float
    jitter_s: float
    gap_rate_per_min: float
    gap_min_s: float
    gap_max_s: float
    gyro_noise_dps_rthz: float
    gyro_turn_on_bias_dps: float
    gyro_bias_instability_dph: float
    gyro_bias_tau_s: float
    gyro_scale_sigma: float
    gyro_cross_axis_sigma: float
    acc_noise_ug_rthz: float
    acc_turn_on_bias_mg: float
    acc_bias_instability_mg: float
    acc_bias_tau_s: float
    acc_scale_sigma: float
    time_resolution_s: float


@dataclass(frozen=True)
class Device:
    name: str
    wifi: WifiDevice
    imu: ImuModel | None


@dataclass(frozen=True)
class Walker:
    speed_mps: float
    speed_sigma_rel: float
    speed_corr_m: float
    turn_speed_factor: float
    turn_radius_m: float
    stop_prob: float
    stop_two_presses_prob: float
    stop_min_s: float
    stop_max_s: float
    start_still_s: float
    end_still_s: float
    step_length_m: float
    step_length_per_speed_s: float
    step_time_jitter_rel: float
    step_model_a_m_per_rad: float
    step_model_b_m: float
    step_model_sigma_m: float
    pitch_max_fraction: float
    swing_fraction: float
    pitch_linear_share: float
    thigh_yaw_per_pitch: float
    thigh_roll_per_pitch: float
    pelvis_yaw_deg: float
    pelvis_roll_deg: float
    wobble_rate_dps: float
    wobble_band_hz: tuple[float, float]
    impact_rate_dps: float
    impact_freq_hz: float
    impact_tau_s: float
    bounce_m: float
    sway_m: float
    surge_m: float
    hip_lateral_m: float
    phone_forward_m: float
    phone_along_thigh_m: float
    placement_tilt_deg: float
    landmark_delay_s: float
    landmark_sigma_s: float
    landmark_spacing_max_m: float


@dataclass(frozen=True)
class Walk:
    """One walk (a session): waypoints, landmark waypoints, placement, configured sensor errors."""

    name: str
    role: str
    waypoints_m: tuple[tuple[float, float], ...]
    landmarks: tuple[int, ...]
    stops: tuple[int, ...] | None
    placement: str
    nominal_length_m: float | None
    gyro_turn_on_bias_dps: tuple[float, float, float] | None
    gyro_scale_error: tuple[float, float, float] | None
    speed_mps: float | None

    @property
    def xy_m(self) -> np.ndarray:
        return np.array(self.waypoints_m, float)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see ``docs/scenarios.md``)."""

    name: str
    description: str
    seed: int
    latitude_deg: float
    floor: Floor
    radio: RadioModel
    anchors: tuple[Anchor, ...]
    devices: dict[str, Device]
    walker: Walker
    paths: tuple[Walk, ...]
    source_path: Path | None = None
    sha256: str = ""
    raw: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def path_names(self) -> list[str]:
        return [p.name for p in self.paths]

    def path(self, name: str) -> Walk:
        for p in self.paths:
            if p.name == name:
                return p
        raise ConfigError(f"scenario {self.name!r} has no path {name!r} (it has {self.path_names})")

    @property
    def anchor_xy_m(self) -> np.ndarray:
        return np.array([(a.x_m, a.y_m) for a in self.anchors], float).reshape(-1, 2)

    @property
    def anchor_ids(self) -> list[str]:
        return [a.id for a in self.anchors]
