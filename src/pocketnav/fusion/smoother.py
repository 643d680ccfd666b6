"""Beyond the paper: Rauch-Tung-Striebel (RTS) smoothing of an EKF run, for offline tracks.

The paper's EKF is causal: the estimate at epoch ``k`` uses the measurements up to ``k`` only. A
recorded walk is usually evaluated offline, where every epoch may also use the fixes that come
after it. The extended RTS smoother (Rauch, Tung and Striebel 1965; Sarkka, *Bayesian Filtering and
Smoothing*, 2013, Alg. 9.5) runs backwards over the filter's posteriors ``x_k, P_k``, re-linearising
the same polar constant-velocity model as the filter (:mod:`pocketnav.fusion.ekf`)::

    T       = t_{k+1} - t_k
    x^-_k+1 = f(x_k, T)                    F_k = df/dx at x_k        (the filter's prediction)
    P^-_k+1 = F_k P_k F_k^T + Q T
    C_k     = P_k F_k^T (P^-_k+1)^-1
    x^s_k   = x_k + C_k (x^s_k+1 - x^-_k+1)      (angle components of the difference wrapped)
    P^s_k   = P_k + C_k (P^s_k+1 - P^-_k+1) C_k^T

starting from ``x^s_n-1 = x_n-1``, ``P^s_n-1 = P_n-1``. It applies to both filters (the paper's
4-state EKF and the 5-state heading-bias EKF of :mod:`pocketnav.fusion.ekf_hb`, whose bias is an
angle too) because both predict with the same kernel. ``Q`` must be the one the filter ran with.

States beyond the first four have identity rows in ``F`` and ``Q_ii = q_i T`` (random walks),
unless a time constant ``tau_i`` is given: such a state is a first-order Gauss-Markov process
(the tightly-coupled filter's per-anchor range biases, :mod:`pocketnav.fusion.ekf_tc`)::

    x+_i = exp(-T / tau_i) x_i,    F_ii = exp(-T / tau_i),
    Q_ii = q_i tau_i / 2 (1 - exp(-2 T / tau_i))      (stationary variance q_i tau_i / 2)

State 4 (when present) is an angle (the PDR heading bias) and wrapped; later states are not.

The smoothed track at epoch ``k`` depends on measurements after ``k``: it is an offline result
(methods ``*-rts``), never a real-time one, and it is reported beside the causal filters, not in the
paper's tables.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import InputError
from pocketnav.fusion import _kernels as K

FloatArray = NDArray[np.float64]
RunT = TypeVar("RunT", bound=Any)


def rts_smooth(run: RunT, q_per_s: ArrayLike | None = None,
               tau_s: ArrayLike | None = None) -> RunT:
    """Smoothed copy of a filter run (see the module docstring).

    Parameters
    ----------
    run : EkfRun or TcEkfRun
        A dataclass with ``t_s`` (n,), ``x`` (n, m) and ``P`` (n, m, m), m >= 4: a run of
        :func:`pocketnav.fusion.ekf.run_ekf` (4 states), :func:`pocketnav.fusion.ekf_hb.run_ekf_hb`
        or :func:`pocketnav.fusion.ekf_tc.run_ekf_tc` (5 states, the same prediction model; 5 + N
        with the per-anchor range biases).
    q_per_s : (m,) float, optional
        The process-noise intensities the filter ran with (``EkfConfig.q_per_s`` for the 4-state
        filter; ``pocketnav.fusion.ekf_hb.q_per_s_hb`` / ``TcEkfConfig.q_per_s`` for 5 states).
        A run that records its own process model (``run.process_q_per_s``, ``run.process_tau_s``,
        as :class:`pocketnav.fusion.ekf_tc.TcEkfRun` does) needs none; if one is given for such
        a run it may be the leading part of the recorded one (e.g. the 5 ``TcEkfConfig.q_per_s``
        of a run with range biases) and must equal it there.
    tau_s : (m,) float, optional
        Gauss-Markov time constant of each state, s (``inf`` = random walk; the first four must
        be ``inf``); default: the run's recorded ``process_tau_s``, else all ``inf``.

    Returns
    -------
    same type as ``run``
        ``x``, ``P`` smoothed; every other field (NIS, degrees of freedom, gate counts) is the
        causal filter's own.
    """
    xs = np.ascontiguousarray(run.x, dtype=float)
    Ps = np.ascontiguousarray(run.P, dtype=float)
    t = np.ascontiguousarray(run.t_s, dtype=float)
    m = xs.shape[1] if xs.ndim == 2 else -1
    run_q = getattr(run, "process_q_per_s", None)
    run_tau = getattr(run, "process_tau_s", None)
    if q_per_s is None:
        if run_q is None:
            raise InputError("rts_smooth: q_per_s is needed (the run does not record its process "
                             "model)")
        q = np.ascontiguousarray(np.asarray(run_q, dtype=float).reshape(-1))
    else:
        q = np.ascontiguousarray(np.asarray(q_per_s, dtype=float).reshape(-1))
        if run_q is not None:
            rq = np.asarray(run_q, dtype=float).reshape(-1)
            if len(q) > len(rq) or not np.array_equal(q, rq[:len(q)]):
                raise InputError(f"rts_smooth: q_per_s {q.tolist()} is not the process model the "
                                 f"run recorded ({rq.tolist()})")
            q = np.ascontiguousarray(rq)
    if tau_s is not None:
        tau = np.ascontiguousarray(np.asarray(tau_s, dtype=float).reshape(-1))
    elif run_tau is not None:
        tau = np.ascontiguousarray(np.asarray(run_tau, dtype=float).reshape(-1))
    else:
        tau = np.full(len(q), np.inf)
    n = len(t)
    if xs.ndim != 2 or xs.shape[0] != n or m < 4 \
            or Ps.shape != (n, m, m) or q.shape != (m,) or tau.shape != (m,):
        raise InputError(f"rts_smooth: expected x (n, m), P (n, m, m), q (m,), tau (m,) with m >= 4 "
                         f"and n = {n}, got {xs.shape}, {Ps.shape}, {q.shape}, {tau.shape}")
    if np.any(np.isnan(tau)) or np.any(tau <= 0) or np.any(np.isfinite(tau[:4])):
        raise InputError("rts_smooth: tau_s must be > 0 (inf = random walk) and inf for the first "
                         "four states")
    if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(Ps)) and np.all(np.isfinite(t))):
        raise InputError("rts_smooth: the filter run has non-finite states, covariances or times")
    if n and np.any(np.diff(t) < 0):
        raise InputError("rts_smooth: epoch times must be non-decreasing")
    if n == 0:
        return dataclasses.replace(run, x=xs.copy(), P=Ps.copy())
    xsm, Psm = K.rts(xs, Ps, t, q, tau)
    return dataclasses.replace(run, x=xsm, P=Psm)
