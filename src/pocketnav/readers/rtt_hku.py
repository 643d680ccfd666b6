"""Registry adapter: an ``rtt_hku`` cleaned walk file -> a :class:`Session`.

Wraps the raw loader :func:`pocketnav.readers._rtt_hku_files.load`. A walk file lives in
``raw_data/<scene>/<circle>/`` and its header starts with ``M<k> Time Stamp (ms)``; the access points
come from ``raw_data/<scene>/AP_idx_<scene>.csv`` (two folders up). The session holds the anchors,
``wifi["phone"]`` (RSS of each heard AP) and the continuous ground truth.
"""

from __future__ import annotations

import re
from pathlib import Path

from pocketnav.errors import InputError
from pocketnav.readers import _rtt_hku_files as files
from pocketnav.session import Session

NAME = "rtt_hku"
_HEAD = re.compile(r"^\ufeff?M(\d+) Time Stamp \(ms\)")


def _ap_file(p: Path) -> Path:
    scene = p.parent.parent
    return scene / f"AP_idx_{scene.name}.csv"


def sniff(path: str | Path) -> bool:
    """True for a ``.csv`` whose first header field is ``M<k> Time Stamp (ms)`` with the scene's
    ``AP_idx_<scene>.csv`` two folders up."""
    p = Path(path)
    if not (p.is_file() and p.suffix.lower() == ".csv" and _ap_file(p).is_file()):
        return False
    with p.open("rb") as fh:
        first = fh.readline(256).decode("utf-8", "replace")
    return _HEAD.match(first.split(",", 1)[0].strip()) is not None


def load(path: str | Path) -> Session:
    """Read the walk with the raw loader."""
    p = Path(path)
    with p.open("rb") as fh:
        first = fh.readline(256).decode("utf-8", "replace")
    m = _HEAD.match(first.split(",", 1)[0].strip())
    if m is None:
        raise InputError("expected a header starting with 'M<k> Time Stamp (ms)'", p, 1)
    dev = f"M{m.group(1)}"
    scene, circle = p.parent.parent.name, p.parent.name
    return files.load(files.WalkInfo(f"{scene}/{circle}/{dev}", scene, circle, dev, p, _ap_file(p)))


def _registry_entry():  # noqa: ANN202
    from pocketnav.readers import Reader

    return Reader(NAME, sniff, load, "rtt_hku walk file raw_data/<scene>/<circle>/*.csv "
                                     "(header 'M<k> Time Stamp (ms)')")


READER = _registry_entry()
