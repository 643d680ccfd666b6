"""The session folder format: one folder per recorded (or simulated) walk.

See ``docs/format.md`` for the full description. In short::

    SESSION/
      meta.json          format name + version, devices, claimed rates, start pose, provenance
      imu_phone.csv      t_s, acc_{x,y,z}_mps2 [, gyr_{x,y,z}_radps]
      wifi_phone.csv     t_s, scan_id, anchor_id, rss_dbm
      wifi_watch.csv     t_s, scan_id, anchor_id, rss_dbm
      anchors.csv        anchor_id, x_m, y_m [, floor]
      landmarks.csv      t_s, x_m, y_m
      truth/pose.csv     t_s, x_m, y_m, heading_rad [, more truth columns]   (simulated only)
      truth/steps.csv    t_s, step_len_m [, delta_pitch_rad]                 (simulated only)

Every file but ``meta.json`` is optional; what a real recording would contain is kept apart from
the exact truth a simulator knows (``truth/``).

Repair rules (applied by :func:`read_session`, each repair counted in ``Session.repairs``):

- A last line of ``imu_<dev>.csv`` or ``wifi_<dev>.csv`` without its line end (the file was cut
  while it was written, possibly inside a number) is dropped and counted
  (``imu_<dev>_unterminated_last_line_dropped``, ``wifi_<dev>_unterminated_last_line_dropped``).
- IMU rows with NaN/inf in any field are dropped (``imu_phone_nan_rows_dropped``).
- IMU rows whose time stamp equals the previous one are dropped (``imu_phone_duplicate_t_dropped``).
- IMU time going backwards is refused (the order of the samples is then unknown).
- IMU gaps (an interval > ``GAP_FACTOR`` x the median interval) are kept as they are and counted
  (``imu_phone_gaps``); the IMU block uses each sample's own time step.
- IMU units are checked: the median specific-force norm must lie in [4, 20] m/s^2 (refuses data in
  g or mg), the 99.9th percentile of the gyro norm must be below 20 rad/s (refuses deg/s), and the
  median sampling interval must lie in [0.1 ms, 1 s] (refuses ms or ns time stamps).
- WiFi rows with NaN RSS are dropped (``wifi_<dev>_nan_rows_dropped``); RSS above 0 dBm or below
  -130 dBm is refused; time going backwards is refused; a repeated (scan, anchor) pair keeps the
  first row (``wifi_<dev>_duplicate_rows_dropped``); rows naming an anchor absent from
  ``anchors.csv`` are dropped and counted (``wifi_<dev>_unknown_anchor_rows_dropped``, and the ids in
  ``Session.unknown_anchors``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.csvio import LINE, atomic_dir, format_table, read_json, read_table
from pocketnav.errors import InputError
from pocketnav.records import (
    RSS_RANGE_TEXT,
    Anchors,
    ImuLog,
    Landmarks,
    Orientation,
    Pressure,
    Steps,
    Trajectory,
    WifiScans,
    rss_out_of_range,
)

FORMAT_NAME = "pocketnav-session"
FORMAT_VERSION = 1
GAP_FACTOR = 5.0
"""An IMU interval longer than this many median intervals counts as a gap."""

IMU_ACC_COLS = ("acc_x_mps2", "acc_y_mps2", "acc_z_mps2")
IMU_GYR_COLS = ("gyr_x_radps", "gyr_y_radps", "gyr_z_radps")
WIFI_COLS = ("t_s", "scan_id", "anchor_id", "rss_dbm")


@dataclass
class Session:
    """Everything one walk holds. Any part but ``meta`` may be absent.

    Attributes
    ----------
    meta : dict
        The contents of ``meta.json`` (see ``docs/format.md``).
    imu : ImuLog or None
        The phone's IMU log.
    wifi : dict of str -> WifiScans
        RSS measurements per device (``"phone"``, ``"watch"``).
    anchors : Anchors or None
        Known anchor positions.
    landmarks : Landmarks or None
        Landmark button presses.
    truth : Trajectory or None
        Exact pose per IMU sample (simulated sessions only), ``method="truth"``; None also when
        the session was read without it (``read_session(..., truth=False)``).
    truth_steps : Steps or None
        Exact step events (simulated sessions only; None when read without the truth).
    pressure : Pressure or None
        Barometer (GetSensorData ``PRES``; not part of the session folder format yet).
    orientation : Orientation or None
        The phone's fused yaw (GetSensorData ``AHRS``; not part of the folder format yet).
    repairs : dict of str -> int
        What the reader repaired, by rule (see the module docstring).
    unknown_anchors : dict of str -> int
        Anchor ids heard but not in the anchor table, with their row counts.
    path : Path or None
        Where it was read from.
    """

    meta: dict[str, Any] = field(default_factory=dict)
    imu: ImuLog | None = None
    wifi: dict[str, WifiScans] = field(default_factory=dict)
    anchors: Anchors | None = None
    landmarks: Landmarks | None = None
    truth: Trajectory | None = None
    truth_steps: Steps | None = None
    pressure: Pressure | None = None
    orientation: Orientation | None = None
    repairs: dict[str, int] = field(default_factory=dict)
    unknown_anchors: dict[str, int] = field(default_factory=dict)
    path: Path | None = None

    @property
    def name(self) -> str:
        return str(self.meta.get("name") or (self.path.name if self.path else "session"))

    @property
    def t_start_s(self) -> float:
        """Earliest time stamp of any sensor (IMU or WiFi), s."""
        ts = [self.imu.t_s[0]] if self.imu is not None and len(self.imu) else []
        ts += [w.t_s[0] for w in self.wifi.values() if len(w)]
        if not ts:
            raise InputError("session has neither IMU nor WiFi data", self.path)
        return float(min(ts))

    @property
    def t_end_s(self) -> float:
        """Latest time stamp of any sensor, s."""
        ts = [self.imu.t_s[-1]] if self.imu is not None and len(self.imu) else []
        ts += [w.t_s[-1] for w in self.wifi.values() if len(w)]
        if not ts:
            raise InputError("session has neither IMU nor WiFi data", self.path)
        return float(max(ts))

    @property
    def start_pose(self) -> tuple[float, float, float] | None:
        """(x_m, y_m, heading_rad) from the metadata, when known."""
        sp = self.meta.get("start_pose")
        if not sp:
            return None
        return float(sp["x_m"]), float(sp["y_m"]), float(sp["heading_rad"])


def new_meta(**kwargs: Any) -> dict[str, Any]:
    """A metadata dict with the format header filled in; keyword arguments are merged in."""
    meta: dict[str, Any] = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "created_by": f"pocketnav {__version__}",
        "name": None,
        "devices": {},
        "start_pose": None,
        "simulated": None,
        "source": None,
    }
    meta.update(kwargs)
    return meta


# --------------------------------------------------------------------------------------- reading


def _read_meta(folder: Path) -> dict[str, Any]:
    p = folder / "meta.json"
    if not p.is_file():
        raise InputError("not a pocketnav session folder: meta.json is missing", folder)
    meta = read_json(p, "a session's meta.json")  # a BOM is accepted, as in the CSV files
    if not isinstance(meta, dict):
        raise InputError("expected a JSON object", p, 1)
    if meta.get("format") != FORMAT_NAME:
        raise InputError(f"expected \"format\": \"{FORMAT_NAME}\", found {meta.get('format')!r}", p)
    v = meta.get("format_version")
    if not isinstance(v, int) or v > FORMAT_VERSION or v < 1:
        raise InputError(f"unsupported format_version {v!r} (this reader knows 1..{FORMAT_VERSION})", p)
    sp = meta.get("start_pose")
    if sp is not None:
        if not isinstance(sp, dict) or not all(k in sp for k in ("x_m", "y_m", "heading_rad")):
            raise InputError("start_pose: expected {x_m, y_m, heading_rad} or null", p)
        try:
            vals = [float(sp[k]) for k in ("x_m", "y_m", "heading_rad")]
        except (TypeError, ValueError):
            raise InputError("start_pose: expected numbers", p) from None
        if not np.all(np.isfinite(vals)):
            raise InputError("start_pose: expected finite numbers", p)
    if not isinstance(meta.get("devices", {}), dict):
        raise InputError("devices: expected an object", p)
    if meta.get("floor_plan") is not None:
        meta["floor_plan"] = check_floor_plan(meta["floor_plan"], p)
    return meta


def _points(v: Any, what: str, path: Path | None, closed: bool) -> list[list[float]]:
    msg = f"{what}: expected a list of [x_m, y_m] points, at least {3 if closed else 2}"
    if not isinstance(v, list) or len(v) < (3 if closed else 2):
        raise InputError(msg, path)
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InputError(msg, path) from None
    if a.ndim != 2 or a.shape[1] != 2 or not np.all(np.isfinite(a)):
        raise InputError(msg + " (finite numbers)", path)
    return a.tolist()


def check_floor_plan(floor: Any, path: str | Path | None = None) -> dict[str, Any]:
    """The optional floor plan of a session (``meta.json`` key ``floor_plan``: ``{"outline": [[x_m,
    y_m], ...], "walls": [[[x_m, y_m], ...], ...]}``, floor-frame metres; the reports draw it),
    checked; InputError naming ``path`` and the key otherwise."""
    p = None if path is None else Path(path)
    if not isinstance(floor, dict) or "outline" not in floor:
        raise InputError("floor_plan: expected {\"outline\": [[x_m, y_m], ...], \"walls\": [...]}", p)
    unknown = sorted(set(floor) - {"outline", "walls"})
    if unknown:
        raise InputError(f"floor_plan: unknown key(s) {unknown} (expected outline, walls)", p)
    walls = floor.get("walls") or []
    if not isinstance(walls, list):
        raise InputError("floor_plan.walls: expected a list of polylines", p)
    return {"outline": _points(floor["outline"], "floor_plan.outline", p, closed=True),
            "walls": [_points(w, f"floor_plan.walls[{i}]", p, closed=False) for i, w in enumerate(walls)]}


def _first_bad_line(t_s: np.ndarray, lines: np.ndarray, bad: np.ndarray) -> int:
    return int(lines[int(np.flatnonzero(bad)[0])])


def read_imu(path: str | Path, repairs: dict[str, int] | None = None, device: str = "phone") -> ImuLog:
    """Read ``imu_<device>.csv`` applying the documented repair rules (see module docstring)."""
    path = Path(path)
    repairs = {} if repairs is None else repairs
    cut: dict[str, int] = {}
    cols = read_table(path, ("t_s",) + IMU_ACC_COLS, IMU_GYR_COLS, counts=cut)
    if cut:
        repairs[f"imu_{device}_unterminated_last_line_dropped"] = 1
    have_gyr = [c in cols for c in IMU_GYR_COLS]
    if any(have_gyr) and not all(have_gyr):
        raise InputError(f"expected all of {list(IMU_GYR_COLS)} or none", path, 1)
    t = cols["t_s"]
    acc = np.column_stack([cols[c] for c in IMU_ACC_COLS])
    gyr = np.column_stack([cols[c] for c in IMU_GYR_COLS]) if all(have_gyr) else None
    lines = cols[LINE]
    finite = np.isfinite(t) & np.all(np.isfinite(acc), axis=1)
    if gyr is not None:
        finite &= np.all(np.isfinite(gyr), axis=1)
    n_nan = int(np.sum(~finite))
    if n_nan:
        repairs[f"imu_{device}_nan_rows_dropped"] = n_nan
        t, acc, lines = t[finite], acc[finite], lines[finite]
        gyr = None if gyr is None else gyr[finite]
    if len(t) < 2:
        raise InputError(f"expected at least 2 valid IMU samples, found {len(t)}", path)
    d = np.diff(t)
    if np.any(d < 0):
        i = int(np.flatnonzero(d < 0)[0]) + 1
        raise InputError(f"time goes backwards: t_s={float(t[i])!r} after {float(t[i - 1])!r} (expected "
                         "increasing time stamps)", path, int(lines[i]))
    dup = np.concatenate([[False], d == 0])
    if np.any(dup):
        repairs[f"imu_{device}_duplicate_t_dropped"] = int(dup.sum())
        keep = ~dup
        t, acc, lines = t[keep], acc[keep], lines[keep]
        gyr = None if gyr is None else gyr[keep]
        d = np.diff(t)
    if len(t) < 2:
        raise InputError("expected at least 2 distinct IMU time stamps", path)
    med = float(np.median(d))
    if not (1e-4 <= med <= 1.0):
        unit = "milliseconds" if med > 1.0 else "nanoseconds or microseconds"
        raise InputError(f"median sampling interval {med:g} s: t_s looks like {unit} "
                         "(expected seconds)", path)
    acc_norm = float(np.median(np.linalg.norm(acc, axis=1)))
    if not (4.0 <= acc_norm <= 20.0):
        hint = " (looks like g: multiply by 9.80665)" if 0.4 <= acc_norm <= 2.0 else ""
        raise InputError(f"median accelerometer norm {acc_norm:.3g}: expected m/s^2 near 9.81{hint}",
                         path)
    if gyr is not None:
        g999 = float(np.quantile(np.linalg.norm(gyr, axis=1), 0.999))
        if g999 > 20.0:
            raise InputError(f"gyroscope norm reaches {g999:.3g}: expected rad/s (looks like deg/s: "
                             "multiply by pi/180)", path)
    n_gaps = int(np.sum(d > GAP_FACTOR * med))
    repairs[f"imu_{device}_gaps"] = n_gaps
    return ImuLog(t, acc, gyr, device)


def read_wifi(
    path: str | Path,
    device: str,
    anchors: Anchors | None = None,
    repairs: dict[str, int] | None = None,
    unknown: dict[str, int] | None = None,
) -> WifiScans:
    """Read ``wifi_<device>.csv`` applying the documented repair rules (see module docstring)."""
    path = Path(path)
    repairs = {} if repairs is None else repairs
    cut: dict[str, int] = {}
    cols = read_table(path, WIFI_COLS, text_columns=("anchor_id",), allow_empty=True, counts=cut)
    if cut:
        repairs[f"wifi_{device}_unterminated_last_line_dropped"] = 1
    t, sid, aid, rss = cols["t_s"], cols["scan_id"], cols["anchor_id"], cols["rss_dbm"]
    lines = cols[LINE]
    if not np.all(np.isfinite(t)):
        raise InputError("t_s: expected finite time stamps", path, _first_bad_line(t, lines, ~np.isfinite(t)))
    bad_sid = ~np.isfinite(sid) | (sid != np.round(sid)) | (np.abs(sid) >= 2.0**62)
    if np.any(bad_sid):
        raise InputError("scan_id: expected an integer", path, _first_bad_line(t, lines, bad_sid))
    nan = np.isnan(rss)
    if np.any(nan):
        repairs[f"wifi_{device}_nan_rows_dropped"] = int(nan.sum())
        keep = ~nan
        t, sid, aid, rss, lines = t[keep], sid[keep], aid[keep], rss[keep], lines[keep]
    out_of_range = ~np.isfinite(rss) | rss_out_of_range(rss)
    if np.any(out_of_range):
        i = int(np.flatnonzero(out_of_range)[0])
        raise InputError(f"rss_dbm={float(rss[i])!r}: expected dBm in {RSS_RANGE_TEXT}", path,
                         int(lines[i]))
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputError(f"time goes backwards: t_s={float(t[i])!r} after {float(t[i - 1])!r}", path, int(lines[i]))
    back = np.flatnonzero(np.diff(sid) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputError("scan_id goes backwards (expected rows grouped by increasing scan)", path,
                         int(lines[i]))
    if len(t):
        key = np.char.add(np.char.add(sid.astype(np.int64).astype(str), "|"), aid)
        _, first = np.unique(key, return_index=True)
        keep = np.zeros(len(t), bool)
        keep[first] = True
        if not keep.all():
            repairs[f"wifi_{device}_duplicate_rows_dropped"] = int((~keep).sum())
            t, sid, aid, rss = t[keep], sid[keep], aid[keep], rss[keep]
    if anchors is not None and len(t):
        known = anchors.index_of(aid) >= 0
        if not known.all():
            repairs[f"wifi_{device}_unknown_anchor_rows_dropped"] = int((~known).sum())
            if unknown is not None:
                ids, cnt = np.unique(aid[~known], return_counts=True)
                for i_, c_ in zip(ids.tolist(), cnt.tolist(), strict=True):
                    unknown[i_] = unknown.get(i_, 0) + int(c_)
            t, sid, aid, rss = t[known], sid[known], aid[known], rss[known]
    return WifiScans(t, sid.astype(np.int64), aid, rss, device)


def read_anchors(path: str | Path) -> Anchors:
    path = Path(path)
    cols = read_table(path, ("anchor_id", "x_m", "y_m"), ("floor",), text_columns=("anchor_id",))
    for c in ("x_m", "y_m"):
        bad = ~np.isfinite(cols[c])
        if np.any(bad):
            raise InputError(f"{c}: expected a finite number", path, int(cols[LINE][np.flatnonzero(bad)[0]]))
    u, first, cnt = np.unique(cols["anchor_id"], return_index=True, return_counts=True)
    if np.any(cnt > 1):
        dupe = u[cnt > 1][0]
        line = int(cols[LINE][np.flatnonzero(cols["anchor_id"] == dupe)[1]])
        raise InputError(f"duplicate anchor_id {str(dupe)!r}", path, line)
    floor = cols.get("floor")
    if floor is not None:
        bad = ~np.isfinite(floor) | (floor != np.round(np.where(np.isfinite(floor), floor, 0.0)))
        if np.any(bad):
            raise InputError("floor: expected an integer", path, _first_bad_line(floor, cols[LINE], bad))
    return Anchors(cols["anchor_id"], cols["x_m"], cols["y_m"], floor)


def read_landmarks(path: str | Path) -> Landmarks:
    path = Path(path)
    cols = read_table(path, ("t_s", "x_m", "y_m"), allow_empty=True)
    for c in ("t_s", "x_m", "y_m"):
        bad = ~np.isfinite(cols[c])
        if np.any(bad):
            raise InputError(f"{c}: expected a finite number", path, int(cols[LINE][np.flatnonzero(bad)[0]]))
    d = np.diff(cols["t_s"])
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0]) + 1
        raise InputError("landmark presses must have strictly increasing t_s", path, int(cols[LINE][i]))
    return Landmarks(cols["t_s"], cols["x_m"], cols["y_m"])


def read_truth(folder: Path) -> tuple[Trajectory | None, Steps | None]:
    pose = steps = None
    p = folder / "truth" / "pose.csv"
    if p.is_file():
        extra_names = _extra_columns(p, {"t_s", "x_m", "y_m", "heading_rad"})
        cols = read_table(p, ("t_s", "x_m", "y_m", "heading_rad"), extra_names)
        extra = {k: cols[k] for k in extra_names}
        pose = Trajectory(cols["t_s"], cols["x_m"], cols["y_m"], "truth",
                          heading_rad=cols["heading_rad"], extra=extra)
    p = folder / "truth" / "steps.csv"
    if p.is_file():
        cols = read_table(p, ("t_s", "step_len_m"), ("delta_pitch_rad",), allow_empty=True)
        steps = Steps(cols["t_s"], cols["step_len_m"], cols.get("delta_pitch_rad"))
    return pose, steps


def _extra_columns(path: Path, known: set[str]) -> list[str]:
    with path.open(encoding="utf-8-sig") as fh:
        header = fh.readline().strip().split(",")
    return [h.strip() for h in header if h.strip() and h.strip() not in known]


def read_session(folder: str | Path, truth: bool = True) -> Session:
    """Read a session folder, validating every file and applying the documented repairs.

    Parameters
    ----------
    folder : str or Path
        The session folder.
    truth : bool
        Read the simulator's exact truth (``truth/pose.csv``, ``truth/steps.csv``). False leaves
        ``Session.truth`` and ``Session.truth_steps`` None without opening either file: for a
        caller that never uses them (``pocketnav track``: the pose file is the largest of a
        simulated session, about 60% of its read).

    Raises
    ------
    InputError
        Naming the file and line for anything that is refused.
    """
    s = read_folder(folder, truth)
    check_time_bases(s)
    return s


def read_folder(folder: str | Path, truth: bool = True) -> Session:
    """:func:`read_session` without its last step, :func:`check_time_bases`: the session-folder
    reader of :mod:`pocketnav.readers`, whose :func:`~pocketnav.readers.load_session` runs that
    check once for a session of any format."""
    folder = Path(folder)
    if not folder.exists():
        raise InputError("session folder not found", folder)
    if not folder.is_dir():
        raise InputError("expected a session folder (a directory with meta.json)", folder)
    meta = _read_meta(folder)
    s = Session(meta=meta, path=folder)
    for name in ("anchors.csv", "imu_phone.csv", "landmarks.csv", "truth/pose.csv",
                 "truth/steps.csv", *(p.name for p in folder.glob("wifi_*.csv"))):
        if (folder / name).is_dir():  # never read as "absent": the user named a file there
            raise InputError("expected a CSV file, found a directory", folder / name)
    if (folder / "anchors.csv").is_file():
        s.anchors = read_anchors(folder / "anchors.csv")
    imu_path = folder / "imu_phone.csv"
    if imu_path.is_file():
        s.imu = read_imu(imu_path, s.repairs, "phone")
    for p in sorted(folder.glob("wifi_*.csv")):
        dev = p.stem[len("wifi_"):]
        s.wifi[dev] = read_wifi(p, dev, s.anchors, s.repairs, s.unknown_anchors)
    if (folder / "landmarks.csv").is_file():
        s.landmarks = read_landmarks(folder / "landmarks.csv")
    if truth:
        s.truth, s.truth_steps = read_truth(folder)
    return s


MAX_GAP_S = 3600.0
"""Largest gap between the span of one log and the span of the reference log (the IMU, else the
first WiFi/BLE log) that :func:`check_time_bases` accepts, s."""

MAX_DURATION_S = 7 * 86400.0
"""Longest session accepted, s (a week; every later array is sized by the duration)."""


def check_time_bases(session: Session) -> None:
    """Refuse a session whose logs do not share one clock: every log (IMU, each WiFi/BLE receiver,
    the landmark presses) must overlap the reference log's span (the IMU, else the first radio
    log) to within :data:`MAX_GAP_S` and last at most 10 times as long plus 10 min (a log in ms
    beside one in s lasts 1000 times as long), and the whole session must last at most
    :data:`MAX_DURATION_S`. A log in milliseconds or in Unix seconds beside an IMU in seconds of
    the recording fails the first rule; the error names both spans (before anything is sized by
    the duration)."""
    spans: list[tuple[str, float, float]] = []
    if session.imu is not None and len(session.imu):
        spans.append((f"imu_{session.imu.device}", float(session.imu.t_s[0]),
                      float(session.imu.t_s[-1])))
    for dev, w in session.wifi.items():
        if len(w):
            spans.append((f"wifi_{dev}", float(np.min(w.t_s)), float(np.max(w.t_s))))
    if session.landmarks is not None and len(session.landmarks):
        spans.append(("landmarks", float(session.landmarks.t_s[0]),
                      float(session.landmarks.t_s[-1])))
    if len(spans) < 1:
        return
    ref, r0, r1 = spans[0]
    for name, a, b in spans[1:]:
        gap = max(a - r1, r0 - b, 0.0)
        longer = (b - a) > 10.0 * (r1 - r0) + 600.0  # ms beside s: 1000x the span
        if gap > MAX_GAP_S or longer:
            raise InputError(f"the logs do not share one clock: {name} spans {a:.6g}..{b:.6g} s but "
                             f"{ref} spans {r0:.6g}..{r1:.6g} s ({gap:.3g} s apart; time stamps "
                             "in ms, or Unix time beside the recording's own seconds?)",
                             session.path)
    t0 = min(sp[1] for sp in spans)
    t1 = max(sp[2] for sp in spans)
    if t1 - t0 > MAX_DURATION_S:
        raise InputError(f"the session lasts {t1 - t0:.3g} s, more than the {MAX_DURATION_S:.0f} s "
                         "accepted (a clock in the wrong unit?)", session.path)


# --------------------------------------------------------------------------------------- writing


def write_session(session: Session, folder: str | Path, overwrite: bool = False) -> Path:
    """Write a session folder atomically (nothing is left behind if writing fails).

    Returns the folder path. ``meta.json`` gets the format header if it is missing.
    """
    folder = Path(folder)
    meta = new_meta()
    meta.update(session.meta)
    meta["format"], meta["format_version"] = FORMAT_NAME, FORMAT_VERSION
    if meta.get("name") is None:
        meta["name"] = folder.name
    with atomic_dir(folder, overwrite=overwrite) as tmp:
        (tmp / "meta.json").write_text(json.dumps(meta, indent=2, sort_keys=False) + "\n",
                                       encoding="utf-8")
        if session.imu is not None:
            cols: dict[str, np.ndarray] = {"t_s": session.imu.t_s}
            for k, c in enumerate(IMU_ACC_COLS):
                cols[c] = session.imu.acc_b_mps2[:, k]
            if session.imu.gyr_b_radps is not None:
                for k, c in enumerate(IMU_GYR_COLS):
                    cols[c] = session.imu.gyr_b_radps[:, k]
            (tmp / f"imu_{session.imu.device}.csv").write_text(format_table(cols), encoding="utf-8")
        for dev, w in session.wifi.items():
            cols = {"t_s": w.t_s, "scan_id": w.scan_id, "anchor_id": w.anchor_id, "rss_dbm": w.rss_dbm}
            (tmp / f"wifi_{dev}.csv").write_text(format_table(cols), encoding="utf-8")
        if session.anchors is not None:
            a = session.anchors
            cols = {"anchor_id": a.anchor_id, "x_m": a.x_m, "y_m": a.y_m,
                    "floor": np.asarray(a.floor)}
            (tmp / "anchors.csv").write_text(format_table(cols), encoding="utf-8")
        if session.landmarks is not None:
            lm = session.landmarks
            (tmp / "landmarks.csv").write_text(
                format_table({"t_s": lm.t_s, "x_m": lm.x_m, "y_m": lm.y_m}), encoding="utf-8")
        if session.truth is not None or session.truth_steps is not None:
            (tmp / "truth").mkdir()
        if session.truth is not None:
            tr = session.truth
            if tr.heading_rad is None:
                raise InputError("truth trajectory needs heading_rad")
            cols = {"t_s": tr.t_s, "x_m": tr.x_m, "y_m": tr.y_m, "heading_rad": tr.heading_rad}
            cols.update(tr.extra)
            (tmp / "truth" / "pose.csv").write_text(format_table(cols), encoding="utf-8")
        if session.truth_steps is not None:
            st = session.truth_steps
            cols = {"t_s": st.t_s, "step_len_m": st.step_len_m}
            if st.delta_pitch_rad is not None:
                cols["delta_pitch_rad"] = st.delta_pitch_rad
            (tmp / "truth" / "steps.csv").write_text(format_table(cols), encoding="utf-8")
    return folder
