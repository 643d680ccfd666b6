"""Raw files of the ``rtt_hku`` dataset: discover the walks and read one (no validation).

Dataset: github.com/haiyaoyu/RTT-Indoor-localization-data-set (MIT). Layout used::

    ROOT/raw_data/<scene>/AP_idx_<scene>.csv      ",x,y" rows "APk,x_m,y_m"; 10000,10000 = unused AP
    ROOT/raw_data/<scene>/<circle>/<c><u><k>.csv   cleaned walk of one phone (header starts with
                                                   "M<k> Time Stamp (ms)"): per AP "APk True
                                                   Distance (m)", "APk RTT Distance (m)", "APk RTT
                                                   std (m)", "APk RSS (dBm)", IMU columns, and
                                                   "M<k> Ground Truth" = "[x, y]"
    ROOT/clean_data/dataset_<scene>.csv            long format of the same walks (counted only)

Every scene folder with an ``AP_idx`` file and every circle folder with cleaned walk files is
discovered; a walk is ``<scene>/<circle>/M<k>`` (two phones recorded at once, carried by
different walkers). Rows whose RSS is 0 (or an AP marked unused) mean "not heard" and are
skipped. The raw ``<n>_<n>_<hh>_<mm>_<ss>.csv`` files (RTT_RESULT lists) and the phone-to-phone
``rtt-log`` files are not used.

The registry adapter is :mod:`pocketnav.readers.rtt_hku`; the dataset's checks are in
:mod:`pocketnav.datasets.rtt_hku` (which re-exports these names).
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pocketnav.errors import InputError
from pocketnav.records import Anchors, Trajectory, WifiScans
from pocketnav.session import Session, new_meta

NAME = "rtt_hku"
UNUSED_XY = 10000.0
_HEAD = re.compile(r"^\ufeff?M(\d+) Time Stamp \(ms\)$")
_RSS = re.compile(r"^AP(\d+) RSS \(dBm\)$")


@dataclass(frozen=True)
class WalkInfo:
    """One cleaned walk file: ``walk_id`` = ``<scene>/<circle>/M<k>``."""

    walk_id: str
    scene: str
    circle: str
    device: str
    path: Path
    ap_path: Path


def read_aps(path: str | Path) -> Anchors:
    """``AP_idx_<scene>.csv`` -> Anchors (ids ``AP1``...; unused ``10000,10000`` rows dropped)."""
    path = Path(path)
    try:
        rows = list(csv.reader(path.read_text(encoding="utf-8-sig").splitlines()))
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path) from None
    ids, xs, ys = [], [], []
    for i, row in enumerate(rows[1:], start=2):
        if not row or not row[0].strip():
            continue
        try:
            x, y = float(row[1]), float(row[2])
        except (IndexError, ValueError):
            raise InputError("expected 'APk,x_m,y_m'", path, i) from None
        if x == UNUSED_XY and y == UNUSED_XY:
            continue
        ids.append(row[0].strip())
        xs.append(x)
        ys.append(y)
    if not ids:
        raise InputError("no access point with a position", path)
    return Anchors(np.array(ids), np.array(xs), np.array(ys))


def _header(path: Path) -> list[str]:
    with path.open(encoding="utf-8-sig", newline="") as fh:
        return next(csv.reader(fh), [])


def discover(root: str | Path) -> list[WalkInfo]:
    """Every cleaned walk of every scene under ``root/raw_data``, sorted by id."""
    root = Path(root)
    raw = root / "raw_data"
    if not raw.is_dir():
        raise InputError(f"{NAME}: expected a raw_data folder", root)
    out = []
    for scene_dir in sorted(p for p in raw.iterdir() if p.is_dir()):
        ap = scene_dir / f"AP_idx_{scene_dir.name}.csv"
        if not ap.is_file():
            continue
        for circle in sorted((p for p in scene_dir.iterdir() if p.is_dir()), key=lambda p: p.name):
            for f in sorted(circle.glob("*.csv")):
                h = _header(f)
                m = _HEAD.match(h[0].strip()) if h else None
                if m is None:
                    continue
                dev = f"M{m.group(1)}"
                out.append(WalkInfo(f"{scene_dir.name}/{circle.name}/{dev}", scene_dir.name,
                                    circle.name, dev, f, ap))
    return sorted(out, key=lambda w: w.walk_id)


def load(info: WalkInfo) -> Session:
    """A walk as a Session: anchors, ``wifi["phone"]`` (RSS of each heard AP), exact truth."""
    anchors = read_aps(info.ap_path)
    with info.path.open(encoding="utf-8-sig", newline="") as fh:
        rows = list(csv.reader(fh))
    if len(rows) < 3:
        raise InputError("expected a header and at least two samples", info.path)
    head = [h.strip() for h in rows[0]]
    rss_cols = {f"AP{m.group(1)}": j for j, h in enumerate(head) if (m := _RSS.match(h))}
    gt = [j for j, h in enumerate(head) if h.endswith("Ground Truth")]
    if not rss_cols or not gt:
        raise InputError("expected 'APk RSS (dBm)' and '... Ground Truth' columns", info.path, 1)
    t: list[float] = []
    x: list[float] = []
    y: list[float] = []
    w_t: list[float] = []
    w_sid: list[int] = []
    w_a: list[str] = []
    w_p: list[float] = []
    known = set(anchors.anchor_id.tolist())
    for i, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        try:
            ts = float(row[0]) / 1000.0
            g = row[gt[0]].strip().strip("[]").split(",")
            gx, gy = float(g[0]), float(g[1])
        except (IndexError, ValueError):
            raise InputError("expected a time stamp (ms) and a ground truth '[x, y]'",
                             info.path, i) from None
        if t and ts < t[-1]:
            raise InputError(f"time goes backwards ({ts} s after {t[-1]} s)", info.path, i)
        t.append(ts)
        x.append(gx)
        y.append(gy)
        for ap, j in rss_cols.items():
            try:
                p = float(row[j])
            except (IndexError, ValueError):
                raise InputError(f"{head[j]}: expected a number", info.path, i) from None
            if p < 0 and ap in known:
                w_t.append(ts)
                w_sid.append(i - 2)
                w_a.append(ap)
                w_p.append(p)
    t_a, x_a, y_a = np.array(t), np.array(x), np.array(y)
    keep = np.concatenate([[True], np.diff(t_a) > 0])  # truth needs increasing time
    t_a, x_a, y_a = t_a[keep], x_a[keep], y_a[keep]
    heading = np.arctan2(np.gradient(y_a), np.gradient(x_a))
    truth = Trajectory(t_a, x_a, y_a, "truth", heading_rad=heading)
    wifi = WifiScans(np.array(w_t), np.array(w_sid, dtype=np.int64), np.array(w_a), np.array(w_p),
                     "phone")
    meta = new_meta(name=info.walk_id.replace("/", "-"))
    meta["source"] = {"dataset": NAME, "walk": info.walk_id, "file": str(info.path)}
    return Session(meta=meta, wifi={"phone": wifi}, anchors=anchors, truth=truth, path=info.path)
