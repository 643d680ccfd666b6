"""Hand-held placement: the phone held in front of the body (reading or typing position).

A hand-held phone does not swing with a leg, so the thigh-pitch cycles of :mod:`pocketnav.imu.steps`
do not exist. Its dead reckoning is built from three other cues:

Steps
    Every step (either foot) jolts the hand: peaks of the low-passed specific-force norm
    ``a(t) = |f_b(t)|`` (resampled to ``resample_hz``, zero-phase 2nd-order Butterworth at
    ``step_lowpass_hz``) higher than ``g + min_peak_mps2``, with prominence ``min_prominence_mps2``,
    at least ``min_step_s`` apart.
Step length
    Weinberg (Analog Devices AN-602, 2002): ``L_k = K (a_max,k - a_min,k)^(1/4)``, with the extremes
    of the low-passed norm since the previous step; ``K`` is a per-user (per-venue) constant fitted
    on survey walks (:func:`fit_weinberg_k`).
Heading
    The phone's own fused orientation (Android's rotation vector, GetSensorData ``AHRS``) gives an
    absolute yaw against magnetic north: the walking direction is ``yaw + c`` with a constant ``c``
    (the floor frame's rotation, the declination and how the phone sits in the hand), learnt per
    venue from survey walks (:func:`fit_heading_offset`). Indoors the magnetic field is disturbed, so
    the fused filter of :mod:`pocketnav.fusion.venue_ekf` carries a heading-bias state on top.
    :func:`vertical_rate` (the gyro about gravity) is the relative alternative when a recording has
    no orientation lines. :func:`complementary_heading` blends the two causally: the gyro's turns
    over seconds, the yaw's level over longer times (a venue setting, its time constant); but the
    rate about gravity is not a tilted hand-held phone's turn. :func:`gyro_heading` turns the
    phone's own attitude (the rotation vector) by the gyro, anchored at the yaw, with a gyro bias
    found from its drift against the yaw (a venue setting, the leave-route-out's choice on the
    IPIN 2023 venue).

Placement
    :mod:`pocketnav.imu.carry` tells hand-held from pocket by how fast the phone turns while the
    walker moves (a pocket swings with the thigh), for a whole log and stretch by stretch.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.frames import GRAVITY_MPS2
from pocketnav.records import ImuLog, Landmarks, Orientation

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class HandheldConfig:
    """Step detector of a hand-held phone (module docstring)."""

    resample_hz: float = 50.0
    step_lowpass_hz: float = 3.0
    min_peak_mps2: float = 0.6
    min_prominence_mps2: float = 0.8
    min_step_s: float = 0.33
    gravity_lowpass_hz: float = 0.5


HANDHELD = HandheldConfig()


@lru_cache(maxsize=8)
def _butter_ba(fs_hz: float, fc_hz: float) -> tuple[FloatArray, FloatArray]:
    """The 2nd-order Butterworth low-pass's coefficients, designed once per rate and cut-off
    (the live tracker filters a window after every batch)."""
    from scipy.signal import butter

    b, a = butter(2, fc_hz / (0.5 * fs_hz))
    return np.asarray(b), np.asarray(a)


def _butter_lowpass(x: FloatArray, fs_hz: float, fc_hz: float) -> FloatArray:
    from scipy.signal import filtfilt

    b, a = _butter_ba(fs_hz, fc_hz)
    pad = min(3 * max(len(a), len(b)), len(x) - 1)
    return np.asarray(filtfilt(b, a, x, axis=0, padlen=pad))


def handheld_steps(imu: ImuLog, config: HandheldConfig = HANDHELD) -> dict[str, FloatArray]:
    """Steps of a hand-held phone from acceleration-norm peaks (module docstring).

    Returns
    -------
    dict
        ``t_s`` (S,) step times, ``weinberg`` (S,) ``(a_max - a_min)^(1/4)`` (m^(1/4) s^(-1/2)),
        ``grid_t_s`` / ``norm_lp_mps2`` (the filtered norm, for figures).
    """
    tg = np.arange(imu.t_s[0], imu.t_s[-1], 1.0 / config.resample_hz)
    pk, w, lp = grid_steps(imu, tg, config)
    return {"t_s": tg[pk], "weinberg": w, "grid_t_s": tg, "norm_lp_mps2": lp}


BOUT_MIN_STEPS = 3
"""A step is walking when it is one of at least this many in a row (:func:`walking_bouts`)."""
BOUT_MAX_GAP_S = 1.0
"""Steps in a row are at most this far apart: above the step interval of the slowest cadence
the step detectors are asked to follow (1.2 steps/s, 0.83 s; issue 18)."""


def walking_bouts(t_s: FloatArray, min_steps: int = BOUT_MIN_STEPS,
                  max_gap_s: float = BOUT_MAX_GAP_S) -> tuple[NDArray[np.bool_], FloatArray]:
    """Which steps are walking, and when each becomes known: a step counts when it is one of at
    least ``min_steps`` consecutive steps no more than ``max_gap_s`` apart (a walking bout).

    A walker standing at a landmark still jolts the hand now and then: on the IPIN 2023 logfiles
    the acceleration-norm detector finds 0-11 steps (up to 5.5 m) in the 30-40 s the protocol's
    walker stands at one mark mid-walk, isolated or two or three together; a walk's steps come in
    bouts of many. The first ``min_steps - 1`` steps of a bout are only known to be walking
    when its ``min_steps``-th step comes: their known time is that step's (a causal track
    applies them then); every later step of the bout is known at its own time.

    Returns
    -------
    keep : (S,) bool
        The steps of bouts of at least ``min_steps``.
    known_t_s : (S,) float
        When each step is known to be walking (its own time, or the time of its bout's
        ``min_steps``-th step); a dropped step's own time.
    """
    t = np.asarray(t_s, dtype=float)
    if not len(t):
        return np.zeros(0, bool), t.copy()
    new = np.concatenate([[True], np.diff(t) > max_gap_s])
    start = np.flatnonzero(new)
    bout = np.cumsum(new) - 1
    size = np.diff(np.append(start, len(t)))[bout]
    keep = size >= min_steps
    pos = np.arange(len(t)) - start[bout]
    known = t.copy()
    early = keep & (pos < min_steps - 1)
    known[early] = t[start[bout[early]] + min_steps - 1]
    return keep, known


def grid_steps(imu: ImuLog, tg: FloatArray, config: HandheldConfig = HANDHELD
               ) -> tuple[NDArray[np.intp], FloatArray, FloatArray]:
    """The steps on the ``config.resample_hz`` grid ``tg``: the acceleration norm interpolated
    onto it and low-passed (zero phase), its peak indices and each peak's Weinberg factor
    ``(a_max - a_min)^(1/4)`` (the minimum since the previous peak, or over the second before
    the first), and the low-passed norm; the batch's and the live tracker's one step rule."""
    from scipy.signal import find_peaks

    fs = config.resample_hz
    norm = np.interp(tg, imu.t_s, np.linalg.norm(imu.acc_b_mps2, axis=1))
    lp = _butter_lowpass(norm, fs, config.step_lowpass_hz) if len(tg) > 12 else norm
    pk, _ = find_peaks(lp - GRAVITY_MPS2, height=config.min_peak_mps2,
                       prominence=config.min_prominence_mps2,
                       distance=max(int(round(config.min_step_s * fs)), 1))
    w = np.empty(len(pk))
    for j, p in enumerate(pk):
        lo = pk[j - 1] if j else max(p - int(fs), 0)
        w[j] = max(lp[p] - lp[lo:p + 1].min(), 0.0) ** 0.25
    return pk, w, lp


def gravity_direction(imu: ImuLog, config: HandheldConfig = HANDHELD) -> FloatArray:
    """(N, 3) unit "up" direction in the body frame at each IMU sample: the low-passed specific
    force."""
    fs = config.resample_hz
    tg = np.arange(imu.t_s[0], imu.t_s[-1], 1.0 / fs)
    acc = np.column_stack([np.interp(tg, imu.t_s, imu.acc_b_mps2[:, k]) for k in range(3)])
    g = _butter_lowpass(acc, fs, config.gravity_lowpass_hz) if len(tg) > 12 else acc
    g_at = np.column_stack([np.interp(imu.t_s, tg, g[:, k]) for k in range(3)])
    return np.asarray(g_at / np.linalg.norm(g_at, axis=1, keepdims=True))


def vertical_rate(imu: ImuLog, config: HandheldConfig = HANDHELD) -> FloatArray:
    """Turn rate about the vertical, ``omega_b . u_b`` (rad/s, counter-clockwise from above)."""
    if imu.gyr_b_radps is None:
        raise InputError("vertical_rate: the IMU log has no gyroscope")
    return np.asarray(np.sum(imu.gyr_b_radps * gravity_direction(imu, config), axis=1))


def yaw_at(orientation: Orientation, t_s: FloatArray) -> FloatArray:
    """The phone's yaw at times ``t_s`` (rad, unwrapped, linearly interpolated)."""
    return np.asarray(np.interp(t_s, orientation.t_s, np.unwrap(orientation.yaw_rad)))


