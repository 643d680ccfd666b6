"""The live tracker: fed records as they arrive, it gives the current estimate on demand.

:class:`Tracker` is built from a learnt venue (:class:`pocketnav.venue.model.Venue`, a venue
method of :data:`pocketnav.venue.track.METHODS`) or a calibrated model
(:class:`pocketnav.model.PositioningModel`, a method of :data:`pocketnav.fusion.methods.TABLE`).
Only causal methods run live; the RTS-smoothed ones are refused.

How it stays equal to the batch track
-------------------------------------
The tracker keeps every released record (:mod:`pocketnav.live.records`: checked on arrival,
reordered within a bounded window). For a venue fed GetSensorData lines with ``pdr``,
``pdr-hde`` or ``fused`` (an unbounded kNN search), each batch is processed incrementally
(:mod:`pocketnav.live.venue_live`): only the new records and a trailing window of a few seconds
are read, the events older than :data:`~pocketnav.live.venue_live.LAG_S` before the newest
record become final (equal to the batch track's to 1e-9 m; their time stamps on the running
clock offset) and go through the venue EKF once from its carried state, and the newer events
are a provisional tail. Otherwise (a model, ``knn``, ``wls``, typed records into a venue) the
batch front-end is not causal in ways that have no bounded reach (the pocket IMU block's
placement, lever arm and step thresholds from the whole walk), and the tracker runs the batch
pipeline itself (the reader's :func:`session_from_rows`, the venue's
:func:`~pocketnav.venue.track.track_events` or :func:`~pocketnav.fusion.methods.run_methods`:
the same compiled filter kernels) on everything received after each batch. Either way
:meth:`Tracker.finish` runs the batch pipeline once on everything, so that :meth:`Tracker.track`
after it IS the batch track. ``benchmarks/bench_live.py`` measures the cost.

Estimate (:meth:`Tracker.estimate`, the service's event): ``t_s`` (the epoch or event it
refers to), ``x_m``, ``y_m``, ``floor``, ``cov`` (2x2, m^2), ``speed_mps``, ``heading_rad``,
``t_last_s`` (the newest record the run used), ``final`` (True only after :meth:`finish`: until
then a later batch may still revise it, see ``docs/service.md`` "How final is an estimate"),
``final_until_s`` (incremental venue path: every event at or before it is final, its position
the batch's; after :meth:`finish` ``t_last_s``; otherwise null: no bound),
plus ``lat``/``lon`` for a georeferenced venue.
For a venue, speed is the step lengths of the last :data:`SPEED_WINDOW_S` over that window and
heading the last step's heading plus the filter's bias (null for ``knn`` and ``wls``).

Checkpoint (:meth:`Tracker.checkpoint`, :meth:`Tracker.restore`): versioned JSON holding the
configuration and every record (released and pending), no pickled objects; restoring rebuilds
the same state (the run is a function of the records; on the incremental venue path one step
over everything restored, whose final events are the batch's: the service's batch log instead
replays each batch's step, :meth:`refresh`, and so rebuilds the uninterrupted state exactly).
"""

from __future__ import annotations

import json
import math
import operator
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.csvio import file_sha256
from pocketnav.errors import InputError
from pocketnav.fusion.methods import TABLE, method_spec, run_methods
from pocketnav.live.records import (
    ORDER,
    REORDER_S,
    TYPED,
    CheckedLines,
    InputForm,
    ReorderBuffer,
    TypedRecords,
    check_lines,
    check_order,
    check_record,
    check_typed,
    json_line,
    typed_stream,
)
from pocketnav.live.venue_live import VenueIncremental, incremental_ok
from pocketnav.model import PositioningModel
from pocketnav.readers._getsensordata_stream import TIME_COLUMN, StreamRows
from pocketnav.readers.getsensordata import session_from_rows
from pocketnav.records import Anchors, Trajectory
from pocketnav.session import Session
from pocketnav.venue.model import Venue
from pocketnav.venue.source import load_source
from pocketnav.venue.track import CAUSAL, METHODS, output_grid, output_times, sample, track_events
from pocketnav.venue.walk import prepare

