"""The venue path's incremental front-end: after each batch, only the new records and a bounded
trailing window are processed (issue 14).

The batch venue track (:func:`pocketnav.venue.track.track_events`, methods ``pdr``, ``pdr-hde``
and ``fused`` with an unbounded kNN search) is a causal EKF over events (steps, kNN fixes) made
by a front-end whose non-causal parts all have a bounded reach:

* the hand-held step detector (:func:`pocketnav.imu.handheld.handheld_steps`) low-passes the
  acceleration norm zero-phase on a 50 Hz grid that starts at the first IMU sample, and keeps
  peaks by height, prominence and distance: a step depends on the samples a few seconds around
  it (the filter's transient, the prominence's bases, the Weinberg factor back to the previous
  peak);
* the phone's yaw at a step is interpolated between orientation samples, the pressure is a
  median over +-0.5 s (:attr:`pocketnav.venue.walk.PRESSURE_SMOOTH_S`);
* the per-epoch RSS vectors are causal (each epoch's window ends at it), on the 1 s grid from the
  session's first sample; the kNN fix of an epoch depends on its vector alone;
* the straight-walking flag of a step looks back two steps;
* a step counts inside a walking bout (:func:`pocketnav.imu.handheld.walking_bouts`: three in a
  row at most 1 s apart), as an event at the time its bout is known: its reach is two steps
  either side; while the newest bout is too short to be known, the window keeps the step
  before it (its first step's Weinberg factor reaches back there, :func:`_weinberg_reach`);
* the gyro step heading of a gyro venue is carried from batch to batch
  (:class:`pocketnav.imu.handheld.GyroHeadingStream`, fed every new IMU and orientation sample).

:class:`VenueIncremental` therefore keeps, per line type, only the rows of the last
:data:`MARGIN_S` seconds before the last final time (plus what came since): a range of the
tracker's stored rows (:class:`pocketnav.readers._getsensordata_stream.StreamRows`: every line
was converted to numbers once, on arrival). The window's session is the batch reader's
(:func:`pocketnav.readers.getsensordata.session_from_rows`) of those rows, built from per-row
values carried from batch to batch (:class:`pocketnav.live.window.WindowReader`: each row looked
at once; the reader itself reads any window that may hold a row it refuses). It then runs the
step detector on the batch grid (the same grid points: start + i x the grid step, as
``numpy.arange`` makes them), and makes final every event older than :data:`LAG_S` before the
newest record (``final_until``). Final events go through the venue EKF once, from the carried
state, covariance and own path (:func:`pocketnav.fusion.venue_ekf.run_venue_ekf`'s ``x0``/``P0``/
``path``: every final step's row, 7 floats, which the own-path measurement reads); the
events after ``final_until`` are a provisional tail run from the carried state after every batch
(they are the current estimate, and may still change).

The clock offset: the reader puts the IMU (and the orientation and pressure, the same sensor
clock) on the AppTs time base with the median of ``AppTs - SensorTs`` over the ACCE lines. The
incremental front-end uses the running median over every ACCE line received so far
(:attr:`offset_s`); the batch run uses the whole file's. An event made final early keeps the time
stamp of the offset then: it differs from the batch's by the change of the median since (up to
about 1 ms on IPIN 2023 files, ``docs/service.md``). Positions are unaffected to 1e-9 m (steps,
their yaw and the pressure move together). :meth:`pocketnav.live.Tracker.finish` re-runs the
batch pipeline once on everything, so the finished track is the batch track exactly.
"""

from __future__ import annotations

import bisect
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.fusion.venue_ekf import FIX, STEP, run_venue_ekf
from pocketnav.imu.handheld import (
    BOUT_MAX_GAP_S,
    BOUT_MIN_STEPS,
    HANDHELD,
    GyroHeadingStream,
    grid_steps,
    walking_bouts,
    yaw_at,
)
from pocketnav.live.window import WindowReader
from pocketnav.readers._getsensordata_env import offset_until
from pocketnav.readers._getsensordata_stream import StreamRows
from pocketnav.rss.fingerprint import epoch_rss
from pocketnav.session import Session
from pocketnav.venue.model import Venue
from pocketnav.venue.steps import (
    arbiter_half_life,
    arbiter_state,
    arbitrate_heading,
    straight_steps,
)
from pocketnav.venue.track import knn_by_floor, merge_events, method_params
from pocketnav.venue.walk import STAIR_REACH_S, Walk

