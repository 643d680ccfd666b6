"""What the live tracker is fed: GetSensorData lines or typed JSON records, checked one by one
as they arrive, held in a bounded reorder window, released in time order.

Two input forms (a session uses one of them; :class:`InputForm`):

``lines``
    GetSensorData text lines (``ACCE;AppTs;...``), exactly as a logfile holds them; the JSON
    form of a line is ``{"type": "ACCE", "fields": [AppTs, SensorTs, ...]}`` (the line's fields
    after the type, numbers or strings). Every line is checked on arrival with the reader's own
    rules and messages (:mod:`pocketnav.readers._getsensordata_lines`: the type tag, the field
    count, the numbers: :func:`pocketnav.readers._getsensordata_stream.arrival_numbers`, which
    converts each line once; the numbers travel with the line, :data:`Line`; every other rule
    on a line's own values: :func:`~pocketnav.readers._getsensordata_stream.arrival_values`),
    and so is the time order the reader asks within a type (:func:`check_order`): a batch with
    a line the reader would refuse is refused whole, naming the line, and nothing of it is kept
    (the session is assembled from the released lines by the reader itself,
    :func:`pocketnav.readers.getsensordata.session_from_rows`, which must not meet a line it
    refuses: the live session would be stuck on it). What the reader repairs (repeated time
    stamps, repeated rows of a scan) it repairs and counts as in a file. A line's time is its
    AppTs (field 2). ``%`` header lines are taken at once. Line types the reader skips are
    counted (the service's ``skipped_lines``).
``records``
    Typed records, the session-folder form (:mod:`pocketnav.session`):

    - ``{"type": "imu", "t_s", "acc_mps2": [3], "gyr_radps": [3]}`` (``gyr_radps`` optional,
      all or none);
    - ``{"type": "rss", "t_s", "receiver": "phone", "scan": int, "anchor": str, "rss_dbm"}``
      (any receiver name; the rows of one scan share ``scan``);
    - ``{"type": "landmark", "t_s", "x_m", "y_m"}``;
    - ``{"type": "pressure", "t_s", "hpa"}`` and ``{"type": "yaw", "t_s", "yaw_rad"}``.

Reorder window (:class:`ReorderBuffer`): records may arrive out of order by up to
``reorder_s`` seconds (default :data:`REORDER_S`). The horizon is the newest time seen minus
``reorder_s``; records older than the horizon are released, in time order (arrival order among
equal times), and are final. A record older than the horizon when it arrives cannot be placed
any more: it is rejected and counted (``rejected_late``).
"""

from __future__ import annotations

import bisect
import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.errors import InputError
from pocketnav.readers._getsensordata_lines import READ_TYPES, _split_lines
from pocketnav.readers._getsensordata_stream import arrival_numbers, arrival_values
from pocketnav.records import (
    RSS_RANGE_DBM,
    RSS_RANGE_TEXT,
    Anchors,
    ImuLog,
    Landmarks,
    Orientation,
    Pressure,
    WifiScans,
)
from pocketnav.session import Session

REORDER_S = 2.0
"""Default reorder window, s."""

TYPED = ("imu", "rss", "landmark", "pressure", "yaw")

@dataclass
class InputForm:
    """Which form a session is fed in (fixed by its first record)."""

    name: str | None = None

    def take(self, form: str, where: str) -> None:
        if self.name is None:
            self.name = form
        elif self.name != form:
            raise InputError(f"{where}: this session is fed {self.name}, not {form} (one form "
                             "per session)")


_NUM = (int, float)


def _number(rec: dict[str, Any], key: str, where: str) -> float:
    v = rec.get(key)
    if type(v) not in _NUM:  # bool is not a number here
        raise InputError(f"{where}: {key!r} expected a number, got {type(v).__name__}")
    x = float(v)  # type: ignore[arg-type]
    if not math.isfinite(x):
        raise InputError(f"{where}: {key!r} expected a finite number, got {v!r}")
    return x


def _vector(rec: dict[str, Any], key: str, where: str) -> list[float]:
    v = rec.get(key)
    if type(v) is list and len(v) == 3 and all(type(x) in _NUM for x in v):
        out = [float(x) for x in v]
        if math.isfinite(out[0] + out[1] + out[2]):
            return out
    if not isinstance(v, list) or len(v) != 3:
        raise InputError(f"{where}: {key!r} expected a list of 3 numbers, got {v!r:.60}")
    return [_number({"v": x}, "v", f"{where} {key}") for x in v]


