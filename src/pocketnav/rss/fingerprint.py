"""RSS fingerprinting: per-epoch RSS vectors and a weighted-kNN fingerprint map.

A fingerprint map needs no transmitter positions: it stores RSS vectors measured at known positions
(along a survey walk's reference path) and locates a new vector by its nearest stored vectors in
RSS space. It is the radio-only baseline for venues whose access points are unknown (issue 12,
``docs/real_venue.md``).

Per-epoch RSS vectors (:func:`epoch_rss`)
    On the 1 s epoch grid of :mod:`pocketnav.epochs` (epoch ``k`` ends at
    ``t_k = t0 + (k + 1) * epoch_s``), the vector of epoch ``k`` holds, per transmitter, the mean RSS
    (dBm) of its measurements in the causal window ``(t_k - window_s, t_k]``; NaN where it was not
    heard. Each receiver kind has its own window: a WiFi scan lists every access point once per scan
    (the IPIN 2023 phones scan every 4.0 s, SM-A520F, or 2.0 s, SM-G930F), so a window of one
    scan interval holds about one scan; a BLE beacon advertises alone, each advertisement a separate
    line, ~0.5-1.5 per beacon per second there, so its window sets how many beacons a vector holds.
    Transmitter ids are ``"<kind>:<id>"`` (``wifi:aa:bb:..`` = a BSSID, ``ble:BE:AC:..`` = a beacon
    MAC), so a BSSID and a beacon MAC can never collide. Each vector also carries the mean time of
    the measurements in it, ``t_meas_s``: where a survey walk's vector was measured (the window
    lags the epoch end by about half its length).

Weighted kNN (:class:`FingerprintMap`)
    Missing RSS (NaN) is replaced by ``missing_dbm`` (default ``MISSING_DBM = -100`` dBm, just below
    the weakest WiFi RSS in the IPIN 2023 logfiles, -99 dBm; weaker values are clipped to it, so a
    barely heard transmitter counts as not heard). The distance between a query ``q`` and a map
    vector ``r`` is Euclidean in dBm,
    ``d = sqrt(sum_i (q_i - r_i)^2)``, over the transmitters heard in either vector (a transmitter
    heard in neither adds 0, so this is the Euclidean distance of the filled vectors; a transmitter
    the map never heard is not a column of the map and is ignored). The ``k`` nearest map vectors
    (ties by map order) give the position ``p = sum w_j p_j / sum w_j`` with ``w_j = 1 / (d_j + eps_db)``,
    the floor by weighted vote (``argmax_f sum_{j: f_j = f} w_j``; a tie goes to the nearest
    neighbour's floor among the tied ones), and a spread
    ``sqrt(sum w_j |p_j - p|^2 / sum w_j)`` (m): how far apart the neighbours are, not a
    calibrated uncertainty. ``k`` is capped at the number of map vectors.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.epochs import EPOCH_S, epoch_times, n_epochs
from pocketnav.errors import InputError, NotFittedError
from pocketnav.records import RSS_RANGE_DBM, RSS_RANGE_TEXT, WifiScans, rss_out_of_range

__all__ = ["MISSING_DBM", "EPS_DB", "FingerprintMap", "EpochRss", "epoch_rss", "scan_interval_s",
           "align_columns"]

FloatArray = NDArray[np.float64]

MISSING_DBM = -100.0
"""RSS given to a transmitter that was not heard, dBm (see the module docstring)."""

EPS_DB = 1e-3
"""``eps`` of the kNN weights ``1 / (d + eps)``, dB: an exact match dominates but stays finite."""


def _matrix(name: str, rss: ArrayLike) -> FloatArray:
    try:
        a = np.asarray(rss, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a numeric (n, n_transmitters) RSS matrix") from None
    if a.ndim != 2:
        raise InputError(f"{name}: expected a 2-D (n, n_transmitters) RSS matrix, got shape "
                         f"{a.shape}")
    if np.isinf(a).any():
        raise InputError(f"{name}: RSS contains inf; use NaN for a transmitter not heard")
    fin = a[np.isfinite(a)]
    if fin.size and rss_out_of_range(fin).any():
        raise InputError(f"{name}: RSS expected in dBm within {RSS_RANGE_TEXT}, found "
                         f"[{fin.min():.4g}, {fin.max():.4g}]")
    return a


def _heard_rows(name: str, a: FloatArray) -> None:
    empty = np.flatnonzero(~np.isfinite(a).any(axis=1))
    if empty.size:
        raise InputError(f"{name}: {empty.size} row(s) hear no transmitter (first: row "
                         f"{int(empty[0])}); pass only rows with at least one finite RSS")


class FingerprintMap:
    """Weighted-kNN fingerprint map (module docstring), scikit-learn style.

    Parameters
    ----------
    k : int
        Number of neighbours (>= 1; capped at the number of map vectors).
    missing_dbm : float
        RSS of a transmitter not heard, dBm (in [-130, 0]).
    eps_db : float
        ``eps`` of the weights ``1 / (d + eps)`` (> 0), dB.

    Attributes (after :meth:`fit`)
    ------------------------------
    transmitters_ : list of str
        The columns of the map, in order.
    rss_ : (n, T) float
        The map's vectors, NaN replaced by ``missing_dbm``.
    xy_m_ : (n, 2) float
    floor_ : (n,) int
    """

    def __init__(self, k: int = 5, missing_dbm: float = MISSING_DBM, eps_db: float = EPS_DB):
        if int(k) != k or k < 1:
            raise InputError(f"FingerprintMap: k must be an integer >= 1, got {k!r}")
        if not RSS_RANGE_DBM[0] <= float(missing_dbm) <= RSS_RANGE_DBM[1]:
            raise InputError(f"FingerprintMap: missing_dbm must be dBm in {RSS_RANGE_TEXT}, got "
                             f"{missing_dbm!r}")
        if not float(eps_db) > 0:
            raise InputError(f"FingerprintMap: eps_db must be > 0, got {eps_db!r}")
        self.k = int(k)
        self.missing_dbm = float(missing_dbm)
        self.eps_db = float(eps_db)
        self.transmitters_: list[str] | None = None

    def _fill(self, a: FloatArray) -> FloatArray:
        return np.maximum(np.where(np.isfinite(a), a, self.missing_dbm), self.missing_dbm)

    def fit(self, rss: ArrayLike, xy_m: ArrayLike, floor: ArrayLike,
            transmitters: Sequence[str] | None = None) -> FingerprintMap:
        """Store the map.

        Parameters
        ----------
        rss : (n, T) float
            One RSS vector (dBm) per row, NaN = not heard; every row must hear something.
        xy_m : (n, 2) float
            Where each vector was measured, m.
        floor : (n,) int
            Its floor.
        transmitters : sequence of T str, optional
            The column ids (unique); default ``"0", "1", ...``.

        Returns
        -------
        self
        """
        a = _matrix("FingerprintMap.fit", rss)
        n, nt = a.shape
        if n == 0 or nt == 0:
            raise InputError(f"FingerprintMap.fit: expected at least one vector and one "
                             f"transmitter, got shape {a.shape}")
        _heard_rows("FingerprintMap.fit", a)
        xy = np.asarray(xy_m, dtype=float)
        if xy.shape != (n, 2) or not np.isfinite(xy).all():
            raise InputError(f"FingerprintMap.fit: xy_m must be finite with shape ({n}, 2), got "
                             f"shape {xy.shape}")
        fl = np.asarray(floor, dtype=float).reshape(-1)
        if fl.shape != (n,) or not np.isfinite(fl).all() or np.any(fl != np.round(fl)):
            raise InputError(f"FingerprintMap.fit: floor must be ({n},) integers, got shape "
                             f"{np.shape(floor)}")
        ids = [str(i) for i in range(nt)] if transmitters is None else [str(t) for t in transmitters]
        if len(ids) != nt or len(set(ids)) != nt:
            raise InputError(f"FingerprintMap.fit: expected {nt} unique transmitter ids (one per "
                             f"column), got {len(ids)} ({len(set(ids))} unique)")
        self.transmitters_ = ids
        self.rss_ = self._fill(a)
        self.xy_m_ = xy.copy()
        self.floor_ = fl.astype(np.int64)
        self._sq = np.einsum("ij,ij->i", self.rss_, self.rss_)
        return self

    def _check_query(self, rss_rows: ArrayLike) -> FloatArray:
        if self.transmitters_ is None:
            raise NotFittedError("FingerprintMap.predict: call fit first")
        q = _matrix("FingerprintMap.predict", rss_rows)
        if q.shape[1] != len(self.transmitters_):
            raise InputError(f"FingerprintMap.predict: expected {len(self.transmitters_)} columns "
                             f"(the fitted transmitters; see align_columns), got {q.shape[1]}")
        _heard_rows("FingerprintMap.predict", q)
        return q

    def kneighbors(self, rss_rows: ArrayLike, k: int | None = None,
                   centers_m: ArrayLike | None = None, radius_m: float | None = None
                   ) -> tuple[FloatArray, NDArray[np.int64]]:
        """Distances (dB) and map rows of the ``k`` nearest vectors, nearest first: (m, k) each.

        With ``centers_m`` (m, 2) and ``radius_m``, only map vectors measured within ``radius_m``
        of each query's center are candidates (a search around a position prior); where fewer
        than ``k`` are, the rest have an infinite distance."""
        q = self._fill(self._check_query(rss_rows))
        kk = min(self.k if k is None else int(k), len(self.rss_))
        d2 = np.einsum("ij,ij->i", q, q)[:, None] + self._sq[None, :] - 2.0 * (q @ self.rss_.T)
        d2 = np.maximum(d2, 0.0)
        if centers_m is not None and radius_m is not None and np.isfinite(radius_m):
            c = np.asarray(centers_m, dtype=float).reshape(-1, 2)
            far = np.sum((c[:, None, :] - self.xy_m_[None, :, :]) ** 2, axis=2) > radius_m ** 2
            d2 = np.where(far, np.inf, d2)
        if kk < d2.shape[1]:  # the kk smallest, then sorted by (distance, map row)
            part = np.argpartition(d2, kk - 1, axis=1)[:, :kk]
            cand = np.take_along_axis(d2, part, axis=1)
            kth = cand.max(axis=1, keepdims=True)
            if np.any(np.sum(d2 <= kth, axis=1) > kk):  # ties at the k-th distance: map order
                part = np.argsort(d2, axis=1, kind="stable")[:, :kk]
        else:
            part = np.broadcast_to(np.arange(kk), d2.shape).copy()
        order = np.lexsort((part, np.take_along_axis(d2, part, axis=1)), axis=1)
        idx = np.take_along_axis(part, order, axis=1)
        return np.sqrt(np.take_along_axis(d2, idx, axis=1)), idx.astype(np.int64)

    def _combine(self, dist: FloatArray, idx: NDArray[np.int64]) -> tuple[FloatArray,
                                                                          NDArray[np.int64],
                                                                          FloatArray]:
        w = 1.0 / (dist + self.eps_db)  # an infinite distance (outside a search radius) weighs 0
        sw = w.sum(axis=1)
        sw = np.where(sw > 0, sw, np.nan)  # no candidate at all: NaN position
        p = self.xy_m_[idx]  # (m, k, 2)
        xy = np.einsum("mk,mkc->mc", w, p) / sw[:, None]
        spread = np.sqrt(np.einsum("mk,mk->m", w, np.sum((p - xy[:, None, :]) ** 2, axis=2)) / sw)
        floors, code = np.unique(self.floor_, return_inverse=True)
        c = code[idx]  # (m, k)
        score = np.zeros((len(idx), len(floors)))
        np.add.at(score, (np.repeat(np.arange(len(idx)), idx.shape[1]), c.ravel()), w.ravel())
        tied = score >= score.max(axis=1, keepdims=True) * (1.0 - 1e-12)
        first = np.argmax(np.take_along_axis(tied, c, axis=1), axis=1)  # nearest tied neighbour
        return xy, floors[c[np.arange(len(idx)), first]].astype(np.int64), spread

    def predict(self, rss_rows: ArrayLike, k: int | None = None,
                centers_m: ArrayLike | None = None, radius_m: float | None = None
                ) -> tuple[FloatArray, NDArray[np.int64], FloatArray]:
        """Position (m, 2), floor (m,) and spread (m,) of each query row (module docstring).

        ``rss_rows`` (m, T) are aligned with :attr:`transmitters_` (NaN = not heard; every row must
        hear at least one of them). ``k`` overrides the constructor's; ``centers_m`` / ``radius_m``
        restrict the search (:meth:`kneighbors`; a query with no candidate gets a NaN position).
        """
        return self._combine(*self.kneighbors(rss_rows, k, centers_m, radius_m))

    def predict_ks(self, rss_rows: ArrayLike, ks: Sequence[int],
                   centers_m: ArrayLike | None = None, radius_m: float | None = None
                   ) -> dict[int, tuple[FloatArray, NDArray[np.int64], FloatArray]]:
        """:meth:`predict` for several ``k`` from one neighbour search (for choosing ``k``), each
        ``k``'s numbers those of :meth:`predict` with that ``k`` to the last bit: the neighbours
        are ordered by (distance, map row), a total order, so the ``k`` nearest are the first ``k``
        of the largest ``k``'s (taken as contiguous arrays, as :meth:`kneighbors` returns them)."""
        dist, idx = self.kneighbors(rss_rows, max(int(k) for k in ks), centers_m, radius_m)
        return {int(k): self._combine(np.ascontiguousarray(dist[:, :k]),
                                      np.ascontiguousarray(idx[:, :k])) for k in ks}