FloatArray = NDArray[np.float64]

LAG_S = 3.0
"""An event older than this before the newest record is final: equal to the batch's (measured
1.3 s on a 5-minute IPIN 2023 logfile by ``scripts/live_finality.py``; 3 s leaves room for the
step detector's right-hand reach: filter, prominence, the next peak)."""
MARGIN_S = 6.0
"""The rows kept before the last final time (and before the newest final step, which the next
step's Weinberg factor reaches back to): the step detector's left-hand reach (the filter's
transient, the prominence's left base); at least the venue's longest RSS window + 2 s. 0.5 s
breaks the equality with the batch on the 5-minute IPIN 2023 logfile, 6 s and 12 s keep it."""
INCREMENTAL = ("pdr", "pdr-hde", "fused")
IMU_TAGS = ("ACCE", "GYRO")
RADIO_TAGS = ("WIFI", "BLE4")
"""The radio's stored line types (left out of the window when the method does not use them)."""


def incremental_ok(venue: Venue, method: str) -> bool:
    """Whether the venue method runs incrementally: ``pdr``, ``pdr-hde``, and ``fused`` with an
    unbounded kNN search or the radio off (a bounded search centres each epoch's search on a
    second, dead-reckoning filter; ``knn``, ``wls`` and that case re-run the batch pipeline after
    each batch), in a venue
    whose step heading is the yaw or the gyro heading (carried from batch to batch,
    :class:`pocketnav.imu.handheld.GyroHeadingStream`): a blended heading
    (:attr:`Venue.heading_tau_s`, a filter state the window does not carry) re-runs the batch
    pipeline. The stair-step length factor is applied in the window, which keeps the stair
    test's reach of pressure before each step."""
    if venue.heading_tau_s > 0:
        return False
    prm = venue.params  # a bounded search matters only with the radio on
    return method in INCREMENTAL and (method != "fused" or not math.isfinite(prm.knn_radius_m)
                                      or not prm.takes_fixes)


def _weinberg_reach(detected: FloatArray, t_fin: float) -> float | None:
    """The detected step whose time the window keeps :data:`MARGIN_S` before (None: no step up
    to ``t_fin`` yet): the newest detected step up to ``t_fin`` (the next step's Weinberg factor
    reaches back to it), or, while the walking bout of the newest ones is still open (its last
    step within ``BOUT_MAX_GAP_S`` of ``t_fin``) and shorter than ``BOUT_MIN_STEPS`` (none of
    its steps is known yet to be walking, :func:`pocketnav.imu.handheld.walking_bouts`), the
    step before that bout, which its first step's Weinberg factor reaches back to."""
    done = detected[detected <= t_fin]
    if not len(done):
        return None
    if t_fin - done[-1] > BOUT_MAX_GAP_S:
        return float(done[-1])
    gaps = np.flatnonzero(np.diff(done) > BOUT_MAX_GAP_S)
    first = int(gaps[-1]) + 1 if len(gaps) else 0  # the newest bout's first step
    if len(done) - first >= BOUT_MIN_STEPS:
        return float(done[-1])
    return float(done[first - 1] if first > 0 else done[first])


def _restamp(obj: Any, d: float) -> Any:
    """The record on another clock offset: its times shifted by ``d`` (the reader checked them;
    a shift keeps them ordered and finite, so the record is not validated again)."""
    if obj is not None:
        t = obj.t_s + d
        t.setflags(write=False)
        object.__setattr__(obj, "t_s", t)
    return obj


