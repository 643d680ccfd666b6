"""Step-and-heading PDR and the whole IMU block (:func:`run_imu`).

Model (Correa et al. 2016, Sec. 2.1; SPEC "1. IMU processing")
---------------------------------------------------------------
Pipeline of :func:`run_imu`:

1. placement ``mat_tb`` from the data (:func:`pocketnav.imu.placement.estimate_placement`), the IMU
   rotated into the thigh frame ("virtual IMU");
2. thigh attitude: the attitude UKF (:mod:`pocketnav.imu.attitude`) on the virtual IMU; without a
   gyroscope, pitch from the gravity direction of the low-passed specific force
   (:func:`pocketnav.imu.attitude.attitude_from_accel`) and no heading;
3. steps from the pitch (:mod:`pocketnav.imu.steps`), both feet, ``S_k = a delta_theta_k + b``;
4. position by step and heading from the start pose ``(x_0, y_0, psi_0)``::

       x_k = x_{k-1} + S_k cos(psi_k),   y_k = y_{k-1} + S_k sin(psi_k),
       psi_k = psi_0 + (yaw(t_k) - yaw_ref)

   where ``yaw`` is the thigh yaw, unwrapped and averaged over a centred window of
   ``heading_window_s`` (one gait cycle: the thigh's own rotation about the vertical during the
   swing averages out), and ``yaw_ref`` is that averaged yaw at the FIRST step: the start heading
   is the direction of the first walked leg, so a walker who stands (and fidgets, or turns on
   the spot) before walking does not offset the track. The UKF runs on the virtual IMU in the
   frame ``u`` (:data:`MAT_UT`: x along the swing axis, y forward, z up the thigh): the thigh
   pitch of :mod:`pocketnav.frames` is then the UKF's ROLL, which is regular over the full
   circle, and the UKF's pitch (the thigh's sideways tilt) stays small. (Had the thigh pitch been
   the UKF's Euler pitch, a seated thigh at ~90 deg would sit on the Euler singularity and the
   yaw would be destroyed; that happens on the real ``sp_sw_har`` front-pocket data.) The UKF yaw
   (counter-clockwise, z up) is the heading of the swing axis = walking heading - pi/2, a
   constant that cancels in ``yaw - yaw_ref``;
5. speed and heading per epoch for the filter (:meth:`ImuResult.speed_heading`)::

       v_k = |p_j - p_i| / (t_j - t_i)

   with ``p_j`` the last PDR position at or before the epoch end ``T_k``, ``p_i`` the last one at
   or before ``T_{k-1}``, and ``t_j, t_i`` THEIR OWN time stamps (step times): the irregular
   IMU rate cannot bias it. Pauses are explicit rows of the track (the walker is at rest from one
   median step interval after the last step until one before the next), so a stop is not smeared
   into a slow walk. An epoch with no new position keeps the previous speed while the last step is
   less than ``stop_after_s`` old, else 0. Heading: that of ``p_j``.

Frames
------
Besides the frames of :mod:`pocketnav.frames` (``b`` phone body, ``t`` thigh, ``n`` floor; ``w``
is the watch and is not used in this package), the IMU block names one more: ``u``, the frame of
the UKF's virtual IMU (u for UKF): x right (the thigh's swing axis ``y_t``), y forward (``x_t``), z
up the thigh (``-z_t``); ``v_u = MAT_UT @ v_t``.

Between steps 1 and 2 the phone's lever-arm accelerations are estimated and removed from the
virtual IMU (:mod:`pocketnav.imu.lever_arm`). The step-model fit and its file format are in
:mod:`pocketnav.imu.step_model`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.frames import wrap_angle
from pocketnav.imu._kernels import pdr_kernel
from pocketnav.imu.config import LEVER_ARM_AUTO, ImuConfig, StepModel
from pocketnav.imu.gait import GaitRhythm, detect_steps
from pocketnav.imu.handover import carry_state, placement_groups
from pocketnav.imu.lever_arm import estimate_lever_arm, lever_arm_vector, remove_lever_arm
from pocketnav.imu.placement import (
    Placement,
    estimate_placement,
    motion_masks,
    rotate_rows,
)
from pocketnav.imu.pocket import PocketPlacement, classify_pocket
from pocketnav.imu.steps import Cycles, cycles_to_steps
from pocketnav.imu.stride_heading import euler_yaw_rate, stride_heading
from pocketnav.records import ImuLog, Steps, Trajectory

FloatArray = NDArray[np.float64]

MAT_UT = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""Thigh frame ``t`` (x fwd, y right, z down) -> the UKF's frame ``u`` (x right = swing axis,
y fwd, z up): ``v_u = MAT_UT @ v_t``. The UKF roll about ``x_u`` is the thigh pitch."""

