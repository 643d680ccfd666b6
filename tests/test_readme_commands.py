"""The README's shell blocks, run as written from a fresh clone (issue 16, "Must show").

Every command line of the README's ```sh blocks is executed by bash (``set -e``) in an empty folder
laid out like a fresh clone after ``make``: ``.venv/bin/pocketnav`` runs this source tree, and
``../shared/data`` is the shared data. Documented exceptions:

- ``make demo`` and ``make test``: ``make test`` is the run this test is part of, and ``make demo``
  is ``pocketnav demo --out pocketnav-demo --force`` (tests/test_demo.py runs it, the
  fault-injection suite runs the command);
- ``pocketnav validate --data ../shared/data ...``: a minute over the whole shared data (``make
  validate``); tests/test_validate_cli.py runs the command on a subset;
- ``LOGFILE.txt`` is the README's placeholder for a GetSensorData logfile: the first IPIN 2023
  logfile of the shared data is copied in under that name (the test skips without the data, and
  fails when ``CI`` is set, as every real-data test).
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, data_dir

README = REPO / "README.md"
SKIPPED = (re.compile(r"^make (demo|test)\b"), re.compile(r"\bpocketnav validate\b|\$pn validate\b"))
"""Lines not run (see the module docstring)."""


def _shell_lines() -> list[str]:
    blocks = re.findall(r"```sh\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)
    lines = [ln.strip() for b in blocks for ln in b.splitlines() if ln.strip()]
    assert len(lines) >= 10, "the README's shell blocks changed shape"
    return lines


def _clone(tmp_path: Path) -> Path:
    clone = tmp_path / "pocketnav"
    (clone / ".venv" / "bin").mkdir(parents=True)
    exe = clone / ".venv" / "bin" / "pocketnav"
    exe.write_text(f"#!/bin/sh\nPYTHONPATH={REPO / 'src'} exec {sys.executable} -m pocketnav.cli "
                   '"$@"\n', encoding="utf-8")
    exe.chmod(exe.stat().st_mode | stat.S_IXUSR)
    (tmp_path / "shared").mkdir()
    (tmp_path / "shared" / "data").symlink_to(data_dir("ipin2023").parent, target_is_directory=True)
    logfile = sorted((data_dir("ipin2023") / "logfiles").glob("*.txt"))[0]
    shutil.copy(logfile, clone / "LOGFILE.txt")
    return clone


@pytest.mark.realdata
def test_the_readmes_shell_commands_run_from_a_fresh_clone(tmp_path: Path) -> None:
    lines = _shell_lines()
    run = [ln for ln in lines if not any(p.search(ln) for p in SKIPPED)]
    skipped = [ln for ln in lines if ln not in run]
    assert len(skipped) == 4, skipped  # make demo, make test and the two validate lines
    clone = _clone(tmp_path)
    script = "set -eu\n" + "\n".join(run) + "\n"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(["bash", "-x", "-c", script], cwd=clone, env=env, capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-4000:]
    # what the tour promises to write
    for f in ("sim/path1/meta.json", "model.json", "steps.json", "track.csv", "tc.csv", "pdr.csv",
              "eval/metrics.json", "eval/report.html", "t.csv", "t.geojson"):
        assert (clone / f).is_file(), f
    assert not any(p.name.startswith(".") and ".tmp-" in p.name for p in clone.rglob("*"))
