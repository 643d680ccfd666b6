"""The paper's five methods on one session, by name.

=============  ===========================================================================
``imu``        PDR only: step-and-heading positions (:func:`pocketnav.imu.run_imu`) sampled
               on the 1 s epoch grid (``ImuResult.position_at``).
``wls-phone``  WLS fixes from the phone alone, path-loss ranging
               (:func:`pocketnav.rss.wls_fixes` method ``"wls-phone"``).
``ekf-phone``  The EKF (:mod:`pocketnav.fusion.ekf`) fed with the ``wls-phone`` fixes and the
               PDR speed and heading per epoch (``ImuResult.speed_heading``).
``wls-smart``  WLS fixes from phone + watch, two-receiver GMM ranging (method ``"wls-smart"``).
``ekf-smart``  The EKF fed with the ``wls-smart`` fixes and the PDR speed and heading.
=============  ===========================================================================

Every track is a :class:`~pocketnav.records.Trajectory` on the session's epoch grid
(:func:`pocketnav.epochs.epoch_times`): WLS tracks have NaN rows where there was no fix; EKF tracks
are complete and carry ``cov_m2``, ``v_mps``, ``heading_rad`` and, in ``extra``, the per-epoch
``nis`` and ``nis_dof`` (measurement rows used: 4 with a fix, 2 without). The EKF methods take the
WLS fixes as position measurements except those flagged degenerate (:func:`usable_fixes`); the WLS
methods' own tracks keep every fix, flagged.

The EKF starts from the session's start pose (``pocketnav.imu.start_pose_of``: the recorded start
pose, else the first landmark and the direction to the second) at the session start ``t0``, with
speed 0 and the configured initial covariance.

What cannot be computed is never silently dropped: a session without WiFi still gets its IMU track,
the WLS tracks are all-NaN and the EKF runs on speed and heading alone (dead reckoning through the
filter); each such situation adds a line to ``MethodsResult.notes`` (and :func:`run_method` emits it
as a :class:`FusionWarning`).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.epochs import EPOCH_S, epoch_times, n_epochs
from pocketnav.errors import InputError
from pocketnav.fusion.ekf import EkfConfig, EkfRun, measurement_arrays, run_ekf
from pocketnav.records import Trajectory
from pocketnav.session import Session

FloatArray = NDArray[np.float64]

METHODS = ("imu", "wls-phone", "ekf-phone", "wls-smart", "ekf-smart")
"""The five methods of the paper, in its order."""

EXTRA_METHODS = ("ekf-phone-hb", "ekf-smart-hb", "ekf-phone-tc", "ekf-smart-tc", "ekf-smart-pl-tc",
                 "ekf-smart-rts", "ekf-smart-hb-rts", "ekf-phone-tc-rts", "ekf-smart-tc-rts",
                 "ekf-smart-pl-tc-rts")
"""Beyond the paper: the EKF with a PDR heading-bias state (``*-hb``,
:mod:`pocketnav.fusion.ekf_hb`), the tightly-coupled EKF that takes the ranges instead of the WLS
fixes (``*-tc``, :mod:`pocketnav.fusion.ekf_tc`; ``ekf-smart-pl-tc`` ranges each receiver's
measurements with its own path-loss model instead of the GMM), and the offline RTS-smoothed tracks of the
filters (``*-rts``, :mod:`pocketnav.fusion.smoother`; an epoch's estimate also uses the later
measurements)."""

ALL_METHODS = METHODS + EXTRA_METHODS

_DEVICES_OF = {"wls-phone": ("phone",), "wls-smart": ("phone", "watch"),
               "wls-smart-pl": ("phone", "watch")}


class FusionWarning(UserWarning):
    """A method could only be computed partially (e.g. no WiFi: no fixes, EKF on PDR alone)."""


@dataclass
class FusionInputs:
    """What the methods are built from, computed once per session.

    Attributes
    ----------
    t0_s : float
        Session start (time of the EKF's initial state), s.
    t_s : (n,) float
        Epoch time stamps (ends of the 1 s epochs), s.
    start_pose : (x_m, y_m, heading_rad) or None
        Start pose used by PDR and the EKF.
    imu : ImuResult or None
        The IMU block's result.
    imu_xy_m : (n, 2) float or None
        PDR position at each epoch.
    v_mps, heading_rad : (n,) float or None
        PDR speed and heading per epoch (the EKF's measurements).
    fixes : dict name -> Trajectory
        WLS fixes per WLS method (all-NaN when the method had no data).
    ranges : dict name -> pocketnav.fusion.ekf_tc.EpochRanges
        Per-epoch ranges per WLS method, for the tightly-coupled methods (empty with a note when
        the method had no data).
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
    notes: list[str] = field(default_factory=list)


@dataclass
class MethodsResult:
    """Tracks of the requested methods on one session (see :func:`run_methods`)."""

    tracks: dict[str, Trajectory]
    ekf_runs: dict[str, EkfRun]
    inputs: FusionInputs
    notes: list[str]
    config: EkfConfig


def _empty_fixes(t_s: FloatArray, name: str) -> Trajectory:
    n = len(t_s)
    nan = np.full(n, np.nan)
    return Trajectory(t_s, nan, nan, name, cov_m2=np.full((n, 2, 2), np.nan),
                      extra={"n_anchors": np.zeros(n), "degenerate": np.zeros(n)})


def _check_method(name: str) -> None:
    if name not in ALL_METHODS:
        raise InputError(f"unknown method {name!r}; expected one of {', '.join(ALL_METHODS)}")


@dataclass(frozen=True)
class FilterMethod:
    """What an EKF method name means: ``ekf-<phone|smart|smart-pl>[-hb|-tc][-rts]``.

    Attributes
    ----------
    wls : str
        The WLS method whose fixes (or, tightly coupled, whose ranges) the filter takes
        (``wls-phone`` / ``wls-smart`` / ``wls-smart-pl``).
    heading_bias : bool
        The 5-state heading-bias filter (``-hb``) instead of the paper's.
    tight : bool
        The tightly-coupled filter (``-tc``; it has the heading-bias state too).
    smoothed : bool
        RTS-smoothed offline track (``-rts``).
    """

    wls: str
    heading_bias: bool
    tight: bool
    smoothed: bool

    @property
    def config_key(self) -> str:
        """Which tuned configuration the method uses: ``"ekf"``, ``"ekf_hb"`` or ``"ekf_tc"``."""
        return "ekf_tc" if self.tight else "ekf_hb" if self.heading_bias else "ekf"


def filter_method(name: str) -> FilterMethod:
    """Parse an EKF method name ``ekf-<phone|smart|smart-pl>[-hb|-tc][-rts]`` (the part after
    ``ekf-`` names the WLS method whose fixes or ranges the filter takes; see
    :class:`FilterMethod`); InputError for other names."""
    rest = name[4:] if name.startswith("ekf-") else ""
    # longest WLS name first, so "smart-pl" is not read as "smart" + "-pl"
    key = next((w[4:] for w in sorted(_DEVICES_OF, key=len, reverse=True)
                if rest == w[4:] or rest.startswith(w[4:] + "-")), None)
    suffix = [] if key is None or rest == key else rest[len(key) + 1:].split("-")
    if key is None or suffix not in ([], ["hb"], ["tc"], ["rts"], ["hb", "rts"], ["tc", "rts"]):
        raise InputError(f"not an EKF method name: {name!r} (expected ekf-phone|ekf-smart|"
                         "ekf-smart-pl [-hb|-tc][-rts])")
    return FilterMethod(f"wls-{key}", "hb" in suffix, "tc" in suffix, "rts" in suffix)


def prepare_inputs(session: Session, model: Any, names: Sequence[str] = METHODS,
                   epoch_s: float = EPOCH_S, strict: bool = False) -> FusionInputs:
    """Run the IMU block and the WLS fixes needed by ``names`` once.

    Parameters
    ----------
    session : Session
    model : pocketnav.model.PositioningModel or None
        Fitted RSS models (and step model); None allows only ``imu``.
    names : sequence of str
        Methods that will be built.
    strict : bool
        Raise :class:`InputError` when a requested method cannot be computed at all (no IMU for
        ``imu``/``ekf-*``, no model for ``wls-*``/``ekf-*``) instead of noting it.
    """
    for nm in names:
        _check_method(nm)
    t0 = session.t_start_s
    t = epoch_times(t0, n_epochs(t0, session.t_end_s, epoch_s), epoch_s)
    inp = FusionInputs(t0_s=t0, t_s=t)
    need_imu = any(nm == "imu" or nm.startswith("ekf") for nm in names)
    if need_imu:
        if session.imu is None or len(session.imu) < 2:
            msg = "no phone IMU in the session: imu and ekf-* methods cannot be computed"
            if strict:
                raise InputError(msg, session.path)
            inp.notes.append(msg)
        else:
            from pocketnav.imu import StepModel, run_imu, start_pose_of

            inp.start_pose = start_pose_of(session)
            step_model = getattr(model, "step_model", None) or StepModel.DEFAULT
            if getattr(model, "step_model", None) is None:
                inp.notes.append("no fitted step model in the model file: using StepModel.DEFAULT")
            inp.imu = run_imu(session.imu, inp.start_pose, step_model=step_model)
            inp.imu_xy_m = np.asarray(inp.imu.position_at(t), dtype=float).reshape(len(t), 2)
            v, h = inp.imu.speed_heading(t)
            inp.v_mps = np.asarray(v, dtype=float).reshape(-1)
            inp.heading_rad = np.asarray(h, dtype=float).reshape(-1)
    filters = {nm: filter_method(nm) for nm in names if nm.startswith("ekf")}
    wls_needed = {filters[nm].wls if nm in filters else nm for nm in names if nm != "imu"}
    ranges_needed = {fm.wls for fm in filters.values() if fm.tight}
    ranged: dict[str, Any] = {}  # pairing + ranging of each WLS method with data, shared with its TC ranges
    for w in sorted(wls_needed):
        devs = [d for d in _DEVICES_OF[w] if d in session.wifi and len(session.wifi[d])]
        if model is None:
            msg = f"{w}: no positioning model given (pocketnav calibrate ...): no WLS fixes"
            if strict:
                raise InputError(msg)
            inp.notes.append(msg)
            inp.fixes[w] = _empty_fixes(t, w)
        elif not devs or (w == "wls-phone" and "phone" not in devs) or session.anchors is None:
            what = "no anchors table" if session.anchors is None else \
                f"no WiFi from {' or '.join(_DEVICES_OF[w])}"
            inp.notes.append(f"{w}: {what} in the session: no WLS fixes"
                             + ("; the EKF runs on PDR speed and heading alone" if need_imu else ""))
            inp.fixes[w] = _empty_fixes(t, w)
        else:
            from pocketnav.rss.fixes import ranged_observations, wls_fixes

            ranged[w] = ranged_observations(session, model, w)
            fx = wls_fixes(session, model, w, ranged=ranged[w])
            if len(fx) != len(t) or not np.allclose(fx.t_s, t):
                raise InputError(f"{w}: fixes are not on the session's epoch grid "
                                 f"({len(fx)} rows for {len(t)} epochs)")
            inp.fixes[w] = fx
            n_fix = int(fx.has_fix.sum())
            if n_fix == 0:
                inp.notes.append(f"{w}: no epoch had a fix (fewer than 3 anchors everywhere)")
    for w in sorted(ranges_needed):
        from pocketnav.fusion.ekf_tc import epoch_ranges

        r = epoch_ranges(session, model, w, ranged=ranged.get(w))
        if len(r.t_s) != len(t) or not np.allclose(r.t_s, t):
            raise InputError(f"{w}: ranges are not on the session's epoch grid")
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


def ekf_track(inputs: FusionInputs, name: str, config: Any = None) -> tuple[Trajectory, Any]:
    """The EKF method ``name`` (``ekf-phone`` / ``ekf-smart``, the heading-bias variants
    ``ekf-*-hb``, the tightly-coupled ``ekf-*-tc`` and the smoothed ``*-rts``;
    :func:`filter_method`) from prepared inputs.

    ``config`` is an :class:`EkfConfig` (a :class:`pocketnav.fusion.ekf_tc.TcEkfConfig` for the
    ``-tc`` methods); None gives the defaults. Returns the track and the filter's run (an
    :class:`EkfRun`, or a ``TcEkfRun``), smoothed for ``-rts``.
    """
    fm = filter_method(name)
    if inputs.imu is None or inputs.start_pose is None or inputs.v_mps is None \
            or inputs.heading_rad is None:
        raise InputError(f"{name}: needs the phone IMU (speed and heading)")
    if fm.tight:
        return _tc_track(inputs, name, fm, config)
    cfg = EkfConfig() if config is None else config
    if not isinstance(cfg, EkfConfig):
        raise InputError(f"{name}: expected an EkfConfig, got {type(cfg).__name__}")
    fx = inputs.fixes[fm.wls]
    z, R, mask = measurement_arrays(usable_fixes(fx), inputs.v_mps, inputs.heading_rad, cfg,
                                    fx.cov_m2)
    x0 = np.array([inputs.start_pose[0], inputs.start_pose[1], 0.0, inputs.start_pose[2]])
    if fm.heading_bias:
        from pocketnav.fusion.ekf_hb import q_per_s_hb, run_ekf_hb

        run = run_ekf_hb(x0, inputs.t0_s, inputs.t_s, z, R, mask, cfg)
        q = q_per_s_hb(cfg)
    else:
        run = run_ekf(x0, inputs.t0_s, inputs.t_s, z, R, mask, cfg)
        q = cfg.q_per_s
    if fm.smoothed:
        from pocketnav.fusion.smoother import rts_smooth

        run = rts_smooth(run, q)
    extra = {"nis": run.nis, "nis_dof": run.dof.astype(float)}
    if fm.heading_bias:
        extra["heading_bias_rad"] = run.x[:, 4]
    if "n_anchors" in fx.extra:
        extra["n_anchors"] = fx.extra["n_anchors"]
    if cfg.gate_nis > 0 and not fm.heading_bias:
        extra["gated"] = run.gated.astype(float)
    tr = Trajectory(run.t_s, run.x[:, 0], run.x[:, 1], name, cov_m2=run.P[:, :2, :2],
                    v_mps=run.x[:, 2], heading_rad=run.x[:, 3], extra=extra)
    return tr, run


def _tc_track(inputs: FusionInputs, name: str, fm: FilterMethod, config: Any) -> tuple[Trajectory, Any]:
    from pocketnav.fusion.ekf_tc import TcEkfConfig, tc_track

    cfg = TcEkfConfig() if config is None else config
    if not isinstance(cfg, TcEkfConfig):
        raise InputError(f"{name}: expected a TcEkfConfig, got {type(cfg).__name__}")
    if fm.wls not in inputs.ranges:
        raise InputError(f"{name}: the inputs have no {fm.wls} ranges (prepare_inputs with {name})")
    tr, run = tc_track(inputs, inputs.ranges[fm.wls], name, cfg)
    if not fm.smoothed:
        return tr, run
    from pocketnav.fusion.smoother import rts_smooth

    run = rts_smooth(run, cfg.q_per_s)
    extra = dict(tr.extra)
    extra["heading_bias_rad"] = run.x[:, 4]
    if "range_bias_rms_m" in extra:  # the smoothed biases, not the causal filter's
        extra["range_bias_rms_m"] = np.sqrt(np.mean(run.range_bias_m ** 2, axis=1))
    return Trajectory(run.t_s, run.x[:, 0], run.x[:, 1], name, cov_m2=run.P[:, :2, :2],
                      v_mps=run.x[:, 2], heading_rad=run.x[:, 3], extra=extra), run


def imu_track(inputs: FusionInputs) -> Trajectory:
    """The ``imu`` method (PDR on the epoch grid) from prepared inputs."""
    if inputs.imu_xy_m is None:
        raise InputError("imu: needs the phone IMU")
    return Trajectory(inputs.t_s, inputs.imu_xy_m[:, 0], inputs.imu_xy_m[:, 1], "imu",
                      v_mps=inputs.v_mps, heading_rad=inputs.heading_rad)


def run_methods(session: Session, model: Any, names: Sequence[str] = METHODS,
                config: EkfConfig | None = None, epoch_s: float = EPOCH_S,
                strict: bool = False, inputs: FusionInputs | None = None,
                config_hb: EkfConfig | None = None, config_tc: Any = None) -> MethodsResult:
    """Tracks of several methods on one session, sharing the IMU and WLS work.

    ``config`` is used by the paper's EKF methods, ``config_hb`` (default: ``config``) by the
    heading-bias variants, ``config_tc`` (a ``TcEkfConfig``; default: the one stored in the model
    by :func:`pocketnav.fusion.ekf_tc.tune_model_tc`, else the defaults) by the tightly-coupled
    ones. Methods that cannot be computed at all (no IMU for ``imu``/``ekf-*``) are left out with a
    note (or raise with ``strict=True``).
    """
    cfg = EkfConfig() if config is None else config
    cfg_hb = cfg if config_hb is None else config_hb
    cfg_tc = tc_config_of(model) if config_tc is None else config_tc
    inp = prepare_inputs(session, model, names, epoch_s, strict) if inputs is None else inputs
    tracks: dict[str, Trajectory] = {}
    runs: dict[str, EkfRun] = {}
    for nm in names:
        if nm == "imu":
            if inp.imu_xy_m is not None:
                tracks[nm] = imu_track(inp)
        elif nm.startswith("wls"):
            tracks[nm] = inp.fixes[nm]
        elif inp.imu is not None:
            fm = filter_method(nm)
            tracks[nm], runs[nm] = ekf_track(inp, nm, cfg_tc if fm.tight else cfg_hb
                                             if fm.heading_bias else cfg)
    return MethodsResult(tracks, runs, inp, list(inp.notes), cfg)


def tc_config_of(model: Any) -> Any:
    """The tightly-coupled EKF's configuration stored in a positioning model
    (``model.config["ekf_tc"]``, written by :func:`pocketnav.fusion.ekf_tc.tune_model_tc`), else
    the defaults."""
    from pocketnav.fusion.ekf_tc import TcEkfConfig

    d = (getattr(model, "config", None) or {}).get("ekf_tc")
    return TcEkfConfig.from_dict(d) if isinstance(d, dict) else TcEkfConfig()


def run_method(session: Session, model: Any, name: str, config: Any = None,
               epoch_s: float = EPOCH_S) -> Trajectory:
    """The track of one method (the paper's five or one of :data:`EXTRA_METHODS`).

    ``config``: an :class:`EkfConfig` for the EKF methods (for the ``-hb`` ones, the heading-bias
    configuration), a ``TcEkfConfig`` for the ``-tc`` ones (None: the model's, else the defaults).
    Notes about what could not be computed are emitted as :class:`FusionWarning`.

    Raises
    ------
    InputError
        Unknown method, or a method that cannot be computed at all from this session.
    """
    _check_method(name)
    tight = name.startswith("ekf") and filter_method(name).tight
    res = run_methods(session, model, [name], None if tight else config, epoch_s, strict=True,
                      config_tc=config if tight else None)
    for note in res.notes:
        warnings.warn(note, FusionWarning, stacklevel=2)
    return res.tracks[name]