GRAVITY_TAU_S = 1.0 / (2.0 * np.pi * HANDHELD.gravity_lowpass_hz)
"""The causal gravity estimate of :func:`complementary_heading`: a one-pole low-pass of the specific
force with the cut-off of :attr:`HandheldConfig.gravity_lowpass_hz`."""
BLEND_GATE_RAD = float(np.radians(30.0))
"""The blend of :func:`complementary_heading` restarts at the yaw where it strays farther from it:
the gyro about gravity is then not the walker's turn (on the IPIN 2023 logfiles the two differ by
hundreds of degrees where the phone is handled; the survey's own heading offset spread is 11.6
deg, so 30 deg is 2.5 of it, the building-direction gate's yaw gate)."""


def complementary_heading(imu: ImuLog | None, orientation: Orientation, t_s: FloatArray,
                          tau_s: float) -> FloatArray:
    """The phone's heading at times ``t_s`` (rad, unwrapped): the yaw blended with the gyro's turn
    rate about gravity in a causal complementary filter of time constant ``tau_s``.

    ``h' = omega_v`` between IMU samples, pulled toward the latest yaw sample with weight
    ``1 - exp(-dt / tau_s)`` at each (:func:`pocketnav.imu._kernels.complementary_yaw_kernel`);
    gravity is the one-pole low-pass of the specific force (:data:`GRAVITY_TAU_S`), so the heading
    at ``t`` reads nothing recorded after it (the latest IMU sample at or before ``t``). The blend
    never strays more than :data:`BLEND_GATE_RAD` from the yaw (it restarts at the yaw there).
    ``tau_s <= 0`` is the yaw alone, exactly :func:`yaw_at`; so is a log without a gyroscope."""
    if not tau_s > 0 or imu is None or imu.gyr_b_radps is None or len(imu) < 2:
        return yaw_at(orientation, t_s)
    from pocketnav.imu._kernels import complementary_yaw_kernel

    h = complementary_yaw_kernel(
        np.ascontiguousarray(imu.t_s, dtype=float),
        np.ascontiguousarray(imu.acc_b_mps2, dtype=float),
        np.ascontiguousarray(imu.gyr_b_radps, dtype=float),
        np.ascontiguousarray(orientation.t_s, dtype=float),
        np.ascontiguousarray(np.unwrap(orientation.yaw_rad), dtype=float),
        float(tau_s), GRAVITY_TAU_S, BLEND_GATE_RAD)
    k = np.searchsorted(imu.t_s, np.asarray(t_s, dtype=float), side="right") - 1
    return np.asarray(h[np.maximum(k, 0)])


