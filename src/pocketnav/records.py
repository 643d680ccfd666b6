"""Typed records passed between the stages.

Each record is a frozen dataclass of equal-length arrays along a time (or anchor) axis. Records copy
their inputs into their own read-only arrays (a caller's array is never kept or mutated) and validate
themselves on construction, raising :class:`~pocketnav.errors.InputError` naming the field. Units
and frames are in every field name; see :mod:`pocketnav.frames`.

Convert to and from pandas at the edges if needed (``pandas.DataFrame(record.to_columns())``); the
records themselves only need numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import ConfigError, InputError

FloatArray = NDArray[np.float64]


def _float_array(name: str, value: ArrayLike, shape_tail: tuple[int, ...] = ()) -> FloatArray:
    try:
        a = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected numbers, got {type(value).__name__} ({exc})") from None
    if a.ndim == 0:
        a = a.reshape(1)
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail:
        want = "(N" + "".join(f", {s}" for s in shape_tail) + ")"
        raise InputError(f"{name}: expected shape {want}, got {a.shape}")
    a.setflags(write=False)
    return a


def _positive_float(name: str, value: Any, what: str,
                    error: type[ConfigError] | type[InputError] = InputError) -> float:
    """``float(value)`` if it is a finite number > 0, else ``error`` naming ``name`` and ``what`` was
    expected (e.g. ``"time step > 0 s"``)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise error(f"{name}: expected a number, got {value!r}") from None
    if not (x > 0 and math.isfinite(x)):
        raise error(f"{name}: expected a finite {what}, got {value!r}")
    return x


def _str_array(name: str, value: ArrayLike) -> NDArray[np.str_]:
    a = np.array(value, dtype=str, copy=True)
    if a.ndim == 0:
        a = a.reshape(1)
    if a.ndim != 1:
        raise InputError(f"{name}: expected a 1-D array of ids, got shape {a.shape}")
    a.setflags(write=False)
    return a


def _int_array(name: str, value: ArrayLike) -> NDArray[np.int64]:
    try:
        f = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected integers") from None
    if f.ndim == 0:
        f = f.reshape(1)
    if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f != np.round(f)):
        raise InputError(f"{name}: expected a 1-D array of finite integers")
    if f.size and np.max(np.abs(f)) >= 2.0**62:
        raise InputError(f"{name}: integer out of range (|value| >= 2**62)")
    a = f.astype(np.int64)
    a.setflags(write=False)
    return a


RSS_RANGE_DBM = (-130.0, 0.0)
"""The RSS every reader and record accepts, dBm (:func:`rss_out_of_range`); a reading outside it is
refused, or dropped and counted where a dataset documents the repair."""

RSS_RANGE_TEXT = f"[{RSS_RANGE_DBM[0]:g}, {RSS_RANGE_DBM[1]:g}]"
""":data:`RSS_RANGE_DBM` as the messages write it: ``[-130, 0]``."""


def rss_out_of_range(rss: ArrayLike) -> NDArray[np.bool_]:
    """Which readings lie outside :data:`RSS_RANGE_DBM` (NaN is not out of range: each reader says
    what a missing reading is)."""
    a = np.asarray(rss, dtype=float)
    return np.asarray((a < RSS_RANGE_DBM[0]) | (a > RSS_RANGE_DBM[1]))


def _check_len(record: str, n: int, **arrays: Any) -> None:
    for name, a in arrays.items():
        if a is not None and len(a) != n:
            raise InputError(f"{record}.{name}: length {len(a)} != length of t_s / ids {n}")


def _check_time(record: str, t_s: FloatArray, strict: bool) -> None:
    if not np.all(np.isfinite(t_s)):
        raise InputError(f"{record}.t_s: contains NaN or inf")
    d = np.diff(t_s)
    bad = np.flatnonzero(d <= 0) if strict else np.flatnonzero(d < 0)
    if bad.size:
        i = int(bad[0]) + 1
        what = "strictly increasing" if strict else "non-decreasing"
        raise InputError(
            f"{record}.t_s: expected {what} times, sample {i} has {float(t_s[i])!r} after {float(t_s[i - 1])!r}"
        )


