"""Raw files of the ``ipin2023`` dataset: the trials' logfiles with the site's beacons and frame.

Layout (Torres-Sospedra et al., IPIN 2023 Track 3, doi:10.5281/zenodo.8362205)::

    ROOT/logfiles/*.txt       GetSensorData logfiles (one trial each; any .txt below ROOT that
                              sniffs as GetSensorData counts)
    ROOT/BLE_Locations.csv    bleID, Lat, Lon, floor of the deployed iBeacons
    ROOT/references.csv       map tie points (pointID, Lat, Lon); point 9999 is the frame origin

Read with :mod:`pocketnav.readers.getsensordata` (see there for clocks, floors, line types). The
dataset's checks are in :mod:`pocketnav.datasets.ipin2023` (which re-exports these names).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pocketnav.errors import InputError
from pocketnav.geo import LocalFrame
from pocketnav.readers.getsensordata import read_getsensordata, sniff
from pocketnav.readers.getsensordata_site import frame_from_tie_points, read_ble_locations
from pocketnav.session import Session

NAME = "ipin2023"


@dataclass(frozen=True)
class TrialInfo:
    """One logfile: ``trial_id`` is its stem."""

    trial_id: str
    path: Path
    root: Path


def discover(root: str | Path) -> list[TrialInfo]:
    """Every GetSensorData logfile under ``root`` (sorted), with the site files of ``root``."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{NAME}: not a folder", root)
    return [TrialInfo(p.stem, p, root) for p in sorted(root.rglob("*.txt"))
            if p.name != "ZZ_README.txt" and sniff(p)]


def site_frame(root: str | Path) -> LocalFrame:
    """The site's floor frame: ``references.csv`` point 9999 (InputError if the file is missing)."""
    p = Path(root) / "references.csv"
    if not p.is_file():
        raise InputError(f"{NAME}: references.csv (site tie points) not found", p)
    return frame_from_tie_points(p)


def load(info: TrialInfo) -> Session:
    """Read one trial in the site frame with the beacon table."""
    locs_p = info.root / "BLE_Locations.csv"
    locs = read_ble_locations(locs_p) if locs_p.is_file() else None
    frame = site_frame(info.root)
    s = read_getsensordata(info.path, frame, locs)
    s.meta["name"] = info.trial_id
    s.meta["ble_locations_local"] = []
    for b in locs or []:
        x, y = frame.to_local(b["lat_deg"], b["lon_deg"])
        s.meta["ble_locations_local"].append({"ble_id": b["ble_id"], "x_m": float(x),
                                              "y_m": float(y), "floor": b["floor"]})
    return s
