"""Pocket placement from the data itself: the rotation from the phone body ``b`` to the thigh ``t``.

The phone may sit in a front or back pocket, screen in or out, upside down; the user does not say
which. The thigh frame (:mod:`pocketnav.frames`) has x forward, y to the right (the swing axis),
z down along the thigh. Three physical cues fix it (and a fourth the pitch zero):

1. **Long axis** ``z_t``: while walking the thigh's own accelerations average out, so the mean
   specific force over the swinging samples points up the thigh: ``z_t = -mean(f_b) / |mean(f_b)|``.
   (The mean thigh pitch over a gait cycle, a few degrees, is absorbed into the pitch offset; steps
   use pitch *differences*.)
2. **Swing axis** ``+-y_t``: the thigh swings about one axis, so the turn rate projected on the plane
   normal to ``z_t`` is dominated by that axis: its principal eigenvector (the largest eigenvalue
   of ``sum om om^T`` over the swinging samples, ``om`` that projected turn rate). Without a
   gyroscope, the gravity direction swings in the ``x_t z_t`` plane, so the principal axis of the
   variation of the normalised specific force (normal to ``z_t``) is ``+-x_t`` instead.
3. **Sign** (which way is forward): a 180 deg rotation about ``z_t`` is walking backwards, which
   gravity and the swing axis cannot tell apart. Gait is asymmetric in time: the forward swing of
   the thigh (hip flexion during the swing phase, ~40 % of the cycle) is fast, the backward motion
   (hip extension during stance, ~60 %) is slow (Perry & Burnfield, *Gait Analysis*, 2010; Winter,
   *Biomechanics of Human Movement*, 2009). So the pitch rate ``d theta / dt`` has a large positive
   peak and a shallow negative lobe: its **skewness is positive** when the sign is right. We choose
   the sign of ``y_t`` that makes the skewness of the pitch rate over the swinging samples positive
   (``ImuConfig.sign_cue = "gait"``, and the fallback of the other cues).
   ``|skewness|`` is reported as the confidence of the choice. When the log also holds a seated
   posture (still samples whose gravity direction is more than ``seated_pitch_deg`` from the
   walking one, about the swing axis), that cue wins: a seated thigh points forward, so its pitch
   is positive. On the real ``sp_sw_har`` data the two cues agree on every front-pocket execution,
   but the gait cue disagrees with the seated cue on some back-pocket subjects (the phone on the
   buttock moves with the gluteal muscles, which spoils the temporal asymmetry); see docs/imu.md.

   **Impact cue** (``ImuConfig.sign_cue = "impact"``): the instrumented leg's pitch maximum is the
   end of its forward swing, and its heel strikes the ground right then; at the pitch minimum the
   *other* foot lands, whose impact reaches the pocket through the pelvis, attenuated. So with the
   right sign the high-pass energy ``e = hp(|f_b|)^2`` (``impact_highpass_hz``) summed over
   ``impact_window_s`` after each pitch maximum exceeds that after each minimum:
   ``r = ln(mean E_max / mean E_min) > 0``. Flipping the sign swaps maxima and minima, so
   ``r -> -r``. Extrema are the sign changes of the low-passed pitch rate at not-still samples,
   kept by a hysteresis of ``impact_min_rise_deg`` on the integrated pitch. The norm of the
   specific force does not depend on the placement, so the cue is independent of the swing-axis
   sign except through the extrema. When ``|r| < impact_min_log_ratio``, or the log's rate is
   below ``2.5 * impact_highpass_hz``, or fewer than 3 rises are found, the gait cue decides. On
   ``sp_sw_har`` the impact cue agrees with the seated posture more often than the gait cue in
   the back pockets (docs/imu.md has the table and the command).

   **Step-phase cue** (:func:`step_phase_deg`, ``ImuConfig.sign_cue = "step_phase"``, the default
   when the log has no seated posture; the gait cue decides when the phase cannot be measured or
   ``|cos(phase - centre)| < ImuConfig.step_phase_min_cos``):
   at each heel strike the forward specific force ``f_x`` and the one along the thigh ``f_z``
   oscillate at the step frequency with a fixed phase between them; flipping the forward axis
   flips ``f_x`` and so turns that phase by 180 deg. It uses neither the pitch nor its extrema,
   so it needs no gyroscope. With the right sign the phase lies within 90 deg of
   :data:`STEP_PHASE_CENTRE_DEG`; ``Placement.step_phase_sign_agrees`` records whether it agrees
   with the seated posture (docs/imu.md, "the step-phase cue").

4. **Pitch zero**: when the log holds at least ``standing_min_s`` of standing (still, not seated),
   ``z_t`` is turned about ``y_t`` onto the mean standing gravity direction, so that pitch 0 is the
   thigh vertical as it stands (else the walking mean pitch, a few degrees forward, is the zero).

Then ``x_t = y_t x z_t`` and ``mat_tb = [x_t; y_t; z_t]`` (rows) maps body vectors to the thigh:
``f_t = mat_tb @ f_b``. :func:`to_thigh` returns the "virtual IMU" in the thigh frame, so that the
attitude filter's pitch is the thigh pitch and its yaw is the walking direction (plus a constant).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.imu.config import ImuConfig
from pocketnav.imu.iir import butter2, sosfiltfilt
from pocketnav.records import ImuLog

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Placement:
    """Where the phone sits on the thigh.

    Attributes
    ----------
    mat_tb : (3, 3) float
        Rotation mapping phone-body vectors to the thigh frame (``v_t = mat_tb @ v_b``), det +1.
    skewness : float
        Skewness of the thigh pitch rate over the swinging samples after the sign choice (> 0 when
        the gait cue decided; small values mean the choice was uncertain).
    n_walk_samples : int
        How many swinging samples the estimate used.
    source : str
        ``"gyro"`` (swing axis from the turn rate) or ``"accel"`` (from the gravity direction).
    sign_cue : str
        Which cue chose the forward direction: ``"seated"``, ``"impact"``, ``"step_phase"`` or
        ``"gait"``.
    gait_sign_agrees : bool or None
        When the seated cue decided: whether the gait cue alone would have chosen the same.
    impact_log_ratio : float
        ``ln(E_after_max / E_after_min)`` of the impact cue for the final sign (> 0: the impact cue
        agrees with it); NaN when it could not be measured.
    impact_sign_agrees : bool or None
        When the seated cue decided and the impact cue was measured: whether it agrees.
    step_phase_deg : float
        :func:`step_phase_deg` for the final sign (NaN when it could not be measured).
    step_phase_sign_agrees : bool or None
        When the seated cue decided and the step phase was measured: whether it is within 90 deg
        of :data:`STEP_PHASE_CENTRE_DEG`.
    standing_pitch_rad : float
        Pitch of the standing posture relative to the walking-mean long axis (0 when the log had
        too little standing and the walking mean is the pitch zero), rad.
    """

    mat_tb: FloatArray
    skewness: float
    n_walk_samples: int
    source: str
    sign_cue: str = "gait"
    gait_sign_agrees: bool | None = None
    standing_pitch_rad: float = 0.0
    impact_log_ratio: float = float("nan")
    impact_sign_agrees: bool | None = None
    step_phase_deg: float = float("nan")
    step_phase_sign_agrees: bool | None = None

    def to_dict(self) -> dict[str, object]:
        r = self.impact_log_ratio
        return {"mat_tb": self.mat_tb.tolist(), "skewness": self.skewness,
                "n_walk_samples": self.n_walk_samples, "source": self.source,
                "sign_cue": self.sign_cue, "gait_sign_agrees": self.gait_sign_agrees,
                "impact_log_ratio": r if np.isfinite(r) else None,
                "impact_sign_agrees": self.impact_sign_agrees,
                "step_phase_deg": self.step_phase_deg if np.isfinite(self.step_phase_deg) else None,
                "step_phase_sign_agrees": self.step_phase_sign_agrees}


def moving_std(x: FloatArray, n_win: int) -> FloatArray:
    """Centred moving standard deviation over ``n_win`` samples (shrinking at the ends).

    Parameters
    ----------
    x : (N,) float
    n_win : int
        Window length in samples (>= 1).

    Returns
    -------
    (N,) float
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    if n == 0:
        return x.copy()
    h = max(int(n_win) // 2, 1)
    c1 = np.concatenate([[0.0], np.cumsum(x)])
    c2 = np.concatenate([[0.0], np.cumsum(x * x)])
    i = np.arange(n)
    lo = np.clip(i - h, 0, n)
    hi = np.clip(i + h + 1, 0, n)
    m = hi - lo
    mean = (c1[hi] - c1[lo]) / m
    var = (c2[hi] - c2[lo]) / m - mean * mean
    return np.sqrt(np.maximum(var, 0.0))


def window_samples(t_s: FloatArray, window_s: float) -> int:
    """Samples in ``window_s`` at the log's median rate (for masks only, never for rates)."""
    if t_s.size < 2:
        return 1
    return max(int(round(window_s / float(np.median(np.diff(t_s))))), 1)


def motion_masks(imu: ImuLog, config: ImuConfig = ImuConfig()) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Which samples are still (standing / seated) and which are swinging (walking).

    Uses the moving std (``config.motion_window_s``) of the gyro norm, or of the specific-force
    norm when there is no gyroscope.

    Returns
    -------
    still, swinging : (N,) bool
    """
    n_win = window_samples(imu.t_s, config.motion_window_s)
    if imu.gyr_b_radps is not None:
        s = moving_std(np.linalg.norm(imu.gyr_b_radps, axis=1), n_win)
        return s < config.still_gyr_std_radps, s > config.walk_gyr_std_radps
    s = moving_std(np.linalg.norm(imu.acc_b_mps2, axis=1), n_win)
    return s < config.still_acc_std_mps2, s > config.walk_acc_std_mps2


def lowpass(t_s: FloatArray, x: FloatArray, cutoff_hz: float) -> FloatArray:
    """Zero-phase 2nd-order Butterworth low-pass along axis 0 (rate from the median interval).

    Irregular sampling is tolerated: the filter is designed at the median rate, which only shifts
    the cut-off by the rate's jitter (a few %).
    """
    x = np.asarray(x, dtype=float)
    if x.shape[0] < 16 or t_s.size < 2:
        return x.copy()
    fs = 1.0 / float(np.median(np.diff(t_s)))
    wn = min(cutoff_hz / (0.5 * fs), 0.99)
    padlen = min(3 * 2 * 2, x.shape[0] - 1)
    return sosfiltfilt(butter2(wn), x, padlen=padlen)


def _skewness(x: FloatArray) -> float:
    x = x - x.mean()
    s = x.std()
    if s <= 0:
        return 0.0
    return float(np.mean(x**3) / s**3)


def _unit(v: FloatArray) -> FloatArray:
    return v / np.linalg.norm(v)


def _principal_axis(v: FloatArray) -> FloatArray:
    evals, vecs = np.linalg.eigh(v.T @ v)
    return vecs[:, int(np.argmax(evals))]


def _pitch_from_acc(f_t: FloatArray) -> FloatArray:
    """Thigh pitch from the specific force in ``t`` (x fwd, z down): atan2(f_x, |f_yz|)."""
    return np.arctan2(f_t[:, 0], np.hypot(f_t[:, 1], f_t[:, 2]))


MAX_PLACEMENT_SAMPLES = 60_000
"""At most this many (evenly thinned) swinging samples enter the placement statistics (10 min
at 100 Hz: plenty for a mean, a 3 x 3 scatter matrix and a skewness; keeps long logs fast)."""


def estimate_placement(
    imu: ImuLog,
    config: ImuConfig = ImuConfig(),
    masks: tuple[NDArray[np.bool_], NDArray[np.bool_]] | None = None,
) -> Placement:
    """Find ``mat_tb`` (body -> thigh) from the walking samples of the log.

    Parameters
    ----------
    imu : ImuLog
        The phone's log (accelerometer, and gyroscope when present).
    config : ImuConfig
    masks : (still, swinging), optional
        :func:`motion_masks` of the log, when the caller already has them.

    Returns
    -------
    Placement

    Raises
    ------
    InputError
        If the log has less than ``config.placement_min_walk_s`` of swinging samples.
    """
    still, swinging = motion_masks(imu, config) if masks is None else masks
    need = window_samples(imu.t_s, config.placement_min_walk_s)
    if int(swinging.sum()) < need:
        raise InputError(
            f"IMU log: cannot find the pocket placement: only {int(swinging.sum())} swinging samples, "
            f"need {need} (~{config.placement_min_walk_s} s of walking)"
        )
    n_sw = int(swinging.sum())
    if n_sw > MAX_PLACEMENT_SAMPLES:
        idx = np.flatnonzero(swinging)
        thin = np.zeros_like(swinging)
        thin[idx[:: int(np.ceil(n_sw / MAX_PLACEMENT_SAMPLES))]] = True
        swinging = thin
    f_b = imu.acc_b_mps2[swinging]
    z_t = _unit(-f_b.mean(axis=0))
    proj = np.eye(3) - np.outer(z_t, z_t)
    if imu.gyr_b_radps is not None:
        om_p = imu.gyr_b_radps[swinging] @ proj
        y_t = _unit(proj @ _principal_axis(om_p))
        x_t = np.cross(y_t, z_t)
        source = "gyro"
    else:
        u = lowpass(imu.t_s, imu.acc_b_mps2, config.acc_lowpass_hz)[swinging]
        u = u / np.linalg.norm(u, axis=1, keepdims=True)
        du = (u - u.mean(axis=0)) @ proj
        x_t = _unit(proj @ _principal_axis(du))
        y_t = np.cross(z_t, x_t)
        source = "accel"
    mat = np.vstack([x_t, y_t, z_t])
    rate_full = _pitch_rate(imu, mat, config)
    skew = _skewness(rate_full[swinging])
    gait_forward = skew >= 0
    impact_r = impact_log_ratio(imu, rate_full, ~still, config)
    # still samples: the raw specific force is gravity (no need to filter)
    f_still = imu.acc_b_mps2[still]
    th = _pitch_from_acc(rotate_rows(f_still, mat))
    seated = np.abs(th) > np.radians(config.seated_pitch_deg)
    cue, agrees, impact_agrees = "gait", None, None
    forward = gait_forward
    impact_ok = bool(np.isfinite(impact_r))
    if int(seated.sum()) >= window_samples(imu.t_s, config.seated_min_s):
        forward = bool(np.median(th[seated]) > 0)
        cue, agrees = "seated", bool(forward == gait_forward)
        impact_agrees = bool(forward == (impact_r > 0)) if impact_ok else None
    elif config.sign_cue == "impact" and impact_ok and abs(impact_r) >= config.impact_min_log_ratio:
        forward = bool(impact_r > 0)
        cue = "impact"
    # pitch zero: the standing posture (thigh vertical) when the log has enough of it, else the
    # walking mean. A rotation about the swing axis only: y_t stays, and it commutes with the
    # sign flip below (which negates x and y), so it is done on the +y_t frame first.
    standing = ~seated
    pitch_offset = 0.0
    if int(standing.sum()) >= window_samples(imu.t_s, config.standing_min_s):
        f_st = f_still[standing]
        up = f_st.mean(axis=0)
        up = up - np.dot(up, y_t) * y_t
        z_new = _unit(-up)
        mat = np.vstack([np.cross(y_t, z_new), y_t, z_new])
        pitch_offset = float(np.median(th[standing]))
    if cue == "gait" and config.sign_cue == "step_phase":
        # for +y_t: keep it when the phase is within 90 deg of the centre, unless near the boundary
        c = np.cos(np.radians(step_phase_deg(imu, mat, ~still) - STEP_PHASE_CENTRE_DEG))
        if np.isfinite(c) and abs(c) >= config.step_phase_min_cos:
            forward = bool(c > 0)
            cue = "step_phase"
    if not forward:
        # 180 deg about z_t: x and y flip, z stays (keeps det = +1).
        mat = np.vstack([-mat[0], -mat[1], mat[2]])
        skew = -skew
        impact_r = -impact_r
    phase = step_phase_deg(imu, mat, ~still)
    phase_agrees = None
    if cue == "seated" and np.isfinite(phase):
        phase_agrees = bool(np.cos(np.radians(phase - STEP_PHASE_CENTRE_DEG)) > 0)
    return Placement(mat, skew, n_sw, source, cue, agrees, pitch_offset, impact_r, impact_agrees,
                     phase, phase_agrees)


def _pitch_rate(imu: ImuLog, mat_tb: FloatArray, config: ImuConfig) -> FloatArray:
    """Thigh pitch rate, (N,) rad/s: low-passed gyro about y_t, or d/dt of the accel pitch."""
    if imu.gyr_b_radps is not None:
        return lowpass(imu.t_s, imu.gyr_b_radps @ mat_tb[1], config.pitch_lowpass_hz)
    f_t = rotate_rows(lowpass(imu.t_s, imu.acc_b_mps2, config.acc_lowpass_hz), mat_tb)
    th = _pitch_from_acc(f_t)
    return np.gradient(th, imu.t_s)


def pitch_extrema(
    t_s: FloatArray, rate_radps: FloatArray, mask: NDArray[np.bool_], min_rise_rad: float
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Pitch maxima and the preceding minima of the rises of at least ``min_rise_rad``.

    The pitch is the trapezoid integral of ``rate_radps`` (its drift does not matter between two
    neighbouring extrema). Candidates are the sign changes of the rate at samples where ``mask``
    holds; a hysteresis of ``min_rise_rad`` keeps the significant ones (a maximum is confirmed
    once the pitch has fallen ``min_rise_rad`` below it, a minimum once it has risen as much), so
    a small wiggle of the rate inside a rise does not split it.

    Parameters
    ----------
    t_s : (N,) float
    rate_radps : (N,) float
        Low-passed pitch rate, rad/s.
    mask : (N,) bool
        Samples where extrema may lie (the swinging ones).
    min_rise_rad : float

    Returns
    -------
    i_max, i_min : (K,) int
        Sample indices of the maximum and of the preceding minimum of each kept rise.
    """
    th = np.concatenate([[0.0], np.cumsum(0.5 * (rate_radps[1:] + rate_radps[:-1]) * np.diff(t_s))])
    pos = rate_radps > 0
    ch = np.flatnonzero(pos[1:] != pos[:-1]) + 1
    ch = ch[mask[ch]]
    i_max: list[int] = []
    i_min: list[int] = []
    lo = hi = -1  # current minimum / maximum candidates
    for i in ch.tolist():
        if lo < 0:
            lo = i
            continue
        if hi < 0:  # after a confirmed minimum, looking for the maximum
            if th[i] < th[lo]:
                lo = i
            elif th[i] - th[lo] >= min_rise_rad:
                hi = i
            continue
        if th[i] > th[hi]:
            hi = i
        elif th[hi] - th[i] >= min_rise_rad:  # fell enough: the maximum is confirmed
            i_max.append(hi)
            i_min.append(lo)
            lo, hi = i, -1
    return np.asarray(i_max, dtype=np.intp), np.asarray(i_min, dtype=np.intp)


MIN_IMPACT_RISES = 3
"""The impact cue needs at least this many pitch rises."""


def impact_log_ratio(
    imu: ImuLog, rate_radps: FloatArray, mask: NDArray[np.bool_], config: ImuConfig
) -> float:
    """The heel-strike impact cue: ``ln(mean E after pitch maxima / mean E after minima)``.

    ``E`` is the energy of the high-passed specific-force norm, ``sum hp(|f|)^2`` over
    ``config.impact_window_s`` after the extremum (see the module docstring). Positive when the
    sign of the pitch behind ``rate_radps`` is right.

    Parameters
    ----------
    imu : ImuLog
    rate_radps : (N,) float
        Low-passed pitch rate of the body -> thigh rotation whose sign is being tested (:func:`_pitch_rate`), rad/s.
    mask : (N,) bool
        Samples where extrema may lie (the not-still ones: a back pocket's small swing is often
        below the "swinging" threshold).
    config : ImuConfig

    Returns
    -------
    float
        NaN when the log's median rate is below ``2.5 * impact_highpass_hz``, there are fewer than
        :data:`MIN_IMPACT_RISES` rises or an energy is zero.
    """
    t = imu.t_s
    if t.size < 32:
        return float("nan")
    fs = 1.0 / float(np.median(np.diff(t)))
    if fs < 2.5 * config.impact_highpass_hz:
        return float("nan")
    i_max, i_min = pitch_extrema(t, rate_radps, mask, np.radians(config.impact_min_rise_deg))
    if i_max.size < MIN_IMPACT_RISES:
        return float("nan")
    sos = butter2(config.impact_highpass_hz / (0.5 * fs), "high")
    e = sosfiltfilt(sos, np.linalg.norm(imu.acc_b_mps2, axis=1)) ** 2
    c = np.concatenate([[0.0], np.cumsum(e)])

    def energy(idx: NDArray[np.intp]) -> float:
        end = np.searchsorted(t, t[idx] + config.impact_window_s, side="left")
        return float(np.mean(c[end] - c[idx]))

    e_max, e_min = energy(i_max), energy(i_min)
    if not (e_max > 0 and e_min > 0):
        return float("nan")
    return float(np.log(e_max / e_min))


STEP_PHASE_CENTRE_DEG = -95.0
"""Circular mean of :func:`step_phase_deg` over the 77 ``sp_sw_har`` executions whose sign the
seated posture decided (all-data choice; the leave-subject-out means are -99 to -88 deg,
``scripts/imu_sign_cues.py --accel-only``)."""

STEP_BAND_HZ = (1.2, 2.6)
"""Where :func:`step_phase_deg` looks for the step frequency (the 1.2-2.4 steps/s cadence range)."""


def step_phase_deg(imu: ImuLog, mat_tb: FloatArray, mask: NDArray[np.bool_]) -> float:
    """Phase of the forward specific force against the one along the thigh at the step frequency.

    On a 100 Hz grid, ``f_x`` and ``f_z`` of ``mat_tb @ f_b`` minus their 2 s centred means, zero
    outside ``mask``, Hann-windowed; the step frequency is the peak of ``|F(f_z)|`` in
    :data:`STEP_BAND_HZ`, and the phase is that of ``sum F(f_x) conj(F(f_z))`` within 0.1 Hz of
    it (zero-padded to at least 8192 points, 0.012 Hz).

    Parameters
    ----------
    imu : ImuLog
    mat_tb : (3, 3) float
        Body -> thigh rotation whose forward sign is being tested.
    mask : (N,) bool
        Samples that may enter (the not-still ones).

    Returns
    -------
    float
        Degrees in (-180, 180]; NaN for a log shorter than 4 s or with fewer than 2 s in ``mask``.
    """
    t = imu.t_s
    if t.size < 2 or t[-1] - t[0] < 4.0:
        return float("nan")
    dt = 0.01
    tg = np.arange(t[0], t[-1], dt)
    mg = np.interp(tg, t, mask.astype(float)) > 0.5
    if int(mg.sum()) * dt < 2.0:
        return float("nan")
    f_t = rotate_rows(imu.acc_b_mps2, mat_tb)
    spectra = []
    n_fft = max(8192, 1 << int(np.ceil(np.log2(tg.size))))
    win = np.hanning(tg.size)
    i = np.arange(tg.size)
    lo, hi = np.maximum(i - 100, 0), np.minimum(i + 100, tg.size)  # 2 s centred window
    for k in (0, 2):
        x = np.interp(tg, t, f_t[:, k])
        c = np.concatenate([[0.0], np.cumsum(x)])
        x = np.where(mg, x - (c[hi] - c[lo]) / (hi - lo), 0.0)
        spectra.append(np.fft.rfft(x * win, n_fft))
    freq = np.fft.rfftfreq(n_fft, dt)
    band = (freq > STEP_BAND_HZ[0]) & (freq < STEP_BAND_HZ[1])
    f0 = float(freq[band][np.argmax(np.abs(spectra[1][band]))])
    near = np.abs(freq - f0) < 0.1
    cross = complex(np.sum(spectra[0][near] * np.conj(spectra[1][near])))
    return float(np.degrees(np.angle(cross))) if cross != 0 else float("nan")


def rotate_rows(v: FloatArray, mat: FloatArray) -> FloatArray:
    """``v @ mat.T`` for (N, 3) rows (einsum: much faster than BLAS for a 3 x 3 matrix)."""
    return np.einsum("ij,kj->ik", v, mat)


def to_thigh(imu: ImuLog, placement: Placement) -> ImuLog:
    """The "virtual IMU": the same samples rotated into the thigh frame ``t``."""
    m = placement.mat_tb
    gyr = None if imu.gyr_b_radps is None else rotate_rows(imu.gyr_b_radps, m)
    return ImuLog(imu.t_s, rotate_rows(imu.acc_b_mps2, m), gyr, imu.device)
