"""A session read without its exact truth (issue 11, the warm ``track``): ``track`` never opens a
session folder's ``truth/`` files, ``evaluate`` still does, and either read checks the logs' time
bases once."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import pocketnav.readers as registry
import pocketnav.session as session_mod
from pocketnav.cli import main
from pocketnav.errors import InputError
from pocketnav.readers import Reader, load_session, register, unregister
from pocketnav.records import Landmarks, Steps, Trajectory
from pocketnav.session import Session, read_session, write_session

from helpers import small_session

SMALL = Path(__file__).resolve().parents[1] / "src" / "pocketnav" / "scenarios" / "small-office.toml"

_OPENED: list[Path] | None = None
"""The files opened while :func:`opened` records (None: not recording)."""


def _audit(event: str, args: tuple[Any, ...]) -> None:
    # every open of a file by path (builtins.open, io.open, os.open, numpy's readers) raises the
    # "open" audit event: what the process reads, whichever function reads it
    if event == "open" and _OPENED is not None and isinstance(args[0], str | bytes | os.PathLike):
        _OPENED.append(Path(os.fsdecode(args[0])).resolve())


sys.addaudithook(_audit)  # an audit hook cannot be removed: it records only inside opened()


@contextlib.contextmanager
def opened() -> Iterator[list[Path]]:
    """The files (resolved paths) the process opens inside the ``with`` block."""
    global _OPENED
    _OPENED = seen = []
    try:
        yield seen
    finally:
        _OPENED = None


def _with_truth(tmp_path: Path) -> Path:
    s = small_session()
    n = len(s.imu)
    s.truth = Trajectory(s.imu.t_s, np.linspace(0, 10, n), np.zeros(n), "truth",
                         heading_rad=np.zeros(n))
    s.truth_steps = Steps([1.0, 2.0], [0.7, 0.71])
    return write_session(s, tmp_path / "s")


def _truth_files(folder: Path) -> set[Path]:
    return {(folder / "truth" / f).resolve() for f in ("pose.csv", "steps.csv")}


def _same_but_truth(a: Session, b: Session) -> None:
    assert a.meta == b.meta and a.repairs == b.repairs and a.path == b.path
    assert a.unknown_anchors == b.unknown_anchors
    assert np.array_equal(a.imu.t_s, b.imu.t_s) and np.array_equal(a.imu.acc_b_mps2, b.imu.acc_b_mps2)
    assert np.array_equal(a.imu.gyr_b_radps, b.imu.gyr_b_radps)
    assert set(a.wifi) == set(b.wifi)
    for dev in a.wifi:
        assert np.array_equal(a.wifi[dev].rss_dbm, b.wifi[dev].rss_dbm)
        assert np.array_equal(a.wifi[dev].anchor_id, b.wifi[dev].anchor_id)
    assert np.array_equal(a.anchors.x_m, b.anchors.x_m)
    assert np.array_equal(a.landmarks.t_s, b.landmarks.t_s)


@pytest.mark.parametrize("read", [read_session, load_session], ids=["read_session", "load_session"])
def test_a_read_without_truth_never_opens_the_truth_files(tmp_path: Path, read) -> None:
    folder = _with_truth(tmp_path)
    with opened() as seen:
        full = read(folder)
    assert _truth_files(folder) <= set(seen)  # the recorder sees what the reader opens
    assert full.truth is not None and len(full.truth) == len(full.imu)
    assert full.truth_steps is not None and len(full.truth_steps) == 2
    with opened() as seen:
        bare = read(folder, truth=False)
    assert (folder / "imu_phone.csv").resolve() in seen
    assert not _truth_files(folder) & set(seen)
    assert bare.truth is None and bare.truth_steps is None
    _same_but_truth(bare, full)


def test_a_broken_truth_file_fails_only_the_reads_that_want_it(tmp_path: Path) -> None:
    folder = _with_truth(tmp_path)
    (folder / "truth" / "pose.csv").write_text("t_s,x_m\n1,2\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"pose\.csv.*missing column"):
        read_session(folder)
    assert read_session(folder, truth=False).truth is None
    assert load_session(folder, truth=False).imu is not None


def test_a_reader_without_a_truthless_read_has_its_truth_dropped(tmp_path: Path) -> None:
    """``load_session(..., truth=False)`` gives a session without truth whichever reader read it;
    the reader's own ``load`` is called when it has no ``load_without_truth``."""
    folder = _with_truth(tmp_path)
    p = tmp_path / "walk.mine"
    p.write_text("mine", encoding="utf-8")
    register(Reader("mine", lambda q: Path(q).suffix == ".mine", lambda q: read_session(folder),
                    "my format"))
    try:
        assert load_session(p).truth is not None
        s = load_session(p, truth=False)
    finally:
        unregister("mine")
    assert s.truth is None and s.truth_steps is None and s.imu is not None


