"""Per-epoch observations: pairing the phone's and the watch's RSS of one anchor into cases A/B/C.

The paper (Correa et al. 2016, Sec. 2.3) distinguishes three cases per anchor and epoch:

- Case A: the phone and the watch both heard the anchor at quasi-simultaneous times,
  observation ``(P_phone, P_watch)``;
- Case B: only the phone heard it, ``(P_phone,)``;
- Case C: only the watch heard it, ``(P_watch,)``.

Rules applied here (epoch ``k`` covers ``[t0 + k, t0 + k + 1)`` s, see :mod:`pocketnav.epochs`):

1. **Several measurements of one anchor by one device in one epoch** (two scans fell into the
   same second) are merged into one: the RSS is the mean of the dBm values, its time the mean of
   their times, and ``n_phone`` / ``n_watch`` count how many were merged. Averaging in dBm keeps
   the model's Gaussian-in-dB noise assumption and the calibration uses the very same rule, so
   the fitted models describe exactly the observations they are applied to.
2. **Case A** when both devices have a (merged) measurement of the anchor in the epoch and
   ``|t_phone - t_watch| <= window_s``. Default ``window_s = 1.0`` s (= the epoch): both devices
   scan about once a second unsynchronised, so their offsets are spread over [0, 1) s; at walking
   speed (<= 1.5 m/s) the receiver moves at most ~1.5 m in that time, well below the ranging error
   of a single RSS (sigma ~4-8 dB, i.e. ~40-90 % of the distance), while the spatially correlated
   shadowing (decorrelation distance of a few metres) stays common to both. A smaller window turns
   pairs into separate B and C observations.
3. Both heard it but further apart than the window: one Case B and one Case C observation.
4. Measurements before the first or after the last epoch, or of anchors absent from the anchor
   table, are dropped (the session reader already drops and counts unknown anchors).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pocketnav.epochs import EPOCH_S, epoch_index
from pocketnav.errors import ConfigError
from pocketnav.records import Anchors, WifiScans

CASE_A, CASE_B, CASE_C = 0, 1, 2
CASES = ("A", "B", "C")
"""Case names by code: A = phone + watch, B = phone only, C = watch only."""

DEFAULT_WINDOW_S = 1.0
"""Default quasi-simultaneous window, s (see module docstring, rule 2)."""


@dataclass(frozen=True, eq=False)
class Observations:
    """One row per (epoch, anchor, case) observation.

    Attributes
    ----------
    epoch : (M,) int
        Epoch index.
    anchor : (M,) int
        Row of the anchor in the anchor table.
    case : (M,) int
        ``CASE_A`` (0), ``CASE_B`` (1) or ``CASE_C`` (2).
    t_s : (M,) float
        Time of the observation (mean of the devices' times for Case A), s.
    rss_phone_dbm, rss_watch_dbm : (M,) float
        Merged RSS per device, dBm; NaN where that device is not part of the observation.
    n_phone, n_watch : (M,) int
        Number of raw measurements merged into each value.
    """

    epoch: NDArray[np.int64]
    anchor: NDArray[np.int64]
    case: NDArray[np.int64]
    t_s: NDArray[np.float64]
    rss_phone_dbm: NDArray[np.float64]
    rss_watch_dbm: NDArray[np.float64]
    n_phone: NDArray[np.int64]
    n_watch: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.epoch)

    def select(self, mask: NDArray[np.bool_]) -> Observations:
        """Rows where ``mask`` is true."""
        return Observations(*(getattr(self, f)[mask] for f in self.__dataclass_fields__))

    def counts(self) -> dict[str, int]:
        return {name: int(np.sum(self.case == c)) for c, name in enumerate(CASES)}


def _merge(
    scans: WifiScans, anchors: Anchors, t0_s: float, n: int, epoch_s: float
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Merge one device's rows per (epoch, anchor): key, mean time, mean RSS, count."""
    if len(scans) == 0:
        z = np.zeros(0)
        return z.astype(np.int64), z, z, z.astype(np.int64)
    k = epoch_index(scans.t_s, t0_s, epoch_s)
    a = anchors.index_of(scans.anchor_id)
    ok = (k >= 0) & (k < n) & (a >= 0)
    key = k[ok] * len(anchors) + a[ok]
    u, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    t = np.bincount(inv, weights=scans.t_s[ok], minlength=u.size) / cnt
    p = np.bincount(inv, weights=scans.rss_dbm[ok], minlength=u.size) / cnt
    return u.astype(np.int64), t, p, cnt.astype(np.int64)


def pair_observations(
    wifi: Mapping[str, WifiScans],
    anchors: Anchors,
    t0_s: float,
    n: int,
    window_s: float = DEFAULT_WINDOW_S,
    epoch_s: float = EPOCH_S,
    devices: tuple[str, ...] = ("phone", "watch"),
    pair: bool = True,
) -> Observations:
    """Build the per-epoch Case A/B/C observations of a session (rules in the module docstring).

    Parameters
    ----------
    wifi : mapping device -> WifiScans
        ``"phone"`` and/or ``"watch"``; other devices are ignored.
    anchors : Anchors
        The anchor table (defines the anchor indices).
    t0_s : float
        Session start, s.
    n : int
        Number of epochs.
    window_s : float
        Quasi-simultaneous window, s (>= 0).
    epoch_s : float
        Epoch length, s.
    devices : tuple of str
        Which devices to use: ``("phone",)`` gives Case B only, ``("phone", "watch")`` all cases.
    pair : bool
        False: never form Case A; every device's measurement stays its own Case B / C observation
        (for ranging each receiver with its own path-loss model).

    Returns
    -------
    Observations
        Sorted by epoch, then anchor, then case.
    """
    if not (np.isfinite(window_s) and window_s >= 0):
        raise ConfigError(f"pairing window_s must be >= 0 s, got {window_s!r}")
    unknown = set(devices) - {"phone", "watch"}
    if unknown:
        raise ConfigError(f"pairing devices must be 'phone' and/or 'watch', got {sorted(unknown)}")
    empty = WifiScans.empty()
    ph = wifi.get("phone", empty) if "phone" in devices else empty
    wa = wifi.get("watch", empty) if "watch" in devices else empty
    kp, tp, pp, cp = _merge(ph, anchors, t0_s, n, epoch_s)
    kw, tw, pw, cw = _merge(wa, anchors, t0_s, n, epoch_s)
    both, ip, iw = np.intersect1d(kp, kw, assume_unique=True, return_indices=True)
    close = np.abs(tp[ip] - tw[iw]) <= window_s if pair else np.zeros(both.size, bool)
    ipa, iwa = ip[close], iw[close]
    only_p = np.ones(kp.size, bool)
    only_p[ipa] = False
    only_w = np.ones(kw.size, bool)
    only_w[iwa] = False
    key = np.concatenate([kp[ipa], kp[only_p], kw[only_w]])
    case = np.concatenate([np.full(ipa.size, CASE_A), np.full(only_p.sum(), CASE_B),
                           np.full(only_w.sum(), CASE_C)]).astype(np.int64)
    t = np.concatenate([0.5 * (tp[ipa] + tw[iwa]), tp[only_p], tw[only_w]])
    rp = np.concatenate([pp[ipa], pp[only_p], np.full(only_w.sum(), np.nan)])
    rw = np.concatenate([pw[iwa], np.full(only_p.sum(), np.nan), pw[only_w]])
    np_ = np.concatenate([cp[ipa], cp[only_p], np.zeros(only_w.sum(), np.int64)])
    nw_ = np.concatenate([cw[iwa], np.zeros(only_p.sum(), np.int64), cw[only_w]])
    order = np.lexsort((case, key))
    n_anchor = max(len(anchors), 1)
    key = key[order]
    return Observations(
        epoch=(key // n_anchor).astype(np.int64),
        anchor=(key % n_anchor).astype(np.int64),
        case=case[order],
        t_s=t[order],
        rss_phone_dbm=rp[order],
        rss_watch_dbm=rw[order],
        n_phone=np_[order].astype(np.int64),
        n_watch=nw_[order].astype(np.int64),
    )