def check_record(rec: Any, where: str) -> tuple[float, tuple[Any, ...]]:
    """A typed JSON record as ``(t_s, (type, values...))``; InputError naming ``where``."""
    if not isinstance(rec, dict):
        raise InputError(f"{where}: expected a JSON object, got {type(rec).__name__}")
    typ = rec.get("type")
    if typ not in TYPED:
        raise InputError(f"{where}: 'type' expected one of {', '.join(TYPED)} or a "
                         f"GetSensorData type (ACCE, WIFI, ...), got {typ!r:.40}")
    t = _number(rec, "t_s", where)
    if typ == "imu":
        gyr = None if rec.get("gyr_radps") is None else _vector(rec, "gyr_radps", where)
        return t, ("imu", _vector(rec, "acc_mps2", where), gyr)
    if typ == "rss":
        rx, aid, scan = rec.get("receiver"), rec.get("anchor"), rec.get("scan")
        if not isinstance(rx, str) or not rx or not isinstance(aid, str) or not aid:
            raise InputError(f"{where}: 'receiver' and 'anchor' expected non-empty strings")
        if isinstance(scan, bool) or not isinstance(scan, int):
            raise InputError(f"{where}: 'scan' expected an integer, got {scan!r:.40}")
        rss = _number(rec, "rss_dbm", where)
        if not RSS_RANGE_DBM[0] <= rss <= RSS_RANGE_DBM[1]:
            raise InputError(f"{where}: 'rss_dbm' {rss!r} outside {RSS_RANGE_TEXT} dBm")
        return t, ("rss", rx, scan, aid, rss)
    if typ == "landmark":
        return t, ("landmark", _number(rec, "x_m", where), _number(rec, "y_m", where))
    if typ == "pressure":
        return t, ("pressure", _number(rec, "hpa", where))
    return t, ("yaw", _number(rec, "yaw_rad", where))


def json_line(rec: dict[str, Any], where: str) -> str:
    """The GetSensorData line of a JSON line record ``{"type": "ACCE", "fields": [...]}``."""
    f = rec.get("fields")
    if not isinstance(f, list) or not all(isinstance(x, str | int | float)
                                          and not isinstance(x, bool) for x in f):
        raise InputError(f"{where}: 'fields' expected a list of numbers or strings")
    parts = [x if isinstance(x, str) else repr(float(x)) if isinstance(x, float) else str(x)
             for x in f]
    if any(";" in p or "\n" in p or "\r" in p for p in parts):
        raise InputError(f"{where}: a field may not contain ';' or a line break")
    return ";".join([str(rec["type"]), *parts])


Line = tuple[tuple[str, ...], list[float], tuple[int, ...]]
"""A checked GetSensorData line: its fields (a tuple), the numbers converted on arrival and their
columns (:mod:`pocketnav.readers._getsensordata_stream`: the line is not converted again)."""


ORDER: dict[str, tuple[int, str, bool]] = {
    "ACCE": (1, "SensorTs", False), "GYRO": (1, "SensorTs", False),
    "PRES": (1, "SensorTs", False), "AHRS": (1, "SensorTs", False), "POSI": (0, "AppTs", True)}
"""The time order the reader asks of a line type besides AppTs's (the release order): per type,
the column of its arrival numbers, its name, and whether it must increase strictly. The reader
orders PRES and AHRS by their SensorTs when the session has an IMU (their times are then the
sensor clock's); the live check asks it always (a session without an IMU tracks nothing)."""


@dataclass
class CheckedLines:
    """A batch of GetSensorData lines after the per-line checks."""

    timed: list[tuple[float, Line]]  # (AppTs, line) of the lines the reader reads, in text order
    header: dict[str, str]
    skipped: dict[str, int]  # line types the reader skips, counted
    line_no: list[int] = field(default_factory=list)  # each timed line's line in the batch
    order: dict[str, tuple[np.ndarray, np.ndarray, list[int]]] = field(default_factory=dict)
    """Per type of :data:`ORDER` in the batch: its lines' AppTs, their ORDER value and their line
    numbers, in text order (what :func:`check_order` reads)."""


