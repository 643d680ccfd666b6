"""The map-aware particle filter: PDR steps in walkable space, weighted by the radio.

State per particle: position, floor (a layer of a :class:`~pocketnav.walkable.WalkableSpace`),
a heading bias (random walk) and a step-length scale (random walk). Each epoch a particle moves by
the PDR displacement of the epoch, rotated by its heading bias and scaled by its step scale, plus
noise; a particle whose step crosses a wall dies (the wall rule of
:mod:`pocketnav.fusion._pf_kernels`). The live ones are weighted by the epoch's ranges (a
Gaussian with the ranging model's std times ``range_k``, mixed with a uniform outlier share
``outlier_eps``) or its position fix, and by the measured floor (a particle off that floor keeps
``floor_mismatch_p`` of its weight). A particle changes floor only inside a connector joining its
floor and the measured one.

Recovery when every particle died: the step is drawn again with the noise doubled, tripled ...
(``n_retry`` times); when still none survives the epoch's step ignores the walls (reported in
``extra["pf_recovery"]`` = 2) and particles outside walkable space walk back in. When most died
(``reset_dead_frac``), the dead are reborn around the estimate (``reset_radius_m``).

Estimate: on the floor with most weight, the weighted mean, or, when the mean is not walkable or
the way from the previous estimate to it crosses a wall, the live particle nearest to it; the
reported covariance is the particles' weighted spread on that floor. Resampling: systematic, when
the effective sample size drops below ``resample_frac`` of the particles.

Random draws are hashes of ``(seed, epoch, particle, draw)``: :class:`ParticleFilter` fed epoch by
epoch equals :func:`run_particle` bit for bit, and the same seed gives the same track.

Smoother (:func:`run_particle_smooth`, the offline ``pf-*-smooth`` methods): a fixed-lag smoother
of the same particle system. The filter runs unchanged; each epoch's particles after weighting
(before resampling) are kept with their parents (the particle of the epoch before that each moved
from; a particle reborn around the estimate gets one by backward simulation: drawn by weight times
the motion density of its step, among those whose straight way to it keeps the wall rule). Epoch
``s`` is estimated from the weights of epoch ``s + lag`` carried back along the lineage onto its
particles, by the filter's estimate rule (weighted mean, else the nearest weighted particle in
sight of the previous smoothed position, else the nearest walkable point in sight), so every
smoothed 1 s leg keeps the wall rule. At a turn the particles that went the right way are those
whose descendants survive; their ancestors carry the turn's weight before the filter's cloud
knew. Memory: ``lag + 1`` epochs of particles, whatever the walk's length.

The configuration (:class:`ParticleConfig`) is not part of the model file's ``fusion`` section:
the filter is not tuned (its values are the defaults below, chosen on the replica's calibration
walk), so the model files and the tuned methods are unchanged by it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.configdict import ConfigDict
from pocketnav.errors import ConfigError, InputError
from pocketnav.fusion import _pf_kernels as PK
from pocketnav.records import Trajectory
from pocketnav.walkable import WalkableSpace

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

SMOOTH_LAG_EPOCHS = 20
"""The fixed-lag smoother's lag, epochs (1 s). Chosen on the replica's calibration seed 20161116
only (the other seeds of ``scripts/map_aware_study.py`` are held out): the lowest mean p90
against the landmark reference over its three paths among 0 / 5 / 10 / 20 / 40 s (2.08 / 1.93 /
1.73 / 1.59 / 1.60 m, docs/map_aware.md)."""


@dataclass(frozen=True)
class ParticleConfig(ConfigDict):
    """The particle filter's settings (module docstring).

    Attributes
    ----------
    n_particles : int
    seed : int
        Of every random draw.
    sig_len_rel, sig_len_m : float
        Step-length noise per epoch: ``sig_len_rel * L + sig_len_m``.
    sig_head_rad : float
        Heading noise per epoch, rad.
    sig_bias_rad_per_sqrt_s, sig_scale_per_sqrt_s : float
        Random walks of the heading bias and the step scale.
    sig_bias0_rad, sig_scale0 : float
        Their initial spread.
    init_sigma_m : float
        Initial position spread around the start, m.
    range_k : float
        Range likelihood std = the ranging model's std times this.
    fix_k : float
        Fix likelihood std = the fix's std times this.
    outlier_eps : float
        Share of the uniform outlier component of each range / fix likelihood.
    floor_mismatch_p : float
        Weight factor of a particle off the measured floor.
    resample_frac : float
        Resample when the effective sample size is below this share of the particles.
    n_retry : int
        Redraws of the step when every particle died, before the walls are ignored.
    reset_dead_frac, reset_radius_m : float
        When more than this share of the particles died in an epoch (the cloud is stuck against
        walls, e.g. behind the walker at a turn), the dead ones are reborn in walkable cells
        within ``reset_radius_m`` of the estimate and weighted like the others (sensor
        resetting).
    off_walkable_p : float
        0 (default): walkable space is walls, a particle whose step crosses one dies. In (0, 1]:
        soft walkable space, for a space learnt from survey walks (whose edges are not walls and
        whose stairs are only those the survey took): no particle dies, one outside walkable
        space after its step keeps this share of its weight per epoch, so does one that takes the
        measured floor outside every connector (it may), and the estimate is the weighted mean.
    """

    n_particles: int = 1000
    seed: int = 0
    sig_len_rel: float = 0.1
    sig_len_m: float = 0.05
    sig_head_rad: float = 0.05
    sig_bias_rad_per_sqrt_s: float = 0.01
    sig_scale_per_sqrt_s: float = 0.003
    sig_bias0_rad: float = 0.05
    sig_scale0: float = 0.05
    init_sigma_m: float = 0.5
    range_k: float = 1.5
    fix_k: float = 1.0
    outlier_eps: float = 0.1
    floor_mismatch_p: float = 0.05
    resample_frac: float = 0.5
    n_retry: int = 2
    reset_dead_frac: float = 0.9
    reset_radius_m: float = 8.0
    off_walkable_p: float = 0.0

    def __post_init__(self) -> None:
        self.check_numbers("non-negative", {
            "n_particles": "positive count", "seed": "count", "n_retry": "count",
            "range_k": "positive", "fix_k": "positive", "outlier_eps": "share",
            "floor_mismatch_p": "share", "resample_frac": "share", "reset_dead_frac": "share",
            "off_walkable_p": "probability"})

    def par(self) -> FloatArray:
        """The kernels' parameter vector (:data:`pocketnav.fusion._pf_kernels.N_PAR`)."""
        return np.array([self.sig_len_rel, self.sig_len_m, self.sig_head_rad,
                         self.sig_bias_rad_per_sqrt_s, self.sig_scale_per_sqrt_s, self.range_k,
                         min(self.outlier_eps, 0.999999), self.fix_k, self.floor_mismatch_p,
                         self.resample_frac, float(self.n_retry), self.init_sigma_m,
                         self.reset_dead_frac, self.reset_radius_m, self.off_walkable_p])


