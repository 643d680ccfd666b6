"""Compiled kernels of the planner (numba): wall losses of a grid, and the per-cell radio terms.

The public drivers (:mod:`pocketnav.plan.bounds`, :mod:`pocketnav.plan.placement`) check their
inputs and call these; the model is written out in :mod:`pocketnav.plan.bounds`' docstring.
Receiver sets: index ``r < R`` is receiver ``r`` alone, index ``R`` (when ``R == 2``) both.
"""

from __future__ import annotations

import math

import numpy as np

from pocketnav.jit import njit

SQRT2 = math.sqrt(2.0)


@njit(cache=True)
def orient(px, py, qx, qy, rx, ry):
    return (qx - px) * (ry - py) - (qy - py) * (rx - px)


@njit(cache=True)
def wall_loss_grid(px, py, ax, ay, seg, loss):
    """(N, K) total loss of the walls crossed by each segment cell ``n`` -> transmitter ``k``
    (proper intersection, the simulator's :func:`pocketnav.sim.geometry.wall_loss_db` test)."""
    n, k, w = px.shape[0], ax.shape[0], seg.shape[0]
    out = np.zeros((n, k))
    for j in range(k):
        bx, by = ax[j], ay[j]
        for s in range(w):
            cx, cy, dx, dy = seg[s, 0], seg[s, 1], seg[s, 2], seg[s, 3]
            o3b = orient(cx, cy, dx, dy, bx, by)
            if o3b == 0.0:
                continue
            lo_x, hi_x = min(cx, dx), max(cx, dx)
            lo_y, hi_y = min(cy, dy), max(cy, dy)
            for i in range(n):
                x, y = px[i], py[i]
                # bounding boxes of the two segments must overlap
                if max(x, bx) < lo_x or min(x, bx) > hi_x or max(y, by) < lo_y or min(y, by) > hi_y:
                    continue
                o1 = orient(x, y, bx, by, cx, cy)
                o2 = orient(x, y, bx, by, dx, dy)
                if o1 * o2 < 0.0 and orient(cx, cy, dx, dy, x, y) * o3b < 0.0:
                    out[i, j] += loss[s]
    return out


@njit(cache=True)
def phi(z):
    return 0.5 * math.erfc(-z / SQRT2)


@njit(cache=True, inline="always")
def _heard(bearing, hd, r, m_face, q_face, keep, sd, r_az, r_body, r_sens):  # noqa: ANN001, ANN202
    """Receiver ``r`` at heading ``hd``: its mean RSS (the body loss when the transmitter is
    behind it, ``bearing`` the direction to it) and the probability that it hears it; facing the
    transmitter, the precomputed ``m_face``, ``q_face``."""
    c = -math.cos(bearing - (hd + r_az[r]))
    if c > 0.0 and r_body[r] > 0.0:
        mu = m_face - r_body[r] * c
        return mu, keep * phi((mu - r_sens[r]) / sd)
    return m_face, q_face


