"""The covariance algebra of the filters' measurement updates, written out as loops (private,
like :mod:`pocketnav.fusion._kernels`, whose filters call them): the Joseph-form update of a few
rows (:func:`joseph_correct`, with :func:`invert_small` for the innovation covariance's inverse)
and of one sparse row (:func:`scalar_correct`).

They are compiled once each and called (not inlined): with ``@`` and ``np.linalg.inv`` every
filter loop compiled numba's BLAS and LAPACK bindings, and these loops inlined into a filter loop
made it compile 3.5x longer (``docs/first_run.md``, issue 11).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pocketnav.jit import njit

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@njit(cache=True)
def invert_small(S: FloatArray) -> FloatArray:
    """The inverse of a small square matrix (an innovation covariance: a few rows) by Gauss-Jordan
    elimination with partial pivoting (as LAPACK's ``getrf``: an ill-conditioned covariance,
    e.g. a tuning grid's smallest noise on correlated states, keeps its pivots), written out, so
    that no LAPACK binding is compiled (issue 11, first run). Nothing is raised: an exactly
    singular matrix gives infinities (``docs/first_run.md``, "The filters' covariance algebra
    written out", on a first version that raised)."""
    m = S.shape[0]
    a = S.copy()
    inv = np.zeros((m, m))
    for i in range(m):
        inv[i, i] = 1.0
    for c in range(m):
        p = c
        for r in range(c + 1, m):
            if abs(a[r, c]) > abs(a[p, c]):
                p = r
        if p != c:
            for j in range(m):
                t = a[c, j]
                a[c, j] = a[p, j]
                a[p, j] = t
                t = inv[c, j]
                inv[c, j] = inv[p, j]
                inv[p, j] = t
        d = a[c, c]
        for j in range(m):
            a[c, j] /= d
            inv[c, j] /= d
        for r in range(m):
            if r != c:
                f = a[r, c]
                for j in range(m):
                    a[r, j] -= f * a[c, j]
                    inv[r, j] -= f * inv[c, j]
    return inv


@njit(cache=True)
def joseph_correct(x: FloatArray, P: FloatArray, H: FloatArray, y: FloatArray,
                    Rm: FloatArray) -> float:
    """In place: ``x += K y``, ``P = (I - K H) P (I - K H)^T + K R K^T`` (symmetrised), with
    ``K = P H^T S^-1``, ``S = H P H^T + R``; returns the NIS ``y^T S^-1 y``. Shared by both EKFs
    (the caller wraps its angle states afterwards). The Joseph form is expanded, ``P - K U^T - U
    K^T + K S K^T`` with ``U = P H^T`` (the same matrix), and written out as loops with
    :func:`invert_small` for ``S^-1``: no matrix product or LAPACK call to compile (issue 11)."""
    n = x.shape[0]
    m = y.shape[0]
    u = np.empty((n, m))  # P H^T
    for i in range(n):
        for a in range(m):
            acc = 0.0
            for k in range(n):
                acc += P[i, k] * H[a, k]
            u[i, a] = acc
    S = Rm.copy()
    for a in range(m):
        for b in range(m):
            for k in range(n):
                S[a, b] += H[a, k] * u[k, b]
    si = invert_small(S)
    K = np.zeros((n, m))
    ks = np.zeros((n, m))  # K S
    for i in range(n):
        for b in range(m):
            for a in range(m):
                K[i, b] += u[i, a] * si[a, b]
    for i in range(n):
        for b in range(m):
            for a in range(m):
                ks[i, b] += K[i, a] * S[a, b]
    for i in range(n):
        for j in range(i, n):
            v = 0.0
            for a in range(m):
                v += ks[i, a] * K[j, a] - K[i, a] * u[j, a] - u[i, a] * K[j, a]
            w = 0.5 * ((P[i, j] + v) + (P[j, i] + v))
            P[i, j] = w
            P[j, i] = w
    nis = 0.0
    for a in range(m):
        for b in range(m):
            nis += y[a] * si[a, b] * y[b]
        for i in range(n):
            x[i] += K[i, a] * y[a]
    return nis


@njit(cache=True)
def scalar_correct(x: FloatArray, P: FloatArray, idx: IntArray, hv: FloatArray, y: float,
                    r: float) -> float:
    """In place: scalar EKF update with a sparse row ``H`` (values ``hv`` at columns ``idx``).

    The Joseph form ``(I - K H) P (I - K H)^T + K r K^T`` expanded for one row, ``P - K u^T - u
    K^T + s K K^T`` with ``u = P H^T``, ``s = H u + r``, ``K = u / s`` (O(n^2) instead of the
    dense O(n^3)), symmetrised. Returns the NIS ``y^2 / s``."""
    n = x.shape[0]
    u = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for a in range(idx.shape[0]):
            acc += P[i, idx[a]] * hv[a]
        u[i] = acc
    hph = 0.0
    for a in range(idx.shape[0]):
        hph += hv[a] * u[idx[a]]
    s = hph + r
    K = u / s
    for i in range(n):
        x[i] = x[i] + K[i] * y
    for i in range(n):
        for j in range(i, n):
            a1 = P[i, j] - K[i] * u[j] - u[i] * K[j] + s * K[i] * K[j]
            a2 = P[j, i] - K[j] * u[i] - u[j] * K[i] + s * K[j] * K[i]
            v = 0.5 * (a1 + a2)
            P[i, j] = v
            P[j, i] = v
    return y * y / s