@dataclass
class ParticleRun:
    """A batch run: epoch times and the :data:`~pocketnav.fusion._pf_kernels.N_OUT` columns."""

    t_s: FloatArray
    xy_m: FloatArray
    cov_m2: FloatArray
    floor: IntArray
    ess: FloatArray
    recovery: IntArray
    n_dead: IntArray
    n_floor_changes: IntArray

    @classmethod
    def of(cls, t_s: FloatArray, out: FloatArray, floors: tuple[int, ...]) -> ParticleRun:
        cov = np.empty((len(out), 2, 2))
        cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 0], cov[:, 1, 1] = out[:, 2], out[:, 3], out[:, 3], \
            out[:, 4]
        fl = np.asarray(floors, dtype=np.int64)[out[:, 5].astype(np.int64)]
        return cls(np.asarray(t_s, float), out[:, :2].copy(), cov, fl, out[:, 6].copy(),
                   out[:, 7].astype(np.int64), out[:, 8].astype(np.int64),
                   out[:, 9].astype(np.int64))


def _layer_connectors(space: WalkableSpace) -> FloatArray:
    """Connectors with their floors as layer indices (connectors to absent floors dropped)."""
    rows = [[c[0], c[1], c[2], space.floors.index(int(c[3])), space.floors.index(int(c[4]))]
            for c in space.connectors if int(c[3]) in space.floors and int(c[4]) in space.floors]
    return np.array(rows, float).reshape(-1, 5)