class _Record:
    """Shared helpers: length, column export."""

    def __len__(self) -> int:
        return len(getattr(self, fields(self)[0].name))  # type: ignore[arg-type]

    def to_columns(self) -> dict[str, np.ndarray]:
        """Flat ``{column_name: 1-D array}`` view (vectors split into ``_x/_y/_z`` columns)."""
        out: dict[str, np.ndarray] = {}
        for f in fields(self):  # type: ignore[arg-type]
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                if v.ndim == 1:
                    out[f.name] = v
                elif v.ndim == 2 and v.shape[1] == 3:
                    stem, unit = f.name.rsplit("_", 1)
                    for k, ax in enumerate("xyz"):
                        out[f"{stem}_{ax}_{unit}"] = v[:, k]
        return out


@dataclass(frozen=True, eq=False)
class ImuLog(_Record):
    """Phone IMU samples.

    Attributes
    ----------
    t_s : (N,) float
        Per-sample time stamps, s, strictly increasing.
    acc_b_mps2 : (N, 3) float
        Specific force in the phone body frame ``b``, m/s^2.
    gyr_b_radps : (N, 3) float or None
        Turn rate in ``b``, rad/s; None for accelerometer-only recordings.
    device : str
        Which device recorded it (``"phone"``).
    """

    t_s: FloatArray
    acc_b_mps2: FloatArray
    gyr_b_radps: FloatArray | None = None
    device: str = "phone"

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _float_array("ImuLog.t_s", self.t_s))
        object.__setattr__(self, "acc_b_mps2", _float_array("ImuLog.acc_b_mps2", self.acc_b_mps2, (3,)))
        if self.gyr_b_radps is not None:
            object.__setattr__(
                self, "gyr_b_radps", _float_array("ImuLog.gyr_b_radps", self.gyr_b_radps, (3,))
            )
        n = len(self.t_s)
        _check_len("ImuLog", n, acc_b_mps2=self.acc_b_mps2, gyr_b_radps=self.gyr_b_radps)
        _check_time("ImuLog", self.t_s, strict=True)
        for name in ("acc_b_mps2", "gyr_b_radps"):
            v = getattr(self, name)
            if v is not None and not np.all(np.isfinite(v)):
                raise InputError(f"ImuLog.{name}: contains NaN or inf")

    @property
    def has_gyro(self) -> bool:
        return self.gyr_b_radps is not None

    def slice_time(self, t0_s: float, t1_s: float) -> ImuLog:
        """Samples with ``t0_s <= t_s < t1_s``."""
        return self.take((self.t_s >= t0_s) & (self.t_s < t1_s))

    def take(self, rows: Any) -> ImuLog:
        """The samples ``rows`` selects (a slice, indices or a boolean mask), in order."""
        gyr = None if self.gyr_b_radps is None else self.gyr_b_radps[rows]
        return ImuLog(self.t_s[rows], self.acc_b_mps2[rows], gyr, self.device)