@dataclass(frozen=True)
class EpochRss:
    """Per-epoch RSS vectors of one session (see :func:`epoch_rss`).

    Attributes
    ----------
    t_s : (n,) float
        Epoch ends, s.
    t_meas_s : (n,) float
        Mean time of the measurements in each vector, s (NaN where none).
    rss_dbm : (n, T) float
        Mean RSS per transmitter in the window, dBm; NaN = not heard.
    transmitters : list of str
        Column ids, ``"<kind>:<id>"``.
    """

    t_s: FloatArray
    t_meas_s: FloatArray
    rss_dbm: FloatArray
    transmitters: list[str]

    @property
    def heard(self) -> NDArray[np.bool_]:
        """(n,) epochs whose vector holds at least one RSS."""
        return np.asarray(np.isfinite(self.rss_dbm).any(axis=1))


def scan_interval_s(scans: WifiScans) -> float | None:
    """Median interval between consecutive distinct measurement times, s (None if < 2)."""
    t = np.unique(scans.t_s)
    return float(np.median(np.diff(t))) if len(t) >= 2 else None


def epoch_rss(wifi: Mapping[str, WifiScans], windows_s: Mapping[str, float], t0_s: float,
              t1_s: float, transmitters: Sequence[str] | None = None,
              epoch_s: float = EPOCH_S) -> EpochRss:
    """Causal per-epoch RSS vectors (module docstring) of the epochs covering ``[t0_s, t1_s]``.

    Parameters
    ----------
    wifi : mapping kind -> WifiScans
        A session's receivers (``session.wifi``: ``"wifi"``, ``"ble"`` for a GetSensorData logfile).
    windows_s : mapping kind -> float
        The receivers to use and the window length of each, s (> 0).
    t0_s, t1_s : float
        The session span (``session.t_start_s``, ``session.t_end_s``).
    transmitters : sequence of str, optional
        The columns, e.g. a fitted map's :attr:`FingerprintMap.transmitters_` (others are dropped,
        unheard ones stay NaN); default: every transmitter heard, sorted.

    Returns
    -------
    EpochRss
    """
    if not windows_s:
        raise InputError("epoch_rss: no receiver kind selected (windows_s is empty)")
    n = n_epochs(t0_s, t1_s, epoch_s)
    t_end = epoch_times(t0_s, n, epoch_s)
    ts, ids, vals, wins = [], [], [], []
    for kind, win in windows_s.items():
        if not float(win) > 0:
            raise InputError(f"epoch_rss: window of {kind!r} must be > 0 s, got {win!r}")
        sc = wifi.get(kind)
        if sc is None or not len(sc):
            continue
        ts.append(sc.t_s)
        ids.append(np.char.add(f"{kind}:", np.asarray(sc.anchor_id, dtype=str)))
        vals.append(sc.rss_dbm)
        wins.append(np.full(len(sc), float(win)))
    cols = sorted(set(np.concatenate(ids).tolist())) if (transmitters is None and ids) else \
        [str(c) for c in (transmitters or [])]
    rss = np.full((n, len(cols)), np.nan)
    t_meas = np.full(n, np.nan)
    if not ids or not cols:
        return EpochRss(t_end, t_meas, rss, cols)
    t = np.concatenate(ts)
    a = np.concatenate(ids)
    v = np.concatenate(vals)
    w = np.concatenate(wins)
    col_of = {c: j for j, c in enumerate(cols)}
    j = np.array([col_of.get(x, -1) for x in a.tolist()], dtype=np.int64)
    keep = j >= 0
    t, j, v, w = t[keep], j[keep], v[keep], w[keep]
    # epoch k holds a measurement at t when t_k - w < t <= t_k, t_k = t0 + (k + 1) epoch_s
    k_first = np.ceil((t - t0_s) / epoch_s - 1.0 - 1e-9).astype(np.int64)
    s = np.zeros((n, len(cols)))
    c = np.zeros((n, len(cols)))
    st = np.zeros(n)
    ct = np.zeros(n)
    for off in range(-1, int(np.ceil(w.max() / epoch_s)) + 2):
        kk = k_first + off
        tk = t0_s + (kk + 1.0) * epoch_s
        ok = (kk >= 0) & (kk < n) & (t <= tk + 1e-9) & (tk - w < t - 1e-9)
        np.add.at(s, (kk[ok], j[ok]), v[ok])
        np.add.at(c, (kk[ok], j[ok]), 1.0)
        np.add.at(st, kk[ok], t[ok])
        np.add.at(ct, kk[ok], 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rss = np.where(c > 0, s / np.maximum(c, 1.0), np.nan)
        t_meas = np.where(ct > 0, st / np.maximum(ct, 1.0), np.nan)
    return EpochRss(t_end, t_meas, rss, cols)


def align_columns(rss: ArrayLike, columns: Sequence[str], to: Sequence[str]) -> FloatArray:
    """Reorder an RSS matrix's columns ``columns`` into ``to`` (NaN for ids it lacks)."""
    a = np.asarray(rss, dtype=float)
    out = np.full((a.shape[0], len(to)), np.nan)
    where = {c: i for i, c in enumerate(columns)}
    for jt, c in enumerate(to):
        i = where.get(c)
        if i is not None:
            out[:, jt] = a[:, i]
    return out
