"""Raw files of the ``sp_sw_har`` dataset: discover the executions and read one (no validation).

Dataset: github.com/GeoTecINIT/sp-sw-har-dataset, CC BY 4.0 (Matey-Sanz et al. 2023). Layout::

    ROOT/DATA/executions_info.csv          execution_id, orientation, first_turn, second_turn
    ROOT/DATA/sXX/sXX_YY_sp.csv            x_acc,y_acc,z_acc,x_gyro,y_gyro,z_gyro,timestamp,label

(``ROOT`` may also be the ``DATA`` folder itself). The phone is in a trouser pocket in one of four
placements: ``front``, ``back``, ``front_inv``, ``back_inv``. Time stamps are UNIX ms (converted
to s); accelerometer m/s^2, gyroscope rad/s.

Loader repairs (counted in :attr:`Execution.repairs`): rows whose time stamp repeats the previous
one are dropped (the ms clock gives ties at 100 Hz).

The registry adapter is :mod:`pocketnav.readers.sp_sw_har`; the dataset's checks are in
:mod:`pocketnav.datasets.sp_sw_har` (which re-exports these names).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.records import ImuLog

NAME = "sp_sw_har"
PLACEMENTS = ("front", "back", "front_inv", "back_inv")
LABELS = ("SEATED", "STANDING_UP", "WALKING", "TURNING", "SITTING_DOWN")
COLUMNS = ("x_acc", "y_acc", "z_acc", "x_gyro", "y_gyro", "z_gyro", "timestamp", "label")


@dataclass(frozen=True)
class ExecutionInfo:
    """One execution found on disk.

    Attributes
    ----------
    execution_id : str
        ``sXX_YY``.
    subject : str
    placement : str
        One of :data:`PLACEMENTS`.
    first_turn, second_turn : str
        ``"l"`` or ``"r"``.
    path : Path
        The pocket phone's file (``_sp.csv``).
    """

    execution_id: str
    subject: str
    placement: str
    first_turn: str
    second_turn: str
    path: Path


@dataclass(eq=False)
class Execution:
    """A loaded execution: the phone's IMU log and the activity label of every sample."""

    info: ExecutionInfo
    imu: ImuLog
    labels: NDArray[np.str_]
    repairs: dict[str, int] = field(default_factory=dict)

    def segments(self) -> list[tuple[str, float, float]]:
        """Contiguous label runs as ``(label, t_start_s, t_end_s)`` (end = first sample of the next)."""
        lab = self.labels
        t = self.imu.t_s
        cut = np.flatnonzero(lab[1:] != lab[:-1]) + 1
        starts = np.concatenate([[0], cut])
        ends = np.concatenate([cut, [lab.size - 1]])
        return [(str(lab[s]), float(t[s]), float(t[e])) for s, e in zip(starts, ends, strict=True)]


def _data_folder(root: Path) -> Path:
    root = Path(root)
    for cand in (root / "DATA", root):
        if (cand / "executions_info.csv").is_file():
            return cand
    raise InputError(f"{NAME}: no executions_info.csv under {root} (expected ROOT/DATA/executions_info.csv)")


def discover(root: str | Path) -> list[ExecutionInfo]:
    """Every execution whose pocket-phone file is present, with its placement, sorted by id.

    Raises
    ------
    InputError
        If the folder has no ``executions_info.csv`` or it lacks the expected columns.
    """
    data = _data_folder(Path(root))
    info_path = data / "executions_info.csv"
    with info_path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    need = {"execution_id", "orientation", "first_turn", "second_turn"}
    if not rows or not need <= set(rows[0]):
        raise InputError(f"expected columns {sorted(need)}", info_path, 1)
    meta = {r["execution_id"].strip(): r for r in rows}
    out = []
    for p in sorted(data.glob("s*/s*_*_sp.csv")):
        eid = p.name[: -len("_sp.csv")]
        r = meta.get(eid)
        if r is None:
            continue
        placement = r["orientation"].strip()
        if placement not in PLACEMENTS:
            raise InputError(f"execution {eid}: unknown orientation {placement!r}, expected one of "
                             f"{PLACEMENTS}", info_path)
        out.append(ExecutionInfo(eid, eid.split("_")[0], placement, r["first_turn"].strip(),
                                 r["second_turn"].strip(), p))
    return out


def load(info: ExecutionInfo) -> Execution:
    """Read one execution's pocket-phone file.

    Raises
    ------
    InputError
        Naming the file and line on a malformed row or a time stamp going backwards.
    """
    p = info.path
    with p.open(newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None or tuple(h.strip() for h in header) != COLUMNS:
            raise InputError(f"expected header {','.join(COLUMNS)}, got {header}", p, 1)
        num, lab = [], []
        for i, row in enumerate(reader, start=2):
            if len(row) != len(COLUMNS):
                raise InputError(f"expected {len(COLUMNS)} fields, got {len(row)}", p, i)
            try:
                num.append([float(v) for v in row[:7]])
            except ValueError:
                raise InputError(f"expected numbers in the first 7 fields, got {row[:7]}", p, i) from None
            if row[7] not in LABELS:
                raise InputError(f"unknown label {row[7]!r}, expected one of {LABELS}", p, i)
            lab.append(row[7])
    a = np.asarray(num, dtype=float)
    if a.shape[0] < 2:
        raise InputError("fewer than 2 samples", p)
    t_s = a[:, 6] / 1000.0
    d = np.diff(t_s)
    back = np.flatnonzero(d < 0)
    if back.size:
        raise InputError(f"time stamp goes backwards ({t_s[back[0]]} -> {t_s[back[0] + 1]} s)", p,
                         int(back[0]) + 3)
    keep = np.concatenate([[True], d > 0])
    labels = np.asarray(lab)[keep]
    a = a[keep]
    if not np.all(np.isfinite(a)):
        raise InputError("NaN or inf values", p)
    imu = ImuLog(a[:, 6] / 1000.0, a[:, 0:3], a[:, 3:6], "phone")
    return Execution(info, imu, labels, {"duplicate_t_dropped": int((~keep).sum())})