GYRO_BIAS_SPAN_S = 30.0
""":func:`gyro_heading` estimates the gyro's vertical bias once its samples span this long."""
GYRO_FALLBACK_RAD = BLEND_GATE_RAD
""":func:`gyro_heading` gives the yaw from the first sample after the start where the gyro heading
strays farther than this from it (the blend's gate, 2.5 of the survey's heading offset spread)
and has drifted since the anchor faster than :data:`GYRO_FALLBACK_RATE`."""
GYRO_FALLBACK_RATE = GYRO_FALLBACK_RAD / GYRO_BIAS_SPAN_S
"""rad/s: a drift that reaches the gate before the bias estimate's span has passed, which the
estimate cannot catch in time (1 deg/s); a slower one is the estimate's, or the yaw's own
disturbance (the yaw of route 24 is 30 deg off for tens of seconds)."""
GYRO_ANCHOR_S = 10.0
""":func:`gyro_heading` anchors the heading at the yaw over this long before the track's start,
and its bias estimate starts there."""


def gyro_heading(imu: ImuLog | None, orientation: Orientation, t_s: FloatArray, t0_s: float,
                 bias_dps: float, fallback_rad: float = GYRO_FALLBACK_RAD) -> FloatArray | None:
    """The phone's heading at times ``t_s`` (rad, counter-clockwise) from the gyroscope, anchored
    at the yaw before ``t0_s`` (the track's start): None without a gyroscope or the rotation
    vector (:attr:`~pocketnav.records.Orientation.quat_xyz`).

    Each interval between two orientation samples turns the phone's own attitude by the gyro's
    rotation; the heading moves as the phone's y axis azimuth does
    (:func:`pocketnav.imu._kernels.attitude_chunk_kernel`), so the yaw's magnetic error (11.6
    deg RMS from segment to segment on the IPIN 2023 logfiles) does not enter, and neither does
    the wrong turn of the rate about gravity (:func:`vertical_rate` turns by 0.04-0.83 of a
    hand-held phone's yaw turn on the 38 logfiles, this heading by 0.79-1.17: a tilted phone's
    azimuth is not the integral of its rate about the vertical). A drift of ``yaw - heading``
    faster than ``bias_dps`` deg/s over the samples since :data:`GYRO_ANCHOR_S` before ``t0_s``
    (once they span :data:`GYRO_BIAS_SPAN_S`) is taken for the gyro's bias and integrated out (a
    few walks of the set have 3-4 deg/s). Where, after ``t0_s``, the heading first strays
    farther than ``fallback_rad`` (default :data:`GYRO_FALLBACK_RAD`; ``inf``: never) from the
    yaw at a mean drift since the anchor faster than :data:`GYRO_FALLBACK_RATE`, the rest of the
    heading is the yaw: a bias the estimate finds too late would otherwise carry the walk off
    (docs/real_venue.md). Linear between the orientation samples, like :func:`yaw_at`. The
    whole recording fed at once to :class:`GyroHeadingStream`, which the live tracker feeds
    batch by batch."""
    pair = gyro_heading_pair(imu, orientation, t_s, t0_s, bias_dps, fallback_rad)
    return None if pair is None else pair[0]