class ParticleFilter:
    """Streaming particle filter (module docstring): :meth:`update` once per epoch.

    Parameters
    ----------
    space : WalkableSpace
    x0_m, y0_m : float
        Start position.
    floor0 : int
        Start floor (a floor of ``space``).
    config : ParticleConfig, optional
    """

    def __init__(self, space: WalkableSpace, x0_m: float, y0_m: float, floor0: int = 0,
                 config: ParticleConfig | None = None):
        self.space = space
        self.config = cfg = config or ParticleConfig()
        self._par = cfg.par()
        self._conn = _layer_connectors(space)
        n = int(cfg.n_particles)
        self.px, self.py = np.zeros(n), np.zeros(n)
        self.pfl = np.zeros(n, np.int64)
        self.pb, self.ps, self.w = np.zeros(n), np.zeros(n), np.zeros(n)
        lay0 = space.layer(int(floor0))
        if not (np.isfinite(x0_m) and np.isfinite(y0_m)):
            raise InputError(f"ParticleFilter: start position must be finite, got {(x0_m, y0_m)}")
        PK.pf_init(int(cfg.seed), self.px, self.py, self.pfl, self.pb, self.ps, self.w,
                   float(x0_m), float(y0_m), lay0, cfg.sig_bias0_rad, cfg.sig_scale0, space.free,
                   space.origin_m[0], space.origin_m[1], space.cell_m, self._par)
        self.est = np.array([float(x0_m), float(y0_m), float(lay0)])
        self.k = 0

    def update(self, dxy_m: tuple[float, float] | FloatArray, dt_s: float,
               fix_xy_m: tuple[float, float] | FloatArray | None = None, fix_sigma_m: float = 0.0,
               anchors_m: FloatArray | None = None, ranges_m: FloatArray | None = None,
               range_sigma_m: FloatArray | None = None, floor: int | None = None) -> FloatArray:
        """One epoch: the PDR displacement ``dxy_m`` over ``dt_s``, optionally a fix (with its
        std), ranges to anchors (with their std) and the measured floor. Returns the epoch's
        :data:`~pocketnav.fusion._pf_kernels.N_OUT` columns."""
        dxy = np.asarray(dxy_m, float).reshape(2)
        if not (np.all(np.isfinite(dxy)) and np.isfinite(dt_s) and dt_s >= 0):
            raise InputError(f"ParticleFilter.update: finite displacement and dt >= 0 expected, "
                             f"got {dxy}, {dt_s}")
        fx = np.full(2, np.nan) if fix_xy_m is None else np.asarray(fix_xy_m, float).reshape(2)
        anc = np.zeros((0, 2)) if anchors_m is None else np.asarray(anchors_m, float).reshape(-1, 2)
        d = np.zeros(0) if ranges_m is None else np.asarray(ranges_m, float).reshape(-1)
        sig = np.zeros(0) if range_sigma_m is None else np.asarray(range_sigma_m, float).reshape(-1)
        if not (len(anc) == len(d) == len(sig)):
            raise InputError("ParticleFilter.update: anchors, ranges and their std differ in length")
        fl = -1 if floor is None or floor not in self.space.floors else self.space.layer(int(floor))
        self.k += 1
        out = np.zeros(PK.N_OUT)
        PK.pf_epoch(int(self.config.seed), self.k, self.px, self.py, self.pfl, self.pb, self.ps,
                    self.w, self.est, self.space.free, self.space.origin_m[0],
                    self.space.origin_m[1], self.space.cell_m, self._conn, float(dxy[0]),
                    float(dxy[1]), float(dt_s), float(fx[0]), float(fx[1]), float(fix_sigma_m),
                    anc, d, sig, int(fl), self._par, out)
        return out

    def state(self) -> tuple[FloatArray, FloatArray]:
        """Copies of the particles ``(N, 3)`` (x, y, floor) and their weights."""
        fl = np.asarray(self.space.floors)[self.pfl]
        return np.column_stack([self.px, self.py, fl]), self.w.copy()