def check_lines(text: str, where: str, wifi_fields: int | None = None) -> CheckedLines:
    """Split and check GetSensorData lines with the reader's rules (errors name ``where`` and the
    line of the batch; of several bad lines, the first); each line's numbers are converted here,
    once. Every rule of the reader on a line's own values is applied
    (:func:`~pocketnav.readers._getsensordata_stream.arrival_numbers` and
    :func:`~pocketnav.readers._getsensordata_stream.arrival_values`; ``wifi_fields``: the
    session's WIFI field count, when it has WIFI lines)."""
    path = Path(where)  # once: a Path per line type cost a tenth of the check (cProfile)
    rows, counts, header = _split_lines(text, path)
    timed: list[tuple[float, Line]] = []
    lines: list[int] = []
    bad: list[InputError] = []
    in_order: dict[str, tuple[np.ndarray, np.ndarray, list[int]]] = {}
    for tag, r in rows.items():
        try:
            a, cols = arrival_numbers(tag, r, path)
            arrival_values(tag, r, a, cols, path, wifi_fields)
        except InputError as exc:
            bad.append(exc)
            continue
        if tag in ORDER:
            in_order[tag] = (a[:, 0], a[:, ORDER[tag][0]], r.lines)
        # the fields as tuples here, in one C-level map (the store keeps tuples: see Tracker)
        timed += zip(a[:, 0].tolist(), zip(map(tuple, r.fields), a.tolist(),
                                           [cols] * len(r.fields), strict=True), strict=True)
        lines += r.lines
    if bad:
        raise min(bad, key=lambda e: e.line or 0)
    if len(rows) > 1:  # back to the batch's text order (a type's rows are in it already)
        order = np.argsort(lines, kind="stable").tolist()
        timed = list(operator.itemgetter(*order)(timed))
        lines.sort()  # the same order: the line numbers are distinct
    skipped = {k: v for k, v in counts.items() if k not in READ_TYPES and k != "%"}
    return CheckedLines(timed, header, skipped, lines, in_order)


_time_seq = operator.itemgetter(0, 1)
_time = operator.itemgetter(0)
_record = operator.itemgetter(1)  # of (t, record)
_held = operator.itemgetter(2)  # of (t, arrival, record)


@dataclass
class ReorderBuffer:
    """Records held until they are older than the horizon (module docstring)."""

    reorder_s: float = REORDER_S
    t_max: float = -math.inf
    horizon: float = -math.inf
    seq: int = 0
    pending: list[tuple[float, int, Any]] = field(default_factory=list)

    def late(self, times: Sequence[float]) -> int | None:
        """Index of the first time older than the horizon (would be rejected), else None."""
        for i, t in enumerate(times):
            if t < self.horizon:
                return i
        return None

    def add(self, items: Sequence[tuple[float, Any]]) -> int:
        """Hold ``(t, record)`` items; returns how many were too late (and dropped)."""
        h = self.horizon
        ts = list(map(_time, items))
        keep = items if not ts or min(ts) >= h else [it for it in items if it[0] >= h]
        if keep:
            if keep is not items:
                ts = list(map(_time, keep))
            n = len(keep)  # (t, arrival number, record), zipped at C level
            self.pending.extend(zip(ts, range(self.seq, self.seq + n), map(_record, keep),
                                    strict=True))
            self.seq += n
            self.t_max = max(self.t_max, max(ts))
        self.horizon = max(self.horizon, self.t_max - self.reorder_s)
        return len(items) - len(keep)

    def release(self, everything: bool = False) -> list[tuple[float, Any]]:
        """The held records older than the horizon (all with ``everything``), in time order."""
        if everything:
            self.horizon = max(self.horizon, self.t_max) if self.pending else self.horizon
        self.pending.sort(key=_time_seq)  # (time, arrival): unique, the records never compared
        n = len(self.pending) if everything else \
            bisect.bisect_left(self.pending, self.horizon, key=_time)
        head = self.pending[:n]
        del self.pending[:n]
        return list(zip(map(_time, head), map(_held, head), strict=True))


