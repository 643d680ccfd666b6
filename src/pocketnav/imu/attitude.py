r"""Attitude of the phone from its gyroscope and accelerometer: an unscented Kalman filter.

The paper's orientation subsystem (Correa et al. 2016, Sensors 16(11):1903, section 3.1 and its
ref. [35]): a UKF whose state is the Euler angles and the three gyroscope biases; the prediction
integrates the bias-corrected turn rates, the biases follow an auto-regressive (first-order
Gauss-Markov) model, and the update corrects roll and pitch from the accelerometer. There is no
magnetometer, so yaw comes from the gyroscope alone and drifts with the residual z bias.

Frames and angles
-----------------
The estimated attitude is that of the sensor frame ``b`` (the phone body frame of
:mod:`pocketnav.frames`, or any frame the caller rotated the IMU vectors into with ``mat_sb``)
relative to a local level frame ``l`` with x east, y north, z **up** (the floor frame ``n`` of
:mod:`pocketnav.frames` extended with z up). ZYX Euler angles:

.. math::

    C^l_b = R_z(\psi)\,R_y(\theta)\,R_x(\phi),

roll :math:`\phi` about body x, pitch :math:`\theta` about the intermediate y, yaw
:math:`\psi` about l's z (up), counter-clockwise seen from above, the same sense as
``heading_rad``. Yaw starts at 0: it is the heading change of the body since the first sample,
not an absolute heading (the PDR block adds the start heading and the placement offset). The
Euler representation is singular at :math:`|\theta| = 90^\circ`; near it the kinematics use
``|cos(theta)| >= min_cos`` (``1e-6``). For a phone upright in a trouser pocket (gravity along
the screen's y axis) roll is near +-90 deg and pitch stays small, so the filter runs far from the
singularity; the thigh swing then shows in roll (the placement step of the PDR block picks it).

Model
-----
State (6): :math:`x = [\phi, \theta, \psi, b_x, b_y, b_z]` (rad, rad/s).

Prediction over a step of :math:`\Delta t` (each sample's own time step), with
:math:`\omega = (p, q, r) = \bar\omega_{gyr} - b` the bias-corrected body rate held constant
over the step (the batch driver uses the mean of the two samples that bound the step), integrated
by the explicit midpoint rule (RK2) in ``ceil(dt / max_substep_s)`` equal sub-steps. A step
longer than ``gap_threshold_s`` is a gap (Android drops samples when busy): the held rate is
integrated over ``gap_threshold_s`` only (extrapolating one rate over a long gap of a swinging
thigh would be wrong by up to the whole swing, or flip the tilt), and the unknown rotation during
the rest of the gap enters Q instead (below):

.. math::

    \dot\phi = p + (q \sin\phi + r \cos\phi)\tan\theta, \quad
    \dot\theta = q\cos\phi - r\sin\phi, \quad
    \dot\psi = (q \sin\phi + r\cos\phi)/\cos\theta,

biases by the exact AR(1) discretisation of a first-order Gauss-Markov process:

.. math::

    b_{k+1} = e^{-\Delta t/\tau} b_k + w_k, \quad
    \operatorname{var} w_k = \sigma_{ss}^2 (1 - e^{-2\Delta t/\tau}).

The stationary bias variance stays :math:`\sigma_{ss}^2`, so the unobservable z bias cannot
blow up (a random-walk bias with a loose prior does, and the covariance then loses
positive-definiteness over long walks). Additive process noise
:math:`Q = \mathrm{blkdiag}(S_g \Delta t\, E E^T, \operatorname{var} w_k\, I_3)` with
:math:`S_g` the gyro white-noise PSD and :math:`E(\phi,\theta)` the body-rate to Euler-rate
matrix at the prior mean; a step longer than ``gap_threshold_s`` (a gap) adds
:math:`\min(\sigma_{gap}^2 (\Delta t - \Delta t_{gap})^2, \sigma_{gap,max}^2)\, E E^T`
(and the white-noise term uses :math:`\min(\Delta t, \Delta t_{gap})`), since the body rate
during a gap is unknown.

Measurement: the normalised specific force :math:`z = f/|f|` against the gravity direction each
sigma point predicts in the body frame (specific force at rest points up):

.. math::

    h(x) = [-\sin\theta,\ \sin\phi\cos\theta,\ \cos\phi\cos\theta]^T, \quad
    R = \sigma_a^2 \left(1 + k \left(\frac{|f| - g}{g}\right)^2\right) I_3,

so the accelerometer is trusted less while the thigh accelerates (:math:`|f|` far from
:math:`g`); samples with :math:`|f| <` ``min_specific_force_mps2`` are not used. The streaming
and batch paths normalise the same way (they run the same compiled code).

Which states the accelerometer corrects (``bias_learning``). With ``"always"`` the update is the
plain UKF update (gain :math:`K = P_{xz} S^{-1}` on all six states). With ``"still"`` (default)
it is a Schmidt ("consider") update: the gain rows of yaw (never observable from gravity: a gain
on it only arises through its correlation with the tilt) and, unless the phone has been still
(:math:`|\omega| \le` ``still_rate_radps`` and :math:`||f| - g|/g \le` ``still_acc_rel`` for
``still_min_s``), of the biases are set to zero; every still sample uses
:math:`R = \sigma_{still}^2 I_3` instead (the accelerometer then sees gravity only; the tilt
settles during the first ``still_min_s`` before the biases learn from it), and the covariance takes the update
valid for any gain, :math:`P^+ = P - K P_{xz}^T - P_{xz} K^T + K S K^T`. Reason: while walking, the
thigh's own acceleration is coloured at the swing frequency and correlated with the attitude;
through the Euler-angle coupling the plain update rectifies it into false biases and heading
(on the four simulated replica walks the plain UKF learns biases 20-50x the true ones and its yaw
drifts 34-837 deg beyond the true gyro drift, against 7-10 deg with the consider update; tested in
``tests/imu/test_attitude_replica.py``).

Unscented transform: Merwe scaled sigma points (:math:`2n+1 = 13`, parameters alpha, beta,
kappa, square root by Cholesky; on failure a growing diagonal jitter is added, counted in
``n_jitter``), additive Q and R, sigma points redrawn from the predicted mean and covariance
for the update (exactly filterpy's ``UnscentedKalmanFilter`` + ``MerweScaledSigmaPoints`` in
the ``"always"`` mode, and filterpy's gain with the consider rows zeroed in the ``"still"`` mode;
tests run both on the same inputs and agree to 1e-8). Covariances are kept exactly symmetric.
Angles are never wrapped inside the filter: they evolve continuously, the measurement depends on
them only through sines and cosines, and the sigma-point spread is far below :math:`\pi`, so
plain means and differences are exact; outputs are wrapped with :func:`pocketnav.frames.wrap_angle`
(yaw is also given unwrapped).

Accelerometer-only mode (:func:`attitude_from_accel`): roll and pitch from the gravity direction
of the low-pass filtered specific force (zero-phase, irregular-rate aware); no yaw.

The streaming filter, one sample at a time, is :class:`pocketnav.imu.attitude_stream.AttitudeUkf`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.configdict import ConfigDict
from pocketnav.errors import ConfigError, InputError
from pocketnav.frames import GRAVITY_MPS2, wrap_angle
from pocketnav.imu import _ukf_kernels as _k
from pocketnav.imu._kernels import lowpass_zero_phase
from pocketnav.records import FloatArray, ImuLog, _check_len, _float_array, _positive_float, _Record

__all__ = [
    "AttitudeConfig",
    "Attitude",
    "estimate_attitude",
    "attitude_from_accel",
    "initial_state",
    "merwe_weights",
    "tilt_from_accel",
]


BIAS_LEARNING = ("still", "always")
"""Values of :attr:`AttitudeConfig.bias_learning`."""


@dataclass(frozen=True)
class AttitudeConfig(ConfigDict):
    """Noise model and tuning of the attitude UKF (all values with units; defaults documented).

    Attributes
    ----------
    gyro_noise_radps_rthz : float
        Gyroscope white noise (angle random walk), rad/s/sqrt(Hz). Default ``1e-3`` (0.057
        deg/s/sqrt(Hz)): a smartphone MEMS gyro is ~0.005-0.01 deg/s/sqrt(Hz); the default is
        inflated to cover scale-factor errors (0.5-2 % of swing rates of several rad/s) and the
        integration error of the kinematics.
    bias_tau_s : float
        Time constant of the first-order Gauss-Markov (AR(1)) gyro bias, s. Default 3600: a phone
        gyro's bias is nearly constant over a walk, and a learned bias should outlast it (in
        development runs with 300 s it decayed back to zero within minutes and the replica
        yaw excess over the true gyro drift was 7-15 deg instead of 7-10 deg); the variance
        stays bounded by ``bias_std_radps``^2 all the same.
    bias_std_radps : float
        Steady-state standard deviation of each gyro bias, rad/s. Default ``0.01`` (0.57 deg/s:
        covers an uncalibrated turn-on bias up to ~1 deg/s at 2 sigma). Bounds the variance of
        the unobservable z bias.
    init_tilt_std_rad : float
        Initial standard deviation of roll and pitch, rad. Default 0.2 (the first accelerometer
        samples may be taken while walking).
    init_yaw_std_rad : float
        Initial standard deviation of yaw, rad. Default 0.01: yaw is *defined* as 0 at the first
        sample, the small value only keeps P0 positive definite.
    init_bias_std_radps : float
        Initial standard deviation of each gyro bias, rad/s. Default 0.01 (= ``bias_std_radps``).
    acc_noise_std : float
        Base standard deviation sigma_a of each component of the normalised specific force
        ``f/|f|`` (a unit vector; for small angles, rad) while moving. Default 0.4. Large on
        purpose: while walking, the thigh's own acceleration (several m/s^2, correlated with the
        swing) tilts the measured gravity direction by ~10 deg at the swing frequency, so the
        accelerometer is a slow, averaged tilt reference and the gyro carries the swing. The
        choice trades pitch against heading: in development runs on the simulated replica a
        smaller sigma_a gave a better thigh pitch (error std 5.4 deg at 0.2 vs 5.8 at 0.4 and
        6.0 at 0.5 on path2) but let more tilt error leak into yaw through the Euler kinematics
        (yaw excess over the true gyro drift up to 20 deg at 0.2, 15 at 0.4, 14 at 0.5 in 5-8
        min, with the earlier 300 s bias time constant). Still samples use
        ``acc_noise_still_std`` instead.
    acc_noise_gain : float
        Growth k of the measurement variance with the relative specific-force deviation:
        ``R = sigma_a^2 (1 + k ((|f| - g)/g)^2) I_3``, dimensionless. Default 300 (R is 13x
        the base value when |f| is 20 % off g).
    min_specific_force_mps2 : float
        Samples with ``|f|`` below this are not used to update (free fall), m/s^2. Default 1.0.
    gravity_mps2 : float
        Local gravity, m/s^2. Default :data:`pocketnav.frames.GRAVITY_MPS2`.
    max_substep_s : float
        Longest integration sub-step of the kinematics, s; longer steps are split. Default
        0.02 (at 100 Hz every step is one sub-step).
    gap_threshold_s : float
        A step longer than this is a gap (Android drops samples when busy), s: the held body
        rate is integrated over ``gap_threshold_s`` only, the rest of the gap adds variance.
        Default 0.05.
    gap_rate_std_radps : float
        Standard deviation of the unknown body rate during a gap, rad/s: a gap of ``dt`` adds
        ``min((gap_rate_std * (dt - gap_threshold))^2, gap_max_std^2)`` (rad^2, mapped by
        ``E E^T``) to the angle variance. Default 2.0 (a thigh swinging 40 deg peak to peak at
        0.9 Hz turns at up to ~2 rad/s).
    gap_max_std_rad : float
        Cap of that extra angle standard deviation, rad. Default 0.5 (a long gap makes the
        attitude as uncertain as the initial tilt, while the sigma points stay well inside
        +-pi).
    init_window_s : float
        :func:`estimate_attitude` initialises roll and pitch from the mean specific force of the
        samples in the first ``init_window_s`` seconds (at least one sample), s. Default 0.5.
    bias_learning : {"still", "always"}
        When the accelerometer update may change the gyro biases. ``"still"`` (default): only
        once the phone has been still for ``still_min_s``; otherwise the update is a Schmidt
        ("consider") update that corrects roll and pitch (accounting for the bias uncertainty)
        but leaves the biases as they are. While walking, the thigh's own acceleration is
        coloured at the swing frequency and correlated with the attitude; through the
        Euler-angle coupling it rectifies into a false bias (on the simulated replica walks the
        ``"always"`` filter learns biases 20-50x the true ones and yaw drifts up to hundreds of
        degrees beyond the true gyro drift; tested). With ``"still"`` yaw is never corrected
        from gravity either (no information; a gain on it only comes through the tilt
        correlation). ``"always"``: the plain UKF (every update estimates all six states;
        identical to filterpy's).
    still_rate_radps : float
        A sample is still when ``|gyro| <=`` this, rad/s. Default 0.05 (3 deg/s; standing
        sway of the thigh is ~0.5-2 deg/s).
    still_acc_rel : float
        ... and ``||f| - g| / g <=`` this, dimensionless. Default 0.03.
    still_min_s : float
        The biases are learned once samples have been still for this long, s. Default 1.0
        (excludes the instants of zero rate at the ends of each swing, and lets the tilt settle
        on the still noise first: in development runs, learning from an unsettled tilt at the
        start of a stop put false biases of ~0.01 rad/s into the replica walks).
    acc_noise_still_std : float
        With ``bias_learning="still"``, the standard deviation of each component of ``f/|f|``
        on the samples that learn the biases (still: the accelerometer sees gravity only), in
        place of the walking R. Default 0.05 (~3 deg: body sway while standing, accelerometer
        noise and bias; in development runs on the replica walks 0.02-0.1 all gave bias errors
        < 1e-3 rad/s).
    alpha, beta, kappa : float
        Merwe scaled sigma-point parameters. Defaults ``alpha=1, beta=2, kappa=0``: spread
        ``sqrt(n) sigma`` and all covariance weights positive (``Wc0 = 2``, others ``1/12``), so
        the unscented transform itself cannot make P indefinite; any ``alpha in (0, 1]`` works
        (tested against filterpy with ``alpha=0.1`` too).
    """

    gyro_noise_radps_rthz: float = 1e-3
    bias_tau_s: float = 3600.0
    bias_std_radps: float = 0.01
    init_tilt_std_rad: float = 0.2
    init_yaw_std_rad: float = 0.01
    init_bias_std_radps: float = 0.01
    acc_noise_std: float = 0.4
    acc_noise_gain: float = 300.0
    min_specific_force_mps2: float = 1.0
    gravity_mps2: float = GRAVITY_MPS2
    max_substep_s: float = 0.02
    gap_threshold_s: float = 0.05
    gap_rate_std_radps: float = 2.0
    gap_max_std_rad: float = 0.5
    init_window_s: float = 0.5
    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0
    bias_learning: str = "still"
    still_rate_radps: float = 0.05
    still_acc_rel: float = 0.03
    still_min_s: float = 1.0
    acc_noise_still_std: float = 0.05

    def __post_init__(self) -> None:
        positive = ("gyro_noise_radps_rthz", "bias_tau_s", "bias_std_radps", "init_tilt_std_rad",
                    "init_yaw_std_rad", "init_bias_std_radps", "acc_noise_std", "gravity_mps2",
                    "max_substep_s", "alpha", "gap_threshold_s", "acc_noise_still_std")
        nonneg = ("acc_noise_gain", "min_specific_force_mps2", "init_window_s", "gap_rate_std_radps",
                  "gap_max_std_rad", "still_rate_radps", "still_acc_rel", "still_min_s")
        if self.bias_learning not in BIAS_LEARNING:
            raise ConfigError(f"AttitudeConfig.bias_learning: expected one of {BIAS_LEARNING}, "
                              f"got {self.bias_learning!r}")
        self.check_numbers("any", {**dict.fromkeys(positive, "positive"),
                                   **dict.fromkeys(nonneg, "non-negative")},
                           skip=("bias_learning",))
        if _k.NX + self.kappa <= 0:
            raise ConfigError(f"AttitudeConfig.kappa: expected > -{_k.NX}, got {self.kappa!r}")

    def to_dict(self) -> dict[str, float | str]:
        """Plain ``{name: value}`` (for result files)."""
        return {k: (v if isinstance(v, str) else float(v)) for k, v in asdict(self).items()}


def merwe_weights(n: int, alpha: float, beta: float, kappa: float) -> tuple[FloatArray, FloatArray, float]:
    """Merwe scaled sigma-point weights (as filterpy's ``MerweScaledSigmaPoints``).

    Returns
    -------
    wm, wc : (2n+1,) float
        Weights of the mean and of the covariance.
    scale : float
        ``sqrt(n + lambda)``, ``lambda = alpha^2 (n + kappa) - n``: sigma points are
        ``x +- scale * L[:, k]`` with ``L L^T = P``.
    """
    lam = alpha * alpha * (n + kappa) - n
    c = 0.5 / (n + lam)
    wm = np.full(2 * n + 1, c)
    wc = np.full(2 * n + 1, c)
    wm[0] = lam / (n + lam)
    wc[0] = lam / (n + lam) + (1.0 - alpha * alpha + beta)
    return wm, wc, math.sqrt(n + lam)


def _params(config: AttitudeConfig) -> FloatArray:
    prm = np.zeros(_k.N_PRM)
    prm[_k.I_GYRO_PSD] = config.gyro_noise_radps_rthz ** 2
    prm[_k.I_TAU] = config.bias_tau_s
    prm[_k.I_BIAS_VAR] = config.bias_std_radps ** 2
    prm[_k.I_ACC_VAR0] = config.acc_noise_std ** 2
    prm[_k.I_ACC_GAIN] = config.acc_noise_gain
    prm[_k.I_MIN_F] = config.min_specific_force_mps2
    prm[_k.I_G] = config.gravity_mps2
    prm[_k.I_MAX_SUB] = config.max_substep_s
    prm[_k.I_SIGMA_SCALE] = merwe_weights(_k.NX, config.alpha, config.beta, config.kappa)[2]
    prm[_k.I_MIN_COS] = 1e-6
    prm[_k.I_GAP_T] = config.gap_threshold_s
    prm[_k.I_GAP_RATE_VAR] = config.gap_rate_std_radps ** 2
    prm[_k.I_GAP_MAX_VAR] = config.gap_max_std_rad ** 2
    prm[_k.I_BIAS_ALWAYS] = 1.0 if config.bias_learning == "always" else 0.0
    prm[_k.I_STILL_RATE] = config.still_rate_radps
    prm[_k.I_STILL_ACC] = config.still_acc_rel
    prm[_k.I_STILL_MIN] = config.still_min_s
    prm[_k.I_ACC_VAR_STILL] = config.acc_noise_still_std ** 2
    return prm


def tilt_from_accel(acc_b_mps2: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Roll and pitch (rad) whose gravity direction matches the specific force (ZYX, l z up).

    ``roll = atan2(f_y, f_z)``, ``pitch = atan2(-f_x, hypot(f_y, f_z))`` for ``f`` (..., 3),
    the inverse of ``h(x)`` in the module docstring.
    """
    f = np.asarray(acc_b_mps2, dtype=np.float64)
    return np.arctan2(f[..., 1], f[..., 2]), np.arctan2(-f[..., 0], np.hypot(f[..., 1], f[..., 2]))


def initial_state(acc_b_mps2: ArrayLike, config: AttitudeConfig = AttitudeConfig()) -> tuple[FloatArray, FloatArray]:
    """Initial state and covariance from accelerometer samples.

    Parameters
    ----------
    acc_b_mps2 : (3,) or (M, 3) float
        Specific force sample(s), m/s^2; their mean gives the gravity direction.
    config : AttitudeConfig

    Returns
    -------
    x0 : (6,) float
        ``[roll, pitch, 0, 0, 0, 0]`` (rad, rad/s).
    P0 : (6, 6) float
        ``diag(init_tilt_std^2, init_tilt_std^2, init_yaw_std^2, init_bias_std^2 x 3)``.
    """
    a = np.asarray(acc_b_mps2, dtype=np.float64)
    if a.ndim == 1:
        a = a.reshape(1, -1)
    if a.ndim != 2 or a.shape[1] != 3 or len(a) == 0:
        raise InputError(f"acc_b_mps2: expected shape (3,) or (M, 3) with M >= 1, got {np.shape(acc_b_mps2)}")
    if not np.all(np.isfinite(a)):
        raise InputError("acc_b_mps2: contains NaN or inf")
    m = a.mean(axis=0)
    if np.linalg.norm(m) < config.min_specific_force_mps2:
        raise InputError(
            f"acc_b_mps2: mean specific force {np.linalg.norm(m):.3g} m/s^2 is below "
            f"min_specific_force_mps2={config.min_specific_force_mps2}: no gravity direction")
    roll, pitch = tilt_from_accel(m)
    x0 = np.array([float(roll), float(pitch), 0.0, 0.0, 0.0, 0.0])
    P0 = np.diag([config.init_tilt_std_rad ** 2] * 2 + [config.init_yaw_std_rad ** 2]
                 + [config.init_bias_std_radps ** 2] * 3)
    return x0, P0


def _check_state(x0: ArrayLike, P0: ArrayLike) -> tuple[FloatArray, FloatArray]:
    x = np.array(x0, dtype=np.float64, copy=True)
    P = np.array(P0, dtype=np.float64, copy=True)
    if x.shape != (_k.NX,) or not np.all(np.isfinite(x)):
        raise InputError(f"x0: expected 6 finite numbers, got shape {x.shape}")
    if P.shape != (_k.NX, _k.NX) or not np.all(np.isfinite(P)):
        raise InputError(f"P0: expected a finite (6, 6) matrix, got shape {P.shape}")
    if not np.allclose(P, P.T, rtol=1e-10, atol=0.0):
        raise InputError("P0: expected a symmetric matrix")
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        raise InputError("P0: expected a positive definite matrix") from None
    return x, 0.5 * (P + P.T)


@dataclass(frozen=True, eq=False)
class Attitude(_Record):
    """Attitude per IMU sample (ZYX Euler angles of the sensor frame in the level frame, z up).

    Attributes
    ----------
    t_s : (N,) float
        Sample times, s.
    roll_rad, pitch_rad, yaw_rad : (N,) float
        Euler angles wrapped to (-pi, pi], rad. yaw is relative to the first sample; NaN in the
        accelerometer-only mode.
    yaw_unwrapped_rad : (N,) float
        Yaw without wrapping (continuous), rad.
    bias_radps : (N, 3) float
        Gyro bias estimate, rad/s (NaN in the accelerometer-only mode).
    var_att_rad2 : (N, 3) float
        Posterior variances of roll, pitch, yaw, rad^2 (NaN in the accelerometer-only mode).
    var_bias_radps2 : (N, 3) float
        Posterior variances of the biases, (rad/s)^2.
    nis : (N,) float
        Normalised innovation squared of each accelerometer update (3 dof); NaN where skipped.
    bias_learned : (N,) float
        Stillness code of the update: 2 where it also estimated the gyro biases (phone still for
        ``still_min_s``), 1 where the phone was still but not yet long enough (tilt corrected
        with the still noise, biases kept), 0 while moving (see
        ``AttitudeConfig.bias_learning``; always 2 in the ``"always"`` mode); NaN in the
        accelerometer-only mode.
    method : str
        ``"ukf"`` or ``"accel"``.
    n_jitter : int
        Number of filter steps whose covariance needed a diagonal jitter to factorise.
    """

    t_s: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    yaw_rad: FloatArray
    yaw_unwrapped_rad: FloatArray
    bias_radps: FloatArray
    var_att_rad2: FloatArray
    var_bias_radps2: FloatArray
    nis: FloatArray
    bias_learned: FloatArray
    method: str = "ukf"
    n_jitter: int = 0

    def __post_init__(self) -> None:
        for name in ("t_s", "roll_rad", "pitch_rad", "yaw_rad", "yaw_unwrapped_rad", "nis",
                     "bias_learned"):
            object.__setattr__(self, name, _float_array(f"Attitude.{name}", getattr(self, name)))
        for name in ("bias_radps", "var_att_rad2", "var_bias_radps2"):
            object.__setattr__(self, name, _float_array(f"Attitude.{name}", getattr(self, name), (3,)))
        _check_len("Attitude", len(self.t_s), roll_rad=self.roll_rad, pitch_rad=self.pitch_rad,
                   yaw_rad=self.yaw_rad, yaw_unwrapped_rad=self.yaw_unwrapped_rad,
                   bias_radps=self.bias_radps, var_att_rad2=self.var_att_rad2,
                   var_bias_radps2=self.var_bias_radps2, nis=self.nis, bias_learned=self.bias_learned)


def _wrapped(angle_rad: FloatArray) -> FloatArray:
    """:func:`pocketnav.frames.wrap_angle` of an array, typed as an array."""
    return np.asarray(wrap_angle(angle_rad), dtype=np.float64)


def _check_imu(imu: object, need_gyro: bool) -> ImuLog:
    if not isinstance(imu, ImuLog):
        raise InputError(f"imu: expected an ImuLog, got {type(imu).__name__}")
    if len(imu.t_s) == 0:
        raise InputError("imu: no samples")
    if need_gyro and imu.gyr_b_radps is None:
        raise InputError("imu: this recording has no gyroscope; use attitude_from_accel(imu) "
                         "for roll and pitch from the accelerometer alone")
    return imu


def _rotate(name: str, mat_sb: ArrayLike | None, v: FloatArray) -> FloatArray:
    if mat_sb is None:
        return v
    m = np.asarray(mat_sb, dtype=np.float64)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise InputError(f"mat_sb: expected a finite (3, 3) rotation matrix, got shape {m.shape}")
    if not np.allclose(m @ m.T, np.eye(3), atol=1e-6) or np.linalg.det(m) < 0:
        raise InputError("mat_sb: expected a proper rotation matrix (orthonormal, det +1)")
    return np.ascontiguousarray(v @ m.T)


def estimate_attitude(imu: ImuLog, config: AttitudeConfig = AttitudeConfig(), *,
                      x0: ArrayLike | None = None, P0: ArrayLike | None = None,
                      mat_sb: ArrayLike | None = None) -> Attitude:
    """Run the attitude UKF over a whole recording (compiled; same result as
    :class:`pocketnav.imu.attitude_stream.AttitudeUkf`).

    Parameters
    ----------
    imu : ImuLog
        With gyroscope. Irregular sampling and gaps are fine (each step uses its own dt).
    config : AttitudeConfig
    x0, P0 : optional
        Initial state / covariance (see :class:`~pocketnav.imu.attitude_stream.AttitudeUkf`). Default: :func:`initial_state`
        from the samples of the first ``config.init_window_s`` seconds.
    mat_sb : (3, 3) float, optional
        Rotation applied to both sensors' vectors first (``v_s = mat_sb @ v_b``); the attitude
        is then that of frame ``s``. E.g. the PDR block's placement rotation.

    Returns
    -------
    Attitude
        One row per IMU sample (the posterior after that sample's update).
    """
    imu = _check_imu(imu, need_gyro=True)
    if not isinstance(config, AttitudeConfig):
        raise ConfigError(f"config: expected AttitudeConfig, got {type(config).__name__}")
    acc = _rotate("acc", mat_sb, np.ascontiguousarray(imu.acc_b_mps2))
    gyr = _rotate("gyr", mat_sb, np.ascontiguousarray(imu.gyr_b_radps))
    t = np.ascontiguousarray(imu.t_s)
    if x0 is None:
        if P0 is not None:
            raise ConfigError("P0 given without x0")
        m = t < t[0] + config.init_window_s
        m[0] = True
        x0_, P0_ = initial_state(acc[m], config)
    else:
        x0_, P0_ = _check_state(x0, initial_state(np.array([0.0, 0.0, config.gravity_mps2]), config)[1]
                                if P0 is None else P0)
    wm, wc, _ = merwe_weights(_k.NX, config.alpha, config.beta, config.kappa)
    n = len(t)
    out_x = np.empty((n, _k.NX))
    out_p = np.empty((n, _k.NX))
    out_nis = np.empty(n)
    out_still = np.empty(n)
    n_jit = _k.run_batch(t, acc, gyr, x0_, P0_, _params(config), wm, wc, out_x, out_p, out_nis,
                         out_still)
    if n_jit < 0 or not np.all(np.isfinite(out_x)):
        raise InputError("estimate_attitude: the filter diverged (covariance not positive definite "
                         "even with jitter); check the IMU units (rad/s, m/s^2)")
    return Attitude(
        t_s=t, roll_rad=_wrapped(out_x[:, 0]), pitch_rad=_wrapped(out_x[:, 1]),
        yaw_rad=_wrapped(out_x[:, 2]), yaw_unwrapped_rad=out_x[:, 2], bias_radps=out_x[:, 3:],
        var_att_rad2=out_p[:, :3], var_bias_radps2=out_p[:, 3:], nis=out_nis,
        bias_learned=out_still, method="ukf",
        n_jitter=int(n_jit))


GRAVITY_CUTOFF_HZ, GRAVITY_PASSES = 2.0, 3
"""Default gravity estimate of :func:`attitude_from_accel`: 3 zero-phase passes at 2 Hz (gain 0.58
at a 0.9 Hz stride, 0.17 at a 1.8 Hz step), chosen against the gyro-integrated thigh pitch of the
95 ``sp_sw_har`` executions (docs/imu.md, "accelerometer-only tilt", scripts/imu_accel_tilt.py)."""


def attitude_from_accel(imu: ImuLog, cutoff_hz: float | None = None, *, mat_sb: ArrayLike | None = None,
                        config: AttitudeConfig = AttitudeConfig(), passes: int | None = None) -> Attitude:
    """Roll and pitch from the accelerometer alone (recordings without a gyroscope).

    The specific force is low-pass filtered (``passes`` times a first-order filter with time
    constant ``1 / (2 pi cutoff_hz)`` using each sample's own dt, run forward and backward: zero
    phase, no resampling of the irregular clock), then
    ``roll = atan2(f_y, f_z)``, ``pitch = atan2(-f_x, hypot(f_y, f_z))`` as in the UKF's
    measurement model. The thigh's own and the hip's linear acceleration are not gravity: at the
    step frequency they outweigh the thigh's rotation in a back pocket, which the default
    (:data:`GRAVITY_CUTOFF_HZ`, :data:`GRAVITY_PASSES`) suppresses; the swing amplitude is still
    less accurate than with the gyroscope.

    Parameters
    ----------
    imu : ImuLog
        Gyroscope not needed (ignored if present).
    cutoff_hz : float, optional
        -3 dB frequency of each pass, Hz. Default :data:`GRAVITY_CUTOFF_HZ`.
    mat_sb : (3, 3) float, optional
        Rotation applied to the specific force first (see :func:`estimate_attitude`).
    config : AttitudeConfig
        Only ``min_specific_force_mps2`` is used: samples whose filtered ``|f|`` is below it
        get NaN angles.
    passes : int, optional
        Zero-phase passes. Default :data:`GRAVITY_PASSES` when ``cutoff_hz`` is not given, else 1
        (the step detector's accelerometer pitch, ``ImuConfig.acc_lowpass_hz``, whose thresholds
        were chosen on one pass).

    Returns
    -------
    Attitude
        ``method="accel"``; yaw, biases, variances and NIS are NaN.
    """
    n_pass = (GRAVITY_PASSES if cutoff_hz is None else 1) if passes is None else passes
    if isinstance(n_pass, bool) or not isinstance(n_pass, int) or n_pass < 1:
        raise ConfigError(f"attitude_from_accel: passes must be an integer >= 1, got {passes!r}")
    cutoff_hz = GRAVITY_CUTOFF_HZ if cutoff_hz is None else cutoff_hz
    imu = _check_imu(imu, need_gyro=False)
    fc = _positive_float("cutoff_hz", cutoff_hz, "frequency > 0 Hz", ConfigError)
    acc = _rotate("acc", mat_sb, np.ascontiguousarray(imu.acc_b_mps2))
    t = np.ascontiguousarray(imu.t_s)
    f = acc
    for _ in range(n_pass):
        f = lowpass_zero_phase(t, f, 1.0 / (2.0 * math.pi * fc))
    roll, pitch = tilt_from_accel(f)
    weak = np.linalg.norm(f, axis=1) < config.min_specific_force_mps2
    roll[weak] = np.nan
    pitch[weak] = np.nan
    n = len(t)
    nan1 = np.full(n, np.nan)
    nan3 = np.full((n, 3), np.nan)
    return Attitude(t_s=t, roll_rad=_wrapped(roll), pitch_rad=_wrapped(pitch), yaw_rad=nan1,
                    yaw_unwrapped_rad=nan1, bias_radps=nan3, var_att_rad2=nan3,
                    var_bias_radps2=nan3, nis=nan1, bias_learned=nan1, method="accel", n_jitter=0)
