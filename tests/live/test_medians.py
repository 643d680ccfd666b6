"""The medians of the live venue path, bit for bit numpy's: Walk.pressure_at's windowed median
(the barometric floors and the stair test, batch and live) and the running clock offset's."""

from __future__ import annotations

import numpy as np

from pocketnav.records import Pressure
from pocketnav.session import Session
from pocketnav.venue.walk import PRESSURE_SMOOTH_S, Walk


def _reference(t_p: np.ndarray, p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """One numpy.nanmedian per window (the interpolated value where a window is empty)."""
    out = np.interp(t, t_p, p)
    for i, ti in enumerate(t):
        w = p[(t_p >= ti - 0.5 * PRESSURE_SMOOTH_S) & (t_p < ti + 0.5 * PRESSURE_SMOOTH_S)]
        if len(w):
            out[i] = np.nanmedian(w)
    return out


def test_pressure_at_is_nanmedian_of_each_window():
    rng = np.random.default_rng(14)
    # irregular sampling (gaps: empty windows; bursts: long ones), repeated values, odd and even
    # counts, values whose two middle ones do not average exactly
    t_p = np.cumsum(np.concatenate([rng.exponential(0.04, 300), [2.5],
                                    rng.exponential(0.2, 60)]))
    p = np.round(1013.0 + np.cumsum(rng.normal(0, 0.01, len(t_p))), 3)
    p[50:60] = p[50]
    s = Session()
    s.pressure = Pressure(t_p, p)
    walk = Walk("w", s, np.zeros(0), np.zeros(0), None, {}, None)
    t = np.concatenate([rng.uniform(t_p[0] - 2, t_p[-1] + 2, 2000), t_p,
                        t_p + 0.5 * PRESSURE_SMOOTH_S, t_p - 0.5 * PRESSURE_SMOOTH_S])
    got = walk.pressure_at(t)
    want = _reference(t_p, p, t)
    assert got is not None
    counts = np.searchsorted(t_p, t + 0.5) - np.searchsorted(t_p, t - 0.5)
    assert (counts == 0).any() and (counts % 2 == 0).any() and (counts % 2 == 1).any()
    assert got.tobytes() == want.tobytes()


def test_running_offset_median_is_numpy_median():
    """The running clock offset's median of counts (venue_live) is numpy.median of the values."""
    from pocketnav.live.venue_live import _median_of_counts

    rng = np.random.default_rng(21)
    for n in (1, 2, 3, 10, 11, 500, 501):
        vals = np.round(-9609.06 + rng.integers(-40, 40, n) * 1e-3, 4)
        keys, counts = np.unique(vals, return_counts=True)
        got = _median_of_counts(keys.tolist(), counts.tolist(), n)
        assert repr(got) == repr(float(np.median(vals))), n