def check_order(checked: CheckedLines, buffer: ReorderBuffer,
                last: dict[str, tuple[float, ...]], where: str) -> None:
    """Refuse a batch of checked lines that would break the reader's time order (:data:`ORDER`)
    once released: the batch's lines of each such type merged, in release order (AppTs, then
    arrival), with the ones the reorder window holds, after the last one released (``last``:
    per type, a tuple whose last item is the :data:`ORDER` value of the last line released).
    Lines released are a prefix of that order and every batch is checked so, so a line once
    held never breaks the order when it is released. The error names the batch's line.

    The held lines are sorted in release order between batches (:meth:`ReorderBuffer.release`
    sorts them), so when a type's new lines all come after its last held one (a stream in
    order) only that one is looked at; otherwise the type's held lines are merged."""
    h = buffer.horizon
    for tag, (t, v, lines) in checked.order.items():
        col, name, strict = ORDER[tag]
        pos: np.ndarray | None = None  # the batch's lines in release order (None: as they are)
        if t[0] < h or (len(t) > 1 and bool((t[1:] < t[:-1]).any())):
            pos = np.argsort(t, kind="stable")  # release order within the batch
            pos = pos[t[pos] >= h]  # an older line is dropped as late, never released
            if not len(pos):
                continue
            t, v = t[pos], v[pos]
        tail = next(((pt, r) for pt, _, r in reversed(buffer.pending) if r[0][0] == tag), None)
        prev_v = last.get(tag, (-math.inf,))[-1]
        if tail is None or t[0] >= tail[0]:  # after every held line of the type
            seq = np.concatenate([[prev_v if tail is None else tail[1][1][col]], v])
            mine = None  # seq[j] is the batch's line j - 1
        else:  # merged with the held ones, which come first at equal times
            # (AppTs, held first, arrival, value, the batch's index or -1)
            held = [(pt, 0, q, r[1][col], -1) for pt, q, r in buffer.pending if r[0][0] == tag]
            got = sorted(held + [(a, 1, k, b, k) for k, (a, b) in enumerate(zip(t.tolist(),
                                                                                  v.tolist(),
                                                                                  strict=True))])
            seq = np.array([prev_v] + [g[3] for g in got])
            mine = [-1] + [g[4] for g in got]
        back = np.flatnonzero(seq[1:] <= seq[:-1] if strict else seq[1:] < seq[:-1])
        if back.size:
            j = int(back[0]) + 1
            pair = (j - 1, j - 2) if mine is None else (mine[j], mine[j - 1])
            k = [m for m in pair if m >= 0]  # the batch's line of the pair, in release order
            at = None if not k else lines[k[0] if pos is None else int(pos[k[0]])]
            how = "increase strictly" if strict else "go forwards"
            raise InputError(f"{tag}: {name} goes backwards ({float(seq[j])!r} after "
                             f"{float(seq[j - 1])!r}, in AppTs order with the lines held and "
                             f"released before); expected {name} to {how} with AppTs",
                             where, at)


def typed_stream(rec: tuple[Any, ...]) -> tuple[str, tuple[Any, ...]]:
    """A typed record's stream (its type; ``rss:<receiver>``) and the part of its order key after
    its time (an RSS row's scan id)."""
    return (f"rss:{rec[1]}", (rec[2],)) if rec[0] == "rss" else (rec[0], ())


def check_typed(items: Sequence[tuple[float, tuple[Any, ...]]], buffer: ReorderBuffer,
                last: dict[str, tuple[float, ...]], gyro: bool | None, where: str) -> None:
    """Refuse a batch of typed records that would break a rule once released or assembled: per
    stream, in release order (time, then arrival) with the records the window holds and after
    the last one released (``last``), strictly increasing times for ``imu`` and ``landmark``
    and non-decreasing scan ids at one time for ``rss``; and the gyro in every IMU record or in
    none (``gyro``: whether the session's IMU records have it, None before the first). The
    :func:`check_order` of typed records; the error names the batch's record."""
    h = buffer.horizon
    new: dict[str, list[tuple[Any, ...]]] = {}
    for i, (t, rec) in enumerate(items):
        if t < h:  # dropped as late, never released
            continue
        if rec[0] == "imu":
            has = rec[2] is not None
            if gyro is None:
                gyro = has
            elif has != gyro:
                raise InputError(f"{where} record {i + 1}: 'gyr_radps' must be given in every "
                                 f"imu record or none (this session's {'have' if gyro else 'lack'}"
                                 " it)")
        if rec[0] in ("imu", "landmark", "rss"):
            key, rest = typed_stream(rec)
            new.setdefault(key, []).append((t, 1, i, (t, *rest), i))
    for t, q, rec in buffer.pending if new else ():
        key, rest = typed_stream(rec)
        if key in new:
            new[key].append((t, 0, q, (t, *rest), -1))
    for key, got in new.items():
        got.sort(key=operator.itemgetter(0, 1, 2))
        strict = not key.startswith("rss:")
        prev = last.get(key)
        for j, g in enumerate(got):
            before = got[j - 1] if j else None
            pk = before[3] if before is not None else prev
            if pk is not None and (g[3] < pk or (strict and g[3] == pk)):
                i = g[4] if g[4] >= 0 else before[4] if before is not None else -1
                raise InputError(f"{where} record {i + 1}: {key} record at t_s={g[0]!r} after "
                                 f"{pk[0]!r}: expected strictly increasing times (and "
                                 "non-decreasing scan ids)")


