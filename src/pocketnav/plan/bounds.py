"""Accuracy maps and bounds: what a transmitter layout gives, cell by cell and along walks.

Radio model (the simulator's, :mod:`pocketnav.sim.radio`, with the building's parameters): a
receiver ``r`` with heading ``psi`` at ``p`` hears transmitter ``a`` in a scan with probability ::

    q = (1 - miss_a)(1 - miss_r) Phi((mu - sens_r) / sigma_r),
    mu = P0_a - 10 alpha_a log10(max(d, d_min) / d0) - walls(p, a) + offset_r
         - L_r max(0, -cos(beta)),        sigma_r^2 = sigma_S^2 + sigma_F,r^2 + 1/12

(``d = sqrt(|p - a|^2 + H^2)``, ``beta`` the angle between the receiver's outward direction
``psi + azimuth_r`` and the direction to ``a``, ``sigma_S`` the shadowing, ``sigma_F`` the fading
std, 1/12 dB^2 the integer rounding). A heard RSS carries the Fisher information about ``p`` ::

    J_a = q g^2 / sigma_r^2 u u^T,        g = 10 alpha / ln 10 * |p - a| / d^2,   u = (p - a) / |p - a|

so the **ranging bound** (Cramér-Rao bound of the distance) is ``d ln 10 sigma_r / (10 alpha)``
(Patwari et al., "Locating the nodes", IEEE Signal Processing Magazine 22(4), 2005) and the
**position bound** of one epoch is ``sqrt(tr J^-1)`` with ``J = sum_a J_a``; the **GDOP** is
``sqrt(tr G^-1)`` with ``G = sum_a q u u^T`` (the layout's geometry alone). Two receivers
(phone + watch) share the shadowing: an anchor heard by both gives ``g^2 1^T C^-1 1`` with
``C = sigma_S^2 11^T + diag(sigma_F,0^2, sigma_F,1^2)``, and whether each hears it is averaged
over the shared shadowing (Gauss-Hermite quadrature). The number heard is a sum of independent
Bernoulli trials: its mean and ``P(>= 3)`` (the Poisson-binomial tail) are exact given the
heading. On a map the heading is unknown: every value is averaged over ``HEADINGS`` headings;
along a walk the walk's heading is used.

**Posterior bound of the filter** along a walk (Tichavský et al., "Posterior Cramér-Rao bounds
for discrete-time nonlinear filtering", IEEE TSP 46(5), 1998; linear-Gaussian dynamics, so its
recursion is the Riccati equation with the expected radio information): state ``[x, y, b, w]``
(position, heading error, gyro bias), 1 s epochs ::

    x+ = x + v T cos(psi + b),  y+ = y + v T sin(psi + b),  b+ = b + T w,  w+ = w
    P+ = F P F^T + Q,   P <- (P+^-1 + J_radio)^-1

``Q`` from the PDR noise (along-track step error, gyro noise and bias random walk, and a white
cross-track error ``cross_m``, zero for a scenario's nominal noise: a white heading error of the
PDR's output), the prior from the start pose and the gyro's turn-on bias. With ``correlated=True`` the shadowing variance in
``J_radio`` is multiplied by ``1 + 2 sum_j exp(-(j v T / dc)^2)``, the effective number of
epochs that share one shadowing value at walking speed ``v`` (decorrelation distance ``dc``): the
white-noise bound treats every epoch's shadowing as new, which a walker does not see.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.plan import _kernels as K
from pocketnav.plan.building import Building, PlanWalk, Receiver, Transmitters

FloatArray = NDArray[np.float64]

HEADINGS = 8
"""Headings a map cell is averaged over (uniform)."""
GH_NODES = 5
"""Gauss-Hermite nodes of the shared-shadowing average (two receivers)."""
CAP_M = 50.0
"""A cell whose information is singular (fewer than two usable directions) counts as this bound, m."""


@dataclass(frozen=True)
class Grid:
    """Cell centres of one floor: ``x_m`` (NX,), ``y_m`` (NY,), ``walkable`` (NY, NX)."""

    level: int
    resolution_m: float
    x_m: FloatArray
    y_m: FloatArray
    walkable: NDArray[np.bool_]

    @property
    def xy_walkable(self) -> FloatArray:
        xs, ys = np.meshgrid(self.x_m, self.y_m)
        return np.column_stack([xs[self.walkable], ys[self.walkable]])


def floor_grid(b: Building, level: int, resolution_m: float) -> Grid:
    if not (np.isfinite(resolution_m) and 0.05 <= resolution_m <= 20.0):
        raise InputError(f"grid resolution must be 0.05..20 m, got {resolution_m!r}")
    f = b.floor(level)
    x0, y0, x1, y1 = f.bbox_m
    x = np.arange(x0 + resolution_m / 2, x1, resolution_m)
    y = np.arange(y0 + resolution_m / 2, y1, resolution_m)
    xs, ys = np.meshgrid(x, y)
    w = f.walkable(np.column_stack([xs.ravel(), ys.ravel()])).reshape(xs.shape)
    if not w.any():
        raise InputError(f"floor {level} has no walkable cell at {resolution_m:g} m", b.source)
    return Grid(level, float(resolution_m), x, y, w)


def set_names(rx: tuple[Receiver, ...]) -> list[str]:
    names = [r.name for r in rx]
    return names + ["+".join(names)] if len(rx) == 2 else names


def rx_arrays(rx: tuple[Receiver, ...]) -> tuple[FloatArray, ...]:
    return (np.array([r.offset_db for r in rx]), np.array([r.sensitivity_dbm for r in rx]),
            np.array([max(r.fading_sigma_db, 0.0) for r in rx]), np.array([r.body_loss_db for r in rx]),
            np.radians([r.body_azimuth_deg for r in rx]), np.array([r.miss_prob for r in rx]))


def gh_nodes() -> tuple[FloatArray, FloatArray]:
    z, w = np.polynomial.hermite_e.hermegauss(GH_NODES)
    return z, w / w.sum()


def wall_losses(b: Building, level: int, xy_m: FloatArray, tx_xy_m: FloatArray) -> FloatArray:
    """(N, K) wall loss between points and transmitters on floor ``level``, dB."""
    f = b.floor(level)
    p = np.ascontiguousarray(xy_m, float).reshape(-1, 2)
    a = np.ascontiguousarray(tx_xy_m, float).reshape(-1, 2)
    if len(f.segments_m) == 0:
        return np.zeros((len(p), len(a)))
    return np.asarray(K.wall_loss_grid(p[:, 0].copy(), p[:, 1].copy(), a[:, 0].copy(),
                                       a[:, 1].copy(), np.ascontiguousarray(f.segments_m),
                                       np.ascontiguousarray(f.segment_loss_db, float)))


def point_terms(b: Building, level: int, xy_m: FloatArray, heading_rad: FloatArray | None,
                tx: Transmitters, rx: tuple[Receiver, ...], infl: float = 1.0,
                wl: FloatArray | None = None) -> dict[str, FloatArray]:
    """Per point and receiver set: ``heard`` (expected number), ``p3`` (P(>= 3 heard)),
    ``info`` ``[Jxx, Jxy, Jyy]`` (1/m^2), ``geo`` (the GDOP sums) and ``q_first`` (N, K), the first
    receiver's probability of hearing each transmitter. ``heading_rad`` None:
    averaged over :data:`HEADINGS` headings."""
    p = np.ascontiguousarray(xy_m, float).reshape(-1, 2)
    t = tx.on(level)
    if heading_rad is None:
        hd = np.tile(np.arange(HEADINGS) * (2 * np.pi / HEADINGS), (len(p), 1))
    else:
        hd = np.asarray(heading_rad, float).reshape(-1, 1)
    if wl is None:
        wl = wall_losses(b, level, p, t.xy_m)
    off, sens, fade, body, az, miss = rx_arrays(rx)
    z, w = gh_nodes()
    heard, p3, info, geo, q0 = K.cell_maps(
        p[:, 0].copy(), p[:, 1].copy(), np.ascontiguousarray(hd), t.xy_m[:, 0].copy(),
        t.xy_m[:, 1].copy(), t.p0_dbm, t.exponent, t.sigma_db, t.miss_prob,
        np.ascontiguousarray(wl), b.ref_distance_m, b.min_distance_m, b.height_m ** 2,
        off, sens, fade, body, az, miss, z, w, float(infl))
    return {"heard": heard, "p3": p3, "info": info, "geo": geo, "q_first": q0}


def trace_bound(j: FloatArray, cap: float = CAP_M) -> FloatArray:
    """``sqrt(tr J^-1)`` of ``[..., 3]`` information ``[Jxx, Jxy, Jyy]``, capped at ``cap``."""
    jxx, jxy, jyy = j[..., 0], j[..., 1], j[..., 2]
    det = jxx * jyy - jxy ** 2
    tr = jxx + jyy
    ok = (det > 1e-12 * np.maximum(tr ** 2, 1e-300)) & (det > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.sqrt(np.where(ok, tr / np.where(ok, det, 1.0), np.inf))
    return np.minimum(v, cap)


def ranging_bound(b: Building, level: int, xy_m: FloatArray, tx: Transmitters, rx: Receiver
                  ) -> FloatArray:
    """(N, K) Cramér-Rao bound of the range to each transmitter of the floor, m."""
    t = tx.on(level)
    p = np.asarray(xy_m, float).reshape(-1, 2)
    d = np.sqrt(np.sum((p[:, None, :] - t.xy_m[None]) ** 2, axis=2) + b.height_m ** 2)
    sig = np.sqrt(t.sigma_db[None] ** 2 + rx.fading_sigma_db ** 2 + 1.0 / 12.0)
    return np.asarray(np.maximum(d, b.min_distance_m) * np.log(10.0) * sig / (10.0 * t.exponent[None]))


@dataclass(frozen=True)
class FloorMaps:
    """The maps of one floor; arrays ``(S, NY, NX)`` per receiver set (NaN off the walkable area)."""

    grid: Grid
    sets: list[str]
    heard: FloatArray
    p3: FloatArray
    crlb_m: FloatArray
    gdop: FloatArray
    ranging_m: FloatArray  # (NY, NX): bound of the best-heard transmitter's range, first receiver


def floor_maps(b: Building, level: int, tx: Transmitters, rx: tuple[Receiver, ...],
               resolution_m: float = 1.0) -> FloorMaps:
    """Every map of one floor (module docstring)."""
    g = floor_grid(b, level, resolution_m)
    xy = g.xy_walkable
    t = point_terms(b, level, xy, None, tx, rx)
    ns = t["heard"].shape[1]
    shape = (ns,) + g.walkable.shape

    def put(v: FloatArray) -> FloatArray:
        out = np.full(shape, np.nan)
        out[:, g.walkable] = v.T
        return out

    crlb = trace_bound(t["info"])
    gdop = trace_bound(t["geo"], cap=np.inf)
    rb = ranging_bound(b, level, xy, tx, rx[0])
    if rb.shape[1]:
        # the best range among the transmitters the first receiver hears half of the time or more
        rb = np.where(t["q_first"] >= 0.5, rb, np.inf).min(axis=1)
        rb[~np.isfinite(rb)] = np.nan
    else:
        rb = np.full(len(xy), np.nan)
    rmap = np.full(g.walkable.shape, np.nan)
    rmap[g.walkable] = rb
    return FloorMaps(g, set_names(rx), put(t["heard"]), put(t["p3"]), put(crlb), put(gdop), rmap)


def shadow_inflation(b: Building, speed_mps: float, epoch_s: float = 1.0) -> float:
    """``1 + 2 sum_j exp(-(j v T / dc)^2)``: epochs sharing one shadowing value (module docstring)."""
    j = np.arange(1, 200)
    return float(1.0 + 2.0 * np.sum(np.exp(-((j * speed_mps * epoch_s) / b.decorrelation_m) ** 2)))


@dataclass(frozen=True)
class WalkBound:
    """Per epoch of a walk (receiver set ``set_name``): heard, P(>=3), the one-epoch position bound
    and the filter's posterior bound (white and correlated shadowing)."""

    walk: str
    set_name: str
    xy_m: FloatArray
    heard: FloatArray
    p3: FloatArray
    crlb_m: FloatArray
    pcrlb_m: FloatArray
    pcrlb_corr_m: FloatArray

    def summary(self) -> dict[str, float]:
        return {"epochs": len(self.xy_m), "mean_heard": float(np.mean(self.heard)),
                "ge3_share": float(np.mean(self.p3)),
                "crlb_rms_m": float(np.sqrt(np.mean(self.crlb_m ** 2))),
                "pcrlb_rms_m": float(np.sqrt(np.mean(self.pcrlb_m ** 2))),
                "pcrlb_corr_rms_m": float(np.sqrt(np.mean(self.pcrlb_corr_m ** 2)))}


