"""The batch output folder: per-recording folders with a checked manifest, attempts, the table.

``OUT/<recording>/manifest.json`` is written last, inside the recording's atomic folder: the task
key (a hash of everything the recording's result depends on: the recording, the model or venue
file's hash, the methods, the evaluation, the pocketnav version) and the SHA-256 of every file of
the folder. A recording is complete when its manifest has the same task key and every file it
lists exists with that hash; only then is it not run again. ``OUT/.batch/attempts/<recording>``
gets one line per start of the recording's task (``<run id>``), which is how re-runs and retries
of dead workers are counted.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

from pocketnav import __version__
from pocketnav.csvio import file_sha256

__all__ = ["MANIFEST", "COLUMNS", "task_key", "write_manifest", "is_complete",
           "note_attempt", "attempts", "format_rows", "ROWS"]

MANIFEST = "manifest.json"
ROWS = "rows.json"

COLUMNS = ("recording", "walk", "method", "status", "rmse_m", "p90_m", "p75_m", "mean_m",
           "median_m", "ce95_m", "max_m", "n", "fix_share", "cep50_m", "cep95_m", "floor_hit",
           "error", "file", "line")
"""The merged table's columns (``table.csv``): one row per recording x walk x method, or one
error row per failed recording (``status`` = ``error``, with ``error``, ``file`` and ``line``)."""


def task_key(parts: dict[str, Any]) -> str:
    """The hash of a recording's task (module docstring)."""
    return hashlib.sha256(json.dumps({**parts, "pocketnav": __version__}, sort_keys=True,
                                     default=str).encode()).hexdigest()


def write_manifest(folder: Path, key: str) -> None:
    """Hash every file under ``folder`` into its manifest (call last, before the folder moves)."""
    files = {str(p.relative_to(folder)): file_sha256(p) for p in sorted(folder.rglob("*"))
             if p.is_file() and p.name != MANIFEST}
    (folder / MANIFEST).write_text(json.dumps({"task": key, "files": files}, indent=1) + "\n",
                                   encoding="utf-8")


def is_complete(folder: Path, key: str) -> bool:
    """Whether ``folder`` holds a finished result of the task ``key`` (hashes checked)."""
    try:
        man = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
        if man.get("task") != key or ROWS not in man.get("files", {}):
            return False
        return all((folder / f).is_file() and file_sha256(folder / f) == h
                   for f, h in man["files"].items())
    except (OSError, ValueError, AttributeError):
        return False


def note_attempt(out: Path, name: str, run_id: str) -> None:
    d = out / ".batch" / "attempts"
    d.mkdir(parents=True, exist_ok=True)
    fd = os.open(d / name, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    try:
        os.write(fd, f"{run_id}\n".encode())
    finally:
        os.close(fd)


def attempts(out: Path, name: str, run_id: str) -> int:
    """How many times the recording's task started in the run ``run_id``."""
    try:
        lines = (out / ".batch" / "attempts" / name).read_text(encoding="utf-8").split()
    except OSError:
        return 0
    return sum(1 for x in lines if x == run_id)


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, float):
        return repr(v)
    s = str(v)
    return '"' + s.replace('"', '""') + '"' if any(c in s for c in ',"\n') else s


def format_rows(rows: list[dict[str, Any]]) -> str:
    """The rows as CSV text with :data:`COLUMNS` (floats in full: ``repr``)."""
    lines = [",".join(COLUMNS)]
    lines += [",".join(_cell(r.get(c)) for c in COLUMNS) for r in rows]
    return "\n".join(lines) + "\n"