def test_the_time_base_check_runs_once_per_read(tmp_path: Path, monkeypatch) -> None:
    calls: list[str | None] = []
    check = session_mod.check_time_bases

    def counted(s: Session) -> None:
        calls.append(s.name)
        check(s)

    monkeypatch.setattr(session_mod, "check_time_bases", counted)
    monkeypatch.setattr(registry, "check_time_bases", counted)
    folder = _with_truth(tmp_path)
    for read in (read_session, load_session):
        for truth in (True, False):
            calls.clear()
            read(folder, truth=truth)
            assert calls == ["small"], (read.__name__, truth)
    # ... and still runs on a session folder read through the registry: presses in ms are refused
    s = read_session(folder)
    lm = s.landmarks
    s.landmarks = Landmarks(lm.t_s * 1000.0, lm.x_m, lm.y_m)
    bad = write_session(s, tmp_path / "ms")
    with pytest.raises(InputError, match="do not share one clock: landmarks"):
        load_session(bad, truth=False)


@pytest.fixture(scope="module")
def office(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The small office simulated (its walk has ``truth/``) and calibrated without tuning."""
    d = tmp_path_factory.mktemp("office")
    assert main(["simulate", str(SMALL), "--out", str(d / "sim")]) == 0
    assert main(["calibrate", str(d / "sim" / "calibration"), "--out", str(d / "model.json"),
                 "--no-tune-ekf"]) == 0
    return {"walk": d / "sim" / "walk", "model": d / "model.json"}


def test_track_never_opens_the_truth_and_evaluate_does(office: dict[str, Path],
                                                       tmp_path: Path) -> None:
    from pocketnav.pipeline import track_session

    walk, model = office["walk"], office["model"]
    pose = (walk / "truth" / "pose.csv").resolve()
    out = tmp_path / "track.csv"
    with opened() as seen:
        assert main(["track", str(walk), "--model", str(model), "--out", str(out)]) == 0
    assert (walk / "imu_phone.csv").resolve() in seen
    assert not _truth_files(walk) & set(seen)
    # the track does not depend on the truth: the same bytes as from a session read with it
    with_truth = tmp_path / "with-truth.csv"
    track_session(walk, model, "ekf-smart", with_truth, load=read_session)
    assert out.read_bytes() == with_truth.read_bytes()
    with opened() as seen:
        assert main(["evaluate", str(walk), "--model", str(model), "--out", str(tmp_path / "ev"),
                     "--no-report"]) == 0
    assert pose in seen
    metrics = json.loads((tmp_path / "ev" / "metrics.json").read_text(encoding="utf-8"))
    assert set(metrics["methods_vs_truth"]) >= {"ekf-smart"} and "reference_vs_truth" in metrics


def test_track_of_a_walk_with_a_broken_truth_file_works(office: dict[str, Path], tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    walk = shutil.copytree(office["walk"], tmp_path / "walk")
    (walk / "truth" / "pose.csv").write_text("not a table\n", encoding="utf-8")
    out = tmp_path / "t.csv"
    assert main(["track", str(walk), "--model", str(office["model"]), "--out", str(out)]) == 0
    assert out.read_text(encoding="utf-8").count("\n") > 10
    capsys.readouterr()
    assert main(["evaluate", str(walk), "--model", str(office["model"]), "--out",
                 str(tmp_path / "ev"), "--no-report"]) != 0  # evaluate reads it, and says so
    assert str(walk / "truth" / "pose.csv") in capsys.readouterr().err


def test_a_venue_recording_is_read_without_its_truth(tmp_path: Path) -> None:
    """``venue build``, ``track --venue``, ``ipin-eval`` and the batch's venue tasks read a session
    folder through :func:`pocketnav.venue.io.read_recording`, and no venue step uses the truth:
    its files are not opened."""
    from pocketnav.venue.io import read_recording

    folder = _with_truth(tmp_path)
    with opened() as seen:
        s = read_recording(folder, None, None)
    assert (folder / "imu_phone.csv").resolve() in seen
    assert not _truth_files(folder) & set(seen)
    assert s.truth is None and s.truth_steps is None
