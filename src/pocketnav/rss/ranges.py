"""Ranges per epoch: the product of the RSS block that the tightly-coupled filter takes.

:func:`epoch_ranges` pairs and ranges a session's observations as the WLS method of the same name
does (:func:`pocketnav.rss.fixes.ranged_observations`) and lays them out per epoch in compressed
(CSR) form, :class:`EpochRanges`: the ranges of epoch ``k`` are rows ``offsets[k]:offsets[k + 1]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.epochs import EPOCH_S, epoch_times, n_epochs
from pocketnav.errors import ConfigError, InputError
from pocketnav.rss.fixes import METHODS, WlsConfig, ranged_observations

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class EpochRanges:
    """Ranges per epoch in compressed (CSR) layout on a session's epoch grid.

    Attributes
    ----------
    t_s : (n,) float
        Epoch times (:func:`pocketnav.epochs.epoch_times`), s.
    offsets : (n + 1,) int
        Ranges of epoch ``k`` are rows ``offsets[k]:offsets[k + 1]``.
    anchor_xy_m : (M, 2) float
        Position of each range's anchor, m.
    d_m, sigma_m : (M,) float
        Range and the ranging model's std, m.
    anchor : (M,) int
        Row of the anchor in the session's anchor table.
    case : (M,) int
        Observation case (0 = A, both devices; 1 = B, phone; 2 = C, watch).
    method : str
        The WLS method whose devices and ranging were used (``wls-smart`` / ``wls-phone``).
    notes : list of str
        Why there are no ranges, when there are none.
    n_anchor_table : int or None
        Rows of the session's anchor table (the number of range-bias states); None: unknown
        (``max(anchor) + 1`` is used).
    """

    t_s: FloatArray
    offsets: IntArray
    anchor_xy_m: FloatArray
    d_m: FloatArray
    sigma_m: FloatArray
    anchor: IntArray
    case: IntArray
    method: str
    notes: list[str] = field(default_factory=list)
    n_anchor_table: int | None = None

    def __post_init__(self) -> None:
        n, m = len(self.t_s), len(self.d_m)
        o = self.offsets
        if (o.shape != (n + 1,) or o[0] != 0 or o[-1] != m or np.any(np.diff(o) < 0)
                or self.anchor_xy_m.shape != (m, 2) or self.sigma_m.shape != (m,)):
            raise InputError(f"EpochRanges: inconsistent CSR layout (offsets {o.shape}, {m} ranges, "
                             f"{n} epochs)")
        if self.n_anchor_table is not None and m and int(np.max(self.anchor)) >= self.n_anchor_table:
            raise InputError(f"EpochRanges: anchor index {int(np.max(self.anchor))} outside the "
                             f"anchor table ({self.n_anchor_table} rows)")

    def __len__(self) -> int:
        return len(self.d_m)

    @property
    def n_per_epoch(self) -> IntArray:
        """(n,) ranges per epoch."""
        return np.diff(self.offsets)

    @property
    def n_anchors(self) -> IntArray:
        """(n,) distinct anchors per epoch."""
        ep = np.repeat(np.arange(len(self.t_s)), self.n_per_epoch)
        out = np.zeros(len(self.t_s), dtype=np.int64)
        if len(self.d_m):
            u = np.unique(np.column_stack([ep, self.anchor]), axis=0)
            np.add.at(out, u[:, 0], 1)
        return out

    @classmethod
    def empty(cls, t_s: ArrayLike, method: str, note: str,
              n_anchor_table: int | None = None) -> EpochRanges:
        t = np.asarray(t_s, dtype=float)
        return cls(t, np.zeros(len(t) + 1, dtype=np.int64), np.zeros((0, 2)), np.zeros(0),
                   np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), method,
                   [note], n_anchor_table)


def epoch_ranges(session: Any, model: Any, method: str = "wls-smart",
                 gmm_method: str | None = None, ranged: Any = None) -> EpochRanges:
    """The ranges the tightly-coupled EKF uses on ``session``, per epoch.

    The observations are those of the WLS method ``method`` (:func:`pocketnav.rss.fixes.wls_result`:
    paired per epoch and anchor, rows without a ranging model dropped); each gets its range and std
    from :func:`pocketnav.rss.fixes.estimate_ranges` with that method's ranging (``"wls-smart"``:
    the per-case GMMs, MAP distance and conditional std; ``"wls-phone"``: the phone's path-loss
    model).

    Parameters
    ----------
    session : Session
    model : PositioningModel or None
    method : {"wls-smart", "wls-phone", "wls-phone-gmm", "wls-smart-pl"}
    gmm_method : {"map", "mean"}, optional
        GMM distance estimator (default: the WLS fixes', :class:`pocketnav.rss.fixes.WlsConfig`,
        i.e. the paper's MAP); ``"mean"`` gives the conditional mean ``E[d | r]``, the minimum-
        variance estimate that goes with the conditional std. Ignored by path-loss ranging.
    ranged : pocketnav.rss.fixes.RangedObservations, optional
        The session's ranged observations for ``method`` when already computed (the WLS fixes of
        the same method use them too; :func:`pocketnav.fusion.methods.prepare_inputs` shares them);
        ``gmm_method`` is then the one they were computed with.

    Returns
    -------
    EpochRanges
        On the session's epoch grid; empty (with a note) when there is no model, no anchors table
        or no WiFi from the method's devices.
    """
    if method not in METHODS:
        raise ConfigError(f"epoch_ranges: unknown method {method!r} (expected one of {sorted(METHODS)})")
    devices, ranging = METHODS[method]
    t0 = session.t_start_s
    epoch_s = model.rss.epoch_s if model is not None else EPOCH_S
    t = epoch_times(t0, n_epochs(t0, session.t_end_s, epoch_s), epoch_s)
    if model is None:
        return EpochRanges.empty(t, method, f"{method}: no positioning model: no ranges")
    if session.anchors is None or len(session.anchors) == 0:
        return EpochRanges.empty(t, method, f"{method}: no anchors table in the session: no ranges")
    if not any(d in session.wifi and len(session.wifi[d]) for d in devices) or \
            (devices == ("phone",) and not ("phone" in session.wifi and len(session.wifi["phone"]))):
        return EpochRanges.empty(t, method, f"{method}: no WiFi from {' or '.join(devices)} in the "
                                            "session: no ranges", len(session.anchors))
    if ranged is None:
        ranged = ranged_observations(session, model, method,
                                     WlsConfig() if gmm_method is None else WlsConfig(gmm_method=gmm_method))
    t_w, obs, d, s = ranged.t_s, ranged.obs, ranged.d_m, ranged.sigma_m
    offsets = np.searchsorted(obs.epoch, np.arange(len(t_w) + 1)).astype(np.int64)
    notes = [] if len(d) else [f"{method}: no anchor was heard in any epoch"]
    return EpochRanges(np.asarray(t_w, float), offsets,
                       np.ascontiguousarray(session.anchors.xy_m[obs.anchor], dtype=float),
                       np.ascontiguousarray(d, dtype=float), np.ascontiguousarray(s, dtype=float),
                       obs.anchor.astype(np.int64), obs.case.astype(np.int64), method, notes,
                       len(session.anchors))