def gyro_heading_pair(imu: ImuLog | None, orientation: Orientation, t_s: FloatArray, t0_s: float,
                      bias_dps: float, fallback_rad: float = GYRO_FALLBACK_RAD
                      ) -> tuple[FloatArray, FloatArray] | None:
    """:func:`gyro_heading` and the same heading without the hand-over to the yaw (the gyro's
    own after its bias estimate: the second candidate of :func:`pocketnav.venue.steps.arbitrate_heading`),
    from one run (None without a gyroscope or the rotation vector)."""
    if imu is None or imu.gyr_b_radps is None or len(imu) < 2 or orientation.quat_xyz is None \
            or len(orientation) < 2:
        return None
    s = GyroHeadingStream(bias_dps, fallback_rad, t0_s)
    t1, h1, g1 = s.feed(imu.t_s, imu.gyr_b_radps, orientation.t_s, orientation.quat_xyz,
                        orientation.yaw_rad)
    t2, h2, g2 = s.finish()
    t = np.concatenate([t1, t2])
    q = np.asarray(t_s, dtype=float)
    return (np.asarray(np.interp(q, t, np.concatenate([h1, h2]))),
            np.asarray(np.interp(q, t, np.concatenate([g1, g2]))))


def _unwrap_steps(p: FloatArray) -> FloatArray:
    """``numpy.unwrap``'s correction of each step of ``p`` (its ``ph_correct``)."""
    dd = np.diff(p)
    ddmod = np.mod(dd + np.pi, 2.0 * np.pi) - np.pi
    np.copyto(ddmod, np.pi, where=(ddmod == -np.pi) & (dd > 0))
    ph = ddmod - dd
    np.copyto(ph, 0.0, where=np.abs(dd) < np.pi)
    return ph


