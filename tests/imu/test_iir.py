"""pocketnav.imu.iir: the IMU block's Butterworth filters equal SciPy's to the bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from pocketnav.imu import iir


@pytest.mark.parametrize("btype", ["low", "high"])
def test_butter2_is_scipys_to_the_bit(btype: str) -> None:
    rng = np.random.default_rng(11)
    wns = np.concatenate([rng.uniform(1e-4, 0.999, 2000), 10.0 ** rng.uniform(-5, -1, 500),
                          [0.99, 0.5, 0.1, 0.01]])
    for wn in wns:
        assert np.array_equal(iir.butter2(float(wn), btype),
                              butter(2, float(wn), btype, output="sos")), wn


@pytest.mark.parametrize("shape", [(300,), (257, 3), (40, 1), (1000, 2)])
@pytest.mark.parametrize("padlen", [None, 0, 12, 30])
def test_sosfiltfilt_is_scipys_to_the_bit(shape: tuple[int, ...], padlen: int | None) -> None:
    rng = np.random.default_rng(sum(shape) + (padlen or 0))
    for _ in range(20):
        x = rng.normal(size=shape) * rng.uniform(0.1, 100.0)
        x += np.cumsum(rng.normal(size=shape), axis=0)  # a drift, as the gyro integral has
        sos = iir.butter2(float(rng.uniform(0.002, 0.95)), str(rng.choice(["low", "high"])))
        assert np.array_equal(iir.sosfiltfilt(sos, x, padlen=padlen),
                              sosfiltfilt(sos, x, axis=0, padlen=padlen))


def test_bad_filters_and_short_signals_are_refused() -> None:
    with pytest.raises(ValueError, match="0 < Wn < 1"):
        iir.butter2(1.0)
    with pytest.raises(ValueError, match="btype"):
        iir.butter2(0.5, "band")
    with pytest.raises(ValueError, match="greater than padlen"):
        iir.sosfiltfilt(iir.butter2(0.2), np.zeros(6))