HEADING_WINDOW_S = 1.0
"""Centred window of the yaw average that gives each step's heading, s (one gait cycle)."""

_ATTITUDE_ROWS = ("t_s", "roll_rad", "pitch_rad", "yaw_rad", "yaw_unwrapped_rad", "bias_radps",
                  "var_att_rad2", "var_bias_radps2", "nis", "bias_learned")



@dataclass(frozen=True, eq=False)
class ThighAttitude:
    """Thigh attitude per IMU sample.

    Attributes
    ----------
    t_s : (N,) float
    roll_rad : (N,) float
        Sideways tilt of the thigh (the UKF pitch in frame ``u``), rad.
    pitch_rad : (N,) float
        Thigh pitch, positive with the knee forward (the UKF roll in frame ``u``), rad.
    yaw_rad : (N,) float or None
        Unwrapped yaw (counter-clockwise, walking heading + const); None without a gyroscope.
    source : str
        ``"ukf"`` or ``"accel"``.
    filter_output : object
        The attitude module's own record (with biases etc.) when the UKF ran, else None.
    """

    t_s: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    yaw_rad: FloatArray | None
    source: str
    filter_output: Any = None


def _thigh_attitude(virt: ImuLog, config: ImuConfig, attitude_config: Any,
                    carry: tuple[FloatArray, FloatArray] | None = None) -> ThighAttitude:
    """Run the attitude estimator on the virtual IMU (already in the UKF frame ``u``).

    ``carry``: the initial state and covariance at the first sample, whose row is then dropped
    (the last sample before a change of placement, see :func:`_run_part`)."""
    from pocketnav.imu import attitude as att

    if virt.gyr_b_radps is None:
        a = att.attitude_from_accel(virt, cutoff_hz=config.acc_lowpass_hz)
        return ThighAttitude(virt.t_s, _fill_nan(virt.t_s, a.pitch_rad), _fill_nan(virt.t_s, a.roll_rad),
                             None, "accel", a)
    cfg = att.AttitudeConfig() if attitude_config is None else attitude_config
    t_v, gyr_v = virt.t_s, virt.gyr_b_radps
    if carry is None:
        a = att.estimate_attitude(virt, cfg)
    else:
        a = att.estimate_attitude(virt, cfg, x0=carry[0], P0=carry[1])
        a = att.Attitude(**{n: getattr(a, n)[1:] for n in _ATTITUDE_ROWS}, method=a.method,
                         n_jitter=a.n_jitter)
        t_v, gyr_v = t_v[1:], gyr_v[1:]
    # thigh pitch = UKF roll in frame u; sideways tilt = UKF pitch
    phi = np.asarray(a.roll_rad, dtype=float)
    theta = np.asarray(a.pitch_rad, dtype=float)
    if config.heading_source == "tilt":
        yaw = tilt_heading(t_v, gyr_v, phi, theta)
    else:  # "ukf"; "stride" replaces it once the strides are known (_run_part)
        yaw = np.asarray(a.yaw_unwrapped_rad, dtype=float)
    return ThighAttitude(t_v, theta, np.unwrap(phi), yaw, "ukf", a)


def tilt_heading(t_s: FloatArray, gyr_radps: FloatArray, roll_rad: FloatArray,
                 pitch_rad: FloatArray) -> FloatArray:
    """Heading by integrating the turn rate about the vertical given by roll and pitch.

    ``psi_dot = (q sin(phi) + r cos(phi)) / cos(theta)`` (ZYX Euler kinematics, z up), integrated
    by the trapezoid rule with each sample's own time step; starts at 0.

    Parameters
    ----------
    t_s : (N,) float
    gyr_radps : (N, 3) float
        Turn rate in the frame whose roll / pitch are given, rad/s.
    roll_rad, pitch_rad : (N,) float

    Returns
    -------
    (N,) float
        Unwrapped heading change since the first sample, rad (counter-clockwise).
    """
    rate = euler_yaw_rate(gyr_radps, roll_rad, pitch_rad)
    out = np.zeros(t_s.size)
    out[1:] = np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t_s))
    return out


