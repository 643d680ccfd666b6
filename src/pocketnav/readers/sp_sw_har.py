"""Registry adapter: an ``sp_sw_har`` execution file (``sXX_YY_sp.csv``) -> a :class:`Session`.

Wraps the raw loader :func:`pocketnav.readers._sp_sw_har_files.load`. The pocket phone's
accelerometer + gyroscope become ``imu``; the activity labels are kept as contiguous segments in
``meta["activity_segments"]`` (``[label, t_start_s, t_end_s]``) and the pocket placement (from
``executions_info.csv`` in the ``DATA`` folder one level up, when present) in
``meta["placement"]``. The watch's file (``_sw.csv``) is not part of the session (a session holds
one IMU: the phone's).
"""

from __future__ import annotations

import re
from pathlib import Path

from pocketnav.errors import InputError
from pocketnav.readers import _sp_sw_har_files as files
from pocketnav.session import Session, new_meta

NAME = "sp_sw_har"
_FILE = re.compile(r"s\d+_\d+_sp\.csv$")


def sniff(path: str | Path) -> bool:
    """True for a file named ``sXX_YY_sp.csv`` whose header is the dataset's column list."""
    p = Path(path)
    if not (p.is_file() and _FILE.match(p.name)):
        return False
    with p.open("rb") as fh:
        first = fh.readline(512).decode("utf-8", "replace").strip()
    return tuple(h.strip() for h in first.split(",")) == files.COLUMNS


def load(path: str | Path) -> Session:
    """Read the execution with the raw loader and wrap it as a session."""
    p = Path(path)
    eid = p.name[: -len("_sp.csv")]
    info = None
    for root in (p.parent.parent, p.parent.parent.parent):
        try:
            info = next((e for e in files.discover(root) if e.path.resolve() == p.resolve()), None)
        except InputError:
            continue
        if info is not None:
            break
    if info is None:
        info = files.ExecutionInfo(eid, eid.split("_")[0], "unknown", "", "", p)
    ex = files.load(info)
    meta = new_meta(name=eid, source={"format": NAME, "dataset": files.NAME, "file": str(p)})
    meta["placement"] = info.placement
    meta["activity_segments"] = [list(seg) for seg in ex.segments()]
    s = Session(meta=meta, imu=ex.imu, path=p)
    s.repairs = dict(ex.repairs)
    return s


def _registry_entry():  # noqa: ANN202
    from pocketnav.readers import Reader

    return Reader(NAME, sniff, load, "sp_sw_har execution file sXX_YY_sp.csv")


READER = _registry_entry()
