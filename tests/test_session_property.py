"""Property tests of the session reader: faults injected into a VALID session folder reach the
repair and refusal paths of ``docs/format.md``.

Each fault (a NaN/inf value, a duplicate or backward time stamp, a time stamp in ms, a garbage
line, an unknown anchor, CRLF / BOM / blank lines, a truncated file) comes with the outcome the
documented rules predict, computed here from the template's own text (``float()`` on the written
cells, not the reader): either the session reads with exactly the expected rows and the expected
repair counters (``Session.repairs``, what ``pocketnav info`` prints) and unknown anchors, or
``read_session`` raises :class:`~pocketnav.errors.InputError` naming the faulty file and the
1-based line (header = line 1).
"""

from __future__ import annotations

import atexit
import shutil
import string
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pocketnav.errors import InputError, PocketnavError
from pocketnav.session import read_session, write_session

from helpers import small_session

_TEMPLATE = Path(tempfile.mkdtemp(prefix="pn-template-")) / "s"
atexit.register(shutil.rmtree, _TEMPLATE.parent, True)  # made at import: removed at exit
write_session(small_session(duration_s=3.0), _TEMPLATE)
CSV_FILES = ["imu_phone.csv", "wifi_phone.csv", "wifi_watch.csv", "anchors.csv", "landmarks.csv"]
FILES = CSV_FILES + ["meta.json"]
TEXT = {f: (_TEMPLATE / f).read_text(encoding="utf-8") for f in FILES}
HEADER = {f: TEXT[f].splitlines()[0].split(",") for f in CSV_FILES}
ROWS = {f: [ln.split(",") for ln in TEXT[f].splitlines()[1:]] for f in CSV_FILES}
BASE_REPAIRS = {"imu_phone_gaps": 0}
TIMED = ["imu_phone.csv", "wifi_phone.csv", "wifi_watch.csv", "landmarks.csv"]
NUMERIC = {f: [j for j, c in enumerate(HEADER[f]) if c != "anchor_id"] for f in CSV_FILES}
# characters a garbage cell is made of: no comma, no quote, no line break (str.splitlines breaks on
# \x1c-\x1e, \x85, \u2028 ...), no NUL (binary data: refused without a line, tested elsewhere)
SAFE = string.ascii_letters + string.digits + " .-+_:;#/%!?()[]{}<>=*&^$@~|'éµ°"

