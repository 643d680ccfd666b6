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


def _gone(pid: int) -> bool:
    """Whether process ``pid`` has ended (gone, or a zombie nobody reaped yet)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except (FileNotFoundError, ProcessLookupError):
        return True


@pytest.mark.skipif(ahead._cores() < 2 or not Path("/proc/self/stat").exists(),
                    reason="compiling ahead needs two cores; the test reads /proc")
def test_the_child_ends_when_its_parent_is_killed(tmp_path: Path) -> None:
    """A parent killed with SIGKILL cannot terminate its child at exit: the child sees it is
    orphaned and ends instead of compiling on (an empty cache: the four loops take seconds),
    whether it was still starting or already compiling when the parent died."""
    import signal
    import time

    code = ("import time\n"
            "from pocketnav.fusion import ahead\n"
            "assert ahead.start(['loop0', 'loop1', 'loop2', 'loop3'])\n"
            "print(ahead._child.pid, flush=True)\n"
            "time.sleep(600)\n")
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
                                   "PYTHONPATH": SRC, ahead.ENV: "1"})
    assert parent.stdout is not None
    child = int(parent.stdout.readline())
    assert not _gone(child)  # compiling (the parent may be gone before the child's first line)
    parent.send_signal(signal.SIGKILL)
    parent.wait(timeout=30)
    t0 = time.monotonic()
    while not _gone(child) and time.monotonic() - t0 < 20.0:
        time.sleep(0.1)
    assert _gone(child), "the orphaned child is still compiling"
    assert time.monotonic() - t0 < 5.0
