"""One recording prepared for a venue: its steps, the phone's yaw at each step, its pressure, its
per-epoch RSS vectors and, for a survey walk, its landmark reference.

Everything a venue is built from (:mod:`pocketnav.venue.build`) and everything a track is made from
(:mod:`pocketnav.venue.track`) is computed here once per recording, so that cross-validation over
many settings never reads or filters a recording twice.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.imu.carry import detect_carry, walk_carry_changes
from pocketnav.imu.handheld import (
    complementary_heading,
    gyro_heading_pair,
    handheld_steps,
    walking_bouts,
    yaw_at,
)
from pocketnav.records import Landmarks, Orientation
from pocketnav.reference import step_reference_positions
from pocketnav.rss.fingerprint import EpochRss, epoch_rss
from pocketnav.session import Session

FloatArray = NDArray[np.float64]

PRESSURE_SMOOTH_S = 1.0
"""Pressure is the median over this window around each time (the sensor's noise is ~0.01 hPa)."""
STAIR_WINDOW_S = 6.0
STAIR_RATE_HPA_S = 0.012
"""A step is a stair step when the pressure changed by more than ``STAIR_RATE_HPA_S`` per second
(0.1 m/s vertical at 0.12 hPa/m) over the ``STAIR_WINDOW_S`` before it, the window ending half a
smoothing window before the step so that no later sample is read (causal). On the 38 IPIN 2023
logfiles this flags at most 6 % of the steps of any level walk (median 0; a 2 s window flagged
13-40 %) and 56-76 % of the steps between two presses on different floors (which include the
landings)."""
STAIR_REACH_S = STAIR_WINDOW_S + PRESSURE_SMOOTH_S
"""How far before a step the stair test reads the pressure (its window, half a smoothing window
before the step, and the median's half window at the far end)."""


@dataclass
class Walk:
    """A prepared recording (module docstring).

    Attributes
    ----------
    name : str
        The session's name (a logfile's stem).
    session : Session
    steps_t_s, weinberg : (S,) float
        Hand-held steps and their Weinberg factors: the steps of walking bouts
        (:func:`pocketnav.imu.handheld.walking_bouts`; :attr:`steps_known_s` when each is known).
    step_yaw_rad : (S,) float or None
        The phone's yaw at each step (None without orientation lines).
    carry : dict
        :func:`pocketnav.imu.carry.detect_carry`.
    landmarks_floor : (L,) int or None
        The floor of each landmark press.
    notes : list of str
        What could not be computed and why.
    """

    name: str
    session: Session
    steps_t_s: FloatArray
    weinberg: FloatArray
    step_yaw_rad: FloatArray | None
    carry: dict[str, Any]
    landmarks_floor: NDArray[np.int64] | None
    notes: list[str] = field(default_factory=list)
    _vectors: dict[tuple[tuple[str, float], ...], EpochRss] = field(default_factory=dict)
    _stairs: NDArray[np.bool_] | None = None
    _headings: dict[tuple[float, float], FloatArray] = field(default_factory=dict)
    _gyro: dict[float, tuple[FloatArray, FloatArray] | None] = field(default_factory=dict)
    _gyro_only: dict[float, FloatArray | None] = field(default_factory=dict)
    steps_known_s: FloatArray | None = None
    """When each step is known to be walking (:func:`pocketnav.imu.handheld.walking_bouts`):
    the time a causal track applies it (None: :attr:`steps_t_s`)."""
    n_steps_detected: int | None = None
    """The steps the detector found, walking bouts or not (None: :attr:`steps_t_s`'s)."""

    def step_counts(self) -> dict[str, int]:
        """The detected steps and those in walking bouts (the track files' ``steps``)."""
        n = len(self.steps_t_s)
        return {"detected": n if self.n_steps_detected is None else self.n_steps_detected,
                "in_walking_bouts": n}

    @property
    def landmarks(self) -> Landmarks | None:
        return self.session.landmarks

    @property
    def device(self) -> str | None:
        """The phone's model as the recording names it (the per-device step and heading
        calibration of a venue is looked up by it)."""
        d = (self.session.meta.get("devices") or {}).get("phone") or {}
        m = d.get("model") if isinstance(d, dict) else None
        return str(m) if m else None

    @property
    def t_start_s(self) -> float:
        """Where a track starts: the first landmark press (the competition's rule), else the
        session start."""
        lm = self.landmarks
        return float(lm.t_s[0]) if lm is not None and len(lm) else self.session.t_start_s

    @property
    def gyro_start_s(self) -> float:
        """The gyro heading's start (:meth:`step_heading`): :attr:`t_start_s` on the sensor
        clock as a live tracker puts it there when the first landmark comes, with the median of
        ``AppTs - SensorTs`` over the ACCE lines up to it (the reader's
        ``clock["offset_at_start_s"]``), not over the whole file (``offset_s``): the anchor's
        window and the bias estimate's span are then the same samples live and after the fact
        (the two medians differ by up to ~1 ms)."""
        clock = (self.session.meta.get("source") or {}).get("clock") or {}
        at, whole = clock.get("offset_at_start_s"), clock.get("offset_s")
        if at is None or whole is None:
            return self.t_start_s
        return self.t_start_s + (float(whole) - float(at))

    def steps_with(self, weinberg_k: float, heading_offset_rad: float, stair_factor: float = 1.0,
                   heading_tau_s: float = 0.0, heading_gyro_dps: float = 0.0
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Step times (when each is known to be walking, :attr:`steps_known_s`: the events of a
        causal track), lengths (``weinberg_k`` x the Weinberg factor, x ``stair_factor`` on a
        stair step, :meth:`stair_steps`) and headings (:meth:`step_heading` with
        ``heading_tau_s`` and ``heading_gyro_dps``, + ``heading_offset_rad``) of a venue's step
        model (:meth:`Venue.pdr_for`, :attr:`Venue.stair_factor`, :attr:`Venue.heading_tau_s`,
        :attr:`Venue.heading_gyro_dps`); no steps without the yaw."""
        if self.step_yaw_rad is None:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        length = weinberg_k * self.weinberg
        if stair_factor != 1.0:
            length = np.where(self.stair_steps(), stair_factor * length, length)
        t = self.steps_t_s if self.steps_known_s is None else self.steps_known_s
        return t, length, \
            self.step_heading(heading_tau_s, heading_gyro_dps) + heading_offset_rad

    def step_heading(self, tau_s: float, gyro_dps: float = 0.0) -> FloatArray:
        """The phone's heading at each step, computed once per setting: with ``gyro_dps > 0``
        the gyroscope's, anchored at the yaw before the track's start and with a drift faster
        than ``gyro_dps`` deg/s taken out (:func:`pocketnav.imu.handheld.gyro_heading`; the yaw,
        and a note, when the recording has no gyroscope or no rotation vector); else the yaw
        (``tau_s <= 0``, :attr:`step_yaw_rad`) or the yaw blended with the gyro about gravity
        with time constant ``tau_s`` (:func:`pocketnav.imu.handheld.complementary_heading`)."""
        assert self.step_yaw_rad is not None
        if not (tau_s > 0 or gyro_dps > 0):
            return self.step_yaw_rad
        key = (float(tau_s), float(gyro_dps))
        if key not in self._headings:
            ori = self.session.orientation
            assert ori is not None
            if gyro_dps > 0:
                g = self._gyro_series(gyro_dps)
                if g is None:
                    note = ("no gyroscope or no rotation vector (AHRS Quat): the step heading is "
                            "the yaw, not the gyro's")
                    if note not in self.notes:
                        self.notes.append(note)
                    h = self.step_yaw_rad
                else:  # gyro_heading's own interpolation of its series (exact at the samples)
                    h = np.asarray(np.interp(self.steps_t_s, ori.t_s, g))
            else:
                h = complementary_heading(self.session.imu, ori, self.steps_t_s, float(tau_s))
            self._headings[key] = h
        return self._headings[key]

    def _gyro_pair(self, gyro_dps: float) -> tuple[FloatArray, FloatArray] | None:
        """:func:`pocketnav.imu.handheld.gyro_heading_pair` at the orientation samples (None
        where it cannot be made), computed once per threshold for the steps and the calibration."""
        key = float(gyro_dps)
        if key not in self._gyro:
            ori = self.session.orientation
            assert ori is not None
            self._gyro[key] = gyro_heading_pair(self.session.imu, ori, ori.t_s,
                                                self.gyro_start_s, key)
        return self._gyro[key]

    def _gyro_series(self, gyro_dps: float) -> FloatArray | None:
        """:func:`pocketnav.imu.handheld.gyro_heading` at the orientation samples (None where it
        cannot be made)."""
        pair = self._gyro_pair(gyro_dps)
        return None if pair is None else pair[0]

    def step_heading_gyro_only(self, gyro_dps: float) -> FloatArray | None:
        """The gyro heading at each step without its hand-over to the yaw (the arbiter's second
        candidate, :func:`pocketnav.venue.steps.arbitrate_heading`; None where the gyro heading
        cannot be made), interpolated as :meth:`step_heading` interpolates the first."""
        key = float(gyro_dps)
        if key not in self._gyro_only:
            ori = self.session.orientation
            pair = None if ori is None else self._gyro_pair(key)
            self._gyro_only[key] = None if pair is None or ori is None else \
                np.asarray(np.interp(self.steps_t_s, ori.t_s, pair[1]))
        return self._gyro_only[key]

    def heading_orientation(self, gyro_dps: float = 0.0) -> Orientation | None:
        """The heading the venue's offset and spread are fitted on (:func:`calibrate_pdr
        <pocketnav.venue.build.calibrate_pdr>`), at the orientation samples: the gyro heading
        of :meth:`step_heading` with ``gyro_dps > 0``, else the recording's orientation (also
        where the gyro heading cannot be made)."""
        ori = self.session.orientation
        if ori is None or not gyro_dps > 0:
            return ori
        g = self._gyro_series(gyro_dps)
        return ori if g is None else Orientation(ori.t_s, g)

    def stair_steps(self) -> NDArray[np.bool_]:
        """Which steps are stair steps (:data:`STAIR_RATE_HPA_S`; none without a barometer),
        computed once."""
        if self._stairs is None:
            self._stairs = self.stairs_at(self.steps_t_s)
        return self._stairs

    def stairs_at(self, t_s: FloatArray) -> NDArray[np.bool_]:
        """Whether a step at each time ``t_s`` is a stair step (:data:`STAIR_RATE_HPA_S`; none
        without a barometer). It reads the pressure of the :data:`STAIR_REACH_S` before the step
        only (the live tracker's window keeps that much)."""
        t = np.asarray(t_s, dtype=float) - 0.5 * PRESSURE_SMOOTH_S
        p1 = self.pressure_at(t)
        p0 = self.pressure_at(t - STAIR_WINDOW_S)
        if p1 is None or p0 is None:
            return np.zeros(len(t), bool)
        return np.asarray(np.abs(p1 - p0) > STAIR_RATE_HPA_S * STAIR_WINDOW_S)

    def vectors(self, windows_s: dict[str, float]) -> EpochRss:
        """Causal per-epoch RSS vectors with these windows (computed once, then cached)."""
        key = tuple(sorted((k, float(v)) for k, v in windows_s.items()))
        if key not in self._vectors:
            s = self.session
            self._vectors[key] = epoch_rss(s.wifi, dict(key), s.t_start_s, s.t_end_s)
        return self._vectors[key]

    def pressure_at(self, t_s: FloatArray) -> FloatArray | None:
        """Median-smoothed pressure (hPa) at times ``t_s`` (None without a barometer)."""
        pr = self.session.pressure
        if pr is None or len(pr) < 2:
            return None
        t = np.asarray(t_s, dtype=float)
        lo = np.searchsorted(pr.t_s, t - 0.5 * PRESSURE_SMOOTH_S)
        hi = np.searchsorted(pr.t_s, t + 0.5 * PRESSURE_SMOOTH_S)
        out = np.interp(t, pr.t_s, pr.p_hpa)
        has = np.flatnonzero(hi > lo)
        if len(has):  # every window's samples in one row padded with +inf (the pressure is
            # finite: the padding sorts last), one sort, and the middle of each row's own count:
            # numpy.nanmedian's numbers (the mean of the two middle values, (a + b) / 2, for an
            # even count), without its masked-array path (0.33 ms a call on a live window; 0.05)
            c = (hi - lo)[has]
            j = lo[has, None] + np.arange(int(c.max()))[None, :]
            rows = np.sort(np.where(j < hi[has, None], pr.p_hpa[np.minimum(j, len(pr) - 1)],
                                    np.inf), axis=1)
            r = np.arange(len(has))
            out[has] = (rows[r, (c - 1) // 2] + rows[r, c // 2]) / 2.0
        return np.asarray(out)

    def survey_rows(self, windows_s: dict[str, float]) -> tuple[FloatArray, FloatArray,
                                                                 NDArray[np.int64], list[str]]:
        """The fingerprint rows of a survey walk: the vectors measured between its first and last
        landmark press, placed on the landmark reference at the mean time of their measurements
        (advancing with the walk's steps between presses,
        :func:`pocketnav.reference.step_reference_positions`),
        with the floor of the nearest press (on a segment between two floors: the floor of the
        nearer end)."""
        lm = self.landmarks
        if lm is None or len(lm) < 2 or self.landmarks_floor is None:
            raise InputError("a survey walk needs at least two landmarks with floors",
                             self.session.path)
        v = self.vectors(windows_s)
        ok = v.heard & (v.t_meas_s >= lm.t_s[0]) & (v.t_meas_s <= lm.t_s[-1])
        t = v.t_meas_s[ok]
        near = np.abs(t[:, None] - lm.t_s[None, :]).argmin(axis=1)
        return (v.rss_dbm[ok], step_reference_positions(lm, self.steps_t_s, t),
                self.landmarks_floor[near], v.transmitters)


def prepare(session: Session) -> Walk:
    """Prepare a session (module docstring); what is missing becomes a note, not an error."""
    notes: list[str] = []
    imu = session.imu
    if imu is None or len(imu) < 10:
        notes.append("no accelerometer: no steps, the track holds the start")
        st = {"t_s": np.zeros(0), "weinberg": np.zeros(0), "known": np.zeros(0)}
        n_detected = 0
        carry: dict[str, Any] = {"placement": "unknown", "reason": "no IMU"}
    else:
        st = handheld_steps(imu)
        keep, known = walking_bouts(st["t_s"])
        st = {"t_s": st["t_s"][keep], "weinberg": st["weinberg"][keep], "known": known[keep]}
        n_detected = len(keep)
        carry = detect_carry(imu)
        if carry["placement"] != "hand":
            why = f" ({carry['reason']})" if "reason" in carry else ""
            notes.append(f"placement detected as {carry['placement']!r}{why}, not hand-held: "
                         "the hand-held step model may not fit")
        changes = walk_carry_changes(imu, session.landmarks, st["t_s"])
        if changes:
            carry["changes"] = changes
            where = ", ".join(f"{c['placement']} {c['t0_s']:.0f}-{c['t1_s']:.0f} s "
                              f"({c['walking_s']:.0f} s of walking)" for c in changes)
            notes.append(f"placement changes within the walk: {where}; the venue's hand-held "
                         "step model and heading offset fit only the hand-held stretches")
    ori = session.orientation
    if ori is None or len(ori) < 2:
        notes.append("no orientation (AHRS) lines: no absolute heading")
        yaw = None
    else:
        yaw = yaw_at(ori, st["t_s"])
    if session.pressure is None:
        notes.append("no barometer (PRES) lines: the floor stays the start floor")
    if not any(len(w) for w in session.wifi.values()):
        notes.append("no WiFi or BLE: no radio fixes")
    fl = session.meta.get("landmarks_floor")
    lm_floor = None if fl is None else np.asarray(fl, dtype=np.int64)
    if session.landmarks is None or not len(session.landmarks):
        notes.append("no landmarks: the track cannot start at a known position nor be scored")
    return Walk(session.name, session, np.asarray(st["t_s"], dtype=float),
                np.asarray(st["weinberg"], dtype=float), yaw, carry, lm_floor, notes,
                steps_known_s=st["known"], n_steps_detected=n_detected)
