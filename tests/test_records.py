"""Records validate themselves, copy their inputs and never mutate the caller's arrays."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.frames import wrap_angle
from pocketnav.records import Anchors, ImuLog, Landmarks, Trajectory, WifiScans


def test_imu_copies_and_freezes() -> None:
    t = np.arange(5) * 0.01
    acc = np.zeros((5, 3))
    imu = ImuLog(t, acc)
    acc[0, 0] = 99.0
    assert imu.acc_b_mps2[0, 0] == 0.0
    with pytest.raises(ValueError):
        imu.acc_b_mps2[0, 0] = 1.0
    assert not imu.has_gyro


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"t_s": [0.0, 0.0, 0.2]}, "strictly increasing"),
        ({"acc_b_mps2": np.zeros((3, 2))}, r"shape \(N, 3\)"),
        ({"acc_b_mps2": np.full((3, 3), np.nan)}, "NaN"),
        ({"gyr_b_radps": np.zeros((2, 3))}, "length 2"),
    ],
)
def test_imu_rejects(kwargs: dict, match: str) -> None:
    base = {"t_s": [0.0, 0.1, 0.2], "acc_b_mps2": np.zeros((3, 3))}
    base.update(kwargs)
    with pytest.raises(InputError, match=match):
        ImuLog(**base)


def test_wifi_and_anchor_checks() -> None:
    with pytest.raises(InputError, match=r"dBm in \[-130, 0\]"):
        WifiScans([0.0], [0], ["a"], [10.0])
    with pytest.raises(InputError, match="non-decreasing"):
        WifiScans([1.0, 0.5], [0, 1], ["a", "b"], [-50.0, -60.0])
    with pytest.raises(InputError, match="duplicate id"):
        Anchors(["a", "a"], [0, 1], [0, 1])
    a = Anchors(["b", "a", "c"], [0, 1, 2], [0, 0, 0])
    assert a.index_of(["a", "zz", "c"]).tolist() == [1, -1, 2]
    assert WifiScans.empty("watch").n_scans == 0
    with pytest.raises(InputError, match="out of range"):
        WifiScans([0.0], [1e300], ["a"], [-50.0])


def test_trajectory_allows_nan_rows_and_checks_cov() -> None:
    tr = Trajectory([0, 1, 2], [0, np.nan, 2], [0, np.nan, 2], "wls-phone")
    assert tr.has_fix.tolist() == [True, False, True]
    with pytest.raises(InputError, match="cov_m2"):
        Trajectory([0, 1], [0, 1], [0, 1], cov_m2=np.zeros((2, 3, 3)))
    with pytest.raises(InputError, match="clash"):
        Trajectory([0, 1], [0, 1], [0, 1], v_mps=[1, 1], extra={"v_mps": [1.0, 2.0]})
    with pytest.raises(InputError, match="strictly increasing"):
        Landmarks([0, 0], [0, 1], [0, 1])


def test_wrap_angle() -> None:
    a = np.array([0.0, np.pi, -np.pi, 3 * np.pi, -3 * np.pi / 2, 7.0])
    w = wrap_angle(a)
    assert np.all(w <= np.pi) and np.all(w > -np.pi)
    assert np.allclose(np.cos(w), np.cos(a)) and np.allclose(np.sin(w), np.sin(a))
    assert wrap_angle(-np.pi) == np.pi
    assert isinstance(wrap_angle(0.5), float)


def test_the_rss_range_is_one_definition_used_by_every_reader() -> None:
    """[-130, 0] dBm: the records, the session folder, the GetSensorData reader, the live records and
    the fingerprint map all refuse what :func:`pocketnav.records.rss_out_of_range` marks."""
    import numpy as np
    import pytest

    from pocketnav.errors import InputError
    from pocketnav.live.records import check_record
    from pocketnav.records import RSS_RANGE_DBM, RSS_RANGE_TEXT, WifiScans, rss_out_of_range
    from pocketnav.rss.fingerprint import FingerprintMap

    assert RSS_RANGE_DBM == (-130.0, 0.0) and RSS_RANGE_TEXT == "[-130, 0]"
    v = np.array([-130.5, -130.0, -60.0, 0.0, 0.5, np.nan])
    assert rss_out_of_range(v).tolist() == [True, False, False, False, True, False]
    for bad in (-130.5, 0.5):
        with pytest.raises(InputError, match=r"\[-130, 0\]"):
            WifiScans(np.zeros(1), np.zeros(1, dtype=np.int64), np.array(["a"]), np.array([bad]))
        with pytest.raises(InputError, match=r"outside \[-130, 0\]"):
            check_record({"type": "rss", "t_s": 1.0, "receiver": "phone", "scan": 0,
                          "anchor": "a", "rss_dbm": bad}, "r")
        with pytest.raises(InputError, match=r"\[-130, 0\]"):
            FingerprintMap(missing_dbm=bad)
    for ok in RSS_RANGE_DBM:
        WifiScans(np.zeros(1), np.zeros(1, dtype=np.int64), np.array(["a"]), np.array([ok]))
