"""Raw files of the ``ble_tetam`` dataset: discover the tracks and read one (no validation).

Dataset: github.com/philotuxo/Position-Annotated-BLE-RSSI-Dataset (CC0 1.0). Layout used::

    ROOT/cnf/tetam.dev     "Dongles:{mac: [[x, y, z], color, alias], ...}"  (receivers, m)
                           "Beacons:{mac: [[], color, alias]}"
    ROOT/trk/*.mbd         ts_s, sensorMAC, beaconMAC, RSSI_dBm, x, y, z, R(3x3)   (no header)

Each receiver is an "anchor" and the beacon's RSSI at that receiver is one measurement (device
``"phone"`` in the session).

Loader repairs (counted in ``Session.repairs``): rows are sorted by time; rows with an RSSI outside
[-130, 0] dBm (two rows of ``straight_05`` report +42 and +29) are dropped
(``rssi_out_of_range_rows_dropped``).

The registry adapter is :mod:`pocketnav.readers.ble_tetam`; the dataset's checks are in
:mod:`pocketnav.datasets.ble_tetam` (which re-exports these names).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pocketnav.errors import InputError
from pocketnav.records import Anchors, Trajectory, WifiScans, rss_out_of_range
from pocketnav.session import Session, new_meta

NAME = "ble_tetam"


@dataclass(frozen=True)
class TrackInfo:
    """One track file: ``track_id`` = file stem."""

    track_id: str
    path: Path
    dev_path: Path


def read_devices(path: str | Path) -> tuple[Anchors, dict[str, float], list[str]]:
    """``tetam.dev`` -> (receivers as Anchors keyed by MAC, receiver heights z_m, beacon MACs)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path) from None
    dongles = beacons = None
    for i, line in enumerate(lines, start=1):
        key, _, rest = line.partition(":")
        if key.strip() in ("Dongles", "Beacons"):
            try:
                val = json.loads(rest)
            except json.JSONDecodeError as exc:
                raise InputError(f"{key.strip()}: not a JSON object ({exc.msg})", path, i) from None
            if key.strip() == "Dongles":
                dongles = val
            else:
                beacons = val
    if not dongles:
        raise InputError("expected a 'Dongles:{...}' line with the receivers", path)
    ids, xs, ys, zs = [], [], [], {}
    for mac, v in dongles.items():
        try:
            x, y, z = (float(c) for c in v[0])
        except (TypeError, ValueError, IndexError):
            raise InputError(f"receiver {mac}: expected [[x, y, z], color, alias]", path) from None
        ids.append(mac)
        xs.append(x)
        ys.append(y)
        zs[mac] = z
    return Anchors(np.array(ids), np.array(xs), np.array(ys)), zs, sorted(beacons or {})


def discover(root: str | Path) -> list[TrackInfo]:
    """Every ``trk/*.mbd`` track, sorted by name."""
    root = Path(root)
    dev = root / "cnf" / "tetam.dev"
    if not dev.is_file():
        raise InputError(f"{NAME}: expected cnf/tetam.dev", root)
    return [TrackInfo(p.stem, p, dev) for p in sorted((root / "trk").glob("*.mbd"))]


def load(info: TrackInfo) -> Session:
    """A track as a Session: receivers as anchors, RSSI as ``wifi["phone"]``, beacon truth."""
    anchors, _, beacons = read_devices(info.dev_path)
    rows = []
    with info.path.open(encoding="utf-8") as fh:
        for i, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            f = line.strip().split(",")
            if len(f) < 7:
                raise InputError(f"expected >= 7 fields (ts, sensor, beacon, rssi, x, y, z), "
                                 f"got {len(f)}", info.path, i)
            try:
                rows.append((float(f[0]), f[1], f[2], float(f[3]), float(f[4]), float(f[5]), i))
            except ValueError:
                raise InputError("expected numbers in ts, RSSI, x, y", info.path, i) from None
    if len(rows) < 2:
        raise InputError("expected at least two rows", info.path)
    rows.sort(key=lambda r: (r[0], r[6]))
    t = np.array([r[0] for r in rows])
    sensor = np.array([r[1] for r in rows])
    beacon = np.array([r[2] for r in rows])
    rssi = np.array([r[3] for r in rows])
    x = np.array([r[4] for r in rows])
    y = np.array([r[5] for r in rows])
    if beacons and not np.isin(beacon, beacons).all():
        raise InputError(f"unknown beacon {beacon[~np.isin(beacon, beacons)][0]!r} (tetam.dev "
                         f"lists {beacons})", info.path)
    ok = anchors.index_of(sensor) >= 0
    if not ok.all():
        raise InputError(f"unknown receiver {sensor[~ok][0]!r} (not in tetam.dev)", info.path)
    bad = rss_out_of_range(rssi)
    repairs = {"rssi_out_of_range_rows_dropped": int(bad.sum())} if bad.any() else {}
    wifi = WifiScans(t[~bad], np.arange(int((~bad).sum())), sensor[~bad], rssi[~bad], "phone")
    first = np.concatenate([[True], np.diff(t) > 0])
    tt, xx, yy = t[first], x[first], y[first]
    heading = np.arctan2(np.gradient(yy), np.gradient(xx)) if tt.size > 1 else np.zeros(tt.size)
    truth = Trajectory(tt, xx, yy, "truth", heading_rad=heading)
    meta = new_meta(name=info.track_id)
    meta["source"] = {"dataset": NAME, "track": info.track_id, "file": str(info.path)}
    return Session(meta=meta, wifi={"phone": wifi}, anchors=anchors, truth=truth, path=info.path,
                   repairs=repairs)
