"""The GetSensorData line splitter, done a column at a time, against the line-by-line loop it
replaced (below, as it was at ec50562): the same rows, counts, header, key orders and first
error on hand-made edge cases and on seeded random texts; and the collector's state after a
read, good or bad."""

from __future__ import annotations

import gc
from pathlib import Path

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.readers._getsensordata_lines import (
    _TAG,
    READ_TYPES,
    SKIPPED_TYPES,
    _Rows,
    _split_lines,
    gc_paused,
)
from pocketnav.readers.getsensordata import read_getsensordata


def _reference(text, path):
    rows, counts, header = {}, {}, {}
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


def _outcome(fn, text):
    try:
        rows, counts, header = fn(text, Path("x.txt"))
    except InputError as exc:
        return "error", str(exc)
    return ({k: (v.lines, v.fields, v.memo) for k, v in rows.items()}, list(rows), counts,
            list(counts), header, list(header))


CASES = [
    "", "\n\n  \n", "% Version 2.0\nACCE;1;2;3;4;5;6\n",
    "ACCE;1;2;3;4;5;6;\n  GYRO;1;2;3;4;5;6  \n%x: y\n% Version a\n% Version b\n",
    "ACCE;1\nacce;2\n", "ACCE;1\nXYZ\nACC;\n", "ABCD;1\nACCE;1;2\nAB\n",
    "%a:1\nZZZZ;1\n%b:2\nPOSI;;;\n;\n", "ACCE;1\n\x0bACCE;2\u2028WIFI;1;2\r\nBLE4;3",
    "ACCEX\n", "ACCE:1\n", "ACC\u00c9;1\n", "ACCE;\n", ";;;;;\n", "12AB;x\nAHRS;1;2\n",
    "GYRO;1\n%\n% \n%:\n%Version \nMAGN;1\nMAGN;2\nGYRO;2\n",
    "\n".join(f"%k{i}: v{i}" for i in range(70)) + "\nPRES;1;2;3;4\n",
]


@pytest.mark.parametrize("text", CASES)
def test_the_split_is_the_line_by_line_loops(text):
    assert _outcome(_split_lines, text) == _outcome(_reference, text)


def test_seeded_random_texts_split_as_line_by_line():
    rng = np.random.default_rng(20260412)
    tags = list(READ_TYPES + SKIPPED_TYPES) + ["ABCD", "acce", "AC", "%", "", "% Version 1",
                                               "% Phone: X"]
    for _ in range(200):
        lines = []
        for _ in range(int(rng.integers(0, 40))):
            t = tags[int(rng.integers(len(tags)))]
            sep = [";", ";", ";", ":", ""][int(rng.integers(5))]
            body = ";".join(str(int(v)) for v in rng.integers(0, 9, int(rng.integers(0, 5))))
            end = ["", ";", " ", "\t"][int(rng.integers(4))]
            lines.append(f"{' ' * int(rng.integers(0, 2))}{t}{sep}{body}{end}")
        text = "\n".join(lines)
        assert _outcome(_split_lines, text) == _outcome(_reference, text), text


def test_a_read_leaves_the_collector_as_it_found_it(tmp_path):
    good = tmp_path / "good.txt"
    good.write_text("ACCE;0.0;0.0;0.1;0.2;9.8;3\nACCE;0.1;0.1;0.1;0.2;9.8;3\n")
    bad = tmp_path / "bad.txt"
    bad.write_text("ACCE;0.0;0.0;0.1;0.2;9.8;3\nnot a line\n")
    assert gc.isenabled()
    read_getsensordata(good)
    assert gc.isenabled()
    with pytest.raises(InputError, match=r"bad\.txt:2: expected a GetSensorData line"):
        read_getsensordata(bad)
    assert gc.isenabled()
    gc.disable()
    try:
        with gc_paused():
            assert not gc.isenabled()
        assert not gc.isenabled()  # it was off before: it stays off
    finally:
        gc.enable()
