"""The 1 s epoch grid shared by the RSS block, the filter, evaluation and ``pocketnav info``.

Epoch ``k`` covers ``[t0_s + k * epoch_s, t0_s + (k + 1) * epoch_s)`` where ``t0_s`` is the session
start (:attr:`pocketnav.session.Session.t_start_s`). The epoch's time stamp is its end,
``t0_s + (k + 1) * epoch_s``: a solution for epoch ``k`` uses only data up to that instant.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from pocketnav.records import WifiScans

EPOCH_S = 1.0
"""Default epoch length, s (the paper's)."""


def n_epochs(t0_s: float, t1_s: float, epoch_s: float = EPOCH_S) -> int:
    """Number of epochs needed to cover ``[t0_s, t1_s]``."""
    return max(int(np.floor((t1_s - t0_s) / epoch_s)) + 1, 1)


def epoch_index(t_s: NDArray[np.float64], t0_s: float, epoch_s: float = EPOCH_S) -> NDArray[np.int64]:
    """Epoch of each time stamp (see module docstring).

    A time within 1e-9 epochs of a boundary belongs to the later epoch, so that ``t0_s + k * epoch_s``
    computed in floating point lands in epoch ``k`` and not ``k - 1``.
    """
    return np.floor((np.asarray(t_s, float) - t0_s) / epoch_s + 1e-9).astype(np.int64)


def epoch_times(t0_s: float, n: int, epoch_s: float = EPOCH_S) -> NDArray[np.float64]:
    """Time stamp (end) of each of ``n`` epochs, s."""
    return np.asarray(t0_s + epoch_s * (np.arange(n) + 1.0), dtype=np.float64)


def distinct_anchors_per_epoch(
    scans: Sequence[WifiScans], t0_s: float, n: int, epoch_s: float = EPOCH_S
) -> NDArray[np.int64]:
    """How many distinct anchors the given devices heard together in each of ``n`` epochs.

    Parameters
    ----------
    scans : sequence of WifiScans
        One per device; their anchors are pooled (an anchor heard by both counts once).
    t0_s : float
        Session start, s.
    n : int
        Number of epochs.

    Returns
    -------
    (n,) int
    """
    ks, ids = [], []
    for w in scans:
        if len(w):
            ks.append(epoch_index(w.t_s, t0_s, epoch_s))
            ids.append(np.asarray(w.anchor_id))
    counts = np.zeros(n, dtype=np.int64)
    if not ks:
        return counts
    k = np.concatenate(ks)
    a = np.concatenate(ids)
    inside = (k >= 0) & (k < n)
    k, a = k[inside], a[inside]
    _, a_code = np.unique(a, return_inverse=True)
    pair = np.unique(k * (int(a_code.max()) + 1 if a_code.size else 1) + a_code)
    kk = pair // (int(a_code.max()) + 1 if a_code.size else 1)
    np.add.at(counts, kk, 1)
    return counts


def histogram(counts: NDArray[np.int64]) -> list[int]:
    """``hist[j]`` = number of epochs with exactly ``j`` anchors, for j = 0..max."""
    if counts.size == 0:
        return [0]
    return np.bincount(counts).astype(int).tolist()