def _batch_args(space: WalkableSpace, x0_m: float, y0_m: float, t0_s: float, t_s: FloatArray,
                dxy_m: FloatArray, config: ParticleConfig | None, floor0: int,
                fix_xy_m: FloatArray | None, fix_sig_m: FloatArray | None,
                offsets: IntArray | None, anchors_m: FloatArray | None, ranges_m: FloatArray | None,
                range_sigma_m: FloatArray | None, floor: IntArray | None,
                who: str) -> tuple[FloatArray, tuple[Any, ...]]:
    """The epoch times and the arguments of :func:`~pocketnav.fusion._pf_kernels.pf_run` (the
    particles initialised), checked."""
    t = np.asarray(t_s, float).reshape(-1)
    n = len(t)
    dxy = np.asarray(dxy_m, float).reshape(n, 2)
    if not np.all(np.isfinite(dxy)):
        raise InputError(f"{who}: the PDR displacements must be finite")
    dt = np.diff(np.concatenate([[float(t0_s)], t]))
    if np.any(~np.isfinite(dt)) or np.any(dt < 0):
        raise InputError(f"{who}: epoch times must increase from t0_s")
    fx = np.full((n, 2), np.nan) if fix_xy_m is None else np.asarray(fix_xy_m, float).reshape(n, 2)
    fs = np.zeros(n) if fix_sig_m is None else np.asarray(fix_sig_m, float).reshape(n)
    off = np.zeros(n + 1, np.int64) if offsets is None else np.asarray(offsets, np.int64)
    if off.shape != (n + 1,):
        raise InputError(f"{who}: offsets must have {n + 1} entries, got {off.shape}")
    anc = np.zeros((0, 2)) if anchors_m is None else np.asarray(anchors_m, float).reshape(-1, 2)
    d = np.zeros(0) if ranges_m is None else np.asarray(ranges_m, float).reshape(-1)
    sig = np.zeros(0) if range_sigma_m is None else np.asarray(range_sigma_m, float).reshape(-1)
    fl_in = np.full(n, -1, np.int64) if floor is None else np.asarray(floor, np.int64).reshape(n)
    lut = {f: i for i, f in enumerate(space.floors)}
    fl = np.array([lut.get(int(f), -1) for f in fl_in], np.int64)
    pf = ParticleFilter(space, x0_m, y0_m, floor0, config)
    return t, (int(pf.config.seed), pf.px, pf.py, pf.pfl, pf.pb, pf.ps, pf.w, pf.est, space.free,
               space.origin_m[0], space.origin_m[1], space.cell_m, pf._conn, dxy, dt, fx, fs,
               off, anc, d, sig, fl, pf._par)


def run_particle(space: WalkableSpace, x0_m: float, y0_m: float, t0_s: float, t_s: FloatArray,
                 dxy_m: FloatArray, config: ParticleConfig | None = None, floor0: int = 0,
                 fix_xy_m: FloatArray | None = None, fix_sigma_m: FloatArray | None = None,
                 offsets: IntArray | None = None, anchors_m: FloatArray | None = None,
                 ranges_m: FloatArray | None = None, range_sigma_m: FloatArray | None = None,
                 floor: IntArray | None = None) -> ParticleRun:
    """Batch run over epochs ``t_s`` (from the start at ``t0_s``): ``dxy_m`` (n, 2) the PDR
    displacement of each epoch; optional fixes (n, 2, NaN = none) with their std (n,); ranges in
    CSR layout (``offsets`` (n + 1,) into ``anchors_m`` (M, 2), ``ranges_m``, ``range_sigma_m``);
    the measured floor per epoch (n,; -1 or a floor the space lacks: none)."""
    t, args = _batch_args(space, x0_m, y0_m, t0_s, t_s, dxy_m, config, floor0, fix_xy_m,
                          fix_sigma_m, offsets, anchors_m, ranges_m, range_sigma_m, floor,
                          "run_particle")
    return ParticleRun.of(t, PK.pf_run(*args), space.floors)


@dataclass
class SmoothedRun:
    """The fixed-lag particle smoother's track (:func:`run_particle_smooth`) and the filter run
    it smoothed."""

    t_s: FloatArray
    xy_m: FloatArray
    cov_m2: FloatArray
    floor: IntArray
    n_ancestors: IntArray
    lag_epochs: int
    filtered: ParticleRun


def run_particle_smooth(space: WalkableSpace, x0_m: float, y0_m: float, t0_s: float,
                        t_s: FloatArray, dxy_m: FloatArray, config: ParticleConfig | None = None,
                        floor0: int = 0, fix_xy_m: FloatArray | None = None,
                        fix_sigma_m: FloatArray | None = None, offsets: IntArray | None = None,
                        anchors_m: FloatArray | None = None, ranges_m: FloatArray | None = None,
                        range_sigma_m: FloatArray | None = None, floor: IntArray | None = None,
                        lag_epochs: int | None = None) -> SmoothedRun:
    """:func:`run_particle` (same arguments, same filter run bit for bit, in ``filtered``) and
    its fixed-lag smoother (module docstring): each epoch's particles weighted by the weights of
    ``lag_epochs`` epochs later (default :data:`SMOOTH_LAG_EPOCHS`) carried back along their
    lineage, each smoothed 1 s leg walkable and in sight of the one before."""
    lag = SMOOTH_LAG_EPOCHS if lag_epochs is None else lag_epochs
    if int(lag) != lag or lag < 0:
        raise ConfigError(f"run_particle_smooth: lag_epochs must be an integer >= 0, got {lag!r}")
    t, args = _batch_args(space, x0_m, y0_m, t0_s, t_s, dxy_m, config, floor0, fix_xy_m,
                          fix_sigma_m, offsets, anchors_m, ranges_m, range_sigma_m, floor,
                          "run_particle_smooth")
    smooth_run: Any = PK.pf_smooth_run  # a numba dispatcher: its call is not typed
    out, sm = smooth_run(*args, int(lag))
    cov = np.empty((len(sm), 2, 2))
    cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 0], cov[:, 1, 1] = sm[:, 2], sm[:, 3], sm[:, 3], \
        sm[:, 4]
    fl = np.asarray(space.floors, dtype=np.int64)[sm[:, 5].astype(np.int64)]
    return SmoothedRun(t, sm[:, :2].copy(), cov, fl, sm[:, 6].astype(np.int64), int(lag),
                       ParticleRun.of(t, out, space.floors))