def _median_of_counts(keys: list[float], counts: list[int], n: int) -> float:
    """``numpy.median`` of ``n`` values given as their sorted distinct ``keys`` and a count each
    (the same number: the middle value, or the mean of the two middle ones)."""
    cum = list(itertools.accumulate(counts))
    out = [keys[bisect.bisect_right(cum, m)] for m in ((n - 1) // 2, n // 2)]  # first cum > m
    return float(np.mean(np.array(out))) if out[0] != out[1] else float(out[0])


class VenueIncremental:
    """The incremental venue front-end and its carried EKF state (module docstring)."""

    def __init__(self, venue: Venue, method: str):
        if not incremental_ok(venue, method):
            raise InputError(f"{method}: not an incremental venue method ({', '.join(INCREMENTAL)}"
                             ", fused only with an unbounded kNN search)")
        self.venue, self.method = venue, method
        self.params = method_params(venue.params, method)
        fp = venue.fingerprints
        # the radio only where the method's filter uses it (as the batch track: no kNN fixes,
        # and no WIFI / BLE4 rows in the window, when the venue switched the radio off)
        self.maps = fp.maps() if method == "fused" and fp is not None \
            and self.params.takes_fixes else {}
        self.windows = None if fp is None or None not in self.maps else \
            dict(sorted((k, float(v)) for k, v in fp.windows_s.items()))
        stairs = [STAIR_REACH_S + 0.5] if venue.stair_factor != 1.0 else []  # the stair test's
        # reach of pressure, when the venue has a stair factor (else the test is not run)
        self.margin_s = max([MARGIN_S, *stairs]
                            + [w + 2.0 for w in (self.windows or {}).values()])
        self.win: dict[str, int] = {}  # tag -> the index of the window's first row
        self.reader = WindowReader(venue.heading_gyro_dps > 0)  # the window's session from
        # carried per-row values
        self._off_keys: list[float] = []  # AppTs - SensorTs of the ACCE lines: the distinct
        self._off_counts: list[int] = []  # values, sorted, and a count each (both clocks tick in
        # ms: few distinct values, ~650 over 5 minutes, a few dozen new a batch)
        self._n_offsets = 0
        self._acc_seen = 0
        self._acc_last: float | None = None
        self.offset_s: float | None = None
        self.t_fin = -math.inf  # events at or before it are final
        self.start: tuple[float, FloatArray, int] | None = None
        self.p_t0: float | None = None
        self._p_t0_final = False
        self._imu0_sensor: float | None = None
        self._radio0: float | None = None
        self.x: FloatArray | None = None
        self.P: FloatArray | None = None
        self.path: FloatArray | None = None  # the filter's own path (venue_ekf's ``path``)
        self.psi_prev = np.zeros(0)
        self.final: list[dict[str, Any]] = []
        self.tail: dict[str, Any] | None = None
        self._cat: dict[str, Any] | None = None
        self.last_step_psi = math.nan
        self.last_peak_t = math.inf  # the step the next final step's Weinberg factor reaches
        # back to (_weinberg_reach): the window keeps MARGIN_S before it too
        self.n_updates = 0
        # the gyro step heading (a gyro venue), on the sensor clock: the stream and the headings
        # it gave out (kept back to the window's start)
        self.gyro = GyroHeadingStream(venue.heading_gyro_dps) if venue.heading_gyro_dps > 0 \
            else None
        self._gyro_out = (np.zeros(0), np.zeros(0), np.zeros(0))  # t, heading, gyro's only
        self.arb = arbiter_state()  # the heading arbiter's after the last final step
        self.arbiter_steps = arbiter_half_life(venue, self.params.hde_gate_rad > 0)  # as the batch

    # ------------------------------------------------------------------------------ rows
    def _advance_rows(self, rows: dict[str, StreamRows], n_rows: dict[str, int],
                      t_keep: float) -> dict[str, tuple[int, int]]:
        """The window's rows: per type, the released rows up to ``n_rows`` from the first one at
        or after ``t_keep`` (IMU rows by SensorTs + the offset; the window's start only moves
        forward and keeps 2 IMU rows), as a range of the stored rows (first, end) per type
        that has rows in it."""
        out: dict[str, tuple[int, int]] = {}
        for tag, full in rows.items():
            if self.windows is None and tag in RADIO_TAGS:
                continue  # no radio in the window: the filter does not use it
            n = n_rows.get(tag, 0)
            i0 = self.win.get(tag, 0)
            thr = t_keep - (self.offset_s or 0.0) if tag in IMU_TAGS else t_keep
            k = int(np.searchsorted(full.times(n), thr, side="left"))
            drop = min(max(k - i0, 0), n - i0 - 2 if tag in IMU_TAGS else n - i0)
            if drop > 0:
                i0 += drop
            self.win[tag] = i0
            if n > i0:
                out[tag] = (i0, n)
        return out

    def _running_offset(self, rows: dict[str, StreamRows], n: int) -> float | None:
        acc = rows.get("ACCE")
        if acc is not None and n > self._acc_seen:
            a = acc.numbers(n)
            if a is not None:
                app, sen = a[self._acc_seen:n, 0], a[self._acc_seen:n, 1]
                prev = np.concatenate([[np.nan if self._acc_last is None else self._acc_last],
                                       sen[:-1]])
                new = sen != prev  # the reader drops a repeated SensorTs
                vals, cnt = np.unique(app[new] - sen[new], return_counts=True)
                keys, counts = self._off_keys, self._off_counts
                for v, c in zip(vals.tolist(), cnt.tolist(), strict=True):
                    i = bisect.bisect_left(keys, v)
                    if i < len(keys) and keys[i] == v:
                        counts[i] += c
                    else:
                        keys.insert(i, v)
                        counts.insert(i, c)
                self._n_offsets += int(new.sum())
                self._acc_last = float(sen[-1])
            self._acc_seen = n
        if len(self._off_keys):
            self.offset_s = _median_of_counts(self._off_keys, self._off_counts, self._n_offsets)
        return self.offset_s

    # ------------------------------------------------------------------------------ step
    def step(self, rows: dict[str, StreamRows], counts: dict[str, int], header: dict[str, str],
             name: str, meta: dict[str, Any], t_hi: float,
             n_rows: dict[str, int] | None = None) -> str:
        """Process the records released up to ``n_rows`` (default: all), the newest at ``t_hi``.
        Returns the status ("tracking" or "waiting: why"); InputError when the window cannot be
        read (the caller keeps the state it had)."""
        n_rows = n_rows or {k: len(r.fields) for k, r in rows.items()}
        off = self._running_offset(rows, n_rows.get("ACCE", 0))
        t_fin = t_hi - LAG_S
        t_keep = min(self.t_fin, t_fin, self.last_peak_t) - self.margin_s
        win = self._advance_rows(rows, n_rows, t_keep)
        # no beacon table: the venue knows its transmitters (the window would re-project it);
        # the reader's session of the window, from per-row values carried (live.window)
        s = self.reader.session(rows, win, counts, header, Path(name), self.venue.frame)
        s.meta.update(meta)
        s.meta["name"] = name
        off_w = (s.meta.get("source") or {}).get("clock", {}).get("offset_s")
        if off is not None and off_w is not None and s.imu is not None:
            d = off - float(off_w)
            s.imu, s.pressure, s.orientation = (_restamp(s.imu, d), _restamp(s.pressure, d),
                                                _restamp(s.orientation, d))
        if self._imu0_sensor is None and s.imu is not None and off is not None:
            self._imu0_sensor = float(s.imu.t_s[0]) - off
            radio = [float(w.t_s[0]) for w in s.wifi.values() if len(w)]
            self._radio0 = min(radio) if radio else None
        walk = Walk(s.name, s, np.zeros(0), np.zeros(0), None, {}, None)  # pressure, device
        self._feed_gyro(s, rows.get("ACCE"), n_rows.get("ACCE", 0))
        detected, steps = self._steps(walk, s)
        reach = _weinberg_reach(detected, t_fin)
        if self.start is None:
            lm = s.landmarks
            if lm is None or not len(lm):
                self.t_fin = max(self.t_fin, t_fin)  # nothing to make final before the start
                if reach is not None:
                    self.last_peak_t = reach
                return "waiting: no landmark yet (a venue track starts at the first)"
            fl = s.meta.get("landmarks_floor")
            self.start = (float(lm.t_s[0]), np.array([lm.x_m[0], lm.y_m[0]]),
                          0 if fl is None else int(fl[0]))
        t0, p0, f0 = self.start
        if not self._p_t0_final:
            p = walk.pressure_at(np.array([t0]))
            self.p_t0 = None if p is None else float(p[0])
            self._p_t0_final = t_fin >= t0
        lo = max(self.t_fin, t0)
        fixes = self._fixes(walk, s, steps[0], lo)
        fin = self._events(steps, fixes, lo, t_fin, self.psi_prev, self.arb)
        psi_after, arb_after = self.psi_prev, self.arb
        if fin is not None:
            arb_after = fin["_arb"]
            psi_after = np.concatenate([self.psi_prev, fin["step_psi_rad"][fin["kind"] == STEP]]
                                       )[-2:]
        x, P, path = self.x, self.P, self.path
        out_f = self._filter(fin, x, P, path, p0)
        if out_f is not None and len(out_f["t_s"]):
            x, P, path = out_f["_x"], out_f["_P"], out_f["_path"]
        tail = self._events(steps, fixes, max(t_fin, lo), math.inf, psi_after, arb_after)
        out_t = self._filter(tail, x, P, path, p0)
        # commit
        if fin is not None and t_fin > self.t_fin:
            if out_f is not None and len(out_f["t_s"]):
                self.final.append(out_f)
                self._cat = None
                st = out_f["kind"] == STEP
                if st.any():
                    self.last_step_psi = float(out_f["step_psi_rad"][st][-1])
            self.x, self.P, self.path = x, P, path
            self.psi_prev, self.arb = psi_after, arb_after
        self.t_fin = max(self.t_fin, t_fin)
        if reach is not None:
            self.last_peak_t = reach
        self.tail = out_t
        self.n_updates += 1
        return "tracking"

    def _steps(self, walk: Walk, s: Session
               ) -> tuple[FloatArray, tuple[FloatArray, FloatArray, FloatArray, FloatArray,
                                            FloatArray]]:
        """The detected steps' times, and the walking steps' known times, lengths, headings
        (as :meth:`pocketnav.venue.walk.Walk.steps_with`), own times and headings without the
        gyro's hand-over (the heading arbiter's other candidate) of the window on the batch's 50 Hz
        grid. A walking bout (:func:`pocketnav.imu.handheld.walking_bouts`) reaches back by
        ``BOUT_MIN_STEPS - 1`` gaps of at most ``BOUT_MAX_GAP_S`` (2 s), inside the window's
        6 s before the last final time; a bout not yet long enough at the window's end has no
        step yet (its steps come when it is, with that time)."""
        none = (np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
        imu = s.imu
        ori = s.orientation
        if imu is None or len(imu) < 10 or ori is None or len(ori) < 2 \
                or self._imu0_sensor is None or self.offset_s is None:
            return np.zeros(0), none
        cfg = HANDHELD
        fs = cfg.resample_hz
        start = self._imu0_sensor + self.offset_s
        delta = (start + 1.0 / fs) - start  # numpy.arange's step: grid i is start + i * delta
        i_lo = max(int(math.ceil((float(imu.t_s[0]) - start) / delta)), 0)
        i_hi = int(math.ceil((float(imu.t_s[-1]) - start) / delta))
        tg = start + np.arange(i_lo, max(i_hi, i_lo), dtype=float) * delta
        tg = tg[(tg >= imu.t_s[0]) & (tg < imu.t_s[-1])]
        if not len(tg):
            return np.zeros(0), none
        pk, w, _ = grid_steps(imu, tg, cfg)
        t_all = tg[pk]
        keep, known = walking_bouts(t_all)
        t_st, w, known = t_all[keep], w[keep], known[keep]
        k, off = self.venue.pdr_for(walk.device)
        length = k * w
        if self.venue.stair_factor != 1.0:  # as Walk.steps_with
            length = np.where(walk.stairs_at(t_st), self.venue.stair_factor * length, length)
        gt, gh, gg = self._gyro_out
        if self.gyro is None or not len(gt):  # the yaw (a gyro venue's before its anchor, or
            psi = yaw_at(ori, t_st) + off  # a recording without a gyroscope)
            psi_b = psi
        else:  # the gyro heading's interpolation (gyro_heading's); a step after its newest
            psi = np.interp(t_st - self.offset_s, gt, gh) + off  # sample takes that sample's
            # (provisional: the tail); and without the hand-over (the arbiter's other candidate)
            psi_b = np.interp(t_st - self.offset_s, gt, gg) + off
        return t_all, (known, length, psi, t_st, psi_b)

    def _feed_gyro(self, s: Session, acc: StreamRows | None, n_acc: int) -> None:
        """Feed the window's new IMU and orientation samples to the gyro heading (a gyro venue
        whose recording has a gyroscope and the rotation vector), on the sensor clock (the
        window's times less the running offset, which may still move); its start is the first
        landmark's time on that clock, with the median of ``AppTs - SensorTs`` over the ACCE
        lines up to it (every one of them has been released: the batch reader's
        ``clock["offset_at_start_s"]``, :attr:`pocketnav.venue.walk.Walk.gyro_start_s`)."""
        imu, ori, off = s.imu, s.orientation, self.offset_s
        if self.gyro is None or off is None or imu is None or imu.gyr_b_radps is None \
                or ori is None or ori.quat_xyz is None:
            return
        lm = s.landmarks
        if self.gyro.t0_s is None and (self.start is not None or (lm is not None and len(lm))):
            t0 = self.start[0] if self.start is not None else float(lm.t_s[0])  # type: ignore[union-attr]
            a = acc.numbers(n_acc) if acc is not None and n_acc else None
            at = None if a is None else offset_until(a[:n_acc, 0], a[:n_acc, 1], t0)
            self.gyro.set_start(t0 - (off if at is None else at))
        ti, to = imu.t_s - off, ori.t_s - off
        # a sample fed before comes back from the window with its time re-made (1e-13 s apart)
        last_i, last_o = self.gyro.fed_until
        mi, mo = ti > last_i + 1e-6, to > last_o + 1e-6
        if not (mi.any() or mo.any()):
            return
        t, h, g = self.gyro.feed(ti[mi], imu.gyr_b_radps[mi], to[mo], ori.quat_xyz[mo],
                                 ori.yaw_rad[mo])
        gt, gh, gg = self._gyro_out
        keep = gt >= min(float(ti[0]), float(to[0])) - 1.0  # back to the window's start
        self._gyro_out = (np.concatenate([gt[keep], t]), np.concatenate([gh[keep], h]),
                          np.concatenate([gg[keep], g]))

    def _floors(self, walk: Walk, t: FloatArray) -> NDArray[np.int64]:
        """The barometric floor at times ``t`` (as ``baro_floors``, from the pressure at the
        start)."""
        assert self.start is not None
        f0 = self.start[2]
        p = walk.pressure_at(t) if len(t) else None
        if p is None or self.p_t0 is None:
            return np.full(len(t), f0, dtype=np.int64)
        return self.venue.floor_of(p, self.p_t0, f0)

    def _fixes(self, walk: Walk, s: Session, step_t: FloatArray, lo: float
               ) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
        """The kNN fixes (times, positions) of the epochs after ``lo`` (as ``knn_fixes`` with
        barometric floors), and the floor at every fix and step time after ``lo`` (sorted
        times, floors: one pressure look-up)."""
        t = np.zeros(0)
        rss = np.zeros((0, 0))
        cols: list[str] = []
        if self.windows is not None and (self._radio0 is not None
                                         or self._imu0_sensor is not None):
            firsts = [] if self._radio0 is None else [self._radio0]
            if self._imu0_sensor is not None and self.offset_s is not None:
                firsts.append(self._imu0_sensor + self.offset_s)
            v = epoch_rss(s.wifi, self.windows, float(min(firsts)), s.t_end_s)
            sel = v.t_s > lo
            t, rss, cols = v.t_s[sel], v.rss_dbm[sel], v.transmitters
        tt = np.unique(np.concatenate([t, step_t[step_t > lo]]))
        floors = self._floors(walk, tt)
        xy, _, _ = knn_by_floor(self.maps, t, rss, cols, floors[np.searchsorted(tt, t)])
        ok = np.isfinite(xy[:, 0])
        return t[ok], xy[ok], tt, floors

    def _events(self, steps: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
                fixes: tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64]],
                lo: float, hi: float, psi_prev: FloatArray, arb: FloatArray
                ) -> dict[str, Any] | None:
        """The events in ``(lo, hi]`` as the batch's ``_events`` orders them (steps by the time
        they are known, taken after the start), their headings arbitrated as the batch's
        (:func:`pocketnav.venue.steps.step_headings`) from the arbiter's state ``arb`` after the
        steps before (``_arb``: its state after these)."""
        if hi <= lo:
            return None
        assert self.start is not None
        t_st, len_st, psi_st, own, psi_b = steps
        m = (t_st > lo) & (t_st <= hi) & (own > self.start[0])
        f_t, f_xy, tt, floors = fixes
        mf = (f_t > lo) & (f_t <= hi)
        psi = psi_st[m]
        if self.arbiter_steps > 0:
            psi, arb = arbitrate_heading(psi, psi_b[m], self.venue.directions_rad,
                                         self.arbiter_steps, arb)
        hist = np.concatenate([psi_prev[-2:], psi])
        merged = merge_events(t_st[m], len_st[m], psi, straight_steps(hist)[len(psi_prev[-2:]):],
                              f_t[mf], f_xy[mf])
        ev = dict(zip(("t_s", "kind", "step_len_m", "step_psi_rad", "fix_xy", "straight"), merged,
                      strict=True))
        ev["floor"] = floors[np.searchsorted(tt, ev["t_s"])]
        ev["_arb"] = arb
        return ev

    def _filter(self, ev: dict[str, Any] | None, x: FloatArray | None, P: FloatArray | None,
                path: FloatArray | None, p0: FloatArray) -> dict[str, Any] | None:
        if ev is None:
            return None
        if x is None:
            x = np.array([p0[0], p0[1], 0.0])
        if not len(ev["t_s"]):
            return {k: v for k, v in ev.items() if k not in ("fix_xy", "straight", "_arb")} | {
                "xy_m": np.zeros((0, 2)), "cov_m2": np.zeros((0, 2, 2)), "bias_rad": np.zeros(0),
                "used": np.zeros(0, bool), "_x": x, "_P": P, "_path": path}
        v = self.venue
        run = run_venue_ekf(ev["t_s"], ev["kind"], ev["step_len_m"], ev["step_psi_rad"],
                            ev["fix_xy"], x, np.array(v.directions_rad), ev["straight"],
                            self.params, v.corridors, v.corridor_floor, ev["floor"], P0=P,
                            path=path)
        return {"t_s": ev["t_s"], "xy_m": run.x[:, :2], "floor": ev["floor"],
                "cov_m2": run.P[:, :2, :2], "kind": ev["kind"], "step_len_m": ev["step_len_m"],
                "step_psi_rad": ev["step_psi_rad"], "bias_rad": run.x[:, 2], "used": run.used,
                "_x": run.x[-1].copy(), "_P": run.P[-1].copy(), "_path": run.path}

    # ------------------------------------------------------------------------------ output
    def events(self) -> dict[str, Any]:
        """The event track so far (the start row, the final events, the provisional tail), as
        :func:`pocketnav.venue.track.filter_events` gives it, plus ``final_until_s``."""
        if self.start is None:
            raise InputError("no venue events yet: no landmark")
        if self._cat is None:
            t0, p0, f0 = self.start
            P0 = np.eye(2) * self.params.pos0_sigma_m ** 2
            head = {"t_s": np.array([t0]), "xy_m": p0[None], "floor": np.array([f0]),
                    "cov_m2": P0[None], "kind": np.array([-1]), "step_len_m": np.zeros(1),
                    "step_psi_rad": np.array([np.nan]), "bias_rad": np.zeros(1),
                    "used": np.zeros(1, bool)}
            self._cat = {k: np.concatenate([head[k]] + [c[k] for c in self.final])
                         for k in head}
        parts = [self._cat] + ([self.tail] if self.tail is not None else [])
        out: dict[str, Any] = {k: np.concatenate([p[k] for p in parts]) for k in self._cat}
        out["n_fixes"] = int(np.sum(out["kind"] == FIX))
        out["n_fixes_used"] = int(out.pop("used").sum())
        out["final_until_s"] = self.t_fin
        return out

    def latest(self, speed_window_s: float) -> dict[str, Any]:
        """The newest event's time, position, covariance, floor, the step lengths of the last
        ``speed_window_s`` over it, and the last step's heading plus the filter's bias."""
        assert self.start is not None
        recent: list[dict[str, Any]] = []
        t_end = math.nan
        back = itertools.chain([self.tail] if self.tail is not None else [], reversed(self.final))
        for c in back:  # the non-empty chunks, from the newest back to the first that starts a
            if not len(c["t_s"]):  # window before the end (not every chunk of the session)
                continue
            if not recent:
                t_end = float(c["t_s"][-1])
            recent.insert(0, c)
            if c["t_s"][0] <= t_end - speed_window_s:
                break
        if not recent:
            t0, p0, f0 = self.start
            return {"t_s": t0, "xy": p0, "cov": np.eye(2) * self.params.pos0_sigma_m ** 2,
                    "floor": f0, "speed": 0.0, "heading": None}
        last = recent[-1]
        t = float(last["t_s"][-1])
        kind = np.concatenate([c["kind"] for c in recent])
        tt = np.concatenate([c["t_s"] for c in recent])
        ln = np.concatenate([c["step_len_m"] for c in recent])
        psi = np.concatenate([c["step_psi_rad"] for c in recent])
        win = (kind == STEP) & (tt > t - speed_window_s) & (tt <= t)
        j = np.flatnonzero(kind == STEP)
        h = float(psi[j[-1]]) if len(j) else self.last_step_psi
        heading = None if not math.isfinite(h) else \
            float(np.angle(np.exp(1j * (h + float(last["bias_rad"][-1])))))
        return {"t_s": t, "xy": last["xy_m"][-1], "cov": last["cov_m2"][-1],
                "floor": int(last["floor"][-1]), "speed": float(ln[win].sum() / speed_window_s),
                "heading": heading}
