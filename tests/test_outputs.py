"""The output rule (issue 16): no command deletes or overwrites a file pocketnav did not write, no
output lands on or around an input, a file never becomes a folder, failures and interrupts exit
non-zero with nothing half-written, and write errors name the user's path."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pocketnav.cli import main
from pocketnav.csvio import atomic_dir, remove_stale_temps
from pocketnav.outputs import MARKER, check_output_dir, check_output_file, written_by_pocketnav
from pocketnav.session import write_session

from helpers import small_session


@pytest.fixture()
def session_dir(tmp_path: Path, replica_dir: Path) -> Path:
    """A walking session (the replica's path 3) copied as the user's own input folder."""
    import shutil

    dst = tmp_path / "sessions" / "loop-a"
    shutil.copytree(replica_dir / "path3", dst)
    write_session(small_session(), tmp_path / "sessions" / "loop-b")
    return dst


def _tree(p: Path) -> dict[str, bytes]:
    return {str(q.relative_to(p)): q.read_bytes() for q in sorted(p.rglob("*")) if q.is_file()}


def test_evaluate_never_deletes_a_users_folder(session_dir: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    keep = tmp_path / "keep"
    (keep / "sub").mkdir(parents=True)
    (keep / "important.txt").write_text("precious\n")
    (keep / "sub" / "x.txt").write_text("also\n")
    before = _tree(keep)
    for extra in ([], ["--force"]):
        assert main(["evaluate", str(session_dir), "--out", str(keep), "--no-report", *extra]) == 2
        assert "not written by pocketnav" in capsys.readouterr().err
        assert _tree(keep) == before


def test_a_file_is_never_turned_into_a_folder(session_dir: Path, tmp_path: Path) -> None:
    f = tmp_path / "afile.txt"
    f.write_text("mine\n")
    assert main(["evaluate", str(session_dir), "--out", str(f), "--no-report"]) == 2
    assert f.is_file() and f.read_text() == "mine\n"


def test_outputs_never_land_on_or_around_the_inputs(session_dir: Path) -> None:
    sessions = session_dir.parent
    before = _tree(sessions)
    assert main(["evaluate", str(session_dir), "--out", str(sessions), "--no-report",
                 "--force"]) == 2
    assert main(["evaluate", str(session_dir), "--out", str(session_dir), "--no-report",
                 "--force"]) == 2
    assert main(["track", str(session_dir), "--method", "imu", "--out",
                 str(session_dir / "imu_phone.csv"), "--force"]) == 2
    assert main(["calibrate", str(session_dir), "--out", str(session_dir / "meta.json"),
                 "--force"]) == 2
    assert _tree(sessions) == before


def test_an_earlier_pocketnav_output_is_replaced_only_with_force(session_dir: Path,
                                                                 tmp_path: Path) -> None:
    out = tmp_path / "ev"
    assert main(["evaluate", str(session_dir), "--out", str(out), "--no-report"]) == 0
    assert (out / MARKER).is_file() and written_by_pocketnav(out)
    assert main(["evaluate", str(session_dir), "--out", str(out), "--no-report"]) == 2
    assert main(["evaluate", str(session_dir), "--out", str(out), "--no-report", "--force"]) == 0
    # a track file: an earlier track is replaced, a user's file only with --force
    t = tmp_path / "t.csv"
    assert main(["track", str(session_dir), "--method", "imu", "--out", str(t)]) == 0
    assert main(["track", str(session_dir), "--method", "imu", "--out", str(t)]) == 0
    mine = tmp_path / "mine.csv"
    mine.write_text("a,b\n1,2\n")
    assert main(["track", str(session_dir), "--method", "imu", "--out", str(mine)]) == 2
    assert mine.read_text() == "a,b\n1,2\n"
    assert main(["track", str(session_dir), "--method", "imu", "--out", str(mine), "--force"]) == 0
    assert mine.read_text().startswith("# pocketnav:")


def test_rule_functions_directly(tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    assert check_output_dir(empty) == empty  # an empty folder loses nothing
    assert check_output_dir(tmp_path / "new") == tmp_path / "new"
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "results.json").write_text("{}")
    check_output_dir(tmp_path / "old", force=True, legacy=("results.json",))  # older pocketnav
    with pytest.raises(Exception, match="not written by pocketnav"):
        check_output_dir(tmp_path / "old", force=True)
    with pytest.raises(Exception, match="is a folder"):
        check_output_file(empty)
    model = tmp_path / "m.json"
    model.write_text(json.dumps({"format": "pocketnav-model", "x": 1}, indent=1))
    assert check_output_file(model) == model


def test_write_errors_name_the_users_path(session_dir: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    target = "/proc/pocketnav-cannot-write-here.csv"
    assert main(["track", str(session_dir), "--method", "imu", "--out", target]) == 2
    err = capsys.readouterr().err
    assert target in err and ".tmp-" not in err and "internal error" not in err


def test_a_failed_check_exits_1(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    import pocketnav.validate as v

    doc = {"datasets": {"x": {"status": "error", "error": "boom"}}}
    monkeypatch.setattr(v, "run_validation", lambda *a, **k: doc)
    monkeypatch.setattr(v, "format_summary", lambda d: "x: error")
    assert main(["validate", "--data", str(tmp_path), "--out", str(tmp_path / "r")]) == 1
    doc["datasets"]["x"]["status"] = "ok"
    assert main(["validate", "--data", str(tmp_path), "--out", str(tmp_path / "r")]) == 0


def test_stale_temporaries_of_a_killed_run_are_removed(tmp_path: Path) -> None:
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    (tmp_path / f".out.tmp-{dead}-abc").mkdir()
    (tmp_path / f".out.old-{dead}").mkdir()
    (tmp_path / f".out.tmp-{os.getpid()}-live").mkdir()  # a live run's: kept
    (tmp_path / ".other.tmp-1-x").mkdir()  # another output's: kept
    assert remove_stale_temps(tmp_path / "out") == 2
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == [".other.tmp-1-x", f".out.tmp-{os.getpid()}-live"]
    with atomic_dir(tmp_path / "out") as tmp:
        (tmp / "a.txt").write_text("x")
    assert (tmp_path / "out" / "a.txt").is_file() and (tmp_path / "out" / MARKER).is_file()


def test_ctrl_c_exits_130_and_leaves_nothing_half_written(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    proc = subprocess.Popen([sys.executable, "-m", "pocketnav.cli", "demo", "--out", str(out),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not any(tmp_path.glob(".demo.tmp-*")):
        time.sleep(0.05)  # interrupt once the demo is writing its output
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "aborted" in err
    assert not out.exists() and not list(tmp_path.glob(".demo.*"))


def test_a_method_without_its_model_says_what_to_pass(session_dir: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 16 (item 10): 'ekf-smart' without --model used to say 'wls-smart: no positioning
    model given'."""
    assert main(["track", str(session_dir), "--method", "ekf-smart", "--out",
                 str(session_dir.parent / "t.csv")]) == 2
    err = capsys.readouterr().err
    assert "ekf-smart needs a positioning model: pass --model" in err


def test_a_negative_seed_is_a_usage_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 16 (item 5): --seed -1 ended as an internal error (exit 1) naming a ValueError."""
    for cmd in (["simulate", "replica", "--out", str(tmp_path / "s")],
                ["demo", "--out", str(tmp_path / "d"), "--quiet"]):
        assert main([*cmd, "--seed", "-1"]) == 2
        err = capsys.readouterr().err
        assert "--seed" in err and "internal error" not in err
    assert not (tmp_path / "s").exists() and not (tmp_path / "d").exists()