@njit(cache=True)
def link_terms(x, y, hds, ax, ay, p0, alpha, sig_s, miss, wl, d0, dmin, h2,
               r_off, r_sens, r_fade, r_body, r_az, r_miss, gh_z, gh_w, infl, out_q, out_i, out_u):
    """One cell and transmitter, each heading ``hds[h]``: per receiver set the heard probability
    (``out_q[h, s]``) and the Fisher information factor ``g^2 / sigma^2`` weighted by the heard
    probabilities (``out_i[h, s]``; the shadowing variance multiplied by ``infl`` there, 1 =
    white); ``out_u`` the unit vector away from the transmitter. Returns False (outputs not
    written) when no receiver can hear it (probability below 1e-9 at every heading)."""
    nr = r_off.shape[0]
    nh = hds.shape[0]
    dx, dy = x - ax, y - ay
    rh = math.sqrt(dx * dx + dy * dy)
    d = math.sqrt(rh * rh + h2)
    dd = max(d, dmin)
    base = p0 - 10.0 * alpha * math.log10(dd / d0) - wl
    ss = sig_s * sig_s
    v0 = r_fade[0] * r_fade[0] + 1.0 / 12.0
    v1 = r_fade[nr - 1] * r_fade[nr - 1] + 1.0 / 12.0
    top = max((base + r_off[0] - r_sens[0]) / math.sqrt(ss + v0),
              (base + r_off[nr - 1] - r_sens[nr - 1]) / math.sqrt(ss + v1))
    if top < -6.0:
        return False
    if rh > 1e-9:
        out_u[0], out_u[1] = dx / rh, dy / rh
    else:
        out_u[0], out_u[1] = 0.0, 0.0
    # d mu / d p = -10 alpha / ln 10 * (p - a) / d^2  (0 inside the near-field clip)
    g = 10.0 * alpha / math.log(10.0) * rh / (d * d) if d >= dmin else 0.0
    g2 = g * g
    bearing = math.atan2(-dy, -dx)  # direction receiver -> transmitter
    keep0 = (1.0 - miss) * (1.0 - r_miss[0])
    keep1 = (1.0 - miss) * (1.0 - r_miss[nr - 1])
    sd0, sd1 = math.sqrt(ss + v0), math.sqrt(ss + v1)
    f0, f1 = math.sqrt(v0), math.sqrt(v1)
    si = infl * ss
    both = (v0 + v1) / (si * (v0 + v1) + v0 * v1)  # 1' C^-1 1, C = si 11' + diag(v0, v1)
    # facing the transmitter (no body loss): the same value at every such heading
    m0f = base + r_off[0]
    q0f = keep0 * phi((m0f - r_sens[0]) / sd0)
    m1f = base + r_off[nr - 1]
    q1f = keep1 * phi((m1f - r_sens[nr - 1]) / sd1)
    for h in range(nh):
        hd = hds[h]
        mu0, q0 = _heard(bearing, hd, 0, m0f, q0f, keep0, sd0, r_az, r_body, r_sens)
        out_q[h, 0] = q0
        out_i[h, 0] = q0 * g2 / (si + v0)
        if nr == 2:
            mu1, q1 = _heard(bearing, hd, 1, m1f, q1f, keep1, sd1, r_az, r_body, r_sens)
            out_q[h, 1] = q1
            out_i[h, 1] = q1 * g2 / (si + v1)
            # both receivers: shared shadowing S ~ N(0, sig_s^2), independent fading
            pb = 0.0
            for j in range(gh_z.shape[0] if min(q0, q1) > 1e-9 else 0):  # pb <= min(q0, q1)
                s = sig_s * gh_z[j]
                pb += gh_w[j] * keep0 * phi((mu0 + s - r_sens[0]) / f0) * keep1 * phi(
                    (mu1 + s - r_sens[1]) / f1)
            out_q[h, 2] = q0 + q1 - pb
            out_i[h, 2] = g2 * ((q0 - pb) / (si + v0) + (q1 - pb) / (si + v1) + pb * both)
    return True


