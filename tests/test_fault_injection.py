"""Fault injection (issue 16, "Must show"): SIGINT and SIGKILL at seeded random points of
`simulate`, `calibrate`, `evaluate` and `demo` on the small-office scenario.

For each command: a reference run in this process; then a SIGINT at a random point of a fresh run
(exit code 130, "aborted", the output complete or absent and no temporary left), a SIGKILL at a
random point of another (the output complete or absent), and a re-run of the same command, which
must succeed, leave no temporary of the killed run behind and write the reference's bytes. The
points are drawn from one seeded generator (``SEED``), between the interpreter's start-up and
90 % of the command's measured duration; cost: about 4 subprocess runs per command.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pocketnav.cli import main

SEED = 16
SMALL = Path(__file__).resolve().parents[1] / "src" / "pocketnav" / "scenarios" / "small-office.toml"
ENV = {**os.environ, "SOURCE_DATE_EPOCH": "1700000000", "OMP_NUM_THREADS": "1"}
START_S = 0.35
"""Time for the interpreter to reach ``cli.main`` (``python -m pocketnav.cli``, measured 0.15 s)."""


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The small office simulated and calibrated once (the inputs of calibrate and evaluate)."""
    d = tmp_path_factory.mktemp("fault-inputs")
    os.environ["SOURCE_DATE_EPOCH"] = ENV["SOURCE_DATE_EPOCH"]
    try:
        assert main(["simulate", str(SMALL), "--out", str(d / "sim")]) == 0
        assert main(["calibrate", str(d / "sim" / "calibration"), "--out", str(d / "model.json"),
                     "--no-tune-ekf"]) == 0
    finally:
        os.environ.pop("SOURCE_DATE_EPOCH")
    return {"sim": d / "sim", "model": d / "model.json"}


def _args(cmd: str, inputs: dict[str, Path], out: Path) -> list[str]:
    return {
        "simulate": ["simulate", str(SMALL), "--out", str(out), "--force"],
        "calibrate": ["calibrate", str(inputs["sim"] / "calibration"), "--out", str(out),
                      "--no-tune-ekf", "--force"],
        "evaluate": ["evaluate", str(inputs["sim"] / "walk"), "--model", str(inputs["model"]),
                     "--out", str(out), "--no-report", "--force"],
        "demo": ["demo", "--scenario", str(SMALL), "--no-tune", "--quiet", "--out", str(out),
                 "--force"],
    }[cmd]


def _tree(p: Path) -> dict[str, bytes]:
    """Every file below ``p`` (or ``p`` itself) by relative path."""
    if p.is_file():
        return {".": p.read_bytes()}
    return {str(q.relative_to(p)): q.read_bytes() for q in sorted(p.rglob("*")) if q.is_file()}


def _litter(parent: Path) -> list[str]:
    return sorted(str(q.relative_to(parent)) for q in parent.rglob(".*")
                  if ".tmp-" in q.name or ".old" in q.name)


def _interrupt(args: list[str], sig: int, after_s: float) -> tuple[int, str]:
    proc = subprocess.Popen([sys.executable, "-m", "pocketnav.cli", *args], env=ENV,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(after_s)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err


def _complete_or_absent(out: Path, reference: dict[str, bytes], cmd: str) -> None:
    if cmd == "simulate":  # the walks' folders inside --out: all of them or none
        walks = sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) \
            if out.is_dir() else []
        assert walks in ([], ["calibration", "walk"]), walks
        if walks:
            assert _tree(out) == reference
        return
    if out.exists():
        assert _tree(out) == reference, f"{cmd}: a partial output at {out}"


@pytest.mark.parametrize("cmd", ["simulate", "calibrate", "evaluate", "demo"])
def test_interrupt_and_kill_leave_complete_or_no_output(cmd: str, inputs: dict[str, Path],
                                                        tmp_path: Path) -> None:
    rng = np.random.default_rng([SEED, ["simulate", "calibrate", "evaluate", "demo"].index(cmd)])
    ref_out = tmp_path / "ref" / ("model.json" if cmd == "calibrate" else "out")
    os.environ["SOURCE_DATE_EPOCH"] = ENV["SOURCE_DATE_EPOCH"]
    try:
        t0 = time.perf_counter()
        assert main(_args(cmd, inputs, ref_out)) == 0
        took_s = time.perf_counter() - t0
    finally:
        os.environ.pop("SOURCE_DATE_EPOCH")
    reference = _tree(ref_out)

    work = tmp_path / "work"
    work.mkdir()
    out = work / ref_out.name
    args = _args(cmd, inputs, out)
    points = START_S + rng.uniform(0.0, 0.9, 2) * took_s  # where the two signals land, s

    rc, err = _interrupt(args, signal.SIGINT, float(points[0]))
    if rc != 0:  # 0: the run ended before the signal (then its output must be complete)
        assert rc == 130, f"{cmd}: SIGINT after {points[0]:.2f} s gave exit {rc}: {err}"
        assert "aborted" in err and "Traceback" not in err
    _complete_or_absent(out, reference, cmd)
    assert _litter(work) == [], f"{cmd}: SIGINT left {_litter(work)}"

    rc, err = _interrupt(args, signal.SIGKILL, float(points[1]))
    assert rc in (0, -signal.SIGKILL), err
    _complete_or_absent(out, reference, cmd)

    again = subprocess.run([sys.executable, "-m", "pocketnav.cli", *args], env=ENV,
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert _litter(work) == [], f"{cmd}: the re-run left {_litter(work)}"
    assert _tree(out) == reference, f"{cmd}: the re-run's bytes differ from the reference's"
