"""Compiled kernels of the map-aware particle filter (private; the driver is
:mod:`pocketnav.fusion.particle`).

Randomness is counter-based: every random number is a hash (splitmix64) of the seed, the epoch,
the particle and the draw, so a run does not depend on a generator's state, the streaming filter
and the batch run draw the same numbers, and the same seed gives the same track bit for bit.

The batch run :func:`pf_run` calls :func:`pf_epoch` epoch by epoch exactly as the streaming filter
does.

Wall rule: :func:`pocketnav.walkable._kernels.step_ok` (a step sampled every quarter cell is
refused when it goes from a walkable cell into a blocked one; a particle outside walkable space,
only after the last-resort recovery, may walk until it re-enters).

Soft walkable space (``off_walkable_p`` > 0, for a space learnt from survey walks, whose edges are
not walls and whose stairs are only those the survey took): no particle dies; one whose position
after the step is outside walkable space keeps ``off_walkable_p`` of its weight, and so does one
that takes the measured floor outside every connector (it may); the estimate is the weighted
mean. ``off_walkable_p`` = 0
(a plan's walls) is the wall rule above.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pocketnav.jit import njit
from pocketnav.walkable._kernels import cell_free, nearest_reachable, step_ok

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

N_PAR = 15
"""``par``: ``[sig_len_rel, sig_len_m, sig_head_rad, sig_bias_rad_per_sqrt_s, sig_scale_per_sqrt_s,
range_k, outlier_eps, fix_k, floor_mismatch_p, resample_frac, n_retry, init_sigma_m,
reset_dead_frac, reset_radius_m, off_walkable_p]``."""
N_OUT = 10
"""Columns of the per-epoch output: ``x, y, cov_xx, cov_xy, cov_yy, floor layer, ess, recovery
(0 none, 1 retried, 2 walls ignored), n_dead, n_floor_changes``."""
OUTLIER_SCALE_M = 30.0
"""Width of the uniform outlier component of a range or fix likelihood, m."""
ESTIMATE_SEARCH_M = 4.0
"""Radius of the last-resort search for a walkable estimate in sight of the previous one, m."""


@njit(cache=True)
def mix64(z: np.uint64) -> np.uint64:
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def uniform(seed: int, k: int, i: int, j: int) -> float:
    """A uniform number in (0, 1) for (seed, epoch k, particle i, draw j)."""
    z = mix64(np.uint64(seed) + np.uint64(0x9E3779B97F4A7C15))
    z = mix64(z ^ (np.uint64(k) * np.uint64(0xD1B54A32D192ED03)))
    z = mix64(z ^ (np.uint64(i) * np.uint64(0xABC98388FB8FAC03) + np.uint64(j)))
    return (float(z >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def normal(seed: int, k: int, i: int, j: int) -> float:
    """A standard normal number (Box-Muller on draws ``2 j`` and ``2 j + 1``)."""
    u1 = uniform(seed, k, i, 2 * j)
    u2 = uniform(seed, k, i, 2 * j + 1)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


@njit(cache=True)
def pf_init(seed: int, px: FloatArray, py: FloatArray, pfl: IntArray, pb: FloatArray,
            ps: FloatArray, w: FloatArray, x0: float, y0: float, lay0: int, sig_b0: float,
            sig_s0: float, free: NDArray[np.uint8], ox: float, oy: float, c: float,
            par: FloatArray) -> None:
    """Particles around the start (x0, y0) on layer ``lay0``, in walkable cells when the start
    is walkable (20 tries each, else at the start)."""
    n = len(px)
    start_free = cell_free(free, lay0, x0, y0, ox, oy, c)
    for i in range(n):
        px[i], py[i] = x0, y0
        for t in range(20):
            x = x0 + par[11] * normal(seed, 0, i, 10 + 2 * t)
            y = y0 + par[11] * normal(seed, 0, i, 11 + 2 * t)
            if not start_free or cell_free(free, lay0, x, y, ox, oy, c):
                px[i], py[i] = x, y
                break
        pfl[i] = lay0
        pb[i] = sig_b0 * normal(seed, 0, i, 0)
        ps[i] = 1.0 + sig_s0 * normal(seed, 0, i, 1)
        w[i] = 1.0 / n


@njit(cache=True)
def _move(seed: int, k: int, i: int, j0: int, boost: float, px: FloatArray, py: FloatArray,
          pb: FloatArray, ps: FloatArray, dx: float, dy: float, dt: float, par: FloatArray
          ) -> tuple[float, float, float, float]:
    b = pb[i] + par[3] * np.sqrt(dt) * normal(seed, k, i, j0)
    s = ps[i] + par[4] * np.sqrt(dt) * normal(seed, k, i, j0 + 1)
    L0 = np.hypot(dx, dy)
    if L0 <= 0.0:
        return px[i], py[i], b, s
    L = max(L0 * s + boost * (par[0] * L0 + par[1]) * normal(seed, k, i, j0 + 2), 0.0)
    h = np.arctan2(dy, dx) + b + boost * par[2] * normal(seed, k, i, j0 + 3)
    return px[i] + L * np.cos(h), py[i] + L * np.sin(h), b, s


@njit(cache=True)
def pf_epoch(seed: int, k: int, px: FloatArray, py: FloatArray, pfl: IntArray, pb: FloatArray,
             ps: FloatArray, w: FloatArray, est: FloatArray, free: NDArray[np.uint8], ox: float,
             oy: float, c: float, conn: FloatArray, dx: float, dy: float, dt: float,
             fix_x: float, fix_y: float, fix_sig: float, anc: FloatArray, d: FloatArray,
             sig: FloatArray, floor_meas: int, par: FloatArray, out: FloatArray) -> None:
    """One epoch ``k``: move every live particle by the PDR displacement ``(dx, dy)`` (with its
    heading bias and step scale and noise), kill those whose step breaks the wall rule, change
    floor only inside a connector, weight by the ranges ``d`` to anchors ``anc`` (std ``sig``),
    the fix and the floor, recover when all died, estimate (``est`` = previous ``x, y, layer``,
    updated) and resample (systematic, when the effective size drops below ``resample_frac``).
    ``out`` gets the :data:`N_OUT` columns."""
    n = len(px)
    born = np.zeros(n, np.bool_)
    idx = np.empty(n, np.int64)
    pf_weigh(seed, k, px, py, pfl, pb, ps, w, est, free, ox, oy, c, conn, dx, dy, dt, fix_x,
             fix_y, fix_sig, anc, d, sig, floor_meas, par, out, born)
    pf_resample(seed, k, px, py, pfl, pb, ps, w, par, out, idx)


@njit(cache=True)
def pf_resample(seed: int, k: int, px: FloatArray, py: FloatArray, pfl: IntArray,
                pb: FloatArray, ps: FloatArray, w: FloatArray, par: FloatArray, out: FloatArray,
                idx: IntArray) -> None:
    """The end of epoch ``k``: systematic resampling when the effective sample size ``out[6]``
    is below ``resample_frac``; ``idx[i]`` = the particle that particle ``i`` is a copy of
    (``i`` itself when there was no resampling)."""
    n = len(px)
    if out[6] < par[9] * n:
        cum = np.cumsum(w)
        u0 = uniform(seed, k, n, 99) / n
        j = 0
        for i in range(n):
            u = u0 + i / n
            while j < n - 1 and cum[j] < u:
                j += 1
            idx[i] = j
        px[:] = px[idx]
        py[:] = py[idx]
        pb[:] = pb[idx]
        ps[:] = ps[idx]
        pfl[:] = pfl[idx]
        w[:] = 1.0 / n
    else:
        for i in range(n):
            idx[i] = i


@njit(cache=True)
def floor_moments(w: FloatArray, x: FloatArray, y: FloatArray, fl: IntArray,
                  n_floors: int) -> tuple[int, float, float, float, float, float, float]:
    """The floor with most weight, that weight, the weighted mean of the particles on it and
    their weighted second moments about it (not yet divided by the weight): the estimate of the
    filter and of the smoother."""
    n = len(w)
    wf = np.zeros(n_floors)
    for i in range(n):
        wf[fl[i]] += w[i]
    lay = int(np.argmax(wf))
    mx = 0.0
    my = 0.0
    for i in range(n):
        if fl[i] == lay:
            mx += w[i] * x[i]
            my += w[i] * y[i]
    mx /= wf[lay]
    my /= wf[lay]
    cxx = 0.0
    cxy = 0.0
    cyy = 0.0
    for i in range(n):
        if fl[i] == lay:
            cxx += w[i] * (x[i] - mx) ** 2
            cxy += w[i] * (x[i] - mx) * (y[i] - my)
            cyy += w[i] * (y[i] - my) ** 2
    return lay, wf[lay], mx, my, cxx, cxy, cyy


@njit(cache=True)
def pf_weigh(seed: int, k: int, px: FloatArray, py: FloatArray, pfl: IntArray, pb: FloatArray,
             ps: FloatArray, w: FloatArray, est: FloatArray, free: NDArray[np.uint8], ox: float,
             oy: float, c: float, conn: FloatArray, dx: float, dy: float, dt: float,
             fix_x: float, fix_y: float, fix_sig: float, anc: FloatArray, d: FloatArray,
             sig: FloatArray, floor_meas: int, par: FloatArray, out: FloatArray,
             born: NDArray[np.bool_]) -> None:
    """:func:`pf_epoch` up to its resampling: the particles moved and weighted (normalised) and
    the estimate; ``born[i]`` True for a particle reborn around the estimate (its step is no
    move of its own)."""
    n = len(px)
    nx = np.empty(n)
    ny = np.empty(n)
    nb = np.empty(n)
    ns = np.empty(n)
    nfl = pfl.copy()
    alive = np.zeros(n, np.bool_)
    recovery = 0
    n_dead = 0
    soft = par[14] > 0.0
    for attempt in range(1 if soft else int(par[10]) + 2):
        boost = 1.0 + attempt
        any_alive = False
        n_dead = 0
        for i in range(n):
            if w[i] <= 0.0:
                alive[i] = False
                nx[i], ny[i], nb[i], ns[i] = px[i], py[i], pb[i], ps[i]
                continue
            x1, y1, b, s = _move(seed, k, i, 4 * attempt, boost, px, py, pb, ps, dx, dy, dt, par)
            nx[i], ny[i], nb[i], ns[i] = x1, y1, b, s
            ok = soft or attempt > par[10] or step_ok(free, pfl[i], px[i], py[i], x1, y1, ox,
                                                      oy, c)
            alive[i] = ok
            if ok:
                any_alive = True
            else:
                n_dead += 1
        if any_alive:
            break
        recovery = 1 if attempt < par[10] else 2
    if recovery < 2 and n_dead > par[12] * n:  # the cloud is stuck against walls: the dead
        for i in range(n):  # respawn in walkable cells around the estimate (sensor resetting)
            if alive[i] or w[i] <= 0.0:
                continue
            for t in range(20):
                a = 2.0 * np.pi * uniform(seed, k, i, 200 + 2 * t)
                r = par[13] * np.sqrt(uniform(seed, k, i, 201 + 2 * t))
                x1, y1 = est[0] + r * np.cos(a), est[1] + r * np.sin(a)
                if cell_free(free, int(est[2]), x1, y1, ox, oy, c):
                    nx[i], ny[i], nfl[i] = x1, y1, int(est[2])
                    alive[i] = True
                    born[i] = True
                    break
    n_fc = 0
    off_conn = np.zeros(n, np.bool_)
    if floor_meas >= 0:  # floor changes only inside a connector joining the two floors
        for i in range(n):
            if not alive[i] or pfl[i] == floor_meas:
                continue
            for q in range(conn.shape[0]):
                a, b2 = int(conn[q, 3]), int(conn[q, 4])
                if not ((a == pfl[i] and b2 == floor_meas) or (b2 == pfl[i] and a == floor_meas)):
                    continue
                if np.hypot(nx[i] - conn[q, 0], ny[i] - conn[q, 1]) <= conn[q, 2]:
                    nfl[i] = floor_meas
                    n_fc += 1
                    break
            if soft and nfl[i] != floor_meas:  # soft: elsewhere too, at the off-walkable share
                nfl[i] = floor_meas
                off_conn[i] = True
                n_fc += 1
    ll = np.full(n, -np.inf)
    llmax = -np.inf
    eps = par[6]
    nr = len(d)
    inv2 = np.empty(nr)  # per range: -1 / (2 s^2) and the Gaussian's peak share
    peak = np.empty(nr)
    for r in range(nr):
        s_r = sig[r] * par[5]
        inv2[r] = -0.5 / (s_r * s_r)
        peak[r] = (1.0 - eps) / (s_r * 2.5066282746)
    floor_r = eps / OUTLIER_SCALE_M
    for i in range(n):
        if not alive[i]:
            continue
        v = 0.0
        prod = 1.0  # the product of the ranges' mixture densities, one log per particle
        for r in range(nr):
            e = d[r] - np.hypot(nx[i] - anc[r, 0], ny[i] - anc[r, 1])
            prod *= peak[r] * np.exp(inv2[r] * e * e) + floor_r
            if prod < 1e-250:
                v += np.log(prod)
                prod = 1.0
        v += np.log(prod)
        if np.isfinite(fix_x) and np.isfinite(fix_y) and fix_sig > 0:
            s_f = fix_sig * par[7]
            e2 = (nx[i] - fix_x) ** 2 + (ny[i] - fix_y) ** 2
            v += np.log((1.0 - eps) * np.exp(-0.5 * e2 / (s_f * s_f)) / (6.283185307 * s_f * s_f)
                        + eps / OUTLIER_SCALE_M ** 2)
        if floor_meas >= 0 and nfl[i] != floor_meas:
            v += np.log(par[8])
        if soft and (off_conn[i] or not cell_free(free, nfl[i], nx[i], ny[i], ox, oy, c)):
            v += np.log(par[14])
        ll[i] = v + np.log(w[i])
        if ll[i] > llmax:
            llmax = ll[i]
    tot = 0.0
    for i in range(n):
        w[i] = np.exp(ll[i] - llmax) if alive[i] else 0.0
        tot += w[i]
    qx = px.copy()
    qy = py.copy()
    for i in range(n):
        w[i] /= tot
        px[i], py[i], pb[i], ps[i], pfl[i] = nx[i], ny[i], nb[i], ns[i], nfl[i]
    # estimate: the floor with most weight, the weighted mean and covariance on it
    lay, wl, mx, my, cxx, cxy, cyy = floor_moments(w, px, py, pfl, free.shape[0])
    cxx /= wl
    cxy /= wl
    cyy /= wl
    # the reported position stays walkable and in sight of the previous one (the 1 s track never
    # cuts through a wall): the mean, or the live particle nearest to it that the previous
    # estimate reaches without crossing a wall, or the nearest such start of this epoch's steps,
    # or the walkable point nearest to the mean that it reaches (a lattice within
    # ESTIMATE_SEARCH_M), else the previous estimate (a cloud gone round a corner in one epoch)
    if not soft and recovery < 2 and not (
            int(est[2]) == lay and step_ok(free, lay, est[0], est[1], mx, my, ox, oy, c)
            and cell_free(free, lay, mx, my, ox, oy, c)):
        best = -1
        bd = np.inf
        best_any = -1
        bd_any = np.inf
        for i in range(n):
            if pfl[i] == lay and w[i] > 0.0:
                dd = (px[i] - mx) ** 2 + (py[i] - my) ** 2
                if dd < bd_any:
                    bd_any = dd
                    best_any = i
                if dd < bd and int(est[2]) == lay and step_ok(free, lay, est[0], est[1], px[i],
                                                              py[i], ox, oy, c):
                    bd = dd
                    best = i
        if best < 0 and int(est[2]) == lay:  # none reachable (a corner turned between two
            for i in range(n):  # epochs): the nearest reachable start of this epoch's steps
                if pfl[i] == lay and w[i] > 0.0:
                    dd = (qx[i] - mx) ** 2 + (qy[i] - my) ** 2
                    if dd < bd and step_ok(free, lay, est[0], est[1], qx[i], qy[i], ox, oy, c):
                        bd = dd
                        best = i
            if best >= 0:
                mx, my = qx[best], qy[best]
                best = -2
        if best >= 0:
            mx, my = px[best], py[best]
        elif best == -1 and int(est[2]) == lay:
            mx, my, _ = nearest_reachable(free, lay, est[0], est[1], mx, my, ox, oy, c,
                                          ESTIMATE_SEARCH_M, 2.0 * c)
        elif best == -1 and best_any >= 0:  # the estimate changed floor: the nearest particle
            mx, my = px[best_any], py[best_any]
    est[0], est[1], est[2] = mx, my, lay
    ess = 0.0
    for i in range(n):
        ess += w[i] * w[i]
    ess = 1.0 / ess
    out[0], out[1], out[2], out[3], out[4] = mx, my, cxx, cxy, cyy
    out[5], out[6], out[7], out[8], out[9] = lay, ess, recovery, n_dead, n_fc


@njit(cache=True)
def pf_run(seed: int, px: FloatArray, py: FloatArray, pfl: IntArray, pb: FloatArray,
           ps: FloatArray, w: FloatArray, est: FloatArray, free: NDArray[np.uint8], ox: float,
           oy: float, c: float, conn: FloatArray, dxy: FloatArray, dt: FloatArray,
           fix: FloatArray, fix_sig: FloatArray, offsets: IntArray, anc: FloatArray,
           d: FloatArray, sig: FloatArray, floor_meas: IntArray, par: FloatArray) -> FloatArray:
    """Every epoch through :func:`pf_epoch` (epoch ``k`` of the arrays is the filter's epoch
    ``k + 1``; epoch 0 is the initialisation)."""
    T = dxy.shape[0]
    out = np.zeros((T, N_OUT))
    for k in range(T):
        a, b = offsets[k], offsets[k + 1]
        pf_epoch(seed, k + 1, px, py, pfl, pb, ps, w, est, free, ox, oy, c, conn,
                 dxy[k, 0], dxy[k, 1], dt[k], fix[k, 0], fix[k, 1], fix_sig[k], anc[a:b],
                 d[a:b], sig[a:b], floor_meas[k], par, out[k])
    return out


# --- the fixed-lag particle smoother (offline ``pf-*-smooth``) --------------------------------

N_SMOOTH = 7
"""Columns of the smoother's per-epoch output: ``x, y, cov_xx, cov_xy, cov_yy, floor layer,
n_ancestors`` (the distinct particles of the epoch that carry the lagged epoch's weight)."""


@njit(cache=True)
def _born_parent(seed: int, k: int, i: int, x: float, y: float, lay: int, px0: FloatArray,
                 py0: FloatArray, pl0: IntArray, pb0: FloatArray, ps0: FloatArray,
                 w0: FloatArray, dx: float, dy: float, dt: float, free: NDArray[np.uint8],
                 ox: float, oy: float, c: float, par: FloatArray) -> int:
    """A parent at epoch ``k - 1`` for the particle ``i`` reborn at (x, y) in epoch ``k``
    (backward simulation): drawn with probability ~ its weight times the motion density of the
    step to (x, y) (Gaussian around its predicted position, the step noise's std), among those on
    the same layer whose straight way there keeps the wall rule (up to 8 draws); -1 when none."""
    n = len(px0)
    L0 = np.hypot(dx, dy)
    s_l = par[0] * L0 + par[1]
    s_h = L0 * (par[2] + par[3] * np.sqrt(dt))
    inv = -0.5 / (s_l * s_l + s_h * s_h + 1e-6)
    h0 = np.arctan2(dy, dx)
    lg = np.full(n, -np.inf)
    mx = -np.inf
    for j in range(n):
        if w0[j] > 0.0 and pl0[j] == lay:
            qx = px0[j] + L0 * ps0[j] * np.cos(h0 + pb0[j])
            qy = py0[j] + L0 * ps0[j] * np.sin(h0 + pb0[j])
            lg[j] = np.log(w0[j]) + inv * ((qx - x) ** 2 + (qy - y) ** 2)
            if lg[j] > mx:
                mx = lg[j]
    for t in range(8):
        if not np.isfinite(mx):
            return -1
        tot = 0.0
        for j in range(n):
            tot += np.exp(lg[j] - mx)
        u = uniform(seed, k, i, 500 + t) * tot
        acc = 0.0
        pick = -1
        for j in range(n):
            if np.isfinite(lg[j]):
                acc += np.exp(lg[j] - mx)
                pick = j
                if acc >= u:
                    break
        if step_ok(free, lay, px0[pick], py0[pick], x, y, ox, oy, c):
            return pick
        lg[pick] = -np.inf
        mx = -np.inf
        for j in range(n):
            mx = max(mx, lg[j])
    return -1


@njit(cache=True)
def _smoothed_estimate(x: FloatArray, y: FloatArray, lay_p: IntArray, ws: FloatArray,
                       w_filt: FloatArray, prev: FloatArray, free: NDArray[np.uint8], ox: float,
                       oy: float, c: float, row: FloatArray) -> None:
    """The smoothed position of one epoch from its particles ``x, y, lay_p`` and their smoothed
    weights ``ws`` (the filter's ``w_filt`` when no lineage reached them), by the filter's
    estimate rule: on the layer with most weight, the weighted mean when it is walkable and in
    sight of the previous smoothed position ``prev`` (x, y, layer; updated), else the weighted
    particle nearest to it in sight, else the nearest walkable lattice point in sight, else
    ``prev`` (after a floor change: the nearest weighted particle). ``row`` gets
    :data:`N_SMOOTH` columns."""
    n = len(x)
    tot = 0.0
    for i in range(n):
        tot += ws[i]
    wv = ws if tot > 0.0 else w_filt
    n_anc = 0
    for i in range(n):
        if wv[i] > 0.0:
            n_anc += 1
    lay, wl, mx, my, cxx, cxy, cyy = floor_moments(wv, x, y, lay_p, free.shape[0])
    same = int(prev[2]) == lay
    if not (same and cell_free(free, lay, mx, my, ox, oy, c)
            and step_ok(free, lay, prev[0], prev[1], mx, my, ox, oy, c)):
        best = -1
        bd = np.inf
        for i in range(n):
            if lay_p[i] == lay and wv[i] > 0.0:
                dd = (x[i] - mx) ** 2 + (y[i] - my) ** 2
                if dd < bd and (not same or step_ok(free, lay, prev[0], prev[1], x[i], y[i], ox,
                                                    oy, c)):
                    bd = dd
                    best = i
        if best >= 0:
            mx, my = x[best], y[best]
        elif same:
            mx, my, _ = nearest_reachable(free, lay, prev[0], prev[1], mx, my, ox, oy, c,
                                          ESTIMATE_SEARCH_M, 2.0 * c)
    prev[0], prev[1], prev[2] = mx, my, lay
    row[0], row[1], row[2], row[3] = mx, my, cxx / wl, cxy / wl
    row[4], row[5], row[6] = cyy / wl, lay, n_anc


@njit(cache=True)
def _back(ws: FloatArray, parent: IntArray, into: FloatArray) -> None:
    """Weights one epoch back along the lineage: ``into[parent[i]] += ws[i]``."""
    into[:] = 0.0
    for i in range(len(ws)):
        if ws[i] > 0.0 and parent[i] >= 0:
            into[parent[i]] += ws[i]


@njit(cache=True)
def pf_smooth_run(seed: int, px: FloatArray, py: FloatArray, pfl: IntArray, pb: FloatArray,
                  ps: FloatArray, w: FloatArray, est: FloatArray, free: NDArray[np.uint8],
                  ox: float, oy: float, c: float, conn: FloatArray, dxy: FloatArray,
                  dt: FloatArray, fix: FloatArray, fix_sig: FloatArray, offsets: IntArray,
                  anc: FloatArray, d: FloatArray, sig: FloatArray, floor_meas: IntArray,
                  par: FloatArray, lag: int) -> tuple[FloatArray, FloatArray]:
    """:func:`pf_run` (the same epochs, the same numbers: its output is the first array) and the
    fixed-lag smoother of its particle system (the second, :data:`N_SMOOTH` columns).

    Each epoch's particles after their move and weighting (before resampling) go into a ring of
    ``lag + 1`` epochs with their parents: the particle of the epoch before that each one moved
    from (through the resampling's copies), a reborn particle's by backward simulation
    (:func:`_born_parent`). Epoch ``s`` is estimated when epoch ``s + lag`` has been weighted:
    that epoch's weights carried back along the lineage onto epoch ``s``'s particles
    (:func:`_back`), then :func:`_smoothed_estimate`; the last ``lag`` epochs from the last
    epoch's weights. Memory: the ring, ``(lag + 1) x n`` particles, whatever the walk's length."""
    T = dxy.shape[0]
    n = len(px)
    B = lag + 1
    out = np.zeros((T, N_OUT))
    sm = np.zeros((T, N_SMOOTH))
    rx = np.empty((B, n))
    ry = np.empty((B, n))
    rb = np.empty((B, n))
    rs = np.empty((B, n))
    rw = np.empty((B, n))
    rl = np.empty((B, n), np.int64)
    rp = np.empty((B, n), np.int64)
    wsb = np.empty((B, n))
    born = np.zeros(n, np.bool_)
    idx = np.arange(n)
    prev = est.copy()
    for k in range(1, T + 1):
        a, b = offsets[k - 1], offsets[k]
        born[:] = False
        pf_weigh(seed, k, px, py, pfl, pb, ps, w, est, free, ox, oy, c, conn, dxy[k - 1, 0],
                 dxy[k - 1, 1], dt[k - 1], fix[k - 1, 0], fix[k - 1, 1], fix_sig[k - 1],
                 anc[a:b], d[a:b], sig[a:b], floor_meas[k - 1], par, out[k - 1], born)
        q = k % B
        o = (k - 1) % B
        for i in range(n):
            rp[q, i] = idx[i]
            if born[i]:
                rp[q, i] = -1 if k == 1 else _born_parent(
                    seed, k, i, px[i], py[i], pfl[i], rx[o], ry[o], rl[o], rb[o], rs[o], rw[o],
                    dxy[k - 1, 0], dxy[k - 1, 1], dt[k - 1], free, ox, oy, c, par)
        rx[q, :] = px
        ry[q, :] = py
        rb[q, :] = pb
        rs[q, :] = ps
        rw[q, :] = w
        rl[q, :] = pfl
        pf_resample(seed, k, px, py, pfl, pb, ps, w, par, out[k - 1], idx)
        s = k - lag
        if s >= 1:
            wsb[q, :] = rw[q]
            for j in range(k, s, -1):
                _back(wsb[j % B], rp[j % B], wsb[(j - 1) % B])
            _smoothed_estimate(rx[s % B], ry[s % B], rl[s % B], wsb[s % B], rw[s % B], prev,
                               free, ox, oy, c, sm[s - 1])
    s0 = max(1, T - lag + 1)
    if T >= s0:
        wsb[T % B, :] = rw[T % B]
        for j in range(T, s0, -1):
            _back(wsb[j % B], rp[j % B], wsb[(j - 1) % B])
        for s in range(s0, T + 1):
            _smoothed_estimate(rx[s % B], ry[s % B], rl[s % B], wsb[s % B], rw[s % B], prev,
                               free, ox, oy, c, sm[s - 1])
    return out, sm
