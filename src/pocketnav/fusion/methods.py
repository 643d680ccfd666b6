"""The method table: every positioning method as one :class:`MethodSpec`, and running them.

A method is a position source, the receivers and the ranging that feed it, a filter and a smoother.
Its name is generated from those parts (:attr:`MethodSpec.name`) and looked up in one place
(:func:`method_spec`); everything that lists methods (the CLI's ``--method`` choices and help, the
report's tables, tuning, the studies) reads :data:`TABLE`. Adding a method is one new entry
(:func:`register`).

==================  ========================================================================
``imu``             PDR only: step-and-heading positions (:func:`pocketnav.imu.run_imu`)
                    sampled on the 1 s epoch grid.
``wls-phone``       WLS fixes from the phone alone, path-loss ranging.
``ekf-phone``       The paper's EKF (:mod:`pocketnav.fusion.ekf`) fed with the ``wls-phone``
                    fixes and the PDR speed and heading per epoch.
``wls-smart``       WLS fixes from phone + watch, two-receiver GMM ranging.
``ekf-smart``       The paper's EKF fed with the ``wls-smart`` fixes (the paper's system).
``*-hb``            Beyond the paper: the EKF with a PDR heading-bias state
                    (:mod:`pocketnav.fusion.ekf_hb`).
``*-tc``            Beyond the paper: the tightly-coupled EKF (:mod:`pocketnav.fusion.ekf_tc`)
                    that takes each range instead of the WLS fix; ``-pl-`` ranges each receiver
                    with its own path-loss model instead of the paired GMM.
``*-rts``           Beyond the paper: the offline RTS-smoothed track of the filter
                    (:mod:`pocketnav.fusion.smoother`).
``pf-*``            Beyond the paper, map-aware: the particle filter in the session's walkable
                    space (:mod:`pocketnav.fusion.particle`; needs the ``floor_plan``).
``*-rts-map``       Beyond the paper, map-aware: the RTS-smoothed track snapped to the walkable
                    space (map matching, :meth:`pocketnav.walkable.WalkableSpace.match`).
``pf-*-smooth``     Beyond the paper, map-aware, offline: the fixed-lag smoother of the particle
                    filter (:func:`pocketnav.fusion.particle.run_particle_smooth`).
==================  ========================================================================

Every track is a :class:`~pocketnav.records.Trajectory` on the session's epoch grid
(:func:`pocketnav.epochs.epoch_times`): WLS tracks have NaN rows where there was no fix; filter
tracks are complete and carry ``cov_m2``, ``v_mps``, ``heading_rad`` and, in ``extra``, the per-epoch
``nis`` and ``nis_dof``. The paper's filters take the WLS fixes as position measurements except those
flagged degenerate (:func:`usable_fixes`). Every filter starts from the session's start pose
(``pocketnav.imu.start_pose_of``) at the session start ``t0`` with speed 0.

What cannot be computed is never silently dropped: a session without WiFi still gets its IMU track,
the WLS tracks are all-NaN and the filters run on speed and heading alone; each such situation adds a
line to ``MethodsResult.notes`` (and :func:`run_method` emits it as a :class:`FusionWarning`).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.epochs import EPOCH_S, epoch_times, n_epochs
from pocketnav.errors import InputError
from pocketnav.fusion import ahead
from pocketnav.fusion.config import CONFIG_TYPES, FusionConfig
from pocketnav.fusion.ekf import measurement_arrays, run_ekf
from pocketnav.fusion.ekf_hb import q_per_s_hb, run_ekf_hb
from pocketnav.fusion.smoother import rts_smooth
from pocketnav.imu import ImuConfig, StepModel, run_imu, start_pose_of
from pocketnav.records import Trajectory
from pocketnav.rss.fixes import METHODS as WLS_METHODS
from pocketnav.rss.fixes import WlsConfig, ranged_observations, wls_fixes
from pocketnav.rss.ranges import epoch_ranges
from pocketnav.session import Session

FloatArray = NDArray[np.float64]

SOURCES = ("none", "fixes", "ranges")
FILTERS = ("none", "paper", "heading-bias", "tight", "particle")
SMOOTHERS = ("none", "rts", "rts-map", "smooth")
RANGINGS = ("pathloss", "gmm")
_FILTER_SUFFIX = {"paper": "", "heading-bias": "-hb", "tight": "-tc", "particle": ""}
_FILTER_CONFIG = {"paper": "ekf", "heading-bias": "ekf_hb", "tight": "ekf_tc"}


class FusionWarning(UserWarning):
    """A method could only be computed partially (e.g. no WiFi: no fixes, EKF on PDR alone)."""


@dataclass(frozen=True)
class MethodSpec:
    """One positioning method.

    Attributes
    ----------
    source : {"none", "fixes", "ranges"}
        Position source: none (PDR alone), WLS fixes, or per-anchor ranges (tightly coupled).
    receivers : tuple of str
        The receivers whose WiFi/BLE feeds the source: ``("phone",)`` or ``("phone", "watch")``.
    ranging : {"pathloss", "gmm"} or None
        How an RSS becomes a distance (None without a radio source).
    filter : {"none", "paper", "heading-bias", "tight"}
        The filter: none (the source itself), the paper's EKF, the heading-bias EKF or the
        tightly-coupled EKF (which needs ``source="ranges"``).
    smoother : {"none", "rts", "rts-map", "smooth"}
        RTS smoothing of the filter's run (an offline track), also map-matched (``rts-map``), or
        the particle filter's fixed-lag smoother (``smooth``, particle filter only).
    paper : bool
        One of the paper's five methods (its tables).
    tuned : bool
        Tuned on the calibration walk together with the other tuned methods of its
        ``config_key`` (one configuration for them all, as the paper's two EKFs share one).
    summary : str
        One line for the CLI's help.
    """

    source: str
    receivers: tuple[str, ...] = ()
    ranging: str | None = None
    filter: str = "none"
    smoother: str = "none"
    paper: bool = False
    tuned: bool = False
    summary: str = ""

    def __post_init__(self) -> None:
        bad = (self.source not in SOURCES or self.filter not in FILTERS
               or self.smoother not in SMOOTHERS
               or (self.source == "none") != (self.ranging is None and not self.receivers)
               or (self.ranging is not None and self.ranging not in RANGINGS)
               or (self.filter == "tight" and self.source != "ranges")
               or (self.source == "ranges" and self.filter not in ("tight", "particle"))
               or (self.filter == "particle" and self.smoother not in ("none", "smooth"))
               or (self.smoother == "smooth" and self.filter != "particle")
               or (self.filter == "none" and self.smoother != "none")
               or (self.source != "none" and self.wls not in WLS_METHODS))
        if bad:
            raise InputError(f"inconsistent method spec: {self!r}")

    @property
    def wls(self) -> str:
        """The WLS method (:data:`pocketnav.rss.fixes.METHODS`) whose receivers and ranging give
        this method's fixes or ranges ("" for PDR alone)."""
        if self.source == "none":
            return ""
        rx = "phone" if self.receivers == ("phone",) else "smart"
        default = "pathloss" if rx == "phone" else "gmm"
        tag = "" if self.ranging == default else "-pl" if self.ranging == "pathloss" else "-gmm"
        return f"wls-{rx}{tag}"

    @property
    def name(self) -> str:
        """The method's name, generated from its parts: ``imu``; ``wls-<rx>``;
        ``ekf-<rx>[-hb|-tc][-rts]`` with ``<rx>`` = ``phone`` / ``smart`` and a ranging tag
        (``-pl``, ``-gmm``) when it is not the receivers' default."""
        if self.source == "none":
            return "imu"
        if self.filter == "none":
            return self.wls
        if self.filter == "particle":
            return "pf" + self.wls[3:] + ("-fix" if self.source == "fixes" else "") \
                + ("-smooth" if self.smoother == "smooth" else "")
        return ("ekf" + self.wls[3:] + _FILTER_SUFFIX[self.filter]
                + {"none": "", "rts": "-rts", "rts-map": "-rts-map"}[self.smoother])

    @property
    def config_key(self) -> str | None:
        """Where its configuration lives in :class:`FusionConfig` (None: no filter)."""
        return _FILTER_CONFIG.get(self.filter)

    @property
    def needs_plan(self) -> bool:
        """Map-aware: needs the session's floor plan (the particle filter, map matching)."""
        return self.filter == "particle" or self.smoother == "rts-map"

    @property
    def needs_imu(self) -> bool:
        return self.source == "none" or self.filter != "none"

    @property
    def causal(self) -> bool:
        """An estimate uses only the measurements up to its epoch (not smoothed)."""
        return self.smoother == "none"


def _table(*specs: MethodSpec) -> dict[str, MethodSpec]:
    return {s.name: s for s in specs}


PH, SM = ("phone",), ("phone", "watch")
TABLE: dict[str, MethodSpec] = _table(
    MethodSpec("none", paper=True, summary="PDR alone"),
    MethodSpec("fixes", PH, "pathloss", paper=True, summary="WLS fixes, phone, path-loss ranges"),
    MethodSpec("fixes", PH, "pathloss", "paper", paper=True, tuned=True,
               summary="the paper's EKF on wls-phone"),
    MethodSpec("fixes", SM, "gmm", paper=True, summary="WLS fixes, phone + watch, GMM ranges"),
    MethodSpec("fixes", SM, "gmm", "paper", paper=True, tuned=True,
               summary="the paper's EKF on wls-smart (the paper's system)"),
    MethodSpec("fixes", PH, "pathloss", "heading-bias", tuned=True,
               summary="EKF with a PDR heading-bias state"),
    MethodSpec("fixes", SM, "gmm", "heading-bias", tuned=True,
               summary="EKF with a PDR heading-bias state"),
    MethodSpec("ranges", PH, "pathloss", "tight", tuned=True,
               summary="tightly coupled: each range into the filter"),
    MethodSpec("ranges", SM, "gmm", "tight", tuned=True,
               summary="tightly coupled, paired GMM ranges"),
    MethodSpec("ranges", SM, "pathloss", "tight", tuned=True,
               summary="tightly coupled, each receiver's path-loss ranges (the best causal)"),
    MethodSpec("fixes", SM, "gmm", "paper", "rts", summary="offline RTS-smoothed"),
    MethodSpec("fixes", SM, "gmm", "heading-bias", "rts", summary="offline RTS-smoothed"),
    MethodSpec("ranges", PH, "pathloss", "tight", "rts", summary="offline RTS-smoothed"),
    MethodSpec("ranges", SM, "gmm", "tight", "rts", summary="offline RTS-smoothed"),
    MethodSpec("ranges", SM, "pathloss", "tight", "rts", summary="offline RTS-smoothed (the best)"),
    MethodSpec("ranges", SM, "pathloss", "particle",
               summary="map-aware particle filter on each receiver's path-loss ranges"),
    MethodSpec("ranges", SM, "pathloss", "tight", "rts-map",
               summary="offline RTS-smoothed, snapped to the walkable space"),
    MethodSpec("ranges", SM, "pathloss", "particle", "smooth",
               summary="offline fixed-lag smoother of the map-aware particle filter"),
)
"""Every method, the paper's five first in the paper's order."""


def register(spec: MethodSpec) -> MethodSpec:
    """Add a method to :data:`TABLE` (its name must be new); returns it."""
    if spec.name in TABLE:
        raise InputError(f"method {spec.name!r} is already in the method table")
    TABLE[spec.name] = spec
    return spec


def unregister(name: str) -> None:
    """Remove a method added by :func:`register` (the built-in ones stay)."""
    if name in _BUILTIN:
        raise InputError(f"method {name!r} is built in")
    TABLE.pop(name, None)


def method_spec(name: str) -> MethodSpec:
    """The spec of the method ``name``; InputError listing the methods for an unknown name."""
    spec = TABLE.get(name)
    if spec is None:
        raise InputError(f"unknown method {name!r}; expected one of {', '.join(TABLE)}")
    return spec


def map_free_names() -> tuple[str, ...]:
    """The methods that need no floor plan, in table order (the demo's default set)."""
    return tuple(n for n, s in TABLE.items() if not s.needs_plan)


def method_names(paper: bool | None = None, **parts: Any) -> tuple[str, ...]:
    """Names of the methods in table order, optionally only the paper's (``paper=True``), the others
    (``paper=False``) or those whose spec attributes equal ``parts`` (e.g. ``filter="tight"``)."""
    return tuple(n for n, s in TABLE.items() if (paper is None or s.paper == paper)
                 and all(getattr(s, k) == v for k, v in parts.items()))


_BUILTIN = frozenset(TABLE)
PAPER_METHODS = method_names(paper=True)
"""The paper's five methods, in its order."""
METHODS = PAPER_METHODS


def methods_help() -> str:
    """The CLI's ``--method`` help, generated from the table."""
    return "; ".join(f"{n} ({s.summary})" if s.summary else n for n, s in TABLE.items())


@dataclass
class FusionInputs:
    """What the methods are built from, computed once per session.

    Attributes
    ----------
    t0_s : float
        Session start (time of the filters' initial state), s.
    t_s : (n,) float
        Epoch time stamps (ends of the 1 s epochs), s.
    start_pose : (x_m, y_m, heading_rad) or None
    imu : ImuResult or None
    imu_xy_m : (n, 2) float or None
        PDR position at each epoch.
    v_mps, heading_rad : (n,) float or None
        PDR speed and heading per epoch (the filters' measurements).
    fixes : dict WLS method -> Trajectory
        WLS fixes (all-NaN when the method had no data).
    ranges : dict WLS method -> pocketnav.rss.ranges.EpochRanges
        Per-epoch ranges, for the tightly-coupled methods.
    walkable : pocketnav.walkable.WalkableSpace or None
        The session's walkable space (from its ``floor_plan``), for the map-aware methods.
    notes : list of str
        What could not be computed and why.
    """

    t0_s: float
    t_s: FloatArray
    start_pose: tuple[float, float, float] | None = None
    imu: Any = None
    imu_xy_m: FloatArray | None = None
    v_mps: FloatArray | None = None
    heading_rad: FloatArray | None = None
    fixes: dict[str, Trajectory] = field(default_factory=dict)
    ranges: dict[str, Any] = field(default_factory=dict)
    walkable: Any = None
    notes: list[str] = field(default_factory=list)


@dataclass
class MethodsResult:
    """Tracks of the requested methods on one session (see :func:`run_methods`)."""

    tracks: dict[str, Trajectory]
    runs: dict[str, Any]
    inputs: FusionInputs
    notes: list[str]
    fusion: FusionConfig


def run_config(fusion: FusionConfig, imu_config: ImuConfig | None = None,
               wls_config: WlsConfig | None = None) -> dict[str, Any]:
    """The configuration a results file records for :func:`run_methods`: every filter's (by
    :class:`FusionConfig` key), the IMU block's (``imu``) and the WLS fixes' (``wls``); the
    defaults where none is given, as :func:`run_methods` then uses them. A results file's
    ``config`` block read back as filter configurations (``pocketnav track --ekf-config``) takes
    the filter keys only."""
    return {**fusion.to_dict(), "imu": (imu_config or ImuConfig()).to_dict(),
            "wls": asdict(wls_config or WlsConfig())}


def _empty_fixes(t_s: FloatArray, name: str) -> Trajectory:
    n = len(t_s)
    nan = np.full(n, np.nan)
    return Trajectory(t_s, nan, nan, name, cov_m2=np.full((n, 2, 2), np.nan),
                      extra={"n_anchors": np.zeros(n), "degenerate": np.zeros(n)})


def prepare_inputs(session: Session, model: Any, names: Sequence[str] = METHODS,
                   epoch_s: float = EPOCH_S, strict: bool = False,
                   imu_config: ImuConfig | None = None,
                   wls_config: WlsConfig | None = None) -> FusionInputs:
    """Run the IMU block and the WLS fixes / ranges needed by ``names`` once.

    Parameters
    ----------
    session : Session
    model : pocketnav.model.PositioningModel or None
        Fitted RSS models (``model.rss``) and step model (``model.step_model``); None allows
        only ``imu``.
    names : sequence of str
        Methods that will be built (names of :data:`TABLE`).
    strict : bool
        Raise :class:`InputError` when a requested method cannot be computed at all (no IMU for
        ``imu``/filters, no model for the radio methods) instead of noting it.
    imu_config, wls_config : optional
        The IMU block's and the WLS fixes' configurations (default: their defaults).
    """
    specs = [method_spec(nm) for nm in names]
    t0 = session.t_start_s
    t = epoch_times(t0, n_epochs(t0, session.t_end_s, epoch_s), epoch_s)
    inp = FusionInputs(t0_s=t0, t_s=t)
    wcfg = WlsConfig() if wls_config is None else wls_config
    if any(s.needs_imu for s in specs):
        if session.imu is None or len(session.imu) < 2:
            msg = "no phone IMU in the session: imu and filter methods cannot be computed"
            if strict:
                raise InputError(msg, session.path)
            inp.notes.append(msg)
        else:
            inp.start_pose = start_pose_of(session)
            step_model = getattr(model, "step_model", None) or StepModel.DEFAULT
            if getattr(model, "step_model", None) is None:
                inp.notes.append("no fitted step model in the model file: using StepModel.DEFAULT")
            inp.imu = run_imu(session.imu, inp.start_pose, step_model=step_model,
                              config=ImuConfig() if imu_config is None else imu_config)
            inp.imu_xy_m = np.asarray(inp.imu.position_at(t), dtype=float).reshape(len(t), 2)
            v, h = inp.imu.speed_heading(t)
            inp.v_mps = np.asarray(v, dtype=float).reshape(-1)
            inp.heading_rad = np.asarray(h, dtype=float).reshape(-1)
    need_filters = any(s.filter != "none" for s in specs)
    ranged: dict[str, Any] = {}  # pairing + ranging per WLS method, shared with its ranges
    for w in sorted({s.wls for s in specs if s.source != "none"}):
        devs = [d for d in WLS_METHODS[w][0] if d in session.wifi and len(session.wifi[d])]
        if model is None:
            msg = f"{w}: no positioning model given (pocketnav calibrate ...): no WLS fixes"
            if strict:
                users = ", ".join(s.name for s in specs if s.wls == w)
                raise InputError(f"{users} needs a positioning model: pass --model MODEL (made by "
                                 "pocketnav calibrate on a walk with known positions)")
            inp.notes.append(msg)
            inp.fixes[w] = _empty_fixes(t, w)
        elif not devs or (WLS_METHODS[w][0] == ("phone",) and "phone" not in devs) \
                or session.anchors is None:
            what = "no anchors table" if session.anchors is None else \
                f"no WiFi from {' or '.join(WLS_METHODS[w][0])}"
            inp.notes.append(f"{w}: {what} in the session: no WLS fixes"
                             + ("; the EKF runs on PDR speed and heading alone"
                                if need_filters else ""))
            inp.fixes[w] = _empty_fixes(t, w)
        else:
            ahead.wait(["gmm"])  # each kernel a child compiles (pipeline.track_session), before
            ranged[w] = ranged_observations(session, model, w, wcfg)  # its first call
            ahead.wait(["wls"])  # if a child compiles it (pipeline.track_session)
            fx = wls_fixes(session, model, w, wcfg, ranged=ranged[w])
            inp.fixes[w] = fx
            if int(fx.has_fix.sum()) == 0:
                inp.notes.append(f"{w}: no epoch had a fix (fewer than 3 anchors everywhere)")
    if any(s.needs_plan for s in specs):
        from pocketnav.walkable import from_session_plan  # on use, like the filters below

        inp.walkable = from_session_plan(session.meta.get("floor_plan"))
        if inp.walkable is None:
            msg = ("no floor plan in the session (meta.json floor_plan): the map-aware methods "
                   "cannot be computed")
            if strict:
                raise InputError(msg, session.path)
            inp.notes.append(msg)
    for w in sorted({s.wls for s in specs if s.source == "ranges"}):
        r = epoch_ranges(session, model, w, ranged=ranged.get(w))
        inp.ranges[w] = r
        if w in ranged:  # without data the fixes' note already says why
            inp.notes += [f"tightly coupled: {n}" for n in r.notes]
    return inp


def usable_fixes(fixes: Trajectory) -> FloatArray:
    """(n, 2) WLS fixes the EKF takes as position measurements: NaN where there is no fix and where
    the fix is flagged degenerate (``extra["degenerate"]`` = 1: collinear anchors or parallel
    directions, where the mirror ambiguity makes the fix unreliable), so such epochs update speed
    and heading only (the rule stated in :mod:`pocketnav.fusion.ekf`)."""
    xy = np.array(fixes.xy_m, dtype=float)
    deg = fixes.extra.get("degenerate")
    if deg is not None:
        xy[np.asarray(deg, dtype=float) > 0] = np.nan
    return xy


def _usable_track(fixes: Trajectory) -> Trajectory:
    xy = usable_fixes(fixes)
    return Trajectory(fixes.t_s, xy[:, 0], xy[:, 1], fixes.method, cov_m2=fixes.cov_m2)


def _filter_trajectory(run: Any, name: str, extra: dict[str, Any]) -> Trajectory:
    return Trajectory(run.t_s, run.x[:, 0], run.x[:, 1], name, cov_m2=run.P[:, :2, :2],
                      v_mps=run.x[:, 2], heading_rad=run.x[:, 3], extra=extra)


def filter_track(inputs: FusionInputs, name: str, config: Any = None) -> tuple[Trajectory, Any]:
    """The filter method ``name`` from prepared inputs; ``config`` is the configuration of its
    :attr:`MethodSpec.config_key` (an ``EkfConfig`` or a ``TcEkfConfig``; None: the defaults).
    Returns the track and the filter's run, smoothed for ``-rts`` methods."""
    spec = method_spec(name)
    if spec.filter == "none":
        raise InputError(f"{name}: not a filter method")
    if spec.needs_plan and inputs.walkable is None:
        raise InputError(f"{name}: needs the session's floor plan (meta.json floor_plan)")
    # the particle filter's and the tightly coupled filter's modules (and their kernels, ~0.1 s
    # of import) are imported when one of their methods runs, not by every command
    if spec.filter == "particle":
        from pocketnav.fusion.particle import ParticleConfig, pf_track

        if config is not None and not isinstance(config, ParticleConfig):
            raise InputError(f"{name}: expected a ParticleConfig, got {type(config).__name__}")
        src = {"ranges": inputs.ranges.get(spec.wls)} if spec.source == "ranges" else \
            {"fixes": _usable_track(inputs.fixes[spec.wls])}
        if spec.source == "ranges" and src["ranges"] is None:
            raise InputError(f"{name}: the inputs have no {spec.wls} ranges (prepare_inputs with {name})")
        return pf_track(inputs, inputs.walkable, name, config=config,
                        smooth=spec.smoother == "smooth", **src)
    if spec.smoother == "rts-map":  # map matching of the smoothed track
        base = name[:-len("-map")]
        tr, run = filter_track(inputs, base, config)
        xy = inputs.walkable.match(tr.xy_m)
        return Trajectory(tr.t_s, xy[:, 0], xy[:, 1], name, cov_m2=tr.cov_m2, v_mps=tr.v_mps,
                          heading_rad=tr.heading_rad, extra=dict(tr.extra)), run
    if inputs.imu is None or inputs.start_pose is None or inputs.v_mps is None \
            or inputs.heading_rad is None:
        raise InputError(f"{name}: needs the phone IMU (speed and heading)")
    key = spec.config_key
    assert key is not None
    typ: Any = CONFIG_TYPES[key]  # EkfConfig or TcEkfConfig, by the spec
    cfg = typ() if config is None else config
    if not isinstance(cfg, typ):
        raise InputError(f"{name}: expected a {typ.__name__}, got "
                         f"{type(cfg).__name__}")
    if spec.filter == "tight":
        from pocketnav.fusion.ekf_tc import tc_track

        if spec.wls not in inputs.ranges:
            raise InputError(f"{name}: the inputs have no {spec.wls} ranges (prepare_inputs with {name})")
        tr, tc_run = tc_track(inputs, inputs.ranges[spec.wls], name, cfg)
        if spec.smoother == "none":
            return tr, tc_run
        sm = rts_smooth(tc_run, cfg.q_per_s)
        extra = dict(tr.extra)
        extra["heading_bias_rad"] = sm.x[:, 4]
        if "range_bias_rms_m" in extra:  # the smoothed biases, not the causal filter's
            extra["range_bias_rms_m"] = np.sqrt(np.mean(sm.range_bias_m ** 2, axis=1))
        return _filter_trajectory(sm, name, extra), sm
    fx = inputs.fixes[spec.wls]
    z, R, mask = measurement_arrays(usable_fixes(fx), inputs.v_mps, inputs.heading_rad, cfg,
                                    fx.cov_m2)
    x0 = np.array([inputs.start_pose[0], inputs.start_pose[1], 0.0, inputs.start_pose[2]])
    hb = spec.filter == "heading-bias"
    if hb:
        run = run_ekf_hb(x0, inputs.t0_s, inputs.t_s, z, R, mask, cfg)
        q = q_per_s_hb(cfg)
    else:
        run = run_ekf(x0, inputs.t0_s, inputs.t_s, z, R, mask, cfg)
        q = cfg.q_per_s
    if spec.smoother == "rts":
        run = rts_smooth(run, q)
    extra = {"nis": run.nis, "nis_dof": run.dof.astype(float)}
    if hb:
        extra["heading_bias_rad"] = run.x[:, 4]
    if "n_anchors" in fx.extra:
        extra["n_anchors"] = fx.extra["n_anchors"]
    if cfg.gate_chi2 > 0 and not hb:
        extra["gated"] = run.gated.astype(float)
    return _filter_trajectory(run, name, extra), run


def imu_track(inputs: FusionInputs) -> Trajectory:
    """The ``imu`` method (PDR on the epoch grid) from prepared inputs."""
    if inputs.imu_xy_m is None:
        raise InputError("imu: needs the phone IMU")
    return Trajectory(inputs.t_s, inputs.imu_xy_m[:, 0], inputs.imu_xy_m[:, 1], "imu",
                      v_mps=inputs.v_mps, heading_rad=inputs.heading_rad)


def run_methods(session: Session, model: Any, names: Sequence[str] = METHODS,
                fusion: FusionConfig | None = None, epoch_s: float = EPOCH_S,
                strict: bool = False, inputs: FusionInputs | None = None,
                imu_config: ImuConfig | None = None,
                wls_config: WlsConfig | None = None) -> MethodsResult:
    """Tracks of several methods on one session, sharing the IMU and radio work.

    ``fusion``: the filters' configurations (default: the model's ``fusion``, else the defaults).
    Methods that cannot be computed at all (no IMU for ``imu``/filters) are left out with a note
    (or raise with ``strict=True``).
    """
    fus = fusion if fusion is not None else getattr(model, "fusion", None) or FusionConfig()
    if not isinstance(fus, FusionConfig):
        raise InputError(f"run_methods: fusion must be a FusionConfig, got {type(fus).__name__}")
    inp = prepare_inputs(session, model, names, epoch_s, strict, imu_config, wls_config) \
        if inputs is None else inputs
    ahead.wait()  # the filters' kernels, if a child compiles them (pipeline.track_session)
    tracks: dict[str, Trajectory] = {}
    runs: dict[str, Any] = {}
    for nm in names:
        spec = method_spec(nm)
        if spec.source == "none":
            if inp.imu_xy_m is not None:
                tracks[nm] = imu_track(inp)
        elif spec.filter == "none":
            tracks[nm] = inp.fixes[spec.wls]
        elif inp.imu is not None and spec.needs_plan and inp.walkable is None:
            continue  # noted by prepare_inputs
        elif inp.imu is not None:
            cfg = None if spec.config_key is None else fus.of(spec.config_key)
            tracks[nm], runs[nm] = filter_track(inp, nm, cfg)
    return MethodsResult(tracks, runs, inp, list(inp.notes), fus)


def run_method(session: Session, model: Any, name: str, fusion: FusionConfig | None = None,
               epoch_s: float = EPOCH_S) -> Trajectory:
    """The track of one method of :data:`TABLE` (``fusion``: as in :func:`run_methods`).
    Notes about what could not be computed are emitted as :class:`FusionWarning`.

    Raises
    ------
    InputError
        Unknown method, or a method that cannot be computed at all from this session.
    """
    method_spec(name)
    res = run_methods(session, model, [name], fusion, epoch_s, strict=True)
    for note in res.notes:
        warnings.warn(note, FusionWarning, stacklevel=2)
    return res.tracks[name]