PROP = settings(max_examples=25, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def test_template_is_clean():
    s = read_session(_TEMPLATE)
    assert s.repairs == BASE_REPAIRS and s.unknown_anchors == {}
    assert len(ROWS["imu_phone.csv"]) == 300 and len(ROWS["wifi_phone.csv"]) >= 4


# ------------------------------------------------------------------------------------ outcomes


@dataclass
class Refused:
    file: str
    line: int | None  # None only for the whole-file rules of docs/format.md (units, too few rows)
    words: str = ""   # a word the message must contain (for the whole-file rules)


@dataclass
class Read:
    rows: dict[str, list[list[str]]]
    repairs: dict[str, int] = field(default_factory=lambda: dict(BASE_REPAIRS))
    unknown: dict[str, int] = field(default_factory=dict)


def _rows() -> dict[str, list[list[str]]]:
    return {f: [list(r) for r in ROWS[f]] for f in CSV_FILES}


def _drop_unknown(out: Read, known: set[str]) -> None:
    """The WiFi rows naming an anchor not in ``known`` are dropped and counted, per device."""
    for f in ("wifi_phone.csv", "wifi_watch.csv"):
        dev = f[5:-4]
        gone = [r for r in out.rows[f] if r[2] not in known]
        if gone:
            out.repairs[f"wifi_{dev}_unknown_anchor_rows_dropped"] = len(gone)
            for r in gone:
                out.unknown[r[2]] = out.unknown.get(r[2], 0) + 1
            out.rows[f] = [r for r in out.rows[f] if r[2] in known]


def _text(header: list[str], rows: list[list[str]]) -> str:
    return "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"


def _dev(f: str) -> str:
    return f[5:-4]


# ------------------------------------------------------------------------------------- faults
# each returns (file, new text, expected outcome)


def fault_bad_value(f: str, r: int, c: int, token: str):
    rows = _rows()
    rows[f][r][c] = token
    text = _text(HEADER[f], rows[f])
    col = HEADER[f][c]
    line = r + 2
    if f == "imu_phone.csv":  # any column: the row is dropped and counted
        out = Read(_rows())
        del out.rows[f][r]
        out.repairs["imu_phone_nan_rows_dropped"] = 1
        return f, text, out
    if f.startswith("wifi_"):
        if col in ("t_s", "scan_id"):
            return f, text, Refused(f, line)
        if col == "anchor_id":  # "nan" is an id like any other, and not in anchors.csv
            out = Read(rows)
            _drop_unknown(out, {r_[0] for r_ in ROWS["anchors.csv"]})
            return f, text, out
        if token.lower() == "nan":  # rss NaN: dropped and counted
            out = Read(_rows())
            del out.rows[f][r]
            out.repairs[f"wifi_{_dev(f)}_nan_rows_dropped"] = 1
            return f, text, out
        return f, text, Refused(f, line)  # rss inf: not dBm
    if f == "anchors.csv":
        if col == "anchor_id":  # the anchor is renamed: the WiFi rows of the old id are unknown
            out = Read(rows)
            _drop_unknown(out, {r_[0] for r_ in rows[f]})
            return f, text, out
        return f, text, Refused(f, line)  # x_m / y_m (a bad floor: refused at its line, the case below)
    return f, text, Refused(f, line)  # landmarks: every column must be finite


def fault_duplicate_line(f: str, r: int):
    rows = _rows()
    rows[f].insert(r + 1, list(rows[f][r]))
    text = _text(HEADER[f], rows[f])
    if f == "imu_phone.csv":
        out = Read(_rows())
        out.repairs["imu_phone_duplicate_t_dropped"] = 1
        return f, text, out
    if f.startswith("wifi_"):
        out = Read(_rows())
        out.repairs[f"wifi_{_dev(f)}_duplicate_rows_dropped"] = 1
        return f, text, out
    return f, text, Refused(f, r + 3)  # a duplicate anchor id / a landmark time not increasing


def fault_duplicate_time(r: int):
    f = "imu_phone.csv"
    rows = _rows()
    rows[f][r][0] = rows[f][r - 1][0]
    out = Read(_rows())
    del out.rows[f][r]
    out.repairs["imu_phone_duplicate_t_dropped"] = 1
    return f, _text(HEADER[f], rows[f]), out


def fault_backward(f: str, r: int, delta: float, column: str = "t_s"):
    rows = _rows()
    c = HEADER[f].index(column)
    if column == "scan_id":
        rows[f][r][c] = str(int(rows[f][r - 1][c]) - 1)
    else:
        rows[f][r][c] = repr(float(rows[f][r - 1][c]) - delta)
    return f, _text(HEADER[f], rows[f]), Refused(f, r + 2)


def fault_ms(r: int | None):
    f = "imu_phone.csv"
    rows = _rows()
    idx = range(len(rows[f])) if r is None else [r]
    for i in idx:
        rows[f][i][0] = repr(float(rows[f][i][0]) * 1000.0)
    text = _text(HEADER[f], rows[f])
    if r is None:
        return f, text, Refused(f, None, "millisecond")
    if r < len(rows[f]) - 1:  # the next sample goes backwards
        return f, text, Refused(f, r + 3)
    out = Read(rows)  # the last sample 1000x later: a gap, kept and counted
    out.repairs["imu_phone_gaps"] = 1
    return f, text, out


def fault_garbage(f: str, pos: int, line: str):
    lines = TEXT[f].splitlines()
    lines.insert(pos + 1, line)
    return f, "\n".join(lines) + "\n", Refused(f, pos + 2)


def fault_unknown_anchor(f: str, r: int, new_id: str):
    rows = _rows()
    rows[f][r][2] = new_id
    text = _text(HEADER[f], rows[f])
    out = Read(rows)
    _drop_unknown(out, {r_[0] for r_ in ROWS["anchors.csv"]})
    assert out.unknown == {new_id: 1}
    return f, text, out


def fault_anchor_removed(r: int):
    f = "anchors.csv"
    rows = _rows()
    del rows[f][r]
    text = _text(HEADER[f], rows[f])
    out = Read(rows)
    _drop_unknown(out, {r_[0] for r_ in rows[f]})
    return f, text, out


def fault_harmless(f: str, how: str, pos: int = 1):
    """CRLF line ends, a UTF-8 BOM, a blank line: the same session, nothing repaired."""
    text = TEXT[f]
    if how == "crlf":
        text = text.replace("\n", "\r\n")
    elif how == "crlf_one_line":
        lines = text.split("\n")
        lines[pos % (len(lines) - 1)] += "\r"
        text = "\n".join(lines)
    elif how == "bom":
        text = "\ufeff" + text
    else:  # blank line in the middle
        lines = text.splitlines()
        lines.insert(1 + pos % len(lines), how)
        text = "\n".join(lines) + "\n"
    return f, text, Read(_rows())


# ------------------------------------------------------------------------------------- checking


def _session_rows(s, f: str) -> dict[str, np.ndarray]:
    if f == "imu_phone.csv":
        a, g = s.imu.acc_b_mps2, s.imu.gyr_b_radps
        return {"t_s": s.imu.t_s, **{f"acc_{ax}_mps2": a[:, k] for k, ax in enumerate("xyz")},
                **{f"gyr_{ax}_radps": g[:, k] for k, ax in enumerate("xyz")}}
    if f.startswith("wifi_"):
        w = s.wifi[_dev(f)]
        return {"t_s": w.t_s, "scan_id": w.scan_id, "anchor_id": w.anchor_id, "rss_dbm": w.rss_dbm}
    if f == "anchors.csv":
        a = s.anchors
        return {"anchor_id": a.anchor_id, "x_m": a.x_m, "y_m": a.y_m, "floor": a.floor}
    lm = s.landmarks
    return {"t_s": lm.t_s, "x_m": lm.x_m, "y_m": lm.y_m}


def _assert_rows(s, f: str, rows: list[list[str]]) -> None:
    got = _session_rows(s, f)
    for j, c in enumerate(HEADER[f]):
        want = [r[j] for r in rows]
        if c == "anchor_id":
            assert got[c].tolist() == want, (f, c)
        else:
            np.testing.assert_array_equal(got[c], np.array([float(v) for v in want]), err_msg=f"{f}:{c}")


def _folder_with(f: str, text: str) -> Path:
    d = Path(tempfile.mkdtemp(prefix="pn-prop-")) / "s"
    shutil.copytree(_TEMPLATE, d)
    (d / f).write_bytes(text.encode("utf-8"))
    return d


def check(fault) -> None:
    f, text, want = fault
    d = _folder_with(f, text)
    try:
        if isinstance(want, Refused):
            with pytest.raises(InputError) as ei:
                read_session(d)
            err = ei.value
            assert err.path == str(d / want.file), str(err)
            assert err.line == want.line, str(err)
            assert want.words in str(err)
            if want.line is not None:
                assert str(err).startswith(f"{d / want.file}:{want.line}: ")
        else:
            s = read_session(d)
            assert s.repairs == want.repairs
            assert s.unknown_anchors == want.unknown
            for g in CSV_FILES:
                _assert_rows(s, g, want.rows[g])
            assert s.meta == read_session(_TEMPLATE).meta
    finally:
        shutil.rmtree(d.parent)


# --------------------------------------------------------------------- every rule, once, by name

RULES = {
    "imu NaN row dropped": lambda: fault_bad_value("imu_phone.csv", 5, 2, "nan"),
    "imu inf row dropped": lambda: fault_bad_value("imu_phone.csv", 299, 0, "inf"),
    "imu duplicate line dropped": lambda: fault_duplicate_line("imu_phone.csv", 10),
    "imu duplicate time dropped": lambda: fault_duplicate_time(50),
    "imu time backwards refused": lambda: fault_backward("imu_phone.csv", 7, 1e-4),
    "imu ms time stamps refused": lambda: fault_ms(None),
    "imu one ms stamp refused": lambda: fault_ms(100),
    "imu last stamp x1000 is a counted gap": lambda: fault_ms(299),
    "imu garbage line refused": lambda: fault_garbage("imu_phone.csv", 20, "1.0,2.0,oops,4,5,6,7"),
    "wifi NaN rss dropped": lambda: fault_bad_value("wifi_phone.csv", 2, 3, "nan"),
    "wifi inf rss refused": lambda: fault_bad_value("wifi_watch.csv", 1, 3, "inf"),
    "wifi NaN time refused": lambda: fault_bad_value("wifi_phone.csv", 1, 0, "nan"),
    "wifi NaN scan_id refused": lambda: fault_bad_value("wifi_phone.csv", 1, 1, "nan"),
    "wifi duplicate row dropped": lambda: fault_duplicate_line("wifi_watch.csv", 3),
    "wifi time backwards refused": lambda: fault_backward("wifi_phone.csv", 4, 0.5),
    "wifi scan_id backwards refused": lambda: fault_backward("wifi_watch.csv", 2, 0, "scan_id"),
    "wifi unknown anchor dropped": lambda: fault_unknown_anchor("wifi_phone.csv", 0, "AP0"),
    "wifi garbage line refused": lambda: fault_garbage("wifi_phone.csv", 3, "x,y"),
    "anchor removed: its rows unknown": lambda: fault_anchor_removed(4),
    "anchor renamed nan: its rows unknown": lambda: fault_bad_value("anchors.csv", 0, 0, "nan"),
    "anchor NaN position refused": lambda: fault_bad_value("anchors.csv", 2, 1, "nan"),
    "anchor duplicate refused": lambda: fault_duplicate_line("anchors.csv", 1),
    "landmark NaN refused": lambda: fault_bad_value("landmarks.csv", 1, 2, "nan"),
    "landmark duplicate refused": lambda: fault_duplicate_line("landmarks.csv", 0),
    "landmark backwards refused": lambda: fault_backward("landmarks.csv", 2, 20.0),
    "CRLF": lambda: fault_harmless("imu_phone.csv", "crlf"),
    "CRLF wifi": lambda: fault_harmless("wifi_watch.csv", "crlf"),
    "CRLF meta": lambda: fault_harmless("meta.json", "crlf"),
    "BOM": lambda: fault_harmless("anchors.csv", "bom"),
    "blank line": lambda: fault_harmless("landmarks.csv", "   ", 2),
}


@pytest.mark.parametrize("rule", list(RULES))
def test_each_documented_rule(rule):
    check(RULES[rule]())


def test_the_rules_reach_every_documented_counter():
    """The table above reaches every repair counter of docs/format.md (the oracle is not empty)."""
    keys = set()
    for make in RULES.values():
        out = make()[2]
        if isinstance(out, Read):
            keys |= {k for k, v in out.repairs.items() if v}
    for want in ("imu_phone_nan_rows_dropped", "imu_phone_duplicate_t_dropped", "imu_phone_gaps",
                 "wifi_phone_nan_rows_dropped", "wifi_watch_duplicate_rows_dropped",
                 "wifi_phone_unknown_anchor_rows_dropped"):
        assert want in keys


# ------------------------------------------------------------------------ the same, drawn at random

_row = st.integers(0, 10**6)
_nonfloat = st.text(SAFE, max_size=8).filter(lambda v: not _parses(v))


def _parses(v: str) -> bool:
    try:
        float(v)
        np.array([v], dtype=np.float64)
    except ValueError:
        return False
    return True


@st.composite
def faults(draw, kind: str):
    if kind == "bad_value":
        f = draw(st.sampled_from(CSV_FILES))
        r = draw(_row) % len(ROWS[f])
        cols = [j for j, c in enumerate(HEADER[f]) if c != "floor"]
        c = draw(st.sampled_from(cols))
        return fault_bad_value(f, r, c, draw(st.sampled_from(["nan", "NaN", "inf", "-inf", "1e999"])))
    if kind == "duplicate":
        f = draw(st.sampled_from(CSV_FILES))
        if f == "imu_phone.csv" and draw(st.booleans()):
            return fault_duplicate_time(1 + draw(_row) % (len(ROWS[f]) - 1))
        return fault_duplicate_line(f, draw(_row) % len(ROWS[f]))
    if kind == "backward":
        f = draw(st.sampled_from(TIMED))
        r = 1 + draw(_row) % (len(ROWS[f]) - 1)
        column = draw(st.sampled_from(["t_s", "scan_id"])) if f.startswith("wifi_") else "t_s"
        return fault_backward(f, r, draw(st.floats(1e-6, 30.0)), column)
    if kind == "ms":
        r = draw(st.one_of(st.none(), st.integers(0, len(ROWS["imu_phone.csv"]) - 1)))
        return fault_ms(r)
    if kind == "garbage":
        f = draw(st.sampled_from(CSV_FILES))
        pos = draw(_row) % (len(ROWS[f]) + 1)
        n = len(HEADER[f])
        if draw(st.booleans()):  # wrong number of fields
            cells = draw(st.lists(st.text(SAFE, max_size=8), min_size=1, max_size=n + 3)
                         .filter(lambda c: len(c) != n and ",".join(c).strip()))
        else:  # the right number, one numeric cell not a number
            cells = list(ROWS[f][draw(_row) % len(ROWS[f])])
            cells[draw(st.sampled_from(NUMERIC[f]))] = draw(_nonfloat)
        return fault_garbage(f, pos, ",".join(cells))
    if kind == "unknown_anchor":
        if draw(st.booleans()):
            return fault_anchor_removed(draw(_row) % len(ROWS["anchors.csv"]))
        f = draw(st.sampled_from(["wifi_phone.csv", "wifi_watch.csv"]))
        new_id = draw(st.text(SAFE.replace(" ", ""), min_size=1, max_size=6)
                      .filter(lambda v: v not in {r[0] for r in ROWS["anchors.csv"]}))
        return fault_unknown_anchor(f, draw(_row) % len(ROWS[f]), new_id)
    f = draw(st.sampled_from(FILES))
    how = draw(st.sampled_from(["crlf", "crlf_one_line", "bom", "", "  ", "\t"]))
    if f == "meta.json" and how != "crlf":  # a BOM in meta.json is refused (see the report)
        how = "crlf"
    return fault_harmless(f, how, draw(_row))


KINDS = ["bad_value", "duplicate", "backward", "ms", "garbage", "unknown_anchor", "harmless"]


@pytest.mark.parametrize("kind", KINDS)
@PROP
@given(data=st.data())
def test_injected_fault_is_repaired_and_counted_or_refused_at_its_line(kind, data):
    check(data.draw(faults(kind)))


# ------------------------------------------------------------------------------------ truncation


def _truncated(f: str, k: int) -> tuple[str, int, str]:
    """The first ``k`` bytes of ``f``: (text, number of complete data rows, the partial last line)."""
    text = TEXT[f][:k]
    complete = text.count("\n")
    return text, max(complete - 1, 0), text.rsplit("\n", 1)[-1] if complete else text


@PROP
@given(f=st.sampled_from(FILES), frac=st.floats(0.0, 1.0, exclude_max=True))
def test_truncated_file_is_refused_or_keeps_every_complete_line(f, frac):
    k = int(len(TEXT[f]) * frac)
    text, n_complete, partial = _truncated(f, k)
    d = _folder_with(f, text)
    try:
        try:
            s = read_session(d)
        except InputError as err:
            assert err.path == str(d / f), str(err)
            if f != "meta.json" and err.line is None:
                # whole-file rules only (too few IMU samples, units; docs/format.md)
                assert "at least 2" in str(err) or "median" in str(err), str(err)
            elif err.line is not None:
                assert 1 <= err.line <= n_complete + 2, str(err)
            return
        if f == "meta.json":
            assert text.strip() == TEXT[f].strip()  # only the final newline may be cut
            return
        got = _session_rows(s, f)
        n = len(next(iter(got.values())))
        # loses at most the partial last line (never a complete one) ...
        assert n_complete <= n <= n_complete + (1 if partial.strip() else 0)
        if n_complete:
            _assert_rows_prefix(got, f, n_complete)
    finally:
        shutil.rmtree(d.parent)


def _assert_rows_prefix(got: dict[str, np.ndarray], f: str, n: int) -> None:
    for j, c in enumerate(HEADER[f]):
        want = [r[j] for r in ROWS[f][:n]]
        if c == "anchor_id":
            assert got[c][:n].tolist() == want
        else:
            np.testing.assert_array_equal(got[c][:n], [float(v) for v in want])


def _cut_inside_last_number(f: str) -> int:
    """The longest prefix of ``f`` whose partial last line still has every field and reads to a
    different value (a write cut short inside the last number)."""
    last = ROWS[f][-1]
    start = len(TEXT[f]) - len(",".join(last)) - 1
    for k in range(len(TEXT[f]) - 2, start, -1):
        cells = TEXT[f][start:k].split(",")
        if len(cells) == len(last) and cells[-1] not in ("", "-") and float(cells[-1]) != float(last[-1]):
            return k
    raise AssertionError(f"no such cut in {f}")  # pragma: no cover


@pytest.mark.parametrize("f", ["imu_phone.csv", "wifi_phone.csv", "wifi_watch.csv"])
def test_cut_inside_the_last_number_is_refused_or_dropped_and_counted(f):
    k = _cut_inside_last_number(f)
    d = _folder_with(f, TEXT[f][:k])
    try:
        try:
            s = read_session(d)
        except InputError as err:
            assert err.path == str(d / f) and err.line == len(ROWS[f]) + 1, str(err)
            return
        n = len(next(iter(_session_rows(s, f).values())))
        assert n == len(ROWS[f]) - 1, "the partial last line was read as a row"
        assert sum(s.repairs.values()) - sum(BASE_REPAIRS.values()) == 1, s.repairs
    finally:
        shutil.rmtree(d.parent)


def test_bad_floor_is_refused_at_its_line():
    check(("anchors.csv", _text(HEADER["anchors.csv"],
                                [r[:3] + (["nan"] if i == 2 else r[3:]) for i, r in enumerate(ROWS["anchors.csv"])]),
           Refused("anchors.csv", 4)))


# ------------------------------------------------------------------------- random bytes (smoke)


@settings(max_examples=20, deadline=None)
@given(name=st.sampled_from(FILES), data=st.binary(max_size=400))
def test_random_bytes_give_only_pocketnav_errors(name: str, data: bytes) -> None:
    d = _folder_with(name, "")
    (d / name).write_bytes(data)
    try:
        read_session(d)
    except PocketnavError as exc:
        assert str(exc)
    finally:
        shutil.rmtree(d.parent)
