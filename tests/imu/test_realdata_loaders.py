"""Dataset loaders of the IMU block on small hand-made excerpts: layout discovery and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pocketnav.datasets import oxford_steps, sp_sw_har
from pocketnav.errors import InputError


def _oxford_walk(folder: Path, acc_rows: list[str], step_rows: list[str]) -> None:
    folder.mkdir(parents=True)
    (folder / "accelerometer.csv").write_text("\n".join(acc_rows) + "\n")
    (folder / "stepcounter.csv").write_text("\n".join(step_rows) + "\n")


def test_oxford_discovers_nested_walks_and_counts_both_feet(tmp_path: Path) -> None:
    acc = [f"{1_000_000_000 + k * 5_000_000},3,0.1,9.8,0.2" for k in range(50)]
    acc.insert(10, acc[9])  # a repeated time stamp: dropped and counted
    steps = ["1000000000,0,0", "1100000000,1,0", "1200000000,1,1", "1300000000,0,1",
             "1400000000,1,0", "1500000000,0,0"]
    _oxford_walk(tmp_path / "a" / "walk1", acc, steps)
    _oxford_walk(tmp_path / "b" / "walk2", acc, steps)
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "accelerometer.csv").write_text(acc[0] + "\n")  # no stepcounter: not a walk
    walks = oxford_steps.discover(tmp_path)
    assert [w.walk_id for w in walks] == ["a/walk1", "b/walk2"]
    w = oxford_steps.load(walks[0])
    assert w.repairs["acc_non_increasing_t_dropped"] == 1 and len(w.imu) == 50
    # 0->1 transitions: foot1 at 1.1 and 1.4 s, foot2 at 1.2 s
    np.testing.assert_allclose(w.truth_step_t_s, [1.1, 1.2, 1.4])
    assert not w.imu.has_gyro


def test_oxford_bad_rows_name_the_file_and_line(tmp_path: Path) -> None:
    _oxford_walk(tmp_path / "w", ["1000,3,0.1,9.8,0.2", "2000,3,0.1,x,0.2"], ["1000,0,0"])
    with pytest.raises(InputError, match=r"accelerometer.csv:2"):
        oxford_steps.load(oxford_steps.discover(tmp_path)[0])
    _oxford_walk(tmp_path / "v", ["1000,3,0.1,9.8,0.2", "2000,3,0.1,9.8,0.2"], ["1000,0,2"])
    with pytest.raises(InputError, match=r"stepcounter.csv:1"):
        oxford_steps.load(oxford_steps.WalkInfo("v", tmp_path / "v"))
    with pytest.raises(InputError, match="not a folder"):
        oxford_steps.discover(tmp_path / "nope")


HEADER = "x_acc,y_acc,z_acc,x_gyro,y_gyro,z_gyro,timestamp,label"


def _sp_root(tmp_path: Path, rows: list[str]) -> Path:
    data = tmp_path / "DATA"
    (data / "s01").mkdir(parents=True)
    (data / "executions_info.csv").write_text(
        "execution_id,orientation,first_turn,second_turn\ns01_01,back_inv,l,r\ns01_02,front,r,r\n")
    (data / "s01" / "s01_01_sp.csv").write_text(HEADER + "\n" + "\n".join(rows) + "\n")
    return tmp_path


def test_sp_sw_har_discovery_labels_and_segments(tmp_path: Path) -> None:
    rows = [f"0.1,9.8,0.2,0.0,0.0,0.0,{1000 + 10 * k},{'SEATED' if k < 5 else 'WALKING'}" for k in range(10)]
    rows.insert(3, rows[2])  # ms clock tie: dropped
    root = _sp_root(tmp_path, rows)
    ex = sp_sw_har.discover(root)
    assert [(e.execution_id, e.placement, e.first_turn) for e in ex] == [("s01_01", "back_inv", "l")]
    e = sp_sw_har.load(ex[0])
    assert e.repairs["duplicate_t_dropped"] == 1 and len(e.imu) == 10
    assert [s[0] for s in e.segments()] == ["SEATED", "WALKING"]
    assert sp_sw_har.discover(root / "DATA")[0].path == ex[0].path


def test_sp_sw_har_bad_input(tmp_path: Path) -> None:
    root = _sp_root(tmp_path, ["0.1,9.8,0.2,0.0,0.0,0.0,1000,SEATED", "0.1,9.8,0.2,0.0,0.0,0.0,1010,JUMPING"])
    with pytest.raises(InputError, match=r"s01_01_sp.csv:3.*JUMPING"):
        sp_sw_har.load(sp_sw_har.discover(root)[0])
    with pytest.raises(InputError, match="executions_info"):
        sp_sw_har.discover(tmp_path / "elsewhere")