_time = operator.itemgetter(0)  # of (t, record)
_fields_of = operator.itemgetter(0)  # of a line (fields, numbers, columns)
_record = operator.itemgetter(1)

CHECKPOINT_FORMAT = "pocketnav-live-checkpoint"
CHECKPOINT_VERSION = 1
SPEED_WINDOW_S = 2.0
"""A venue estimate's speed: the step lengths of this many seconds before it, over it."""


def _f(v: Any) -> float | None:
    x = float(v)
    return x if math.isfinite(x) else None


class LateRecordsError(InputError):
    """A batch holds records older than the reorder horizon and the caller asked to refuse it
    whole (``refuse_late=True``: the service's "time went backwards")."""


class Tracker:
    """Streaming positioning in a venue or with a model (module docstring).

    Parameters
    ----------
    source : Venue or PositioningModel
    method : str
        A causal venue method (venue) or a causal method of the method table (model).
    anchors : Anchors, optional
        The anchor table of a model session (the venue knows its own transmitters).
    meta : dict, optional
        Session meta (e.g. ``start_pose``, ``floor``), as a session folder's ``meta.json``.
    reorder_s : float
        The reorder window (:mod:`pocketnav.live.records`).
    ble_locations : list of dict, optional
        The site's beacon table for GetSensorData lines (as the reader takes it).
    name : str
        Names the stream in error messages.
    source_sha256 : str, optional
        The source file's digest, recorded in checkpoints and checked on restore.
    """

    def __init__(self, source: Venue | PositioningModel, method: str, *,
                 anchors: Anchors | None = None, meta: dict[str, Any] | None = None,
                 reorder_s: float = REORDER_S, ble_locations: list[dict[str, Any]] | None = None,
                 name: str = "live", source_sha256: str | None = None):
        if isinstance(source, Venue):
            self.kind = "venue"
            if method not in METHODS:
                raise InputError(f"unknown venue method {method!r}; expected one of "
                                 f"{', '.join(CAUSAL)}")
            if method not in CAUSAL:
                raise InputError(f"{method} is smoothed (not causal): the live tracker runs "
                                 f"causal methods only, one of {', '.join(CAUSAL)}")
        elif isinstance(source, PositioningModel):
            self.kind = "model"
            if not method_spec(method).causal:
                raise InputError(f"{method} is smoothed (not causal): the live tracker runs "
                                 "causal methods only, one of "
                                 f"{', '.join(n for n, s in TABLE.items() if s.causal)}")
        else:
            raise InputError(f"Tracker: expected a Venue or a PositioningModel, got "
                             f"{type(source).__name__}")
        if not (isinstance(reorder_s, int | float) and 0 <= reorder_s < math.inf):
            raise InputError(f"reorder_s: expected a finite number >= 0, got {reorder_s!r}")
        self.source, self.method, self.name = source, method, name
        self.anchors, self.meta = anchors, dict(meta or {})
        self.ble_locations, self.source_sha256 = ble_locations, source_sha256
        self.form = InputForm()
        self.buffer = ReorderBuffer(float(reorder_s))
        self._fields: list[tuple[str, ...]] = []  # released GetSensorData lines' fields, in
        # time order: tuples of strings, which the garbage collector stops tracking (a session
        # holds one per line; lists would be traversed by every full collection)
        self.rows: dict[str, StreamRows] = {}  # the same per type, with their numbers
        self.header: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        self.records: list[tuple[float, tuple[Any, ...]]] = []  # released typed records
        self._typed = TypedRecords()
        self.rejected_late = 0
        self.finished = False
        self._last: dict[str, tuple[float, ...]] = {}  # per stream: the last released key
        self._session: Session | None = None
        self._result: Any = None
        self._estimate: dict[str, Any] | None = None
        self.status = "waiting: no data yet"
        self.t_last_s: float | None = None
        # the venue path's incremental front-end (GetSensorData lines; pocketnav.live.venue_live)
        self._inc = VenueIncremental(source, method) \
            if isinstance(source, Venue) and incremental_ok(source, method) else None
        self._inc_pending: list[tuple[dict[str, int], float | None]] = []  # update=False batches

    def _wifi_fields(self) -> int | None:
        """The field count of the session's WIFI lines (one for all; None before the first)."""
        w = self.rows.get("WIFI")
        if w is not None and w.fields:
            return len(w.fields[0])
        held = (r[0] for _, _, r in self.buffer.pending if self.form.name == "lines")
        return next((len(f) for f in held if f[0] == "WIFI"), None)

    @property
    def lines(self) -> list[str]:
        """The released GetSensorData lines, in time order (joined when asked: a checkpoint)."""
        return [";".join(f) for f in self._fields]

    @classmethod
    def from_file(cls, path: str | Path, method: str, **kw: Any) -> Tracker:
        """A tracker on a venue or model file (its SHA-256 goes into checkpoints)."""
        p = Path(path)
        return cls(load_source(p), method, source_sha256=file_sha256(p), **kw)

    # ------------------------------------------------------------------------------ feeding
    def feed_lines(self, text: str, where: str = "batch",
                   refuse_late: bool = False, update: bool = True) -> dict[str, int]:
        """Feed GetSensorData lines (one or many); see :meth:`feed`."""
        if not isinstance(text, str):
            raise InputError(f"{where}: expected text lines, got {type(text).__name__}")
        checked = check_lines(text, where, self._wifi_fields())
        if checked.timed:
            self.form.take("lines", where)
        return self._take(checked.timed, checked.header,
                          checked.skipped, where, refuse_late, update, checked)

    def feed(self, records: list[Any], where: str = "batch",
             refuse_late: bool = False, update: bool = True) -> dict[str, int]:
        """Feed JSON records (typed, or GetSensorData lines as ``{"type", "fields"}``).

        The whole batch is checked first; a bad record raises InputError naming it and nothing
        of the batch is kept. Records older than the reorder horizon are dropped and counted
        (``rejected_late``), or, with ``refuse_late``, the whole batch is refused with a
        :class:`LateRecordsError` (still counted). With ``update=False`` the records are taken
        but the pipeline is not run (replaying a log of batches: run :meth:`refresh` once after
        the last). Returns ``{"accepted", "rejected_late"}``."""
        if not isinstance(records, list):
            raise InputError(f"{where}: expected a list of records, got {type(records).__name__}")
        typed: list[tuple[float, tuple[Any, ...]]] = []
        lines: list[str] = []
        for i, rec in enumerate(records):
            w = f"{where} record {i + 1}"
            if isinstance(rec, dict) and isinstance(rec.get("type"), str) \
                    and rec["type"] not in TYPED:
                lines.append(json_line(rec, w))
            else:
                typed.append(check_record(rec, w))
        if typed and lines:
            raise InputError(f"{where}: mixes typed records and GetSensorData lines")
        if lines:
            return self.feed_lines("\n".join(lines), where, refuse_late, update)
        if typed:
            self.form.take("records", where)
            if not (refuse_late and self.buffer.late([t for t, _ in typed]) is not None):
                check_typed(typed, self.buffer, self._last, self._gyro(), where)
        return self._take(typed, {}, {}, where, refuse_late, update)

    def _gyro(self) -> bool | None:
        """Whether the session's IMU records carry the gyro (None before the first)."""
        imu = self._typed.cols.get("imu")
        if imu is not None:
            return imu[2][0] is not None
        return next((r[2] is not None for _, _, r in self.buffer.pending
                     if self.form.name == "records" and r[0] == "imu"), None)

    def finish(self) -> None:
        """The end of the stream: release every held record and run on all of them."""
        snap = self._snapshot()
        try:
            self._release(self.buffer.release(everything=True), "finish")
        except InputError:
            self._rollback(snap)
            raise
        self.finished = True
        self._update()

    def refresh(self) -> None:
        """Run the pipeline on everything released (after feeding with ``update=False``); the
        incremental venue path runs its step at the end of each batch fed so, as if each had
        been fed with ``update=True`` (the same state)."""
        if self._inc is not None and not self.finished and self.form.name == "lines":
            pending, self._inc_pending = self._inc_pending, []
            for n_rows, t_hi in pending[:-1]:
                if t_hi is not None:  # a batch that released nothing (e.g. the header) has no step
                    self._step(n_rows, t_hi)
        self._inc_pending = []
        self._update()

    def _take(self, items: list[tuple[float, Any]], header: dict[str, str],
              skipped: dict[str, int], where: str, refuse_late: bool = False,
              update: bool = True, checked: CheckedLines | None = None) -> dict[str, int]:
        if self.finished and items:
            raise InputError(f"{where}: the session is finished; it takes no more records")
        i = self.buffer.late([t for t, _ in items]) if refuse_late else None
        if i is not None:
            self.rejected_late += len(items)
            at = f"{where}:{checked.line_no[i]}" if checked else f"{where} record {i + 1}"
            raise LateRecordsError(
                f"{at}: t={items[i][0]!r} s is older than the reorder horizon "
                f"({self.buffer.horizon!r} s = the newest time minus the "
                f"{self.buffer.reorder_s:g} s window): time went backwards; nothing of this "
                "batch was kept")
        if checked is not None:
            check_order(checked, self.buffer, self._last, where)
        snap = self._snapshot()
        try:
            late = self.buffer.add(items)
            for hk, hv in header.items():
                self.header.setdefault(hk, hv)
            for sk, sv in skipped.items():
                self.counts[sk] = self.counts.get(sk, 0) + sv
            self._release(self.buffer.release(), where)
        except InputError:
            self._rollback(snap)
            raise
        self.rejected_late += late
        if update:
            self._update()
        elif self._inc is not None:  # refresh() runs the incremental step at each batch's end
            self._inc_pending.append(({k: len(r.fields) for k, r in self.rows.items()},
                                      self.t_last_s))
        return {"accepted": len(items) - late, "rejected_late": late}

    def _release(self, out: list[tuple[float, Any]], where: str) -> None:
        """Append released records, checking the rules that compare records across batches."""
        if not out:
            return
        t_new = max(map(_time, out))
        self.t_last_s = t_new if self.t_last_s is None else max(self.t_last_s, t_new)
        if self.form.name == "lines":  # the fields of each line (tuples), checked on arrival
            recs = list(map(_record, out))
            by_tag: dict[str, list[int]] = {}
            for i, fl in enumerate(map(_fields_of, recs)):
                by_tag.setdefault(fl[0], []).append(i)
            n0 = len(self._fields)
            for tag, idx in by_tag.items():
                got = recs if len(by_tag) == 1 else [recs[idx[0]]] if len(idx) == 1 else \
                    operator.itemgetter(*idx)(recs)
                fields, vals, layouts = zip(*got, strict=True)
                cols = layouts[0]
                if layouts.count(cols) != len(layouts):  # WIFI lines of two layouts: AppTs only
                    cols = (1,)
                    nums = np.array([v[:1] for v in vals])
                else:
                    nums = np.array(vals)
                dst = self.rows.get(tag)
                key = TIME_COLUMN.get(tag, 0)
                tt = nums[:, key]
                prev = self._last.get(tag, (-math.inf,))[0]
                back = np.flatnonzero(np.diff(np.concatenate([[prev], tt])) < 0)
                if tag == "POSI" and not back.size:
                    back = np.flatnonzero(np.diff(np.concatenate([[prev], tt])) <= 0)
                if back.size:
                    j = int(back[0])
                    v, before = float(tt[j]), float(prev if j == 0 else tt[j - 1])
                    raise InputError(f"{tag}: {'SensorTs' if key == 1 else 'AppTs'} goes "
                                     f"backwards ({v!r} after {before!r}); expected lines in "
                                     "time order", where)
                self._last[tag] = (float(tt[-1]),) if tag not in ORDER else \
                    (float(tt[-1]), float(nums[-1, ORDER[tag][0]]))  # check_order's last too
                if dst is None:
                    dst = self.rows[tag] = StreamRows(tag)
                dst.append((np.asarray(idx) + (n0 + 1)).tolist(), list(fields), nums, cols)
                self.counts[tag] = self.counts.get(tag, 0) + len(got)
            self._fields += map(_fields_of, recs)
        else:
            for t, rec in out:
                stream, rest = typed_stream(rec)
                rkey = (t, *rest)
                rprev = self._last.get(stream)
                if rprev is not None and (rkey < rprev or (rec[0] in ("imu", "landmark")
                                                           and rkey == rprev)):
                    raise InputError(f"{where}: {stream} record at t_s={t!r} after "
                                     f"{rprev[0]!r}: expected strictly increasing times (and "
                                     "non-decreasing scan ids)")
                self._last[stream] = rkey
            self.records += out
            self._typed.append(out)

    def _snapshot(self) -> tuple[Any, ...]:
        b = self.buffer
        return (len(self._fields), {k: len(r.lines) for k, r in self.rows.items()},
                dict(self.counts), dict(self.header), len(self.records), dict(self._last),
                list(b.pending), b.t_max, b.horizon, b.seq, self.form.name)

    def _rollback(self, snap: tuple[Any, ...]) -> None:
        n_lines, n_rows, counts, header, n_rec, last, pending, t_max, horizon, seq, form = snap
        del self._fields[n_lines:]
        for k in list(self.rows):
            n = n_rows.get(k, 0)
            if n == 0:
                del self.rows[k]
            else:
                self.rows[k].truncate(n)
        self.counts, self.header, self._last = counts, header, last
        if n_rec < len(self.records):
            del self.records[n_rec:]
            self._typed = TypedRecords()
            self._typed.append(self.records)
        b = self.buffer
        b.pending, b.t_max, b.horizon, b.seq = pending, t_max, horizon, seq
        self.form.name = form

    # ------------------------------------------------------------------------------ running
    def session(self) -> Session | None:
        """The session of the records released so far (None before any)."""
        if self.form.name == "lines" and self._fields:
            frame = self.source.frame if isinstance(self.source, Venue) else None
            s = session_from_rows(dict(self.rows), self.counts, self.header, Path(self.name), frame,
                                  self.ble_locations)
            s.meta.update(self.meta)
            s.meta["name"] = self.name
            return s
        if self.form.name == "records" and self.records:
            return self._typed.session({"name": self.name} | self.meta, self.anchors)
        return None

    def _step(self, n_rows: dict[str, int] | None, t_hi: float | None) -> None:
        """The incremental venue step (:mod:`pocketnav.live.venue_live`) up to ``n_rows``."""
        assert self._inc is not None and t_hi is not None
        try:
            self.status = self._inc.step(self.rows, self.counts, self.header, self.name,
                                         self.meta, t_hi, n_rows)
        except InputError as exc:  # too little data in the window so far
            self.status = f"waiting: {exc}"
            return
        if self.status == "tracking":
            self._result = self._inc
            self._estimate = self._make_estimate()

    def _update(self) -> None:
        """Run the pipeline on everything released (module docstring): incrementally for the
        venue path until :meth:`finish`, which re-runs the batch pipeline once."""
        if not (self._fields or self.records):
            return
        if self._inc is not None and not self.finished and self.form.name == "lines":
            self._step(None, self.t_last_s)
            return
        try:
            s = self.session()
            assert s is not None
            if isinstance(self.source, Venue):
                walk = prepare(s)
                if walk.landmarks is None or not len(walk.landmarks):
                    self.status = "waiting: no landmark yet (a venue track starts at the first)"
                    return
                maps = self.source.fingerprints.maps() if self.source.fingerprints else {}
                self._result = (walk, track_events(walk, self.source, self.method, maps))
            else:
                res = run_methods(s, self.source, [self.method], strict=True)
                if self.method not in res.tracks:
                    self.status = "waiting: " + "; ".join(res.notes or ["no track yet"])
                    return
                self._result = res.tracks[self.method]
            self._session = s
            self.t_last_s = s.t_end_s
        except InputError as exc:  # too little data so far (e.g. fewer than 2 IMU samples)
            self.status = f"waiting: {exc}"
            return
        self.status = "tracking"
        self._estimate = self._make_estimate()

    def _make_estimate(self) -> dict[str, Any]:
        floor: Any = self.meta.get("floor", 0)
        final_until = self.t_last_s if self.finished else None
        if isinstance(self._result, VenueIncremental):
            la = self._result.latest(SPEED_WINDOW_S)
            t, xy, cov, floor = la["t_s"], la["xy"], la["cov"], la["floor"]
            speed, heading = la["speed"], la["heading"]
            final_until = _f(self._result.t_fin)
        elif isinstance(self.source, Venue):
            _, ev = self._result
            k = len(ev["t_s"]) - 1
            t, xy, cov = float(ev["t_s"][k]), ev["xy_m"][k], ev["cov_m2"][k]
            floor = int(ev["floor"][k])
            speed = heading = None
            if "kind" in ev:
                step = ev["kind"] == 0
                win = step & (ev["t_s"] > t - SPEED_WINDOW_S) & (ev["t_s"] <= t)
                speed = float(ev["step_len_m"][win].sum() / SPEED_WINDOW_S)
                j = np.flatnonzero(step[:k + 1])
                if len(j):
                    heading = _f(np.angle(np.exp(1j * (ev["step_psi_rad"][j[-1]]
                                                      + ev["bias_rad"][k]))))
        else:
            tr: Trajectory = self._result
            ok = np.flatnonzero(np.isfinite(tr.x_m))
            k = int(ok[-1]) if len(ok) else len(tr) - 1
            t, xy = float(tr.t_s[k]), np.array([tr.x_m[k], tr.y_m[k]])
            cov = tr.cov_m2[k] if tr.cov_m2 is not None else np.full((2, 2), np.nan)
            speed = None if tr.v_mps is None else _f(tr.v_mps[k])
            heading = None if tr.heading_rad is None else _f(tr.heading_rad[k])
        out: dict[str, Any] = {
            "t_s": t, "x_m": _f(xy[0]), "y_m": _f(xy[1]), "floor": floor,
            "cov": [[_f(cov[0, 0]), _f(cov[0, 1])], [_f(cov[1, 0]), _f(cov[1, 1])]],
            "speed_mps": speed, "heading_rad": heading, "t_last_s": self.t_last_s,
            "final": self.finished, "final_until_s": final_until}
        frame = getattr(self.source, "frame", None)
        if frame is not None and out["x_m"] is not None and out["y_m"] is not None:
            lat, lon, _ = frame.to_geodetic(np.array([xy[0]]), np.array([xy[1]]))
            out["lat"], out["lon"] = float(np.asarray(lat)[0]), float(np.asarray(lon)[0])
        return out

    def estimate(self) -> dict[str, Any] | None:
        """The current estimate (module docstring), None while waiting (see :attr:`status`)."""
        return None if self._estimate is None else dict(self._estimate)

    def track(self) -> Trajectory:
        """The track of the records released so far: after :meth:`finish` on a whole session,
        the batch track (venue: :func:`pocketnav.venue.track.track_walk`'s 2 Hz track; model:
        the method's epoch track)."""
        if self._result is None:
            raise InputError(f"{self.name}: no track yet ({self.status})")
        if isinstance(self._result, VenueIncremental):
            ev = self._result.events()
            t0 = float(ev["t_s"][0])
            sm = sample(ev, output_times(t0, float(self.t_last_s or t0)))
            return Trajectory(sm["t_s"], sm["xy_m"][:, 0], sm["xy_m"][:, 1], self.method,
                              cov_m2=sm["cov_m2"], extra={"floor": sm["floor"].astype(float)})
        if isinstance(self.source, Venue):
            walk, ev = self._result
            sm = sample(ev, output_grid(walk))
            return Trajectory(sm["t_s"], sm["xy_m"][:, 0], sm["xy_m"][:, 1], self.method,
                              cov_m2=sm["cov_m2"], extra={"floor": sm["floor"].astype(float)})
        tr: Trajectory = self._result
        return tr

    def events(self) -> dict[str, Any]:
        """The venue run's event-level output (:func:`pocketnav.venue.track.track_events`)."""
        if not isinstance(self.source, Venue) or self._result is None:
            raise InputError(f"{self.name}: no venue events ({self.status})")
        if isinstance(self._result, VenueIncremental):
            return self._result.events()
        return dict(self._result[1])

    # --------------------------------------------------------------------------- checkpoint
    def checkpoint(self) -> bytes:
        """The tracker's state as versioned JSON bytes (module docstring)."""
        a = self.anchors
        doc = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
               "pocketnav": __version__, "kind": self.kind, "method": self.method,
               "name": self.name, "source_sha256": self.source_sha256,
               "reorder_s": self.buffer.reorder_s, "meta": self.meta,
               "ble_locations": self.ble_locations, "form": self.form.name,
               "anchors": None if a is None else {
                   "id": a.anchor_id.tolist(), "x_m": a.x_m.tolist(), "y_m": a.y_m.tolist(),
                   "floor": None if a.floor is None else a.floor.tolist()},
               "header": self.header, "lines": self.lines,
               "records": [[t, list(r)] for t, r in self.records],
               "pending": [[t, q, ";".join(r[0]) if self.form.name == "lines" else list(r)]
                           for t, q, r in self.buffer.pending],
               "t_max": _f(self.buffer.t_max), "horizon": _f(self.buffer.horizon),
               "seq": self.buffer.seq, "rejected_late": self.rejected_late,
               "finished": self.finished,
               "skipped": {k: v for k, v in self.counts.items() if k not in self.rows}}
        return json.dumps(doc, separators=(",", ":"), allow_nan=False).encode()

    @classmethod
    def restore(cls, blob: bytes, source: Venue | PositioningModel,
                source_sha256: str | None = None) -> Tracker:
        """The tracker a :meth:`checkpoint` saved, on its source (InputError when the
        checkpoint is not one, is of another version, or the source's digest differs)."""
        try:
            doc = json.loads(blob)
            ok = isinstance(doc, dict) and doc.get("format") == CHECKPOINT_FORMAT
        except (ValueError, UnicodeDecodeError):
            ok = False
        if not ok:
            raise InputError("not a pocketnav live checkpoint")
        if doc.get("version") != CHECKPOINT_VERSION:
            raise InputError(f"live checkpoint version {doc.get('version')!r}; this pocketnav "
                             f"reads version {CHECKPOINT_VERSION}")
        if source_sha256 and doc["source_sha256"] and source_sha256 != doc["source_sha256"]:
            raise InputError("the checkpoint was made on another venue or model file "
                             f"(sha256 {doc['source_sha256'][:12]}..., given "
                             f"{source_sha256[:12]}...)")
        a = doc["anchors"]
        anchors = None if a is None else Anchors(np.array(a["id"], dtype=str),
                                                 np.array(a["x_m"]), np.array(a["y_m"]),
                                                 None if a["floor"] is None
                                                 else np.array(a["floor"]))
        tr = cls(source, doc["method"], anchors=anchors, meta=doc["meta"],
                 reorder_s=doc["reorder_s"], ble_locations=doc["ble_locations"],
                 name=doc["name"], source_sha256=doc["source_sha256"])
        tr.form.name = doc["form"]
        tr.header = dict(doc["header"])
        tr.counts = dict(doc["skipped"])
        lines = tr.form.name == "lines"
        tr._release(check_lines("\n".join(doc["lines"]), "checkpoint").timed if lines else
                    [(float(t), tuple(r)) for t, r in doc["records"]], "checkpoint")
        b = tr.buffer
        held = check_lines("\n".join(r for _, _, r in doc["pending"]), "checkpoint").timed \
            if lines else [(t, tuple(r)) for t, _, r in doc["pending"]]
        if len(held) != len(doc["pending"]):
            raise InputError("live checkpoint: its held lines are not one line each")
        b.pending = [(float(t), int(q), r) for (t, q, _), (_, r) in zip(doc["pending"], held,
                                                                         strict=True)]
        b.t_max = -math.inf if doc["t_max"] is None else float(doc["t_max"])
        b.horizon = -math.inf if doc["horizon"] is None else float(doc["horizon"])
        b.seq, tr.rejected_late, tr.finished = int(doc["seq"]), int(doc["rejected_late"]), \
            bool(doc["finished"])
        tr._update()
        return tr
