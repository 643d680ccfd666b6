"""Registry adapter: a ``ble_tetam`` track file (``trk/*.mbd``) -> a :class:`Session`.

Wraps the raw loader :func:`pocketnav.readers._ble_tetam_files.load`. A track file has no
header; each line is ``ts_s, sensorMAC, beaconMAC, RSSI, x, y, z, R(3x3)`` (16 comma-separated
fields); the receivers come from ``cnf/tetam.dev`` one folder up from ``trk/``. The session holds
the receivers as anchors, the RSSI as ``wifi["phone"]`` and the beacon's ground truth.
"""

from __future__ import annotations

from pathlib import Path

from pocketnav.readers import _ble_tetam_files as files
from pocketnav.session import Session

NAME = "ble_tetam"
N_FIELDS = 16


def _dev_file(p: Path) -> Path:
    return p.parent.parent / "cnf" / "tetam.dev"


def sniff(path: str | Path) -> bool:
    """True for a ``.mbd`` file with ``cnf/tetam.dev`` next to its folder whose first line has the
    track's 16 comma-separated fields."""
    p = Path(path)
    if not (p.is_file() and p.suffix == ".mbd" and _dev_file(p).is_file()):
        return False
    with p.open("rb") as fh:
        first = fh.readline(1024).decode("utf-8", "replace").strip()
    return len(first.split(",")) == N_FIELDS


def load(path: str | Path) -> Session:
    """Read the track with the raw loader."""
    p = Path(path)
    return files.load(files.TrackInfo(p.stem, p, _dev_file(p)))


def _registry_entry():  # noqa: ANN202
    from pocketnav.readers import Reader

    return Reader(NAME, sniff, load, "ble_tetam track trk/*.mbd with cnf/tetam.dev")


READER = _registry_entry()