class GyroHeadingStream:
    """:func:`gyro_heading` fed in time order, batch by batch (the live tracker): the same
    numbers at every orientation sample as one run over the whole recording.

    :meth:`feed` takes the IMU and orientation samples after the ones fed before (older ones are
    skipped); an orientation sample is processed once the track's start ``t0_s`` is known
    (:meth:`set_start`: the live tracker learns it from the first landmark) and an IMU sample at
    or after it has come (the gyro's integral is interpolated there), and given out once the
    heading's anchor is known (a sample after ``t0_s`` processed) with the hand-over to the yaw
    applied. The state carried
    from batch to batch is the kernel's (:data:`pocketnav.imu._kernels.GYRO_STATE` floats), the
    last IMU sample, the orientation samples waiting for the IMU or for the anchor, and the
    yaw's unwrapping."""

    def __init__(self, bias_dps: float, fallback_rad: float = GYRO_FALLBACK_RAD,
                 t0_s: float | None = None):
        from pocketnav.imu._kernels import GYRO_STATE

        self.t0_s = None if t0_s is None else float(t0_s)
        self.fallback_rad = float(fallback_rad)
        self.lam_radps = float(np.radians(bias_dps))
        self.state = np.zeros(GYRO_STATE)
        self._imu_t = np.zeros(0)  # the IMU samples from the one at or before the newest
        self._imu_cum = np.zeros((0, 3))  # processed orientation sample (the interpolation's)
        self._gyr_last = np.zeros(3)
        self._wait = (np.zeros(0), np.zeros((0, 3)), np.zeros(0))  # orientation: t, quat, yaw
        self._yaw_raw: float | None = None  # the last yaw fed and the unwrapping's running sum
        self._yaw_sum = 0.0
        self._held = (np.zeros(0), np.zeros(0), np.zeros(0))  # processed: t, h, yaw (no anchor)
        self.anchor: float | None = None
        self._handover: float | None = None  # yaw + this after the hand-over

    def _unwrap(self, yaw: FloatArray) -> FloatArray:
        """The yaw unwrapped as ``numpy.unwrap`` unwraps the whole series."""
        if not len(yaw):
            return yaw
        if self._yaw_raw is None:
            ph = _unwrap_steps(yaw)
            run = np.cumsum(ph)
            up = yaw.copy()
            up[1:] = yaw[1:] + run
        else:
            ph = _unwrap_steps(np.concatenate([[self._yaw_raw], yaw]))
            run = np.cumsum(np.concatenate([[self._yaw_sum], ph]))[1:]
            up = yaw + run
        if len(run):
            self._yaw_sum = float(run[-1])
        self._yaw_raw = float(yaw[-1])
        return np.asarray(up)

    def feed(self, imu_t_s: FloatArray, gyr_b_radps: FloatArray, ori_t_s: FloatArray,
             quat_xyz: FloatArray, yaw_rad: FloatArray
             ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Feed the next samples; returns the times and headings (rad) given out by this call,
        and the same headings without the hand-over to the yaw."""
        from pocketnav.imu._kernels import gyro_cum_kernel

        t = np.ascontiguousarray(imu_t_s, dtype=float)
        g = np.ascontiguousarray(gyr_b_radps, dtype=float).reshape(-1, 3)
        if len(self._imu_t):
            new = t > self._imu_t[-1]
            t, g = t[new], g[new]
        if len(t):
            has = len(self._imu_t) > 0
            cum0 = self._imu_cum[-1] if has else np.zeros(3)
            cum = gyro_cum_kernel(t, g, cum0, float(self._imu_t[-1]) if has else 0.0,
                                  self._gyr_last, has)
            self._imu_t = np.concatenate([self._imu_t, t])
            self._imu_cum = np.concatenate([self._imu_cum, cum])
            self._gyr_last = g[-1].copy()
        to = np.ascontiguousarray(ori_t_s, dtype=float)
        q = np.ascontiguousarray(quat_xyz, dtype=float).reshape(-1, 3)
        y = np.asarray(yaw_rad, dtype=float)
        new = to > self.fed_until[1]
        to, q, y = to[new], q[new], y[new]
        wt, wq, wy = self._wait
        self._wait = (np.concatenate([wt, to]), np.concatenate([wq, q]),
                      np.concatenate([wy, self._unwrap(y)]))
        return self._process(final=False)

    @property
    def fed_until(self) -> tuple[float, float]:
        """The times of the last IMU and the last orientation sample fed (-inf before any)."""
        t_o = self._wait[0][-1] if len(self._wait[0]) else self.state[7] if self.state[0] \
            else -np.inf
        return (float(self._imu_t[-1]) if len(self._imu_t) else -np.inf), float(t_o)

    def set_start(self, t0_s: float) -> None:
        """The track's start (once; the samples fed so far wait for it)."""
        if self.t0_s is not None:
            raise ValueError("GyroHeadingStream: the start is already set")
        self.t0_s = float(t0_s)

    def finish(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Every sample not given out yet (the ones after the last IMU sample as well, the
        anchor made from what there is): the recording is complete."""
        return self._process(final=True)

    def _process(self, final: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
        from pocketnav.imu._kernels import (
            attitude_anchor,
            attitude_chunk_kernel,
            interp_cols_kernel,
        )

        t0 = self.t0_s
        if t0 is None:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        wt, wq, wy = self._wait
        n = len(wt) if final else int(np.searchsorted(wt, self._imu_t[-1], side="right")) \
            if len(self._imu_t) else 0
        if n and len(self._imu_t):
            ci = interp_cols_kernel(np.ascontiguousarray(wt[:n]), self._imu_t, self._imu_cum)
            h = attitude_chunk_kernel(wt[:n], np.ascontiguousarray(wq[:n]),
                                      np.ascontiguousarray(wy[:n]), ci, t0,
                                      self.lam_radps, GYRO_BIAS_SPAN_S, GYRO_ANCHOR_S,
                                      self.state)
            ht, hh, hy = self._held
            self._held = (np.concatenate([ht, wt[:n]]), np.concatenate([hh, h]),
                          np.concatenate([hy, wy[:n]]))
            self._wait = (wt[n:], wq[n:], wy[n:])
            k = max(int(np.searchsorted(self._imu_t, wt[n - 1], side="right")) - 1, 0)
            self._imu_t, self._imu_cum = self._imu_t[k:], self._imu_cum[k:]
        ht, hh, hy = self._held
        if self.anchor is None and len(ht) and (self.state[23] > 0.0 or final):
            self.anchor = float(attitude_anchor(self.state, float(hy[-1] - hh[-1])))
        if self.anchor is None or not len(ht):
            return np.zeros(0), np.zeros(0), np.zeros(0)
        self._held = (np.zeros(0), np.zeros(0), np.zeros(0))
        h = hh + self.anchor
        if self._handover is not None:
            return ht, hy + self._handover, h
        # the first sample after t0 where the heading strays farther than the gate from the yaw
        # (a gyro bias the estimate has not caught, or the phone handled): the yaw from there on
        e = np.angle(np.exp(1j * (hy - h)))
        since = ht - (t0 - 0.5 * GYRO_ANCHOR_S)  # from the anchor window's middle
        off = np.flatnonzero((ht > t0) & (np.abs(e) > self.fallback_rad)
                             & (np.abs(e) > GYRO_FALLBACK_RATE * since))
        if off.size:
            k = int(off[0])
            self._handover = float(h[k] + e[k] - hy[k])  # on the heading's branch
            return ht, np.concatenate([h[:k], hy[k:] + self._handover]), h
        return ht, h, h


def segment_steps(step_t_s: FloatArray, weinberg: FloatArray, landmarks: Landmarks,
                  ) -> tuple[FloatArray, FloatArray]:
    """Per landmark-to-landmark segment: its straight length (m) and the sum of the Weinberg
    factors of the steps inside it (the data of :func:`fit_weinberg_k`)."""
    lm = landmarks
    length = np.hypot(np.diff(lm.x_m), np.diff(lm.y_m))
    k = np.searchsorted(lm.t_s, step_t_s, side="left") - 1  # segment of each step (t0, t1]
    inside = (k >= 0) & (k < len(lm) - 1)
    w = np.bincount(k[inside], weights=weinberg[inside], minlength=len(lm) - 1)
    return np.asarray(length), np.asarray(w[:len(lm) - 1])


def fit_weinberg_k(lengths_m: FloatArray, weinberg_sums: FloatArray) -> float:
    """Weinberg's ``K``: total surveyed length over the total Weinberg factor (InputError if the
    survey holds no steps)."""
    den = float(np.sum(weinberg_sums))
    if not den > 0:
        raise InputError("fit_weinberg_k: the survey walks hold no steps between landmarks")
    return float(np.sum(lengths_m)) / den


def segment_heading_offsets(orientation: Orientation, landmarks: Landmarks, min_len_m: float = 3.0,
                            min_coherence: float = 0.9, margin_s: float = 1.0) -> FloatArray:
    """Length-weighted unit phasors ``L exp(i (psi_seg - mean yaw))`` of the straight segments
    between landmarks: the data of :func:`fit_heading_offset`.

    A segment counts when it is at least ``min_len_m`` long and the yaw inside it (``margin_s``
    trimmed at each end, where the walker turns) is coherent: the mean resultant length of
    ``exp(i yaw)`` is at least ``min_coherence`` (a turn-around inside the segment fails it)."""
    lm = landmarks
    out = []
    for k in range(len(lm) - 1):
        dx, dy = lm.x_m[k + 1] - lm.x_m[k], lm.y_m[k + 1] - lm.y_m[k]
        length = float(np.hypot(dx, dy))
        m = (orientation.t_s > lm.t_s[k] + margin_s) & (orientation.t_s < lm.t_s[k + 1] - margin_s)
        if length < min_len_m or m.sum() < 10:
            continue
        z = np.mean(np.exp(1j * orientation.yaw_rad[m]))
        if abs(z) < min_coherence:
            continue
        out.append(length * np.exp(1j * (np.arctan2(dy, dx) - np.angle(z))))
    return np.asarray(out, dtype=complex)


def fit_heading_offset(phasors: FloatArray) -> tuple[float, float]:
    """The venue heading offset ``c`` (rad) and its spread (rad, circular standard deviation of the
    segments, length-weighted) from :func:`segment_heading_offsets` phasors."""
    z = np.asarray(phasors, dtype=complex)
    if not len(z):
        raise InputError("fit_heading_offset: no straight segment with a coherent yaw in the survey")
    r = abs(np.sum(z)) / float(np.sum(np.abs(z)))
    return float(np.angle(np.sum(z))), float(np.sqrt(max(-2.0 * np.log(max(r, 1e-12)), 0.0)))
