"""Compiling ahead (pocketnav.fusion.ahead): the signatures it compiles are the ones a track run
calls, and its child fills numba's cache so that the dispatcher finds them there."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from pocketnav.fusion import ahead

SRC = str(Path(__file__).resolve().parents[2] / "src")


@pytest.fixture(scope="module")
def model_path(replica_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from pocketnav.calibration import calibrate
    from pocketnav.model import save_model
    from pocketnav.session import read_session

    p = tmp_path_factory.mktemp("ahead") / "model.json"
    save_model(calibrate([read_session(replica_dir / "calibration")]), p)
    return p


@pytest.mark.parametrize("method", ["ekf-smart", "ekf-phone", "ekf-smart-hb-rts"])
def test_kernels_of_a_method_are_the_signatures_its_track_calls(
        method: str, replica_dir: Path, model_path: Path, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    from pocketnav.fusion.methods import method_spec
    from pocketnav.pipeline import track_session

    monkeypatch.setenv(ahead.ENV, "0")  # this process compiles (or loads) them itself
    names = ahead.kernels_of(method_spec(method))
    assert names  # every one of these methods has radio and filter kernels after its IMU block
    track_session(replica_dir / "path1", model_path, method, tmp_path / "track.csv")
    table = ahead.kernels()
    for nm in names:
        disp, sig = table[nm]
        assert tuple(sig) in [tuple(s) for s in disp.signatures], (nm, disp.signatures)


def test_no_child_for_the_pdr_alone_nor_when_turned_off(monkeypatch: pytest.MonkeyPatch) -> None:
    from pocketnav.fusion.methods import method_spec

    assert ahead.kernels_of(method_spec("imu")) == []
    monkeypatch.setenv(ahead.ENV, "0")
    assert ahead.start(["gmm"]) is False


def _run(code: str, cache: Path, **env: str) -> str:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                       env={**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": SRC,
                            **env})
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout.strip()


@pytest.mark.skipif(ahead._cores() < 2, reason="compiling ahead needs two cores")
def test_child_fills_the_cache_once(tmp_path: Path) -> None:
    code = ("from pocketnav.fusion import ahead\n"
            "before = ahead.is_cached('gmm')\n"
            "started = ahead.start(['gmm'])\n"
            "ahead.wait()\n"
            "print(before, started, ahead.is_cached('gmm'), ahead.start(['gmm']))")
    # an empty cache: the child compiles it; then it is there and nothing more is started
    assert _run(code, tmp_path / "cache") == "False True True False"
    # a second process finds it: no child
    assert _run(code, tmp_path / "cache") == "True False True False"


@pytest.mark.skipif(ahead._cores() < 2, reason="compiling ahead needs two cores")
def test_a_failed_child_leaves_the_compiling_to_this_process(tmp_path: Path) -> None:
    code = ("from pocketnav.fusion import ahead\n"
            "ahead.CHILD = 'raise SystemExit(3)'\n"
            "started = ahead.start(['gmm'])\n"
            "ahead.wait(['gmm'])\n"
            "print(started, ahead._child is None, ahead.is_cached('gmm'))")
    assert _run(code, tmp_path / "cache") == "True True False"
