"""Line-level parsing of GetSensorData logfiles: split into typed rows, field counts, numbers and
time order, every error naming the file and the 1-based line (used by
:mod:`pocketnav.readers.getsensordata`)."""

from __future__ import annotations

import gc
import re
from collections import Counter
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from operator import itemgetter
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


@contextmanager
def gc_paused() -> Iterator[None]:
    """The cyclic garbage collector off inside (as it was after): splitting a logfile makes a list
    of strings per line, hundreds of thousands of objects without a cycle among them, which the
    collector would otherwise traverse again and again while they are made (about 45 % of
    :func:`_split_lines`' time on the IPIN logfiles). Reference counting still frees memory."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


_KNOWN_HEADS = frozenset(f"{t};" for t in READ_TYPES + SKIPPED_TYPES)


def _split_lines(text: str, path: Path) -> tuple[dict[str, _Rows], dict[str, int], dict[str, str]]:
    """Group the lines by type; return rows per type, counts per type and header key/values.

    The lines are handled a column at a time (each line's first five characters, the types'
    line numbers, their fields), in comprehensions rather than one statement after another per
    line: the same rows, counts (in order of first appearance), header and first error as
    reading the lines one by one, 3-4x faster on the IPIN logfiles."""
    lines = [line.strip() for line in text.splitlines()]
    heads = [s[:5] for s in lines]
    n_of = Counter(heads)
    order = list(dict.fromkeys(heads))  # the distinct heads in order of first appearance
    bad = [h for h in order if h and h[0] != "%" and h not in _KNOWN_HEADS and (
        len(h) < 5 or h[4] != ";" or not _TAG.match(h[:4]))]
    if bad:
        i = min(heads.index(h) for h in bad)
        raise InputError(f"expected a GetSensorData line 'TYPE;...' (TYPE = four capital "
                         f"letters/digits) or a '%' comment, found {lines[i][:40]!r}", path, i + 1)
    rows: dict[str, _Rows] = {}
    counts: dict[str, int] = {}
    header: dict[str, str] = {}
    for h in order:
        if not h:
            continue
        if h[0] == "%":
            if "%" not in counts:
                counts["%"] = sum(n for g, n in n_of.items() if g[:1] == "%")
            continue
        tag = h[:4]
        counts[tag] = n_of[h]
        if tag in READ_TYPES:
            at = [i for i, g in enumerate(heads) if g == h]
            fields: list[Sequence[str]] = [lines[i].split(";") for i in at]
            for f in fields:
                if len(f) > 1 and f[-1] == "":
                    f.pop()  # type: ignore[attr-defined]  # the lists split() made
            rows[tag] = _Rows([i + 1 for i in at], fields)
    for s in (lines[i] for i, g in enumerate(heads) if g[:1] == "%"):
        body = s[1:].strip()
        if body.startswith("Version ") and "Version" not in header:
            header["Version"] = body[len("Version "):].strip()
        elif ":" in body and len(header) < 64:
            k, _, v = body.partition(":")
            header.setdefault(k.strip(), v.strip())
    return rows, counts, header


def _check_nfields(tag: str, rows: _Rows, path: Path) -> None:
    ok = FIELDS[tag]
    done = 0
    if rows.memo is not None:
        done = len(rows.memo.get((), ()))
        rows.memo[()] = np.zeros(len(rows.fields), bool)  # the rows checked (all, on return)
    if set(map(len, rows.fields[done:])) <= set(ok):
        return  # every count accepted; else the first row with another one raises, below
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
    data = list(map(itemgetter(*cols), rows.fields))  # per row a tuple (one column: a str)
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
        raise InputError(f"{tag}: {what} goes backwards ({float(t[i])!r} after "
                         f"{float(t[i - 1])!r}); expected lines in time order", path, lines[i])