def pdr_displacements(start_xy_m: FloatArray, imu_xy_m: FloatArray) -> FloatArray:
    """(n, 2) PDR displacement of each epoch from the PDR positions at the epochs (the first from
    the start)."""
    p = np.vstack([np.asarray(start_xy_m, float).reshape(1, 2), np.asarray(imu_xy_m, float)])
    return np.diff(p, axis=0)


def pf_track(inputs: Any, walkable: WalkableSpace, name: str, ranges: Any = None,
             fixes: Any = None, config: ParticleConfig | None = None, smooth: bool = False,
             lag_epochs: int | None = None) -> tuple[Trajectory, Any]:
    """The particle-filter method ``name`` from prepared inputs
    (:class:`pocketnav.fusion.methods.FusionInputs`): the PDR positions, and the ranges
    (:class:`pocketnav.rss.ranges.EpochRanges`) or the fixes (a Trajectory of usable fixes).
    With ``smooth`` the fixed-lag smoother's track (and its :class:`SmoothedRun`) instead of the
    filter's."""
    if inputs.imu_xy_m is None or inputs.start_pose is None:
        raise InputError(f"{name}: needs the phone IMU")
    sx, sy, _ = inputs.start_pose
    dxy = pdr_displacements(np.array([sx, sy]), inputs.imu_xy_m)
    kw: dict[str, Any] = {}
    if ranges is not None:
        if len(ranges.t_s) != len(inputs.t_s):
            raise InputError(f"{name}: the ranges are not on the session's epoch grid")
        kw.update(offsets=ranges.offsets, anchors_m=ranges.anchor_xy_m, ranges_m=ranges.d_m,
                  range_sigma_m=ranges.sigma_m)
    if fixes is not None:
        xy = np.asarray(fixes.xy_m, float)
        cov = fixes.cov_m2
        sd = np.full(len(xy), 3.0) if cov is None else np.sqrt(np.maximum(
            0.5 * (cov[:, 0, 0] + cov[:, 1, 1]), 1e-6))
        kw.update(fix_xy_m=xy, fix_sigma_m=np.where(np.isfinite(sd), sd, 0.0))
    if smooth:
        srun = run_particle_smooth(walkable, sx, sy, inputs.t0_s, inputs.t_s, dxy, config,
                                   lag_epochs=lag_epochs, **kw)
        f = srun.filtered
        extra = {"pf_ess": f.ess, "pf_recovery": f.recovery.astype(float),
                 "pf_dead": f.n_dead.astype(float),
                 "pf_ancestors": srun.n_ancestors.astype(float)}
        return Trajectory(srun.t_s, srun.xy_m[:, 0], srun.xy_m[:, 1], name, cov_m2=srun.cov_m2,
                          extra=extra), srun
    run = run_particle(walkable, sx, sy, inputs.t0_s, inputs.t_s, dxy, config, **kw)
    extra = {"pf_ess": run.ess, "pf_recovery": run.recovery.astype(float),
             "pf_dead": run.n_dead.astype(float)}
    tr = Trajectory(run.t_s, run.xy_m[:, 0], run.xy_m[:, 1], name, cov_m2=run.cov_m2,
                    extra=extra)
    return tr, run


__all__ = ["SMOOTH_LAG_EPOCHS", "ParticleConfig", "ParticleFilter", "ParticleRun", "SmoothedRun",
           "pdr_displacements", "pf_track", "run_particle", "run_particle_smooth"]