@dataclass(frozen=True, eq=False)
class WifiScans(_Record):
    """RSS measurements of one device, one row per (scan, anchor).

    Attributes
    ----------
    t_s : (M,) float
        Time of the measurement, s, non-decreasing.
    scan_id : (M,) int
        Which scan the row belongs to (rows of one scan share it), non-decreasing.
    anchor_id : (M,) str
        Access-point id (e.g. BSSID), as in the anchor table.
    rss_dbm : (M,) float
        Received signal strength, dBm.
    device : str
        ``"phone"`` or ``"watch"`` (any name is allowed; those two are what the methods use).
    """

    t_s: FloatArray
    scan_id: NDArray[np.int64]
    anchor_id: NDArray[np.str_]
    rss_dbm: FloatArray
    device: str = "phone"

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _float_array("WifiScans.t_s", self.t_s))
        object.__setattr__(self, "scan_id", _int_array("WifiScans.scan_id", self.scan_id))
        object.__setattr__(self, "anchor_id", _str_array("WifiScans.anchor_id", self.anchor_id))
        object.__setattr__(self, "rss_dbm", _float_array("WifiScans.rss_dbm", self.rss_dbm))
        _check_len("WifiScans", len(self.t_s), scan_id=self.scan_id, anchor_id=self.anchor_id,
                   rss_dbm=self.rss_dbm)
        _check_time("WifiScans", self.t_s, strict=False)
        if np.any(np.diff(self.scan_id) < 0):
            raise InputError("WifiScans.scan_id: expected non-decreasing scan ids")
        if not np.all(np.isfinite(self.rss_dbm)):
            raise InputError("WifiScans.rss_dbm: contains NaN or inf")
        if np.any(rss_out_of_range(self.rss_dbm)):
            raise InputError(f"WifiScans.rss_dbm: expected dBm in {RSS_RANGE_TEXT}")

    @classmethod
    def empty(cls, device: str = "phone") -> WifiScans:
        return cls(np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=str), np.zeros(0), device)

    @property
    def n_scans(self) -> int:
        return int(np.unique(self.scan_id).size)


@dataclass(frozen=True, eq=False)
class Anchors(_Record):
    """Anchor (access point / beacon / receiver) table in the floor frame ``n``.

    Attributes
    ----------
    anchor_id : (K,) str
        Unique ids.
    x_m, y_m : (K,) float
        Position in ``n``, m.
    floor : (K,) int
        Floor number (0 when single-floor).
    """

    anchor_id: NDArray[np.str_]
    x_m: FloatArray
    y_m: FloatArray
    floor: NDArray[np.int64] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "anchor_id", _str_array("Anchors.anchor_id", self.anchor_id))
        object.__setattr__(self, "x_m", _float_array("Anchors.x_m", self.x_m))
        object.__setattr__(self, "y_m", _float_array("Anchors.y_m", self.y_m))
        fl = np.zeros(len(self.anchor_id)) if self.floor is None else self.floor
        object.__setattr__(self, "floor", _int_array("Anchors.floor", fl))
        _check_len("Anchors", len(self.anchor_id), x_m=self.x_m, y_m=self.y_m, floor=self.floor)
        if not (np.all(np.isfinite(self.x_m)) and np.all(np.isfinite(self.y_m))):
            raise InputError("Anchors: x_m / y_m contain NaN or inf")
        u, c = np.unique(self.anchor_id, return_counts=True)
        if np.any(c > 1):
            raise InputError(f"Anchors.anchor_id: duplicate id {str(u[c > 1][0])!r}")

    @property
    def xy_m(self) -> FloatArray:
        """(K, 2) positions, m."""
        return np.column_stack([self.x_m, self.y_m])

    def index_of(self, anchor_id: ArrayLike) -> NDArray[np.int64]:
        """Row index of each id; -1 where the id is not in the table."""
        ids = np.asarray(anchor_id, dtype=str)
        order = np.argsort(self.anchor_id)
        sorted_ids = self.anchor_id[order]
        pos = np.searchsorted(sorted_ids, ids)
        pos = np.clip(pos, 0, max(len(sorted_ids) - 1, 0))
        if len(sorted_ids) == 0:
            return np.full(ids.shape, -1, dtype=np.int64)
        found = sorted_ids[pos] == ids
        return np.where(found, order[pos], -1).astype(np.int64)


@dataclass(frozen=True, eq=False)
class Landmarks(_Record):
    """Landmark button presses: the walker says "I am at (x, y) now".

    Attributes
    ----------
    t_s : (L,) float
        Time of the press, s, strictly increasing.
    x_m, y_m : (L,) float
        The landmark's surveyed position in ``n``, m.
    """

    t_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _float_array("Landmarks.t_s", self.t_s))
        object.__setattr__(self, "x_m", _float_array("Landmarks.x_m", self.x_m))
        object.__setattr__(self, "y_m", _float_array("Landmarks.y_m", self.y_m))
        _check_len("Landmarks", len(self.t_s), x_m=self.x_m, y_m=self.y_m)
        _check_time("Landmarks", self.t_s, strict=True)
        if not (np.all(np.isfinite(self.x_m)) and np.all(np.isfinite(self.y_m))):
            raise InputError("Landmarks: x_m / y_m contain NaN or inf")


