"""Configurations of the filters, and :class:`FusionConfig` that holds them all.

Each filter's noise values are a frozen dataclass with a checked dict round trip
(:class:`pocketnav.configdict.ConfigDict`): :class:`EkfConfig` for the paper's EKF and its heading-bias variant,
:class:`TcEkfConfig` for the tightly-coupled EKF. :class:`FusionConfig` bundles one of each under
the keys the method table names (:attr:`pocketnav.fusion.methods.MethodSpec.config_key`:
``"ekf"``, ``"ekf_hb"``, ``"ekf_tc"``); it is what tuning produces
(:func:`pocketnav.tuning.tune_fusion`), what the model file stores once (``"fusion"``,
:mod:`pocketnav.model`) and what the pipeline passes to the filters.

The innovation gate has one name in every filter, ``gate_chi2``: a chi-square threshold on the
NIS of the gated measurement (2 dof for the paper's position rows, 1 dof per range in the
tightly-coupled filter); 0 disables it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from pocketnav.configdict import ConfigDict
from pocketnav.errors import ConfigError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EkfConfig(ConfigDict):
    """Noise configuration of the EKF (all diagonal; the paper's values were not recoverable).

    Defaults were chosen by the grid search of :func:`pocketnav.tuning.grid_search`
    on the simulated replica's *calibration* walk only (never on the evaluation paths); see
    ``docs/fusion.md`` for the grid, the score and the command.

    Attributes
    ----------
    q_xy_m2ps : float
        Process noise of x and of y, m^2 per second of prediction (model error of the
        constant-velocity motion: turns, speed changes between epochs).
    q_v_m2ps3 : float
        Process noise of the speed, (m/s)^2 per second.
    q_psi_rad2ps : float
        Process noise of the heading, rad^2 per second.
    r_xy_m2 : float
        Variance of each WLS position coordinate, m^2 (the paper's fixed R; the same for every
        method and path).
    r_v_m2ps2 : float
        Variance of the PDR speed, (m/s)^2.
    r_psi_rad2 : float
        Variance of the PDR heading, rad^2.
    p0_xy_m2, p0_v_m2ps2, p0_psi_rad2 : float
        Initial state variances around the start pose (position, speed, heading).
    adaptive_r : bool
        Beyond the paper: use the WLS fix covariance (``Trajectory.cov_m2``) for the position block
        of ``R``, floored at ``r_xy_min_m2`` and capped at ``r_xy_max_m2`` per axis. False (the
        paper's fixed R) by default.
    r_xy_min_m2, r_xy_max_m2 : float
        Floor and cap of the adaptive position variance, m^2.
    gate_chi2 : float
        Beyond the paper: the innovation gate. Reject the position rows of an update whose
        position-only NIS (2 dof) exceeds this chi-square value (0 disables gating, the paper's
        behaviour and the default; 9.21 is the 0.99 quantile).
    q_bias_rad2ps, p0_bias_rad2 : float
        Beyond the paper, used only by the heading-bias variant (:mod:`pocketnav.fusion.ekf_hb`):
        random-walk intensity of the PDR heading bias, rad^2/s, and its initial variance, rad^2.
    """

    LEGACY_KEYS: ClassVar[dict[str, str]] = {"gate_nis": "gate_chi2"}  # model format 1

    q_xy_m2ps: float = 0.05
    q_v_m2ps3: float = 0.05
    q_psi_rad2ps: float = 0.01
    r_xy_m2: float = 9.0
    r_v_m2ps2: float = 0.04
    r_psi_rad2: float = 0.01
    p0_xy_m2: float = 1.0
    p0_v_m2ps2: float = 0.25
    p0_psi_rad2: float = 0.04
    adaptive_r: bool = False
    r_xy_min_m2: float = 1.0
    r_xy_max_m2: float = 400.0
    gate_chi2: float = 0.0
    q_bias_rad2ps: float = 1e-4
    p0_bias_rad2: float = 0.01

    def __post_init__(self) -> None:
        if not isinstance(self.adaptive_r, bool):
            raise ConfigError(f"EkfConfig.adaptive_r: expected true/false, got {self.adaptive_r!r}")
        self.check_numbers("non-negative", {f.name: "positive" for f in fields(self)
                                            if f.name.startswith(("r_", "p0_"))},
                           skip=("adaptive_r",))
        if self.r_xy_min_m2 > self.r_xy_max_m2:
            raise ConfigError("EkfConfig: r_xy_min_m2 must not exceed r_xy_max_m2")

    @property
    def q_per_s(self) -> FloatArray:
        """(4,) diagonal of Q per second."""
        return np.array([self.q_xy_m2ps, self.q_xy_m2ps, self.q_v_m2ps3, self.q_psi_rad2ps])

    @property
    def r_diag(self) -> FloatArray:
        """(4,) diagonal of the fixed R."""
        return np.array([self.r_xy_m2, self.r_xy_m2, self.r_v_m2ps2, self.r_psi_rad2])

    @property
    def p0_diag(self) -> FloatArray:
        """(4,) diagonal of the initial covariance."""
        return np.array([self.p0_xy_m2, self.p0_xy_m2, self.p0_v_m2ps2, self.p0_psi_rad2])


ORDERS = ("nearest", "given")


@dataclass(frozen=True)
class TcEkfConfig(ConfigDict):
    """Configuration of the tightly-coupled EKF (see the module docstring for the model).

    Defaults: the choice of :func:`pocketnav.tuning.tune_fusion` (one configuration shared by
    ``ekf-phone-tc`` and ``ekf-smart-tc``, the study's grid) on the simulated replica's calibration
    walk with the scenario's seed (``docs/fusion_tc.md`` gives the command); the evaluation paths
    were never used. ``pocketnav calibrate`` re-tunes them for every model (:data:`pocketnav.tuning.TC_GRID`, every
    tightly-coupled method of the method table) and the methods use the model's values. ``q_v``, ``q_psi``, ``r_v``, ``r_psi`` and the initial variances are not searched: they
    are the heading-bias EKF's values (``q_psi`` and ``r_psi`` from its grid
    :data:`pocketnav.tuning.HB_GRID`).

    Attributes
    ----------
    q_xy_m2ps, q_v_m2ps3, q_psi_rad2ps, q_bias_rad2ps : float
        Process noise per second of prediction: position (m^2/s), speed ((m/s)^2/s), heading
        (rad^2/s), PDR heading bias (random walk, rad^2/s).
    r_v_m2ps2, r_psi_rad2 : float
        Variance of the PDR speed ((m/s)^2) and of the PDR heading (rad^2).
    range_k : float
        Scale of the ranging model's std in the range variance ``R_i = (k sigma_i)^2 + r0``.
    range_r0_m2 : float
        Additive range variance, m^2 (a floor for ranges the model is over-confident about).
    gate_chi2 : float
        Reject a range whose ``y_i^2 / S_i`` exceeds this (1 dof; 0 disables: 6.63 is the 0.99
        quantile, 10.83 the 0.999 quantile).
    huber_c : float
        Huber threshold on ``|y_i| / sqrt(S_i)`` above which ``R_i`` is inflated (0 disables).
    order : {"nearest", "given"}
        Order of the sequential range updates within an epoch.
    min_dist_m : float
        Floor of ``|p - a_i|`` in the Jacobian ``H_i``, m.
    p0_xy_m2, p0_v_m2ps2, p0_psi_rad2, p0_bias_rad2 : float
        Initial variances around the start pose.
    """

    q_xy_m2ps: float = 0.003
    q_v_m2ps3: float = 0.05
    q_psi_rad2ps: float = 0.2
    q_bias_rad2ps: float = 1e-5
    r_v_m2ps2: float = 0.04
    r_psi_rad2: float = 0.04
    range_k: float = 2.0
    range_r0_m2: float = 0.0
    gate_chi2: float = 3.84
    huber_c: float = 0.0
    order: str = "given"
    min_dist_m: float = 0.5
    p0_xy_m2: float = 1.0
    p0_v_m2ps2: float = 0.25
    p0_psi_rad2: float = 0.04
    p0_bias_rad2: float = 0.01
    range_bias_sigma_m: float = 0.0
    range_bias_tau_s: float = 60.0

    def __post_init__(self) -> None:
        if self.order not in ORDERS:
            raise ConfigError(f"TcEkfConfig.order: expected one of {ORDERS}, got {self.order!r}")
        self.check_numbers("non-negative", {f.name: "positive" for f in fields(self)
                                            if f.name.startswith(("r_v", "r_psi", "p0_"))
                                            or f.name in ("range_k", "min_dist_m",
                                                          "range_bias_tau_s")},
                           skip=("order",))

    @property
    def q_per_s(self) -> FloatArray:
        """(5,) diagonal of Q per second."""
        return np.array([self.q_xy_m2ps, self.q_xy_m2ps, self.q_v_m2ps3, self.q_psi_rad2ps,
                         self.q_bias_rad2ps])

    @property
    def p0_diag(self) -> FloatArray:
        """(5,) diagonal of the initial covariance."""
        return np.array([self.p0_xy_m2, self.p0_xy_m2, self.p0_v_m2ps2, self.p0_psi_rad2,
                         self.p0_bias_rad2])

    @property
    def range_bias(self) -> bool:
        """Whether the per-anchor range-bias states are on (``range_bias_sigma_m > 0``)."""
        return self.range_bias_sigma_m > 0

    def process_model(self, n_anchors: int = 0) -> tuple[FloatArray, FloatArray]:
        """``(q_per_s, tau_s)``, each ``(5 + n_anchors,)``: the process model in the layout of
        :func:`pocketnav.fusion.smoother.rts_smooth`. The first five states are random walks
        (``tau = inf``, ``Q_ii = q_i T``); a bias state is a Gauss-Markov process with
        ``tau = range_bias_tau_s`` and ``q = 2 sigma^2 / tau`` (so ``Q_ii = q tau / 2 (1 -
        exp(-2 T / tau)) = sigma^2 (1 - exp(-2 T / tau))``)."""
        nb = int(n_anchors) if self.range_bias else 0
        q = np.r_[self.q_per_s, np.full(nb, 2.0 * self.range_bias_sigma_m ** 2 / self.range_bias_tau_s)]
        tau = np.r_[np.full(5, np.inf), np.full(nb, float(self.range_bias_tau_s))]
        return q, tau

    @property
    def r_pdr(self) -> FloatArray:
        """(4, 4) measurement covariance in the layout of the heading-bias EKF's update
        (``[x, y, v, psi_pdr]``; only the speed and heading entries are used)."""
        return np.diag([1.0, 1.0, self.r_v_m2ps2, self.r_psi_rad2])


CONFIG_TYPES: dict[str, type[ConfigDict]] = {"ekf": EkfConfig, "ekf_hb": EkfConfig,
                                             "ekf_tc": TcEkfConfig}
"""The configuration class stored under each key of :class:`FusionConfig`."""

CONFIG_KEYS = tuple(CONFIG_TYPES)
"""The keys of :class:`FusionConfig`, in order."""


@dataclass(frozen=True)
class FusionConfig:
    """Every filter's configuration, by the key the method table names.

    Attributes
    ----------
    ekf : EkfConfig
        The paper's EKF (``ekf-phone``, ``ekf-smart`` and their ``-rts``), one configuration for
        both as in the paper.
    ekf_hb : EkfConfig
        The heading-bias variant (``*-hb``).
    ekf_tc : TcEkfConfig
        The tightly-coupled EKF (``*-tc``).
    """

    ekf: EkfConfig = field(default_factory=EkfConfig)
    ekf_hb: EkfConfig = field(default_factory=EkfConfig)
    ekf_tc: TcEkfConfig = field(default_factory=TcEkfConfig)

    def __post_init__(self) -> None:
        for k, typ in CONFIG_TYPES.items():
            if not isinstance(getattr(self, k), typ):
                raise ConfigError(f"FusionConfig.{k}: expected a {typ.__name__}, got "
                                  f"{type(getattr(self, k)).__name__}")

    def of(self, key: str) -> Any:
        """The configuration stored under ``key`` (one of :data:`CONFIG_KEYS`)."""
        if key not in CONFIG_KEYS:
            raise ConfigError(f"FusionConfig: unknown key {key!r} (expected one of {CONFIG_KEYS})")
        return getattr(self, key)

    def replace(self, **kw: Any) -> FusionConfig:
        """A copy with some filters' configurations replaced."""
        return FusionConfig(**{**{k: getattr(self, k) for k in CONFIG_KEYS}, **kw})

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k).to_dict() for k in CONFIG_KEYS}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FusionConfig:
        """Inverse of :meth:`to_dict`; a missing key gets the defaults, an unknown key or value
        a :class:`ConfigError` naming it. Also reads the ``ekf`` block alone (both loosely-coupled
        filters then use it, as ``--ekf-config`` files of EkfConfig values always meant)."""
        if not isinstance(d, Mapping):
            raise ConfigError(f"FusionConfig: expected an object, got {type(d).__name__}")
        unknown = set(d) - set(CONFIG_KEYS)
        if unknown:
            raise ConfigError(f"FusionConfig: unknown key(s) {sorted(unknown)}; expected "
                              f"{list(CONFIG_KEYS)}")
        for k in CONFIG_KEYS:
            if k in d and not isinstance(d[k], Mapping):
                raise ConfigError(f"FusionConfig.{k}: expected an object, got {d[k]!r}")
        ekf = EkfConfig.from_dict(d["ekf"]) if "ekf" in d else EkfConfig()
        ekf_hb = EkfConfig.from_dict(d["ekf_hb"]) if "ekf_hb" in d else ekf
        ekf_tc = TcEkfConfig.from_dict(d["ekf_tc"]) if "ekf_tc" in d else TcEkfConfig()
        return cls(ekf, ekf_hb, ekf_tc)