@dataclass
class TypedRecords:
    """Released typed records, kept as columns per type (what a session is assembled from)."""

    cols: dict[str, list[list[Any]]] = field(default_factory=dict)

    def append(self, recs: Sequence[tuple[float, tuple[Any, ...]]]) -> None:
        for t, r in recs:
            key = r[0] if r[0] != "rss" else f"rss:{r[1]}"
            c = self.cols.get(key)
            if c is None:
                c = self.cols[key] = [[] for _ in range(len(r))]
            c[0].append(t)
            for j in range(1, len(r)):
                c[j].append(r[j])

    def session(self, meta: dict[str, Any], anchors: Anchors | None) -> Session:
        """The session of the released records, with its meta and anchor table."""
        s = Session(meta=dict(meta))
        c = self.cols
        if "imu" in c:
            t, acc, gyr = c["imu"]
            has = [g is not None for g in gyr]
            if any(has) and not all(has):
                raise InputError("imu records: 'gyr_radps' must be given in every record or "
                                 "none")
            s.imu = ImuLog(np.array(t), np.array(acc), np.array(gyr) if all(has) else None,
                           "phone")
        for key in sorted(k for k in c if k.startswith("rss:")):
            t, rx, scan, aid, rss = c[key]
            s.wifi[key[4:]] = WifiScans(np.array(t), np.array(scan, dtype=np.int64),
                                        np.array(aid, dtype=str), np.array(rss), key[4:])
        if "landmark" in c:
            t, x, y = c["landmark"]
            s.landmarks = Landmarks(np.array(t), np.array(x), np.array(y))
        if "pressure" in c:
            s.pressure = Pressure(np.array(c["pressure"][0]), np.array(c["pressure"][1]))
        if "yaw" in c:
            s.orientation = Orientation(np.array(c["yaw"][0]), np.array(c["yaw"][1]))
        s.anchors = anchors
        return s


def records_of_session(session: Session) -> list[dict[str, Any]]:
    """A session as typed JSON records in time order (what a client would post; the test and
    replay input)."""
    out: list[tuple[float, int, dict[str, Any]]] = []
    k = 0

    def put(t: float, rec: dict[str, Any]) -> None:
        nonlocal k
        out.append((t, k, rec))
        k += 1

    imu = session.imu
    if imu is not None:
        for i in range(len(imu)):
            rec: dict[str, Any] = {"type": "imu", "t_s": float(imu.t_s[i]),
                                   "acc_mps2": imu.acc_b_mps2[i].tolist()}
            if imu.gyr_b_radps is not None:
                rec["gyr_radps"] = imu.gyr_b_radps[i].tolist()
            put(rec["t_s"], rec)
    for rx, w in session.wifi.items():
        for i in range(len(w)):
            put(float(w.t_s[i]), {"type": "rss", "t_s": float(w.t_s[i]), "receiver": rx,
                                  "scan": int(w.scan_id[i]), "anchor": str(w.anchor_id[i]),
                                  "rss_dbm": float(w.rss_dbm[i])})
    if session.landmarks is not None:
        lm = session.landmarks
        for i in range(len(lm)):
            put(float(lm.t_s[i]), {"type": "landmark", "t_s": float(lm.t_s[i]),
                                   "x_m": float(lm.x_m[i]), "y_m": float(lm.y_m[i])})
    out.sort(key=lambda p: (p[0], p[1]))
    return [r for _, _, r in out]