@dataclass(frozen=True, eq=False)
class Pressure(_Record):
    """Barometer samples.

    Attributes
    ----------
    t_s : (N,) float
        Time stamps, s, non-decreasing.
    p_hpa : (N,) float
        Static pressure, hPa (= mbar), in [300, 1100] (a value in Pa or kPa is refused).
    """

    t_s: FloatArray
    p_hpa: FloatArray

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _float_array("Pressure.t_s", self.t_s))
        object.__setattr__(self, "p_hpa", _float_array("Pressure.p_hpa", self.p_hpa))
        _check_len("Pressure", len(self.t_s), p_hpa=self.p_hpa)
        _check_time("Pressure", self.t_s, strict=False)
        if not np.all(np.isfinite(self.p_hpa)) or (
                len(self.p_hpa) and not (300.0 <= self.p_hpa.min() and self.p_hpa.max() <= 1100.0)):
            raise InputError("Pressure.p_hpa: expected finite hPa in [300, 1100]")


@dataclass(frozen=True, eq=False)
class Orientation(_Record):
    """The phone's own fused orientation (Android rotation vector): its yaw, and optionally the
    rotation vector itself.

    Attributes
    ----------
    t_s : (N,) float
        Time stamps, s, non-decreasing.
    yaw_rad : (N,) float
        Yaw of the phone about the vertical, rad, counter-clockwise, against the phone's own
        (magnetic) reference: a constant offset from the floor frame's x axis, learnt per venue.
    quat_xyz : (N, 3) float or None
        The rotation vector's ``x, y, z`` (GetSensorData ``AHRS`` ``Quat(2..4)``): the unit
        quaternion of the device-to-world rotation (world: east, north, up) with the scalar part
        ``sqrt(1 - |v|^2)``; norm at most :data:`QUAT_NORM_MAX`. None when not recorded.
    """

    t_s: FloatArray
    yaw_rad: FloatArray
    quat_xyz: FloatArray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _float_array("Orientation.t_s", self.t_s))
        object.__setattr__(self, "yaw_rad", _float_array("Orientation.yaw_rad", self.yaw_rad))
        _check_len("Orientation", len(self.t_s), yaw_rad=self.yaw_rad)
        _check_time("Orientation", self.t_s, strict=False)
        if not np.all(np.isfinite(self.yaw_rad)):
            raise InputError("Orientation.yaw_rad: contains NaN or inf")
        if self.quat_xyz is not None:
            q = _float_array("Orientation.quat_xyz", self.quat_xyz, (3,))
            _check_len("Orientation", len(self.t_s), quat_xyz=q)
            if not np.all(np.isfinite(q)) or (len(q) and np.max(np.sum(q * q, axis=1))
                                              > QUAT_NORM_MAX ** 2):
                raise InputError(f"Orientation.quat_xyz: expected finite rotation-vector "
                                 f"components of norm <= {QUAT_NORM_MAX:g}")
            object.__setattr__(self, "quat_xyz", q)


QUAT_NORM_MAX = 1.001
"""The largest norm of a rotation vector's ``x, y, z`` (a unit quaternion's vector part: at most
1; GetSensorData prints 8 decimals, so a little over 1 is rounding)."""


