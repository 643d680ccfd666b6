"""Line-level parsing of GetSensorData logfiles: split into typed rows, field counts, numbers and
time order, every error naming the file and the 1-based line (used by
:mod:`pocketnav.readers.getsensordata`)."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pocketnav.errors import InputError

READ_TYPES = ("ACCE", "GYRO", "WIFI", "BLE4", "POSI", "PRES", "AHRS")
"""Line types this reader turns into records."""

SKIPPED_TYPES = ("MAGN", "LIGH", "PROX", "HUMI", "TEMP", "GNSS", "SOUN", "BLUE",
                 "RFID", "IMUX", "IMUL", "IMUI")
"""Line types of the format that are counted and skipped (no record holds them)."""

FIELDS = {"ACCE": (7,), "GYRO": (7,), "POSI": (6, 7), "PRES": (5,), "AHRS": (10,)}
"""Accepted field counts, including the type (a final ``;`` is ignored)."""

_TAG = re.compile(r"[A-Z0-9]{4}$")


@dataclass
class _Rows:
    lines: list[int]
    fields: list[Sequence[str]]  # lists as split; tuples in the live store (not GC-tracked)
    memo: dict[tuple[int, ...], np.ndarray] | None = None
    """Rows that only grow (the live tracker's) keep their checked numbers here, so that the
    rows are checked and converted once, not again each time the session is assembled."""


def _split_lines(text: str, path: Path) -> tuple[dict[str, _Rows], dict[str, int], dict[str, str]]:
    """Group the lines by type; return rows per type, counts per type and header key/values."""
    rows: dict[str, _Rows] = {}
    counts: dict[str, int] = {}
    header: dict[str, str] = {}
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s:
            continue
        if s.startswith("%"):
            counts["%"] = counts.get("%", 0) + 1
            body = s[1:].strip()
            if body.startswith("Version ") and "Version" not in header:
                header["Version"] = body[len("Version "):].strip()
            elif ":" in body and len(header) < 64:
                k, _, v = body.partition(":")
                header.setdefault(k.strip(), v.strip())
            continue
        tag = s[:4]
        if len(s) < 5 or s[4] != ";" or not _TAG.match(tag):
            raise InputError(f"expected a GetSensorData line 'TYPE;...' (TYPE = four capital "
                             f"letters/digits) or a '%' comment, found {s[:40]!r}", path, lineno)
        counts[tag] = counts.get(tag, 0) + 1
        if tag in READ_TYPES:
            r = rows.setdefault(tag, _Rows([], []))
            r.lines.append(lineno)
            f = s.split(";")
            if len(f) > 1 and f[-1] == "":
                f.pop()
            r.fields.append(f)
    return rows, counts, header


def _check_nfields(tag: str, rows: _Rows, path: Path) -> None:
    ok = FIELDS[tag]
    done = 0
    if rows.memo is not None:
        done = len(rows.memo.get((), ()))
        rows.memo[()] = np.zeros(len(rows.fields), bool)  # the rows checked (all, on return)
    for ln, f in zip(rows.lines[done:], rows.fields[done:], strict=True):
        n = len(f)
        if n not in ok:
            raise InputError(f"{tag}: expected {ok[0]} ';'-separated fields, found {n}", path, ln)


def _floats(tag: str, rows: _Rows, cols: list[int], names: list[str], path: Path) -> np.ndarray:
    """(n, len(cols)) floats from the given field indices, errors naming line and field."""
    if rows.memo is not None:  # convert only the rows added since the last call
        done = rows.memo.get(tuple(cols))
        n0 = 0 if done is None else len(done)
        if n0 < len(rows.fields) or done is None:
            new = _floats(tag, _Rows(rows.lines[n0:], rows.fields[n0:]), cols, names, path)
            done = new if done is None else np.concatenate([done, new])
            rows.memo[tuple(cols)] = done
        return done.copy()
    data = [[f[c] for c in cols] for f in rows.fields]
    try:
        a = np.array(data, dtype=np.float64).reshape(len(data), len(cols))
    except ValueError:
        a = None
    if a is not None and np.all(np.isfinite(a)):
        return a
    for ln, f in zip(rows.lines, rows.fields, strict=True):
        for c, name in zip(cols, names, strict=True):
            try:
                v = float(f[c])
            except ValueError:
                raise InputError(f"{tag}: field {c + 1} ({name}) expected a number, found "
                                 f"{f[c][:40]!r}", path, ln) from None
            if not np.isfinite(v):
                raise InputError(f"{tag}: field {c + 1} ({name}) expected a finite number, found "
                                 f"{f[c][:40]!r}", path, ln)
    raise InputError(f"{tag}: unparseable numbers", path)  # pragma: no cover


def _monotone(tag: str, t: np.ndarray, lines: list[int], path: Path, what: str) -> None:
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputError(f"{tag}: {what} goes backwards ({t[i]!r} after {t[i - 1]!r}); expected "
                         "lines in time order", path, lines[i])