def posterior_bound(xy_m: FloatArray, heading_rad: FloatArray, info: FloatArray, pdr: object
                    ) -> FloatArray:
    """Per epoch ``sqrt(P_xx + P_yy)`` of the recursion in the module docstring (``info`` the
    expected radio information ``(N, 3)`` per epoch, ``pdr`` a :class:`PdrNoise`)."""
    n = len(xy_m)
    p = np.diag([pdr.p0_xy_m ** 2, pdr.p0_xy_m ** 2, pdr.p0_heading_rad ** 2,  # type: ignore[attr-defined]
                 pdr.gyro_bias_radps ** 2])  # type: ignore[attr-defined]
    out = np.empty(n)
    jz = np.zeros((4, 4))
    for k in range(n):
        if k:
            step = xy_m[k] - xy_m[k - 1]
            vt = float(np.hypot(*step))
            h = float(heading_rad[k - 1])
            f = np.eye(4)
            f[0, 2], f[1, 2], f[2, 3] = -vt * np.sin(h), vt * np.cos(h), 1.0
            c, s = np.cos(h), np.sin(h)
            q = np.zeros((4, 4))
            a2 = pdr.along_m ** 2  # type: ignore[attr-defined]
            x2 = pdr.cross_m ** 2  # type: ignore[attr-defined]
            q[:2, :2] = (a2 * np.array([[c * c, c * s], [c * s, s * s]])
                         + x2 * np.array([[s * s, -c * s], [-c * s, c * c]]) + 1e-8 * np.eye(2))
            q[2, 2] = pdr.heading_rw_rad ** 2  # type: ignore[attr-defined]
            q[3, 3] = pdr.bias_rw_radps ** 2  # type: ignore[attr-defined]
            p = f @ p @ f.T + q
        jz[0, 0], jz[0, 1], jz[1, 0], jz[1, 1] = info[k, 0], info[k, 1], info[k, 1], info[k, 2]
        p = np.linalg.inv(np.linalg.inv(p) + jz)
        p = 0.5 * (p + p.T)
        out[k] = np.sqrt(p[0, 0] + p[1, 1])
    return out


def walk_bound(b: Building, walk: PlanWalk, tx: Transmitters, rx: tuple[Receiver, ...]) -> WalkBound:
    """The bounds along one walk for the last receiver set of ``rx`` (both receivers when two)."""
    t0 = point_terms(b, walk.floor, walk.xy_m, walk.heading_rad, tx, rx)
    infl = shadow_inflation(b, b.speed_mps)
    t1 = point_terms(b, walk.floor, walk.xy_m, walk.heading_rad, tx, rx, infl=infl)
    s = t0["heard"].shape[1] - 1
    return WalkBound(walk.name, set_names(rx)[s], walk.xy_m, t0["heard"][:, s], t0["p3"][:, s],
                     trace_bound(t0["info"][:, s]),
                     posterior_bound(walk.xy_m, walk.heading_rad, t0["info"][:, s], b.pdr),
                     posterior_bound(walk.xy_m, walk.heading_rad, t1["info"][:, s], b.pdr))