def _fill_nan(t_s: FloatArray, x: FloatArray) -> FloatArray:
    """Linear interpolation over NaN samples (attitude_from_accel's free-fall samples)."""
    x = np.array(x, dtype=float)
    bad = ~np.isfinite(x)
    if bad.all():
        raise InputError("imu: no sample with a usable specific force (all near free fall)")
    if bad.any():
        x[bad] = np.interp(t_s[bad], t_s[~bad], x[~bad])
    return x


def centred_mean(t_s: FloatArray, x: FloatArray, t_q: FloatArray, window_s: float) -> FloatArray:
    """Mean of ``x`` over the samples with ``|t_s - t_q| <= window_s / 2`` for each query time."""
    c = np.concatenate([[0.0], np.cumsum(x)])
    lo = np.searchsorted(t_s, t_q - 0.5 * window_s, side="left")
    hi = np.searchsorted(t_s, t_q + 0.5 * window_s, side="right")
    hi = np.maximum(hi, lo + 1)
    hi = np.minimum(hi, t_s.size)
    lo = np.minimum(lo, hi - 1)
    return (c[hi] - c[lo]) / (hi - lo)


def speed_heading_from_track(
    track: Trajectory, t_epoch_s: FloatArray, stop_after_s: float
) -> tuple[FloatArray, FloatArray]:
    """Per-epoch speed and heading from PDR positions with their own time stamps (causal).

    Parameters
    ----------
    track : Trajectory
        PDR track (``heading_rad`` set).
    t_epoch_s : (n,) float
        Epoch END times, increasing, s.
    stop_after_s : float
        With no new position, the speed is held while the last position is younger than this, then 0.

    Returns
    -------
    v_mps, heading_rad : (n,) float
    """
    te = np.asarray(t_epoch_s, dtype=float)
    if te.ndim != 1:
        raise InputError(f"t_epoch_s: expected a 1-D array, got shape {te.shape}")
    if te.size > 1 and np.any(np.diff(te) <= 0):
        raise InputError("t_epoch_s: expected strictly increasing epoch times")
    t, xy, hd = track.t_s, track.xy_m, track.heading_rad
    if hd is None:
        raise InputError("speed_heading: the track has no heading_rad")
    j_all = np.searchsorted(t, te, side="right") - 1
    v = np.zeros(te.size)
    head = np.empty(te.size)
    t_prev = te[0] - (te[1] - te[0] if te.size > 1 else 1.0)
    i = int(np.searchsorted(t, t_prev, side="right") - 1)
    v_prev = 0.0
    for k in range(te.size):
        j = int(j_all[k])
        if j < 0:
            v[k], head[k] = 0.0, hd[0]
            continue
        head[k] = hd[j]
        i_eff = max(i, 0)
        if j > i_eff:
            v_prev = float(np.hypot(*(xy[j] - xy[i_eff])) / (t[j] - t[i_eff]))
            v[k] = v_prev
        elif te[k] - t[j] <= stop_after_s:
            v[k] = v_prev
        else:
            v[k] = v_prev = 0.0
        i = j
    return v, head