@njit(cache=True)
def cell_maps(px, py, hd, ax, ay, p0, alpha, sig_s, miss, wl, d0, dmin, h2,
              r_off, r_sens, r_fade, r_body, r_az, r_miss, gh_z, gh_w, infl):
    """Per cell (averaged over the cell's headings ``hd[n, :]``) and receiver set: expected number
    heard, P(>= 3 heard), the position information ``[Jxx, Jxy, Jyy]`` and the geometry sums
    ``sum q u u^T`` (for the GDOP); and (N, K) the first receiver's probability of hearing each
    transmitter."""
    n, nh = hd.shape
    k = ax.shape[0]
    nr = r_off.shape[0]
    ns = nr + 1 if nr == 2 else nr
    heard = np.zeros((n, ns))
    p3 = np.zeros((n, ns))
    info = np.zeros((n, ns, 3))
    geo = np.zeros((n, ns, 3))
    q0 = np.zeros((n, k))
    q = np.zeros((nh, 3))
    fi = np.zeros((nh, 3))
    u = np.zeros(2)
    dist = np.zeros((nh, 3, 4))
    inv = 1.0 / nh
    for i in range(n):
        dist[:, :, :] = 0.0
        dist[:, :, 0] = 1.0
        for j in range(k):
            if not link_terms(px[i], py[i], hd[i], ax[j], ay[j], p0[j], alpha[j], sig_s[j],
                              miss[j], wl[i, j], d0, dmin, h2, r_off, r_sens, r_fade, r_body, r_az,
                              r_miss, gh_z, gh_w, infl, q, fi, u):
                continue
            uxx, uxy, uyy = u[0] * u[0], u[0] * u[1], u[1] * u[1]
            for h in range(nh):
                q0[i, j] += q[h, 0] * inv
                for s in range(ns):
                    qq = q[h, s]
                    f = fi[h, s] * inv
                    heard[i, s] += qq * inv
                    info[i, s, 0] += f * uxx
                    info[i, s, 1] += f * uxy
                    info[i, s, 2] += f * uyy
                    geo[i, s, 0] += qq * inv * uxx
                    geo[i, s, 1] += qq * inv * uxy
                    geo[i, s, 2] += qq * inv * uyy
                    dist[h, s, 3] += dist[h, s, 2] * qq
                    dist[h, s, 2] = dist[h, s, 2] * (1.0 - qq) + dist[h, s, 1] * qq
                    dist[h, s, 1] = dist[h, s, 1] * (1.0 - qq) + dist[h, s, 0] * qq
                    dist[h, s, 0] = dist[h, s, 0] * (1.0 - qq)
        for h in range(nh):
            for s in range(ns):
                p3[i, s] += dist[h, s, 3] * inv
    return heard, p3, info, geo, q0


@njit(cache=True)
def bound_of(jxx, jxy, jyy, cap):
    det = jxx * jyy - jxy * jxy
    tr = jxx + jyy
    if det <= 1e-12 * max(tr * tr, 1e-300) or det <= 0.0:
        return cap
    return min(math.sqrt(tr / det), cap)


@njit(cache=True)
def greedy_scores(px, py, hd, cx, cy, c_wl, p0, alpha, sig_s, miss, d0, dmin, h2,
                  r_off, r_sens, r_fade, r_body, r_az, r_miss, gh_z, gh_w, infl, rset,
                  info, heard, objective, cap, weight):
    """Objective of the map with each candidate ``c`` added to the current ``info`` (N, 3) and
    ``heard`` (N,) of receiver set ``rset``: 0 mean bound, 1 90th-percentile bound, 2 area with
    fewer than 3 expected heard (``weight`` = cell area, m^2). Returns (C,)."""
    n, nh = hd.shape
    nc = cx.shape[0]
    out = np.empty(nc)
    q = np.zeros((nh, 3))
    fi = np.zeros((nh, 3))
    u = np.zeros(2)
    vals = np.empty(n)
    for c in range(nc):
        acc = 0.0
        for i in range(n):
            jxx, jxy, jyy, hq = info[i, 0], info[i, 1], info[i, 2], heard[i]
            if link_terms(px[i], py[i], hd[i], cx[c], cy[c], p0, alpha, sig_s, miss,
                          c_wl[i, c], d0, dmin, h2, r_off, r_sens, r_fade, r_body, r_az,
                          r_miss, gh_z, gh_w, infl, q, fi, u):
                f = 0.0
                for h in range(nh):
                    f += fi[h, rset]
                    hq += q[h, rset] / nh
                f /= nh
                jxx += f * u[0] * u[0]
                jxy += f * u[0] * u[1]
                jyy += f * u[1] * u[1]
            if objective == 2:
                if hq < 3.0:
                    acc += weight
            else:
                b = bound_of(jxx, jxy, jyy, cap)
                vals[i] = b
                acc += b
        if objective == 0:
            out[c] = acc / n
        elif objective == 1:
            out[c] = np.percentile(vals, 90.0)
        else:
            out[c] = acc
    return out
