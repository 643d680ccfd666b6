"""Raw files of the ``oxford_steps`` dataset: discover the walks and read one (no validation).

Dataset: github.com/Oxford-step-counter/DataSet, CC BY 4.0 (Brajdic & Harle's Oxford step
counter). Layout: any folder below ``ROOT`` holding both files is one walk::

    WALK/accelerometer.csv   ts_ns, accuracy, ax, ay, az      (no header; m/s^2; 200 or 400 Hz)
    WALK/stepcounter.csv     ts_ns, foot1, foot2               (no header; 0/1 foot switches)

Both files share the ``ts_ns`` clock (converted to seconds). Ground truth: each 0 -> 1 transition
of either foot is one step, so counts are steps of both feet.

Loader repairs: accelerometer rows whose time stamp repeats (or goes back from) the previous one
are dropped and counted.

The registry adapter is :mod:`pocketnav.readers.oxford_steps`; the dataset's checks are in
:mod:`pocketnav.datasets.oxford_steps` (which re-exports these names).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.records import ImuLog

NAME = "oxford_steps"


@dataclass(frozen=True)
class WalkInfo:
    """One walk on disk: ``walk_id`` is the folder path relative to the root (``/``-separated)."""

    walk_id: str
    folder: Path


@dataclass(eq=False)
class Walk:
    """A loaded walk: accelerometer-only IMU log and ground-truth step times (both feet)."""

    info: WalkInfo
    imu: ImuLog
    truth_step_t_s: NDArray[np.float64]
    repairs: dict[str, int] = field(default_factory=dict)


def discover(root: str | Path) -> list[WalkInfo]:
    """Every folder under ``root`` holding ``accelerometer.csv`` and ``stepcounter.csv``, sorted."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{NAME}: not a folder: {root}")
    out = []
    for acc in sorted(root.rglob("accelerometer.csv")):
        if (acc.parent / "stepcounter.csv").is_file():
            out.append(WalkInfo(acc.parent.relative_to(root).as_posix(), acc.parent))
    return out


def _read_numeric(path: Path, ncol: int) -> NDArray[np.float64]:
    rows = []
    with path.open(encoding="utf-8") as fh:
        for i, line in enumerate(fh, start=1):
            s = line.strip()
            if not s:
                continue
            parts = s.split(",")
            if len(parts) != ncol:
                raise InputError(f"expected {ncol} comma-separated fields, got {len(parts)}", path, i)
            try:
                rows.append([float(v) for v in parts])
            except ValueError:
                raise InputError(f"expected numbers, got {s!r}", path, i) from None
    if not rows:
        raise InputError("empty file", path)
    a = np.asarray(rows, dtype=float)
    if not np.all(np.isfinite(a)):
        raise InputError("NaN or inf values", path)
    return a


def truth_steps(foot_ts_ns: NDArray[np.float64], foot1: NDArray[np.float64],
                foot2: NDArray[np.float64]) -> NDArray[np.float64]:
    """Ground-truth step times, s: every 0 -> 1 transition of either foot switch, sorted."""
    t = []
    for f in (foot1, foot2):
        up = np.flatnonzero((f[1:] == 1) & (f[:-1] == 0)) + 1
        t.append(foot_ts_ns[up] * 1e-9)
    return np.sort(np.concatenate(t))


def load(info: WalkInfo) -> Walk:
    """Read one walk (accelerometer + foot switches)."""
    acc_p = info.folder / "accelerometer.csv"
    step_p = info.folder / "stepcounter.csv"
    a = _read_numeric(acc_p, 5)
    s = _read_numeric(step_p, 3)
    t = a[:, 0] * 1e-9
    keep = np.concatenate([[True], np.diff(t) > 0])
    # a time stamp going back from its predecessor: drop until time increases again
    run_max = np.maximum.accumulate(t)
    keep &= np.concatenate([[True], t[1:] > run_max[:-1]])
    a = a[keep]
    if not np.all(np.isin(s[:, 1:], (0.0, 1.0))):
        bad = int(np.flatnonzero(~np.all(np.isin(s[:, 1:], (0.0, 1.0)), axis=1))[0]) + 1
        raise InputError("expected foot switch values 0 or 1", step_p, bad)
    imu = ImuLog(a[:, 0] * 1e-9, a[:, 2:5], None, "phone")
    return Walk(info, imu, truth_steps(s[:, 0], s[:, 1], s[:, 2]),
                {"acc_non_increasing_t_dropped": int((~keep).sum())})
