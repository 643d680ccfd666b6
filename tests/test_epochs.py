"""The 1 s epoch grid: counts, indices at boundaries, time stamps, distinct anchors per epoch."""

from __future__ import annotations

import numpy as np

from pocketnav.epochs import (
    distinct_anchors_per_epoch,
    epoch_index,
    epoch_times,
    histogram,
    n_epochs,
)
from pocketnav.records import WifiScans


def test_grid_counts_and_time_stamps() -> None:
    assert n_epochs(10.0, 10.0) == 1
    assert n_epochs(10.0, 19.999) == 10 and n_epochs(10.0, 20.0) == 11
    assert n_epochs(0.0, 9.0, epoch_s=2.0) == 5
    np.testing.assert_array_equal(epoch_times(10.0, 3), [11.0, 12.0, 13.0])
    np.testing.assert_array_equal(epoch_times(0.0, 2, 0.5), [0.5, 1.0])


def test_a_boundary_belongs_to_the_later_epoch_even_in_floating_point() -> None:
    t0 = 0.1
    t = t0 + 0.1 * np.arange(1, 30)  # t0 + k * 0.1 is not exact in binary
    k = epoch_index(t, t0, 0.1)
    np.testing.assert_array_equal(k, np.arange(1, 30))
    np.testing.assert_array_equal(epoch_index(np.array([0.0, 0.999, 1.0]), 0.0), [0, 0, 1])


def test_distinct_anchors_pool_the_devices_and_count_each_anchor_once() -> None:
    def scans(rows: list[tuple[float, str]], dev: str) -> WifiScans:
        return WifiScans([r[0] for r in rows], list(range(len(rows))), [r[1] for r in rows],
                         [-60.0] * len(rows), dev)

    phone = scans([(0.2, "a"), (0.4, "a"), (0.6, "b"), (1.5, "a"), (7.0, "z")], "phone")
    watch = scans([(0.3, "b"), (0.9, "c"), (2.5, "c")], "watch")
    c = distinct_anchors_per_epoch([phone, watch], 0.0, 4)
    np.testing.assert_array_equal(c, [3, 1, 1, 0])  # the scan at 7 s is outside the 4 epochs
    np.testing.assert_array_equal(distinct_anchors_per_epoch([phone], 0.0, 4), [2, 1, 0, 0])
    np.testing.assert_array_equal(distinct_anchors_per_epoch([], 0.0, 3), [0, 0, 0])
    assert histogram(c) == [1, 2, 0, 1] and histogram(np.zeros(0, np.int64)) == [0]