@dataclass(frozen=True, eq=False)
class Steps(_Record):
    """Detected (or true) steps.

    Attributes
    ----------
    t_s : (S,) float
        Time of the step event, s.
    step_len_m : (S,) float
        Length of the step, m. Steps of BOTH feet: pitch-based detection reports each cycle of
        the instrumented leg as the two steps it contains (see :mod:`pocketnav.imu.steps`), so the
        lengths sum to the walked distance.
    delta_pitch_rad : (S,) float or None
        Thigh pitch amplitude of the step, rad.
    """

    t_s: FloatArray
    step_len_m: FloatArray
    delta_pitch_rad: FloatArray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _float_array("Steps.t_s", self.t_s))
        object.__setattr__(self, "step_len_m", _float_array("Steps.step_len_m", self.step_len_m))
        if self.delta_pitch_rad is not None:
            object.__setattr__(
                self, "delta_pitch_rad", _float_array("Steps.delta_pitch_rad", self.delta_pitch_rad)
            )
        _check_len("Steps", len(self.t_s), step_len_m=self.step_len_m,
                   delta_pitch_rad=self.delta_pitch_rad)
        _check_time("Steps", self.t_s, strict=False)


@dataclass(frozen=True, eq=False)
class Trajectory(_Record):
    """A track or a set of fixes in the floor frame ``n``.

    Epochs without a solution are NaN rows (never silently dropped).

    Attributes
    ----------
    t_s : (N,) float
        Epoch times, s, non-decreasing.
    x_m, y_m : (N,) float
        Position, m (NaN where there is no fix).
    method : str
        Which method produced it (``imu``, ``wls-phone``, ``ekf-smart``, ``truth``, ...).
    cov_m2 : (N, 2, 2) float or None
        Position covariance, m^2.
    v_mps : (N,) float or None
        Speed, m/s.
    heading_rad : (N,) float or None
        Heading from +x counter-clockwise, rad.
    """

    t_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    method: str = "unknown"
    cov_m2: FloatArray | None = None
    v_mps: FloatArray | None = None
    heading_rad: FloatArray | None = None
    extra: dict[str, FloatArray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _float_array("Trajectory.t_s", self.t_s))
        object.__setattr__(self, "x_m", _float_array("Trajectory.x_m", self.x_m))
        object.__setattr__(self, "y_m", _float_array("Trajectory.y_m", self.y_m))
        n = len(self.t_s)
        if self.cov_m2 is not None:
            c = np.array(self.cov_m2, dtype=float, copy=True)
            if c.shape != (n, 2, 2):
                raise InputError(f"Trajectory.cov_m2: expected shape ({n}, 2, 2), got {c.shape}")
            c.setflags(write=False)
            object.__setattr__(self, "cov_m2", c)
        for name in ("v_mps", "heading_rad"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _float_array(f"Trajectory.{name}", v))
        clash = sorted(set(self.extra) & ({f.name for f in fields(self)} | {"cov_xx_m2", "cov_xy_m2",
                                                                               "cov_yy_m2"}))
        if clash:
            raise InputError(f"Trajectory.extra: column name(s) {clash} clash with the record's fields")
        object.__setattr__(
            self, "extra", {k: _float_array(f"Trajectory.extra[{k}]", v) for k, v in self.extra.items()}
        )
        _check_len("Trajectory", n, x_m=self.x_m, y_m=self.y_m, v_mps=self.v_mps,
                   heading_rad=self.heading_rad)
        _check_len("Trajectory.extra", n, **self.extra)
        _check_time("Trajectory", self.t_s, strict=False)

    @property
    def xy_m(self) -> FloatArray:
        """(N, 2) positions, m."""
        return np.column_stack([self.x_m, self.y_m])

    @property
    def has_fix(self) -> NDArray[np.bool_]:
        return np.isfinite(self.x_m) & np.isfinite(self.y_m)

    def to_columns(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {"t_s": self.t_s, "x_m": self.x_m, "y_m": self.y_m}
        if self.cov_m2 is not None:
            out["cov_xx_m2"] = self.cov_m2[:, 0, 0]
            out["cov_xy_m2"] = self.cov_m2[:, 0, 1]
            out["cov_yy_m2"] = self.cov_m2[:, 1, 1]
        if self.v_mps is not None:
            out["v_mps"] = self.v_mps
        if self.heading_rad is not None:
            out["heading_rad"] = self.heading_rad
        out.update(self.extra)
        return out
