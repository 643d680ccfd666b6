"""Configuration of the IMU block: the step-length model and every threshold, with documented defaults.

Step-length model (Correa et al. 2016, Sec. 2.1; SPEC "1. IMU processing")::

    S = a * delta_theta + b

``S`` is the length of ONE step (one foot), m; ``delta_theta = theta_max - theta_min`` is the
thigh-pitch amplitude of the instrumented leg's cycle, rad. One pitch cycle of the instrumented leg
holds two steps (one of each foot); :mod:`pocketnav.imu.steps` reports both, each of length ``S``.

Universal defaults (the paper's values were lost): a line through two reference gaits taken from
the typical published magnitudes the SPEC quotes ("step length 0.6-0.8 m; thigh pitch swings ~35-50
deg peak to peak at normal speed, less when walking slowly"): a slow step of 0.6 m at 35 deg and a
brisk step of 0.8 m at 50 deg. That gives ``a = 0.2 m / (15 deg) = 0.764 m/rad`` and
``b = 0.6 m - a * 35 deg = 0.133 m`` (computed below from those four named numbers, not typed in).
A pendulum check: a 0.9 m leg swinging 40 deg gives a step of ``2 * 0.9 * sin(20 deg) = 0.62 m``;
the line gives 0.67 m. Fit ``(a, b)`` per walker with :func:`pocketnav.imu.fit_step_model`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from pocketnav.configdict import ConfigDict, check_number
from pocketnav.errors import ConfigError

REF_SLOW_STEP_M = 0.6
"""Reference slow step length, m (SPEC gait magnitudes)."""
REF_SLOW_PITCH_DEG = 35.0
"""Thigh pitch peak to peak of the slow reference step, deg."""
REF_BRISK_STEP_M = 0.8
"""Reference brisk step length, m."""
REF_BRISK_PITCH_DEG = 50.0
"""Thigh pitch peak to peak of the brisk reference step, deg."""


@dataclass(frozen=True)
class StepModel:
    """Linear step-length model ``S = a * delta_theta + b`` (length of one step of one foot).

    Parameters
    ----------
    a_m_per_rad : float
        Slope, m per rad of thigh-pitch amplitude.
    b_m : float
        Offset, m.
    """

    a_m_per_rad: float
    b_m: float
    DEFAULT: ClassVar[StepModel]

    def __post_init__(self) -> None:
        for f in ("a_m_per_rad", "b_m"):
            v = getattr(self, f)
            check_number(f"StepModel.{f}", v)
            object.__setattr__(self, f, float(v))

    def length_m(self, delta_pitch_rad):  # noqa: ANN001, ANN201 - float or array in, same out
        """Step length, m, for a pitch amplitude (float or array, rad); never negative."""
        import numpy as np

        s = self.a_m_per_rad * np.asarray(delta_pitch_rad, dtype=float) + self.b_m
        s = np.maximum(s, 0.0)
        return float(s) if s.ndim == 0 else s

    def to_dict(self) -> dict[str, Any]:
        return {"a_m_per_rad": self.a_m_per_rad, "b_m": self.b_m}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StepModel:
        """Inverse of :meth:`to_dict` (also accepts the ``calibrate-steps`` output file's dict)."""
        if not isinstance(d, dict):
            raise ConfigError(f"StepModel: expected a mapping, got {type(d).__name__}")
        if "step_model" in d and isinstance(d["step_model"], dict):
            d = d["step_model"]
        missing = [k for k in ("a_m_per_rad", "b_m") if k not in d]
        if missing:
            raise ConfigError(f"StepModel: missing key(s) {missing}")
        return cls(d["a_m_per_rad"], d["b_m"])

    @classmethod
    def from_reference_gaits(
        cls, s1_m: float, pitch1_deg: float, s2_m: float, pitch2_deg: float
    ) -> StepModel:
        """The line through two (pitch amplitude, step length) reference gaits."""
        d1, d2 = math.radians(pitch1_deg), math.radians(pitch2_deg)
        if d2 == d1:
            raise ConfigError("StepModel.from_reference_gaits: the two pitch amplitudes must differ")
        a = (s2_m - s1_m) / (d2 - d1)
        return cls(a, s1_m - a * d1)


StepModel.DEFAULT = StepModel.from_reference_gaits(
    REF_SLOW_STEP_M, REF_SLOW_PITCH_DEG, REF_BRISK_STEP_M, REF_BRISK_PITCH_DEG
)


HEADING_SOURCES = ("ukf", "tilt", "stride")
"""Where the PDR heading comes from (see :attr:`ImuConfig.heading_source`)."""

SIGN_CUES = ("gait", "impact", "step_phase")
"""Which cue fixes the pitch sign when the log has no seated posture (see :attr:`ImuConfig.sign_cue`)."""

LEVER_ARM_AUTO = "auto"
"""The value of :attr:`ImuConfig.lever_arm_m` that estimates the lever arm from each log."""

STRING_FIELDS = ("heading_source", "sign_cue")
NONNEGATIVE_FIELDS = ("lever_arm_m", "swing_rel_amplitude", "stride_gap_fill_rel", "step_phase_min_cos")
CORRELATION_FIELDS = ("step_harmonic_min_corr",)
"""Fields that are correlations: any value in [-1, 1]."""

# The step-detection choices of pocketnav.imu.cv.STEP_GRID made on ALL the shared oxford_steps walks
# and sp_sw_har executions together (most units passing, then the smallest mean |count error| on
# oxford_steps; printed by scripts/imu_pockets.py, docs/imu.md "Every pocket"). The validation
# reports each unit with the choice made WITHOUT it (leave-walk-out / leave-subject-out).
SWING_REL_AMPLITUDE = 0.4
MIN_PITCH_AMPLITUDE_FLOOR_DEG = 6.0
STEP_HARMONIC_MIN_CORR = 0.0
STRIDE_LOWPASS_RATIO = 1.5
"""Fields where 0 is allowed (it switches the feature off)."""


@dataclass(frozen=True)
class ImuConfig(ConfigDict):
    """Every threshold of placement, step detection and PDR (attitude noises live in ``attitude``).

    Attributes
    ----------
    motion_window_s : float
        Window of the moving standard deviation that tells moving from still, s.
    still_gyr_std_radps : float
        Below this moving std of the gyro norm the phone is still (standing / seated), rad/s.
    still_acc_std_mps2 : float
        Below this moving std of the specific-force norm the phone is still (used when there is no
        gyroscope), m/s^2.
    walk_gyr_std_radps : float
        Above this moving std of the gyro norm the thigh is swinging (samples used to find the
        placement), rad/s.
    walk_acc_std_mps2 : float
        Same from the specific-force norm when there is no gyroscope, m/s^2.
    pitch_lowpass_hz : float
        Zero-phase low-pass cut-off applied to the thigh pitch before finding extrema, Hz
        (removes heel-strike jolts; the gait fundamental is ~0.8-1 Hz).
    acc_lowpass_hz : float
        Low-pass cut-off of the specific force in accelerometer-only mode, Hz.
    min_pitch_amplitude_deg : float
        A thigh cycle with ``theta_max - theta_min`` below this is not a step, deg (shuffling,
        fidgeting). A front pocket swings ~25-45 deg, but a phone in a back pocket rides on the
        buttock and swings only ~10-20 deg (measured on ``sp_sw_har``, subject s10); 10 deg keeps
        those and still rejects the small bumps of turning on the spot (chosen on the real data:
        12 deg loses back-pocket steps, 8 deg adds false steps on ``oxford_steps``).
    min_cycle_s : float
        Minimum time between two maxima of the instrumented leg, s (2 steps; 0.55 s = 3.6 steps/s).
    max_cycle_s : float
        A cycle longer than this starts a new walking bout: its minimum is searched only within
        this window before the maximum, s.
    placement_min_walk_s : float
        Minimum swinging time needed to estimate the placement, s.
    seated_pitch_deg : float
        Still samples whose thigh pitch (from gravity) is beyond this are a seated posture, deg
        (a seated thigh is near 90 deg; standing near 0); they fix the sign of the pitch.
    seated_min_s : float
        At least this much seated-posture time is needed for the seated cue to decide the sign, s.
        0.5 s is the leave-subject-out choice on ``sp_sw_har`` (``scripts/imu_sign_cues.py
        --seated-hold``: every fold, with the step phase as the fallback); shorter still glimpses
        are the phone being handled (both ``oxford_steps`` back walks: one of 0.20 / 0.39 s
        outside the walk, against which the step phase and the impact cue agree), and are left to
        the fallback cue.
    standing_min_s : float
        At least this much standing (still, not seated) time makes the standing posture the pitch
        zero, s.
    stop_after_s : float
        The PDR speed drops to 0 when no step came for this long, s.
    heading_source : str
        ``"ukf"`` (default, the paper's): the attitude UKF's own yaw (with its consider update
        that never corrects yaw from gravity, :mod:`pocketnav.imu.attitude`); ``"tilt"``: integrate
        the measured turn rate about the vertical that the UKF's roll and pitch give,
        ``psi_dot = (q sin(phi) + r cos(phi)) / cos(theta)``, ignoring the UKF's yaw and bias states
        (a fallback that was better than an earlier UKF whose accelerometer updates dragged yaw;
        on the current replica ``"ukf"`` follows the true gyro drift more closely, see docs/imu.md);
        ``"stride"``: the heading change of each stride (pitch maximum to pitch maximum of the
        instrumented thigh) from the gyro's own rotation over it, projected on the UKF's body
        vertical, so the swing's tilt error is not rectified into yaw; the UKF's yaw increments
        outside the strides (:mod:`pocketnav.imu.stride_heading`, docs/imu_attitude.md).
    sign_cue : str
        Which cue fixes the sign of the pitch (forward vs backward) when the log has no still
        seated posture (the seated posture always wins when present,
        :mod:`pocketnav.imu.placement`): ``"gait"``: the skewness of the pitch rate (fast
        forward swing, slow stance); ``"impact"``: the instrumented foot's heel-strike impact, which
        comes just after a pitch *maximum* (the leg has swung forward and lands), while the other
        foot lands near the pitch minimum and reaches the pocket attenuated; the cue compares the
        high-pass energy of the specific-force norm just after the maxima with that just after the
        minima, and falls back to ``"gait"`` when the log's rate cannot carry the band or the
        energy ratio is within ``impact_min_log_ratio`` of 1; ``"step_phase"``: the phase of the
        forward specific force against the one along the thigh at the step frequency
        (:func:`pocketnav.imu.placement.step_phase_deg`, right within 90 deg of
        ``STEP_PHASE_CENTRE_DEG``), ``"gait"`` when it cannot be measured or is within
        ``step_phase_min_cos`` of the 90 deg boundary. ``"step_phase"`` is the default (issue 18):
        chosen over the other two in every leave-subject-out fold on ``sp_sw_har`` with the
        seated cue off (94/95 executions right against 73/95 for the gait cue;
        ``scripts/imu_sign_cues.py --seated-hold``, docs/imu.md).
    impact_highpass_hz : float
        High-pass cut-off of the specific-force norm for the impact cue, Hz (above the gait
        harmonics, below the heel-strike transient's ~10-30 Hz).
    impact_min_rise_deg : float
        Hysteresis of the pitch extrema the impact cue uses, deg (5 deg: a back pocket's swing is
        often only 10-15 deg and its integrated-gyro pitch extrema are less clean than the
        steps'; with 10 deg fewer than half the rises of some back-pocket executions survive. Chosen
        on ``sp_sw_har``, see docs/imu.md).
    impact_window_s : float
        The impact energy is summed over this long after each pitch extremum, s.
    impact_min_log_ratio : float
        ``|ln(E_after_max / E_after_min)|`` below this leaves the sign to the gait cue.
    step_phase_min_cos : float
        ``|cos(step phase - STEP_PHASE_CENTRE_DEG)|`` below this (a phase near 90 deg from the
        centre, where the two signs are alike) leaves the sign to the gait cue, in [0, 1]
        (leave-subject-out choice on ``sp_sw_har``, ``scripts/imu_sign_cues.py --seated-hold``).
    lever_arm_m : float or "auto"
        Distance from the hip joint to the phone along the thigh, m (0 disables the compensation),
        or ``"auto"``: the phone's position ``r`` relative to the hip (along the thigh AND
        forward / backward of its axis, so a front and a back pocket get their own) is estimated
        from the log's own walking samples by least squares
        (:func:`pocketnav.imu.lever_arm.estimate_lever_arm`); its component along the thigh is then
        removed as below (the forward component is estimated and reported in
        ``ImuResult.lever_arm_estimate_t_m`` but not removed: on the replica's calibration walk
        removing it as well raised the heading-minus-drift RMS from 5.5 to 6.8 deg, 6.7 deg even
        with the simulator's true 0.06 m; docs/imu.md). Without a gyroscope nothing is removed.
        The default: on the replica it removes the UKF's ~12 deg walking pitch bias, on the real
        ``sp_sw_har`` recordings it estimates ~1 cm and changes almost nothing (docs/imu.md).
    lever_arm_lowpass_hz : float
        Low-pass of the turn rate before it is differentiated into the angular acceleration, Hz.
    lever_arm_fit_lowpass_hz : float
        Low-pass of the specific force and the turn rate inside the ``"auto"`` estimate, Hz.
        Chosen on the replica's calibration walk (true ``r`` 0.30 m down the thigh, 0.06 m
        forward): 3 / 6 / 10 / 15 Hz give 0.13 / 0.28 / 0.29 / 0.30 m down (docs/imu.md).
    lever_arm_max_m : float
        The ``"auto"`` estimate is clipped to this distance from the hip, m (a trouser pocket).
    cadence_min_steps_per_s, cadence_max_steps_per_s : float
        The walking cadences the detector expects (steps of both feet per second): they bound the
        stride period that :mod:`pocketnav.imu.gait` searches (issue 18: 1.2-2.4 steps/s).
    swing_rel_amplitude : float
        The minimum cycle amplitude is lowered to this fraction of the log's own swing amplitude
        when that is below ``min_pitch_amplitude_deg`` (a back pocket's 10-15 deg swing); 0
        switches the adaptation off. Chosen by cross-validation (:mod:`pocketnav.imu.cv`).
    min_pitch_amplitude_floor_deg : float
        The adapted minimum amplitude never goes below this, deg (cross-validated too).
    step_harmonic_min_corr : float
        When the walking pitch's autocorrelation half a stride later exceeds this (in [-1, 1]),
        the pitch has one bump per step rather than one cycle per stride (a phone riding on the
        buttock) and is low-passed at ``stride_lowpass_ratio / T`` before the cycles are found.
    stride_lowpass_ratio : float
        That low-pass cut-off in units of the stride frequency (between the stride fundamental,
        1, and its second harmonic, the step frequency, 2; cross-validated over 1.5 and 1.75).
    stride_gap_fill_rel : float
        In the stride band, a gap of 1.5-2.5 stride periods between two cycles (no still sample
        in it: the walker did not stop) is a cycle too weak for the minimum amplitude; the
        highest maximum at least half a stride from both ends that makes a cycle of this
        fraction of the minimum amplitude fills it (:func:`pocketnav.imu.gait.fill_stride_gaps`;
        0 switches it off). The leave-walk-out count of ``oxford_steps`` Pixel back pocket is the
        same (+0.4 %) for 0.3, 0.5 and 0.7 (docs/imu.md); with the seated cue's 0.5 s minimum
        +2.72 / +1.95 / +1.95 / +1.95 % for 0.3 / 0.5 / 0.7 / 0.9.
    gait_bout_min_cycles : int
        A step must belong to a gait bout (:func:`pocketnav.imu.steps.gait_bouts`, issue 18): a
        chain of cycles ``min_cycle_s`` to ``max_cycle_s`` apart with at least this many cycles
        (1: any cycle; chosen leave-subject-out on ``sp_sw_har``, docs/imu.md).
    gait_bout_edge_max_rel : float
        A cycle at a bout's edge whose amplitude exceeds this many times the median cycle
        amplitude of the log is the phone being handled, not a stride, and is dropped (from both
        ends until one is not; chosen leave-subject-out on ``sp_sw_har``, docs/imu.md).
    """

    motion_window_s: float = 1.0
    still_gyr_std_radps: float = 0.15
    still_acc_std_mps2: float = 0.4
    walk_gyr_std_radps: float = 0.5
    walk_acc_std_mps2: float = 1.0
    pitch_lowpass_hz: float = 3.0
    acc_lowpass_hz: float = 3.0
    min_pitch_amplitude_deg: float = 10.0
    min_cycle_s: float = 0.55
    max_cycle_s: float = 2.0
    placement_min_walk_s: float = 2.0
    seated_pitch_deg: float = 30.0
    seated_min_s: float = 0.5
    standing_min_s: float = 1.0
    stop_after_s: float = 1.5
    heading_source: str = "ukf"
    sign_cue: str = "step_phase"
    impact_highpass_hz: float = 8.0
    impact_min_rise_deg: float = 5.0
    impact_window_s: float = 0.25
    impact_min_log_ratio: float = 0.1
    step_phase_min_cos: float = 0.45
    lever_arm_m: float | str = LEVER_ARM_AUTO
    lever_arm_lowpass_hz: float = 15.0
    lever_arm_fit_lowpass_hz: float = 15.0
    lever_arm_max_m: float = 0.5
    cadence_min_steps_per_s: float = 1.2
    cadence_max_steps_per_s: float = 2.4
    swing_rel_amplitude: float = SWING_REL_AMPLITUDE
    min_pitch_amplitude_floor_deg: float = MIN_PITCH_AMPLITUDE_FLOOR_DEG
    step_harmonic_min_corr: float = STEP_HARMONIC_MIN_CORR
    stride_lowpass_ratio: float = STRIDE_LOWPASS_RATIO
    stride_gap_fill_rel: float = 0.5
    gait_bout_min_cycles: int = 1
    gait_bout_edge_max_rel: float = 3.0

    def __post_init__(self) -> None:
        if self.heading_source not in HEADING_SOURCES:
            raise ConfigError(f"ImuConfig.heading_source: expected one of {HEADING_SOURCES}, "
                              f"got {self.heading_source!r}")
        if self.sign_cue not in SIGN_CUES:
            raise ConfigError(f"ImuConfig.sign_cue: expected one of {SIGN_CUES}, got {self.sign_cue!r}")
        auto = isinstance(self.lever_arm_m, str) and self.lever_arm_m == LEVER_ARM_AUTO
        if isinstance(self.lever_arm_m, str) and not auto:
            raise ConfigError(f"ImuConfig.lever_arm_m: expected a non-negative number or "
                              f"{LEVER_ARM_AUTO!r}, got {self.lever_arm_m!r}")
        self.check_numbers("positive", {**dict.fromkeys(NONNEGATIVE_FIELDS, "non-negative"),
                                        **dict.fromkeys(CORRELATION_FIELDS, "correlation")},
                           skip=(*STRING_FIELDS, *(("lever_arm_m",) if auto else ())))
        if self.step_phase_min_cos > 1.0:
            raise ConfigError(f"ImuConfig.step_phase_min_cos: expected a number in [0, 1], "
                              f"got {self.step_phase_min_cos!r}")
        if isinstance(self.gait_bout_min_cycles, bool) or not isinstance(self.gait_bout_min_cycles, int):
            raise ConfigError(f"ImuConfig.gait_bout_min_cycles: expected a positive integer, "
                              f"got {self.gait_bout_min_cycles!r}")
        if self.min_cycle_s >= self.max_cycle_s:
            raise ConfigError("ImuConfig: min_cycle_s must be below max_cycle_s")
        if self.cadence_min_steps_per_s >= self.cadence_max_steps_per_s:
            raise ConfigError("ImuConfig: cadence_min_steps_per_s must be below cadence_max_steps_per_s")
        if self.still_gyr_std_radps >= self.walk_gyr_std_radps:
            raise ConfigError("ImuConfig: still_gyr_std_radps must be below walk_gyr_std_radps")
