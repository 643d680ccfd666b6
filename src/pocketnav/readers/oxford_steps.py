"""Registry adapter: an ``oxford_steps`` walk folder -> a :class:`Session`.

Wraps the raw loader :func:`pocketnav.readers._oxford_steps_files.load`. A walk folder holds
``accelerometer.csv`` and ``stepcounter.csv`` (no header lines). The session gets the
accelerometer-only ``imu`` and the foot-switch steps as ``truth_steps`` (times of every 0 -> 1
transition of either foot; the step length is unknown, so ``step_len_m`` is NaN); no radio, no
landmarks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pocketnav.readers import _oxford_steps_files as files
from pocketnav.records import Steps
from pocketnav.session import Session, new_meta

NAME = "oxford_steps"


def sniff(path: str | Path) -> bool:
    """True for a folder holding both ``accelerometer.csv`` and ``stepcounter.csv``."""
    p = Path(path)
    return p.is_dir() and (p / "accelerometer.csv").is_file() and (p / "stepcounter.csv").is_file()


def load(path: str | Path) -> Session:
    """Read the walk with the raw loader and wrap it as a session."""
    p = Path(path)
    walk = files.load(files.WalkInfo(p.name, p))
    t = np.asarray(walk.truth_step_t_s, dtype=float)
    meta = new_meta(name=p.name, source={"format": NAME, "dataset": files.NAME, "folder": str(p),
                                         "truth_steps": "foot-switch 0->1 transitions, both feet; "
                                                        "step_len_m unknown (NaN)"})
    s = Session(meta=meta, imu=walk.imu, truth_steps=Steps(t, np.full(t.shape, np.nan)), path=p)
    s.repairs = dict(walk.repairs)
    return s


def _registry_entry():  # noqa: ANN202
    from pocketnav.readers import Reader

    return Reader(NAME, sniff, load, "oxford_steps walk folder: accelerometer.csv + stepcounter.csv")


READER = _registry_entry()