@dataclass(frozen=True, eq=False)
class ImuResult:
    """Everything the IMU block produced for one log.

    Attributes
    ----------
    attitude : ThighAttitude
        Thigh roll / pitch / yaw per IMU sample.
    steps : Steps
        Steps of BOTH feet (two per pitch cycle, see :mod:`pocketnav.imu.steps`); ``step_len_m``
        sums to the walked distance.
    track : Trajectory
        ``method="imu"``: the start pose, one row per step, plus rest rows around pauses;
        ``heading_rad`` set, ``extra["is_step"]`` 1 on step rows.
    cycles : Cycles
        The instrumented leg's pitch cycles.
    placement : Placement
        The body -> thigh rotation found from the data.
    heading_available : bool
        False in accelerometer-only mode (the track then runs straight along the start heading).
    config : ImuConfig
    step_model : StepModel
    still : (N,) bool
        The still samples.
    lever_arm_t_m : (3,) float
        The lever arm removed before the attitude filter, in the thigh frame (x forward, y right,
        z down the thigh), m: zeros when off, ``(0, 0, lever_arm_m)`` for a fixed distance, the
        along-thigh component of the per-log estimate for ``lever_arm_m="auto"``.
    lever_arm_estimate_t_m : (3,) float
        The full ``"auto"`` estimate (:func:`estimate_lever_arm`, forward component included) in
        the thigh frame, m; NaN when ``lever_arm_m`` is not ``"auto"`` or there is no gyroscope.
    rhythm : GaitRhythm
        Stride period, step-harmonic strength, swing amplitude and the adapted step thresholds
        (:mod:`pocketnav.imu.gait`).
    pocket : PocketPlacement
        The detected pocket (front / back / front_inv / back_inv / unknown) and its confidence
        (:mod:`pocketnav.imu.pocket`).
    segments : tuple of PlacementSegment
        The stretches tracked with one placement each, in time order: one unless the phone
        changed pocket (:mod:`pocketnav.imu.handover`); ``placement``, ``rhythm``, ``pocket`` and
        the lever arms above are those of the stretch with the most walking.
    """

    attitude: ThighAttitude
    steps: Steps
    track: Trajectory
    cycles: Cycles
    placement: Placement
    heading_available: bool
    config: ImuConfig
    step_model: StepModel
    still: NDArray[np.bool_] = field(repr=False, default_factory=lambda: np.zeros(0, bool))
    lever_arm_t_m: FloatArray = field(default_factory=lambda: np.zeros(3))
    lever_arm_estimate_t_m: FloatArray = field(default_factory=lambda: np.full(3, np.nan))
    rhythm: GaitRhythm | None = None
    pocket: PocketPlacement | None = None
    segments: tuple[PlacementSegment, ...] = ()

    def speed_heading(self, t_epoch_s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Per-epoch speed (m/s) and heading (rad) for the filter; see the module docstring."""
        return speed_heading_from_track(self.track, t_epoch_s, self.config.stop_after_s)

    def position_at(self, t_s: FloatArray) -> FloatArray:
        """PDR position linearly interpolated in time at ``t_s`` (held before/after), (n, 2) m."""
        tq = np.atleast_1d(np.asarray(t_s, dtype=float))
        tr = self.track
        return np.column_stack([np.interp(tq, tr.t_s, tr.x_m), np.interp(tq, tr.t_s, tr.y_m)])

    @property
    def distance_m(self) -> float:
        return float(np.sum(self.steps.step_len_m))


def _check_pose(start_pose: Any) -> tuple[float, float, float]:
    try:
        x0, y0, psi0 = (float(v) for v in start_pose)
    except (TypeError, ValueError):
        raise InputError(f"start_pose: expected (x_m, y_m, heading_rad), got {start_pose!r}") from None
    if not all(math.isfinite(v) for v in (x0, y0, psi0)):
        raise InputError(f"start_pose: expected finite numbers, got {start_pose!r}")
    return x0, y0, psi0


def run_imu(
    imu: ImuLog,
    start_pose: tuple[float, float, float],
    step_model: StepModel = StepModel.DEFAULT,
    config: ImuConfig = ImuConfig(),
    attitude_config: Any = None,
    placement: Placement | None = None,
) -> ImuResult:
    """The whole IMU block: placement, thigh attitude, steps, PDR track.

    A log whose walking bouts sit in different placements (a change of pocket,
    :func:`pocketnav.imu.handover.placement_groups`) is tracked stretch by stretch, each with its
    own placement, lever arm and step thresholds, the attitude filter's state carried across
    each change (:func:`pocketnav.imu.handover.carry_state`) and one PDR track over all of them
    (``ImuResult.segments``); a log with one placement runs as one stretch.

    Parameters
    ----------
    imu : ImuLog
        Phone IMU log (irregular time stamps are fine; accelerometer-only logs are accepted).
    start_pose : (x_m, y_m, heading_rad)
        Start position in the floor frame and the heading of the first walked leg.
    step_model : StepModel
    config : ImuConfig
    attitude_config : AttitudeConfig, optional
        Noise values of the attitude UKF (:mod:`pocketnav.imu.attitude`).
    placement : Placement, optional
        Skip the placement search and use this one for the whole log.

    Returns
    -------
    ImuResult

    Raises
    ------
    InputError
        Bad start pose, or too little walking to find the placement.
    """
    if not isinstance(imu, ImuLog):
        raise InputError(f"imu: expected an ImuLog, got {type(imu).__name__}")
    if not isinstance(step_model, StepModel):
        raise InputError(f"step_model: expected a StepModel, got {type(step_model).__name__}")
    x0, y0, psi0 = _check_pose(start_pose)
    if len(imu) < 16:
        raise InputError(f"imu: only {len(imu)} samples")
    still, swinging = motion_masks(imu, config)
    groups = [(0, len(imu))] if placement is not None else placement_groups(imu, config, still, swinging)
    parts: list[_Part] = []
    for k, (i0, i1) in enumerate(groups):
        parts.append(_run_part(imu, i0, i1, still, swinging, config, attitude_config, placement,
                               parts[-1] if parts else None, k + 1 < len(groups)))
    if len(parts) == 1:
        att, cycles = parts[0].att, parts[0].cycles
    else:
        att, cycles = _concat_attitude([p.att for p in parts]), _concat_cycles(parts)
    steps = cycles_to_steps(cycles, step_model)
    if att.yaw_rad is not None and len(steps):
        yaw_s = centred_mean(imu.t_s, att.yaw_rad, steps.t_s, HEADING_WINDOW_S)
        psi = psi0 + (yaw_s - yaw_s[0])
    else:
        psi = np.full(len(steps), psi0)
    d_steps = np.diff(steps.t_s)
    rest_dt = float(np.clip(np.median(d_steps), 0.3, 1.0)) if d_steps.size else 0.5
    t, x, y, h, is_step = pdr_kernel(np.ascontiguousarray(steps.t_s), np.ascontiguousarray(steps.step_len_m),
                                     np.ascontiguousarray(psi), x0, y0, psi0, float(imu.t_s[0]), float(imu.t_s[-1]),
                                     rest_dt, float(config.stop_after_s))
    track = Trajectory(t, x, y, "imu", heading_rad=np.asarray(wrap_angle(h)), extra={"is_step": is_step})
    main = max(parts, key=lambda p: p.placement.n_walk_samples)
    segs = tuple(PlacementSegment(float(imu.t_s[p.i0]), float(imu.t_s[p.i1 - 1]), p.placement,
                                  p.rhythm, classify_pocket(p.placement, p.rhythm),
                                  MAT_UT.T @ p.lever_u) for p in parts)
    return ImuResult(att, steps, track, cycles, main.placement, att.yaw_rad is not None, config, step_model,
                     still, MAT_UT.T @ main.lever_u, MAT_UT.T @ main.estimate_u, main.rhythm,
                     classify_pocket(main.placement, main.rhythm), segs)


@dataclass(frozen=True, eq=False)
class PlacementSegment:
    """A stretch of the log tracked with one placement (:func:`pocketnav.imu.handover.placement_groups`).

    ``t_start_s`` / ``t_end_s`` its first and last sample; ``placement``, ``rhythm``, ``pocket``
    and ``lever_arm_t_m`` as in :class:`ImuResult`, for this stretch alone.
    """

    t_start_s: float
    t_end_s: float
    placement: Placement
    rhythm: GaitRhythm
    pocket: PocketPlacement
    lever_arm_t_m: FloatArray

    def to_dict(self) -> dict[str, Any]:
        return {"t_start_s": self.t_start_s, "t_end_s": self.t_end_s, **self.pocket.to_dict(),
                "sign_cue": self.placement.sign_cue,
                "lever_arm_t_m": [float(v) for v in self.lever_arm_t_m]}


@dataclass(frozen=True, eq=False)
class _Part:
    i0: int
    i1: int
    placement: Placement
    mat_ub: FloatArray
    att: ThighAttitude
    cycles: Cycles
    rhythm: GaitRhythm
    lever_u: FloatArray
    estimate_u: FloatArray


def _run_part(imu: ImuLog, i0: int, i1: int, still: NDArray[np.bool_], swinging: NDArray[np.bool_],
              config: ImuConfig, attitude_config: Any, placement: Placement | None,
              prev: _Part | None, before_change: bool = False) -> _Part:
    """Placement, lever arm, attitude and cycles of samples ``[i0, i1)``; after a change of
    placement (``prev`` given) the attitude filter starts from ``prev``'s state at sample
    ``i0 - 1`` carried into the new frame (:func:`pocketnav.imu.handover.carry_state`): the filter
    re-runs that sample in the new frame (its prediction to sample ``i0`` is then the real one)
    and its row is dropped.

    Next to a change (after it when ``prev`` is given, before it when ``before_change``) a cycle
    whose maximum lies in the gap without swinging is dropped: the phone is being handled there,
    and its turn moves the pitch of either frame (on two joined ``sp_sw_har`` executions the
    handling completed the sit-down's rise into a "step" while seated)."""
    whole = i0 == 0 and i1 == len(imu)
    sub = imu if whole else imu.take(slice(i0, i1))
    st, sw = (still, swinging) if whole else (still[i0:i1], swinging[i0:i1])
    pl = estimate_placement(sub, config, (st, sw)) if placement is None else placement
    # the virtual IMU in the UKF frame u, in one rotation (body -> thigh -> u)
    mat_ub = MAT_UT @ pl.mat_tb
    j0 = i0 - 1 if prev is not None and imu.gyr_b_radps is not None else i0
    run = sub if j0 == i0 else imu.take(slice(j0, i1))
    virt_u = ImuLog(run.t_s, rotate_rows(run.acc_b_mps2, mat_ub),
                    None if run.gyr_b_radps is None else rotate_rows(run.gyr_b_radps, mat_ub),
                    run.device)
    lever_u = np.zeros(3)
    estimate_u = np.full(3, np.nan)
    if virt_u.gyr_b_radps is not None:
        if config.lever_arm_m == LEVER_ARM_AUTO:
            estimate_u = estimate_lever_arm(virt_u, swinging[j0:i1], config.lever_arm_fit_lowpass_hz,
                                            config.lever_arm_max_m)
            # only the component along the thigh is removed (see ImuConfig.lever_arm_m)
            lever_u = np.array([0.0, 0.0, estimate_u[2]])
        elif float(config.lever_arm_m) > 0:
            lever_u = lever_arm_vector(float(config.lever_arm_m))
        if np.any(lever_u != 0):
            virt_u = remove_lever_arm(virt_u, lever_u, config.lever_arm_lowpass_hz)
    carry = None
    if j0 < i0 and prev is not None:
        a = prev.att.filter_output
        k = len(a.t_s) - 1
        x1 = np.r_[a.roll_rad[k], a.pitch_rad[k], a.yaw_unwrapped_rad[k], a.bias_radps[k]]
        carry = carry_state(x1, np.r_[a.var_att_rad2[k], a.var_bias_radps2[k]], prev.mat_ub, mat_ub)
    att = _thigh_attitude(virt_u, config, attitude_config, carry)
    cycles, rhythm = detect_steps(sub.t_s, att.pitch_rad, st, config)
    if config.heading_source == "stride" and att.source == "ukf":
        att = _with_stride_heading(att, virt_u, j0 < i0, cycles, config, attitude_config)
    if (prev is not None and att.yaw_rad is not None and prev.att.yaw_rad is not None
            and config.heading_source != "ukf"):
        # continue from the previous stretch, across the change of frame u: the carried UKF's
        # yaw jump from the last sample before to the first after (the new frame's yaw offset in
        # the phone, 180 deg from a front to a back pocket; without it the heading after the
        # change was reversed)
        jump = float(att.filter_output.yaw_unwrapped_rad[0] - prev.att.filter_output.yaw_unwrapped_rad[-1])
        att = ThighAttitude(att.t_s, att.roll_rad, att.pitch_rad,
                            att.yaw_rad + float(prev.att.yaw_rad[-1]) + jump, att.source,
                            att.filter_output)
    if prev is not None or before_change:
        cycles = _cycles_within_walking(cycles, sub.t_s, sw, prev is not None, before_change)
    return _Part(i0, i1, pl, mat_ub, att, cycles, rhythm, lever_u, estimate_u)


def _with_stride_heading(att: ThighAttitude, virt_u: ImuLog, carried: bool, cycles: Cycles,
                         config: ImuConfig, attitude_config: Any) -> ThighAttitude:
    """``att`` with the stride-to-stride heading (:mod:`pocketnav.imu.stride_heading`), starting at
    0 like ``"tilt"`` (the caller adds the previous stretch's last heading)."""
    from pocketnav.imu.attitude import AttitudeConfig

    a = att.filter_output
    gyr_all = virt_u.gyr_b_radps
    if gyr_all is None:  # not reached: the UKF ran, so the log has a gyroscope
        raise InputError("stride heading: the log has no gyroscope")
    gyr = gyr_all[1:] if carried else gyr_all
    gap_t = (AttitudeConfig() if attitude_config is None else attitude_config).gap_threshold_s
    yaw, _ = stride_heading(a.t_s, gyr, a.bias_radps, a.roll_rad, a.pitch_rad, cycles.i_max,
                            max_stride_s=config.max_cycle_s, gap_threshold_s=gap_t)
    return ThighAttitude(att.t_s, att.roll_rad, att.pitch_rad, yaw, att.source, att.filter_output)


def _cycles_within_walking(cycles: Cycles, t_s: FloatArray, swinging: NDArray[np.bool_],
                           after_change: bool, before_change: bool) -> Cycles:
    """The cycles whose maximum is not before the first (``after_change``) / after the last
    (``before_change``) swinging sample."""
    ts = t_s[swinging]
    keep = np.ones(len(cycles), dtype=bool)
    if ts.size and after_change:
        keep &= cycles.t_max_s >= ts[0]
    if ts.size and before_change:
        keep &= cycles.t_max_s <= ts[-1]
    return cycles.take(keep)


def _concat_attitude(atts: list[ThighAttitude]) -> ThighAttitude:
    from pocketnav.imu.attitude import Attitude

    yaw = None if atts[0].yaw_rad is None else np.concatenate([a.yaw_rad for a in atts])  # type: ignore[misc]
    outs = [a.filter_output for a in atts]
    out = Attitude(**{n: np.concatenate([getattr(o, n) for o in outs]) for n in _ATTITUDE_ROWS},
                   method=outs[0].method, n_jitter=sum(o.n_jitter for o in outs))
    return ThighAttitude(np.concatenate([a.t_s for a in atts]),
                         np.concatenate([a.roll_rad for a in atts]),
                         np.concatenate([a.pitch_rad for a in atts]), yaw, atts[0].source, out)


def _concat_cycles(parts: list[_Part]) -> Cycles:
    cs = [p.cycles for p in parts]
    return Cycles(np.concatenate([c.i_max + p.i0 for c, p in zip(cs, parts, strict=True)]),
                  np.concatenate([c.i_min + p.i0 for c, p in zip(cs, parts, strict=True)]),
                  np.concatenate([c.t_max_s for c in cs]), np.concatenate([c.t_min_s for c in cs]),
                  np.concatenate([c.delta_pitch_rad for c in cs]),
                  np.concatenate([c.from_rest for c in cs]))


def start_pose_of(session: Any) -> tuple[float, float, float]:
    """The start pose of a session: ``session.start_pose``, else the first landmark and the
    direction from it to the second.

    Raises
    ------
    InputError
        If the session has neither a start pose nor two distinct landmarks.
    """
    sp = session.start_pose
    if sp is not None:
        return _check_pose(sp)
    lm = session.landmarks
    if lm is not None and len(lm) >= 2:
        x, y = lm.x_m, lm.y_m
        for k in range(1, len(lm)):
            dx, dy = x[k] - x[0], y[k] - y[0]
            if math.hypot(dx, dy) > 1e-6:
                return float(x[0]), float(y[0]), math.atan2(dy, dx)
    raise InputError("session has no start pose (meta.json start_pose) and no two distinct "
                     "landmarks to derive one from", getattr(session, "path", None))
