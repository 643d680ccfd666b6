"""The CLI: --version, info (text and JSON), exit codes and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from pocketnav import __version__
from pocketnav.cli import main
from pocketnav.epochs import distinct_anchors_per_epoch
from pocketnav.info import summarize
from pocketnav.records import WifiScans
from pocketnav.session import write_session

from helpers import small_session, walk_with_stretch


def test_version(capsys) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"pocketnav {__version__}"


def test_info_json_schema(tmp_path: Path, capsys) -> None:
    folder = write_session(small_session(), tmp_path / "s")
    assert main(["info", str(folder), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("duration_s", "imu", "wifi", "anchors_per_epoch"):
        assert key in out
    assert set(out["imu"]) >= {"n", "rate_hz", "jitter_s", "gaps"}
    for dev in ("phone", "watch"):
        assert set(out["wifi"][dev]) >= {"scans", "measurements"}
    for g in ("phone", "combined"):
        h = out["anchors_per_epoch"][g]["hist"]
        assert sum(h) == out["anchors_per_epoch"]["n_epochs"]
        share = sum(h[3:]) / sum(h)
        assert abs(out["anchors_per_epoch"][g]["ge3_share"] - share) < 1e-12
    assert out["imu"]["n"] == 2000
    assert 95 < out["imu"]["rate_hz"] < 105
    assert 0.0003 < out["imu"]["jitter_s"] < 0.0008
    # combined can only hear more
    assert out["anchors_per_epoch"]["combined"]["ge3_share"] >= out["anchors_per_epoch"]["phone"]["ge3_share"]


def test_info_text(tmp_path: Path, capsys) -> None:
    folder = write_session(small_session(), tmp_path / "s")
    assert main(["info", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "phone+watch" in out and "Hz mean" in out


def test_info_names_a_change_between_hand_and_pocket(tmp_path: Path, capsys) -> None:
    """A hand-held walk with a pocket from 40 to 80 s (imu.carry.carry_changes): the text names
    each stretch, the JSON has them under placement.changes; a walk in one hand has none."""
    import dataclasses

    imu, _ = walk_with_stretch(1.6, 40.0, 80.0)
    s = dataclasses.replace(small_session(), imu=imu)
    t0 = float(s.landmarks.t_s[0])  # the windows start at the first landmark, as a venue walk's
    folder = write_session(s, tmp_path / "s")
    assert main(["info", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "placement changes" in out
    assert f"{t0 + 40:.1f}-{t0 + 80:.1f} s: pocket (40 s of walking)" in out
    assert main(["info", str(folder), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)["placement"]["changes"]
    assert [c["placement"] for c in got] == ["hand", "pocket", "hand"]
    one, _ = walk_with_stretch(0.3, 40.0, 80.0)
    folder = write_session(dataclasses.replace(small_session(), imu=one), tmp_path / "one")
    assert main(["info", str(folder), "--json"]) == 0
    assert "changes" not in json.loads(capsys.readouterr().out)["placement"]


def test_bad_input_exit_2_one_line(tmp_path: Path) -> None:
    folder = write_session(small_session(), tmp_path / "s")
    (folder / "imu_phone.csv").write_text("t_s,acc_x_mps2,acc_y_mps2,acc_z_mps2\n0,1,2\n")
    r = subprocess.run([sys.executable, "-m", "pocketnav.cli", "info", str(folder)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "imu_phone.csv:2" in r.stderr
    assert "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "pocketnav.cli", "--debug", "info", str(folder)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" in r.stderr


def test_anchor_counts_pool_devices() -> None:
    p = WifiScans([0.1, 0.1, 1.2], [0, 0, 1], ["a", "b", "a"], [-50, -60, -55], "phone")
    w = WifiScans([0.6, 0.6, 1.5], [0, 0, 1], ["b", "c", "d"], [-50, -60, -55], "watch")
    assert distinct_anchors_per_epoch([p], 0.0, 3).tolist() == [2, 1, 0]
    assert distinct_anchors_per_epoch([p, w], 0.0, 3).tolist() == [3, 2, 0]


def test_summary_counts_measurements(tmp_path: Path) -> None:
    s = small_session()
    out = summarize(s)
    assert out["wifi"]["phone"]["measurements"] == len(s.wifi["phone"])
    assert out["wifi"]["watch"]["scans"] == len(np.unique(s.wifi["watch"].scan_id))


def test_epoch_boundaries_survive_float_rounding() -> None:
    from pocketnav.epochs import epoch_index

    t0 = 0.2
    k = np.arange(1000)
    assert np.array_equal(epoch_index(t0 + k * 1.0, t0), k)
    assert np.array_equal(epoch_index(k + 0.2, 0.2), k)


def test_outputs_are_not_private(tmp_path: Path) -> None:
    import os
    import stat

    from pocketnav.csvio import atomic_write_text

    atomic_write_text(tmp_path / "a.txt", "x")
    folder = write_session(small_session(), tmp_path / "s")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o666 & ~umask
    assert stat.S_IMODE(folder.stat().st_mode) == 0o777 & ~umask
