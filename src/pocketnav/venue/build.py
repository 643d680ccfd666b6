"""Learning a venue from survey walks (``pocketnav venue build``).

A survey walk is a recording with landmark presses (position and floor at every turn). From the
walks this module learns (every quantity named in :mod:`pocketnav.venue.model`):

Routes
    Walks whose landmark sequences agree (same positions within ``ROUTE_TOL_M`` and floors) are one
    route: repetitions of a route are never split between fitting and scoring.
Step length and heading (:func:`calibrate_pdr`; per phone model, partially pooled towards the
venue's, with :func:`per_device_pdr`)
    ``K`` = total landmark-segment length / total Weinberg factor of the steps inside them, over
    the segments on one floor; a stair step (the barometer moving, :meth:`Walk.stair_steps`) is
    ``stair_factor`` times shorter, fitted on the segments that change floor;
    heading offset = the length-weighted circular mean of ``segment direction - mean yaw`` over
    straight segments with a coherent yaw (:func:`pocketnav.imu.handheld.segment_heading_offsets`);
    corridor directions (:func:`corridor_directions`): the segment directions modulo 180 degrees,
    clustered.
Floor levels (:func:`floor_levels`)
    Every walk that changes floor gives the median pressure at each floor's presses; levels and a
    per-walk offset are solved by least squares, the highest floor at 0. A floor that no such walk
    visits is interpolated linearly in floor number between the known levels (held beyond them);
    floor numbers are taken as contiguous, so a floor between two surveyed ones is included.
    Without a walk that changes floor, levels follow the standard atmosphere (0.12 hPa/m) at
    ``DEFAULT_FLOOR_HEIGHT_M`` per floor number, and the venue says so.
Fingerprints (:func:`fingerprints`)
    Every walk's per-epoch RSS vectors between its first and last press, on its landmark reference.
Transmitters (:func:`pocketnav.venue.transmitters.transmitter_table`)
    Per transmitter, its floor, position with uncertainty and log-distance model where one fits.
Corridors (:func:`corridor_segments`)
    The survey's straight landmark-to-landmark segments, each kept once.
Filter settings (:func:`choose_settings`)
    The fingerprint windows, ``k``, a global or a local kNN search (around the dead-reckoning
    prior), the fix sigma,
    the building-direction gate, the corridor gate and the own-path gate (the walk's own earlier
    steps as corridors, ``VenueEkfParams.own_path_gate_m``) of the fused filter, the time constant of
    the step heading's blend of the yaw with the gyro (``heading_tau_s``, 0 = the yaw alone,
    :func:`pocketnav.imu.handheld.complementary_heading`) and the heading filter's noise pair
    (the bias random walk per step and the building-direction sigma,
    :attr:`BuildGrid.heading_noise_deg`) are chosen by leave-route-out over the
    survey walks: each route is tracked with a venue
    learnt from the other routes only, and each setting gets its pooled competition score (p75 of
    the landmark errors, :func:`pocketnav.metrics.competition_score`). The one-standard-error rule
    (Breiman et al. 1984; Hastie et al., *Elements of Statistical Learning*, 7.10) then picks the
    simplest setting whose score is within one standard error of the best one (the error's standard
    error from a bootstrap over the routes, :data:`SE_BOOTSTRAP` draws with a fixed seed): simplest
    is the fewest optional parts switched on (building directions, radio fixes, a local kNN search,
    corridors, the own path, the gyro blend; the per-phone constants where
    :attr:`BuildGrid.per_device_k` offers one for every phone as well), ties to the lower score (a noise pair is a
    level, not a part). The heading blend and the noise pair are chosen first, on the dead
    reckoning alone (:func:`choose_heading_tau`: each heading option scored by its best row, the
    step-model and gate settings profiled out, since the second stage chooses them again; the own
    path is not in it: a position measurement, chosen with the radio in the second stage), the
    other settings then with them. With a single route there is nothing to cross-validate: the defaults are kept
    (the yaw alone) and the venue says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav import __version__
from pocketnav.errors import InputError
from pocketnav.fusion.venue_ekf import VenueEkfParams
from pocketnav.geo import LocalFrame
from pocketnav.imu.handheld import (
    fit_heading_offset,
    fit_weinberg_k,
    segment_heading_offsets,
    segment_steps,
)
from pocketnav.metrics import competition_score
from pocketnav.rss.fingerprint import align_columns
from pocketnav.venue.crossval import Search, heading_errors, settings_errors
from pocketnav.venue.crossval import score_walk as score_walk  # re-exported (its home before)
from pocketnav.venue.model import Fingerprints, Venue
from pocketnav.venue.pooling import between_variance, ratio_variance, shrink
from pocketnav.venue.select import SE_BOOTSTRAP, one_se, one_se_heading
from pocketnav.venue.select import n_parts as n_parts  # re-exported (its home before)
from pocketnav.venue.select import route_bootstrap_se as route_bootstrap_se  # re-exported
from pocketnav.venue.steps import ARBITER_HALF_LIFE_STEPS
from pocketnav.venue.transmitters import transmitter_table
from pocketnav.venue.walk import Walk

FloatArray = NDArray[np.float64]

ROUTE_TOL_M = 1.0
DEFAULT_FLOOR_HEIGHT_M = 4.0
HPA_PER_M = 0.12
MIN_TX_PER_FLOOR = 3
HDE_YAW_GATE_SD = 2.5
"""The building-direction measurement needs the step's own calibrated yaw within this many of the
survey's heading-offset spreads (``heading_spread_rad``, the circular SD of ``segment direction -
yaw`` over its straight segments) of a corridor axis (``VenueEkfParams.hde_yaw_gate_rad``): 2.5 SD
keeps about 99 % of the survey's own segments and drops a corridor 25 deg or more off the axes."""
TX_WINDOW_S = 4.0
"""The transmitter table is fitted on every receiver's vectors with this window, whatever windows
the fingerprint filter chose."""


@dataclass(frozen=True)
class BuildGrid:
    """The settings :func:`choose_settings` chooses from."""

    windows: tuple[tuple[tuple[str, float], ...], ...] = (
        (("wifi", 4.0),), (("ble", 4.0), ("wifi", 8.0)))
    k: tuple[int, ...] = (4, 12)
    fix_sigma_m: tuple[float, ...] = (10.0, 16.0, 24.0, 32.0, 48.0, float("inf"))
    hde_gate_deg: tuple[float, ...] = (0.0, 25.0, 35.0)
    corridor_gate_m: tuple[float, ...] = (0.0, 3.0, 6.0)
    own_path_gate_m: tuple[float, ...] = (0.0, 3.0)
    """The walk's own path as a corridor (``VenueEkfParams.own_path_gate_m``): off, or matched
    within 3 m across (the survey corridors' smaller gate, about a corridor's width)."""
    per_device_k: tuple[bool, ...] = (True,)
    """A step-length constant per phone model, partially pooled towards the venue's
    (:func:`per_device_pdr`, :mod:`pocketnav.venue.pooling`), or one for every phone. A
    calibration of the step model, which the survey decides by itself (how far each phone's
    constant stands from the venue's against its sampling error), so the default does not cross
    it; ``(False, True)`` offers both to the leave-route-out, counted as a part. Before the
    pooling the default offered both, and with the own path as one more part the
    one-standard-error rule dropped the per-phone constant in 9 of 11 folds although the two
    phones of the shared survey differ by 6.2 standard errors (all 38 walks) (docs/real_venue.md)."""
    knn_radius_m: tuple[float, ...] = (float("inf"), 12.0)
    heading_tau_s: tuple[float, ...] = (0.0, 2.0, 5.0, 10.0)
    heading_gyro_dps: tuple[float, ...] = (0.5, 1.0, 2.0)
    """The gyro heading's bias thresholds, deg/s (:attr:`Venue.heading_gyro_dps`): each an option
    of the heading stage beside the yaw and its blends (:meth:`heading_options`). The
    leave-route-out study chose 0.5 in all 11 folds (docs/real_venue.md)."""
    heading_noise_deg: tuple[tuple[float, float], ...] = ((0.5, 5.0),)
    """(heading-bias random walk per step, building-direction sigma) pairs, degrees
    (``VenueEkfParams.bias_sigma_rad``, ``hde_sigma_rad``); the first is the filter's default.
    Only the default by default: with ``(2.0, 2.5)`` offered too (``HEADING_NOISE_MEASURED``) the
    leave-route-out study chose it in 1 of 11 folds, route 25's, which then lost out of fold (3.89
    -> 5.06 m; pooled ``fused`` 3.49 -> 3.82 m, docs/real_venue.md)."""

    def heading_options(self) -> list[tuple[float, float]]:
        """The heading stage's step headings ``(heading_tau_s, heading_gyro_dps)``: the yaw and
        its blends, then the gyro heading of each threshold."""
        return [(float(t), 0.0) for t in self.heading_tau_s] + \
            [(0.0, float(g)) for g in self.heading_gyro_dps if g > 0]

    def to_dict(self) -> dict[str, Any]:
        return {"windows": [dict(w) for w in self.windows], "k": list(self.k),
                "fix_sigma_m": [None if not np.isfinite(s) else s for s in self.fix_sigma_m],
                "hde_gate_deg": list(self.hde_gate_deg),
                "corridor_gate_m": list(self.corridor_gate_m),
                "own_path_gate_m": list(self.own_path_gate_m),
                "per_device_k": list(self.per_device_k),
                "knn_radius_m": [None if not np.isfinite(r) else r for r in self.knn_radius_m],
                "heading_tau_s": list(self.heading_tau_s),
                "heading_gyro_dps": list(self.heading_gyro_dps),
                "heading_noise_deg": [list(p) for p in self.heading_noise_deg]}


HEADING_NOISE_MEASURED = ((0.5, 5.0), (2.0, 2.5))
"""The noise pairs of the leave-route-out study that measured the choice (``scripts/venue_study.py
--heading-noise-pairs``; docs/real_venue.md)."""


def _survey(walks: Sequence[Walk]) -> list[Walk]:
    out = [w for w in walks if w.landmarks is not None and len(w.landmarks) >= 2
           and w.landmarks_floor is not None]
    if not out:
        raise InputError("venue build: no survey walk (a recording with at least two landmark "
                         "presses with floors)")
    return out


def routes(walks: Sequence[Walk]) -> list[str]:
    """A route label per walk (module docstring): ``"r<i>"`` in order of first appearance."""
    keys: list[tuple[np.ndarray, np.ndarray]] = []
    out = []
    for w in walks:
        lm = w.landmarks
        assert lm is not None and w.landmarks_floor is not None
        xy, fl = np.column_stack([lm.x_m, lm.y_m]), w.landmarks_floor
        for i, (kx, kf) in enumerate(keys):
            if kx.shape == xy.shape and np.array_equal(kf, fl) and \
                    np.max(np.hypot(*(kx - xy).T)) <= ROUTE_TOL_M:
                out.append(f"r{i + 1}")
                break
        else:
            keys.append((xy, fl))
            out.append(f"r{len(keys)}")
    return out


DIRECTION_TOL_RAD = float(np.radians(10.0))
DIRECTION_MIN_SHARE = 0.2
MIN_SEGMENT_M = 3.0


def corridor_directions(lengths_m: np.ndarray, angles_rad: np.ndarray) -> list[float]:
    """The corridors' directions modulo pi: repeatedly, the direction with the most segment length
    within ``DIRECTION_TOL_RAD`` (its members' length-weighted circular mean), its members removed,
    while it holds at least ``DIRECTION_MIN_SHARE`` of the surveyed length (segments shorter than
    ``MIN_SEGMENT_M`` are left out)."""
    keep = lengths_m >= MIN_SEGMENT_M
    w, a = lengths_m[keep].astype(float), np.mod(angles_rad[keep], np.pi)
    total = float(w.sum())
    out: list[float] = []
    while total > 0:
        dist = np.abs(np.angle(np.exp(2j * (a[:, None] - a[None, :])))) / 2.0
        near = dist < DIRECTION_TOL_RAD
        dens = near @ w
        i = int(np.argmax(dens))
        if dens[i] < DIRECTION_MIN_SHARE * total:
            break
        m = near[i] & (w > 0)
        out.append(float(np.mod(np.angle(np.sum(w[m] * np.exp(2j * a[m]))) / 2.0, np.pi)))
        w = np.where(m, 0.0, w)
    return sorted(out)


def heading_offset(walks: Sequence[Walk], heading_gyro_dps: float = 0.0) -> tuple[float, float]:
    """The venue's heading offset and its spread (:func:`calibrate_pdr`'s ``heading_offset_rad``
    and ``heading_spread_rad``): the length-weighted circular mean of ``segment direction -
    heading`` over the walks' coherent straight segments, with the yaw (``heading_gyro_dps`` 0)
    or the gyro step heading."""
    phasors = []
    for w in walks:
        ori = w.heading_orientation(heading_gyro_dps)
        if ori is not None:
            assert w.landmarks is not None
            phasors.append(segment_heading_offsets(ori, w.landmarks))
    return fit_heading_offset(np.concatenate(phasors) if phasors else np.zeros(0, complex))


def calibrate_pdr(walks: Sequence[Walk], heading_gyro_dps: float = 0.0) -> dict[str, Any]:
    """``weinberg_k``, ``stair_factor``, ``heading_offset_rad``, ``heading_spread_rad``,
    ``directions_rad`` (module docstring); with ``heading_gyro_dps > 0`` the offset, its spread
    and the stair factor are those of the gyro step heading
    (:meth:`Walk.heading_orientation`, :meth:`Walk.step_heading`), else of the yaw.

    ``K`` is fitted on the segments between two presses on one floor. The segments that change
    floor (a stairwell: ~45 steps between presses 3.5 m apart, the flights turning back and forth)
    give the stair factor ``f``: the least-squares fit of their landmark vectors ``d`` by the
    dead-reckoned displacements ``D_level + f D_stair`` (``D = sum K w exp(i (yaw + offset))`` of
    their level and stair steps, :meth:`Walk.stair_steps`), clipped to [0, 1]; 1 when the survey
    has no such segment with stair steps and a yaw."""
    lengths, wsum, dirs, seg_len = [], [], [], []
    for w in walks:
        lm = w.landmarks
        assert lm is not None
        ln, ws, change = level_sums(w)
        seg_len.append(ln)
        lengths.append(ln[~change])
        wsum.append(ws[~change])
        dirs.append(np.arctan2(np.diff(lm.y_m), np.diff(lm.x_m)))
    k = fit_weinberg_k(np.concatenate(lengths), np.concatenate(wsum))
    c, spread = heading_offset(walks, heading_gyro_dps)
    num = den = 0.0
    for w in walks:
        lm, fl = w.landmarks, w.landmarks_floor
        assert lm is not None
        if fl is None or w.step_yaw_rad is None or not np.any(fl[1:] != fl[:-1]):
            continue
        seg = np.searchsorted(lm.t_s, w.steps_t_s, side="left") - 1  # as segment_steps
        inside = (seg >= 0) & (seg < len(lm) - 1)
        inside[inside] &= fl[seg[inside]] != fl[seg[inside] + 1]
        z = k * w.weinberg * np.exp(1j * (w.step_heading(0.0, heading_gyro_dps) + c))
        st = w.stair_steps()
        n = len(lm) - 1
        d_lev = np.zeros(n, complex)
        d_st = np.zeros(n, complex)
        np.add.at(d_lev, seg[inside & ~st], z[inside & ~st])
        np.add.at(d_st, seg[inside & st], z[inside & st])
        truth = np.diff(lm.x_m) + 1j * np.diff(lm.y_m)
        num += float(np.sum((np.conj(d_st) * (truth - d_lev)).real))
        den += float(np.sum(np.abs(d_st) ** 2))
    stair = float(np.clip(num / den, 0.0, 1.0)) if den > 0 else 1.0
    return {"weinberg_k": k, "stair_factor": stair, "heading_offset_rad": c,
            "heading_spread_rad": spread,
            "directions_rad": corridor_directions(np.concatenate(seg_len), np.concatenate(dirs))}


def floor_levels(walks: Sequence[Walk]) -> tuple[dict[int, float], str]:
    """Floor -> pressure level (hPa, relative to the highest floor) and how it was found.

    Every walk that changes floor gives the median pressure ``m_wf`` at its presses on each floor
    ``f``; ``m_wf = level_f + offset_w`` (the weather and the phone shift a whole walk) is solved by
    least squares with ``level_top = 0``."""
    seen_floors = {int(f) for w in walks if w.landmarks_floor is not None for f in w.landmarks_floor}
    # floors are numbered contiguously: one between two surveyed floors exists even if no survey
    # walk pressed a landmark on it (it is interpolated below)
    floors = list(range(min(seen_floors), max(seen_floors) + 1)) if seen_floors else []
    rows: list[tuple[int, int, float]] = []
    n_walks = 0
    for w in walks:
        lm, fl = w.landmarks, w.landmarks_floor
        if lm is None or fl is None or len(set(fl.tolist())) < 2:
            continue
        p = w.pressure_at(lm.t_s)
        if p is None:
            continue
        rows += [(n_walks, int(f), float(np.median(p[fl == f]))) for f in sorted(set(fl.tolist()))]
        n_walks += 1
    seen = sorted({f for _, f, _ in rows})
    if rows and len(seen) >= 2 and max(seen) == max(floors):
        top = max(floors)
        unk = [f for f in floors if f != top]
        a = np.zeros((len(rows), len(unk) + n_walks))
        b = np.array([m for _, _, m in rows])
        for i, (wi, f, _) in enumerate(rows):
            if f != top:
                a[i, unk.index(f)] = 1.0
            a[i, len(unk) + wi] = 1.0
        sol = np.linalg.lstsq(a, b, rcond=None)[0]
        known = {top: 0.0} | {f: float(sol[unk.index(f)]) for f in seen if f != top}
        kf = np.array(sorted(known))
        levels = {f: known[f] if f in known else
                  float(np.interp(f, kf, [known[int(g)] for g in kf])) for f in floors}
        missing = [f for f in floors if f not in known]
        return levels, (f"barometer at the presses of {n_walks} walk(s) that change floor" +
                        (f"; floor(s) {missing} interpolated in floor number" if missing else ""))
    top = max(floors) if floors else 0
    return ({f: (top - f) * DEFAULT_FLOOR_HEIGHT_M * HPA_PER_M for f in floors},
            "no survey walk links all floors: standard atmosphere "
            f"({HPA_PER_M} hPa/m), {DEFAULT_FLOOR_HEIGHT_M} m per floor number")


def fingerprints(walks: Sequence[Walk], windows: dict[str, float], k: int) -> Fingerprints | None:
    """The fingerprint map of the walks (None when no walk hears anything)."""
    parts = [w.survey_rows(windows) for w in walks]
    cols = sorted({c for p in parts for c in p[3]})
    if not cols:
        return None
    rss = np.vstack([align_columns(p[0], p[3], cols) for p in parts])
    keep = np.isfinite(rss).any(axis=1)
    if not keep.any():
        return None
    return Fingerprints(rss[keep], np.vstack([p[1] for p in parts])[keep],
                        np.concatenate([p[2] for p in parts])[keep], cols, dict(windows), int(k))


def corridor_segments(walks: Sequence[Walk]) -> tuple[np.ndarray, np.ndarray]:
    """The survey's straight segments (``[a_x, a_y, u_x, u_y, length]``, floor): consecutive
    landmarks on one floor at least ``MIN_SEGMENT_M`` apart; a segment walked again (either way,
    ends within ``ROUTE_TOL_M``) is kept once."""
    rows: list[list[float]] = []
    floors: list[int] = []
    for w in walks:
        lm, fl = w.landmarks, w.landmarks_floor
        assert lm is not None and fl is not None
        for i in range(len(lm) - 1):
            a = np.array([lm.x_m[i], lm.y_m[i]])
            b = np.array([lm.x_m[i + 1], lm.y_m[i + 1]])
            ln = float(np.hypot(*(b - a)))
            if fl[i] != fl[i + 1] or ln < MIN_SEGMENT_M:
                continue
            if rows:  # the kept segments' starts and ends on this floor, against a and b
                r = np.asarray(rows)
                start, end = r[:, :2], r[:, :2] + r[:, 4:5] * r[:, 2:4]
                near = lambda p, q: np.hypot(*(p - q).T) < ROUTE_TOL_M  # noqa: E731
                dup = bool(np.any((np.asarray(floors) == fl[i]) & (
                    (near(start, a) & near(end, b)) | (near(start, b) & near(end, a)))))
            else:
                dup = False
            if not dup:
                rows.append([a[0], a[1], (b - a)[0] / ln, (b - a)[1] / ln, ln])
                floors.append(int(fl[i]))
    return np.array(rows, dtype=float).reshape(-1, 5), np.array(floors, dtype=np.int64)


MIN_DEVICE_WALKS = 4
"""A phone model gets its own step-length constant from at least this many survey walks with
steps between landmarks (fewer: the venue's)."""
K_SE_FLOOR = 1e-6
"""The smallest relative standard error of a phone's ``K`` (:func:`per_device_pdr`): walks that
agree to the last digit (a simulated survey) would otherwise give a zero sampling variance."""


def level_sums(w: Walk) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """A survey walk's per-segment landmark lengths and Weinberg sums
    (:func:`pocketnav.imu.handheld.segment_steps`) and which segments change floor (those are
    not the data of ``K``)."""
    lm, fl = w.landmarks, w.landmarks_floor
    assert lm is not None
    ln, ws = segment_steps(w.steps_t_s, w.weinberg, lm)
    return ln, ws, (np.zeros(len(ln), bool) if fl is None else fl[1:] != fl[:-1])


def per_device_pdr(walks: Sequence[Walk], venue_k: float | None = None
                   ) -> dict[str, dict[str, float]]:
    """``weinberg_k`` per phone model with ``MIN_DEVICE_WALKS`` survey walks or more, partially
    pooled towards the venue's ``venue_k`` (:mod:`pocketnav.venue.pooling`; ``None``: fitted on
    ``walks``; the spread between phones from every phone with two such walks or more). Each
    entry also holds the phone's own ratio estimate (``weinberg_k_own``), its
    standard error (``weinberg_k_se``), the share of its own estimate in the pooled one
    (``pooling_weight``), and its heading offset (reported; the tracker uses the venue's,
    :meth:`Venue.pdr_for`)."""
    if venue_k is None:
        venue_k = calibrate_pdr(walks)["weinberg_k"]
    sums: dict[str, tuple[list[Walk], float, float, int]] = {}
    for dev in sorted({w.device for w in walks if w.device}):
        mine = [w for w in walks if w.device == dev]
        per_walk = [(float(ln[~ch].sum()), float(ws[~ch].sum()))
                    for ln, ws, ch in map(level_sums, mine)]
        length, wsum = np.array(per_walk).reshape(-1, 2).T
        if np.sum(wsum > 0) >= 2:  # a sampling variance: a group of the between-phone spread
            own = float(length.sum() / wsum.sum())
            sums[str(dev)] = (mine, own, max(ratio_variance(length[wsum > 0], wsum[wsum > 0]),
                                             (K_SE_FLOOR * own) ** 2), int(np.sum(wsum > 0)))
    tau2 = between_variance([s[1] for s in sums.values()], [s[2] for s in sums.values()])
    out: dict[str, dict[str, float]] = {}
    for dev, (mine, own, var, n) in sums.items():
        if n < MIN_DEVICE_WALKS:
            continue
        k, b = shrink(own, var, float(venue_k), tau2)
        out[dev] = {"weinberg_k": k, "weinberg_k_own": own, "weinberg_k_se": float(np.sqrt(var)),
                    "pooling_weight": b,
                    "heading_offset_rad": heading_offset(mine)[0],
                    "n_walks": float(len(mine))}
    return out


def venue_from(walks: Sequence[Walk], windows: dict[str, float], k: int,
               params: VenueEkfParams, frame: LocalFrame | None = None,
               heading_tau_s: float = 0.0, heading_gyro_dps: float = 0.0) -> Venue:
    """A venue of these survey walks with given settings (no cross-validation)."""
    cal = calibrate_pdr(walks, heading_gyro_dps)
    params = _with_yaw_gate(params, cal)
    levels, src = floor_levels(walks)
    seg, seg_floor = corridor_segments(walks)
    return Venue(frame, levels, src, cal["weinberg_k"], cal["heading_offset_rad"],
                 cal["heading_spread_rad"], cal["directions_rad"],
                 fingerprints(walks, windows, k), params, seg, seg_floor,
                 per_device_pdr(walks, cal["weinberg_k"]), stair_factor=cal["stair_factor"],
                 heading_tau_s=float(heading_tau_s), heading_gyro_dps=float(heading_gyro_dps),
                 heading_arbiter_steps=arbiter_steps(heading_gyro_dps))


def arbiter_steps(heading_gyro_dps: float) -> float:
    """The heading arbiter's half-life of a venue with this gyro setting
    (:data:`pocketnav.venue.steps.ARBITER_HALF_LIFE_STEPS` with the gyro heading, else 0)."""
    return ARBITER_HALF_LIFE_STEPS if heading_gyro_dps > 0 else 0.0


def venue_with_heading(venue: Venue, walks: Sequence[Walk], heading_tau_s: float,
                       heading_gyro_dps: float) -> Venue:
    """``venue`` (of the survey ``walks``, made with the yaw, :func:`venue_from`) with another
    step heading: a blend keeps the yaw's offset, spread and stair factor (as
    :func:`venue_from` makes it); the gyro heading has its own (:func:`calibrate_pdr`)."""
    v = replace(venue, heading_tau_s=float(heading_tau_s),
                heading_gyro_dps=float(heading_gyro_dps),
                heading_arbiter_steps=arbiter_steps(heading_gyro_dps))
    if not heading_gyro_dps > 0:
        return v
    cal = calibrate_pdr(walks, heading_gyro_dps)
    return replace(v, heading_offset_rad=cal["heading_offset_rad"],
                   heading_spread_rad=cal["heading_spread_rad"], stair_factor=cal["stair_factor"],
                   params=_with_yaw_gate(v.params, cal))


def _with_yaw_gate(params: VenueEkfParams, cal: dict[str, Any]) -> VenueEkfParams:
    """``params`` with the building-direction yaw gate of a calibration (:func:`calibrate_pdr`):
    :data:`HDE_YAW_GATE_SD` of its heading spread."""
    return replace(params, hde_yaw_gate_rad=HDE_YAW_GATE_SD * cal["heading_spread_rad"])


def _folds(walks: Sequence[Walk], labels: Sequence[str], grid: BuildGrid, base: VenueEkfParams
           ) -> list[tuple[str, list[Walk], Venue, list[Walk]]]:
    """Per route: the route, the other routes' walks, their venue (the first window and ``k``;
    only the fingerprints depend on them) and the route's walks."""
    out = []
    for r in sorted(set(labels)):
        train = [w for w, lab in zip(walks, labels, strict=True) if lab != r]
        test = [w for w, lab in zip(walks, labels, strict=True) if lab == r]
        out.append((r, train, venue_from(train, dict(grid.windows[0]), grid.k[0], base), test))
    return out


def with_heading_noise(params: VenueEkfParams, noise_deg: Sequence[float]) -> VenueEkfParams:
    """``params`` with a ``(bias random walk per step, building-direction sigma)`` pair, degrees
    (:attr:`BuildGrid.heading_noise_deg`)."""
    return replace(params, bias_sigma_rad=float(np.radians(noise_deg[0])),
                   hde_sigma_rad=float(np.radians(noise_deg[1])))


def choose_heading_tau(walks: Sequence[Walk], labels: Sequence[str], grid: BuildGrid,
                       base: VenueEkfParams = VenueEkfParams(),
                       folds: Sequence[tuple[str, list[Walk], Venue, list[Walk]]] | None = None,
                       search: Search | None = None) -> dict[str, Any]:
    """The first stage of :func:`choose_settings`: the step heading's blend time constant
    (``grid.heading_tau_s``) and the heading filter's noise pair (``grid.heading_noise_deg``:
    the bias random walk and the building-direction sigma), chosen by the same leave-route-out
    and one-standard-error rule on the dead reckoning alone (no radio: every step-model setting,
    building-direction gate and corridor gate, crossed with every time constant and noise pair).
    Both act on the heading of the steps only, and the radio rows would multiply the search by
    their number. Only the heading is handed on, so each heading option (time constant, gyro
    threshold, noise pair) is scored by its best row and the rule picks among the options
    (:func:`pocketnav.venue.select.one_se_heading`). A noise pair is a level, not an optional part (:func:`pocketnav.venue.select.n_parts`):
    within one standard error the lower score decides between two pairs. ``folds``: the folds of the
    leave-route-out (:func:`_folds`), when the caller has built them already; ``search``: the
    products shared with the second stage (:class:`pocketnav.venue.crossval.Search`)."""
    rts = sorted(set(labels))
    errs = heading_errors(folds or _folds(walks, labels, grid, base), grid, search or Search(),
                          with_heading_noise, venue_with_heading)
    table = []
    for (per_dev, gate, cg, tau, gyro, noise), e in errs.items():
        sc = competition_score([x for _, x in e])
        table.append({"per_device_k": per_dev, "fix_sigma_m": None, "knn_radius_m": None,
                      "hde_gate_deg": gate, "corridor_gate_m": cg, "own_path_gate_m": 0.0,
                      "heading_tau_s": tau,
                      "heading_gyro_dps": gyro, "heading_noise_deg": list(noise),
                      "p75_m": sc["p75_m"], "floor_hit": sc["floor_hit"],
                      "n_points": sc["n_points"]})
    best, chosen, se = one_se_heading(errs, table, rts)
    return {"heading_tau_s": float(table[chosen]["heading_tau_s"]),
            "heading_gyro_dps": float(table[chosen]["heading_gyro_dps"]),
            "heading_noise_deg": list(table[chosen]["heading_noise_deg"]),
            "chosen": table[chosen], "best": table[best], "standard_error_m": se, "table": table}


def choose_settings(walks: Sequence[Walk], labels: Sequence[str], grid: BuildGrid,
                    base: VenueEkfParams = VenueEkfParams()) -> dict[str, Any]:
    """Leave-route-out choice of the fused filter's settings (module docstring): first the
    heading blend and noise pair (:func:`choose_heading_tau`), then every other setting with them."""
    rts = sorted(set(labels))
    folds = _folds(walks, labels, grid, base)  # built once for both stages
    search = Search()  # the walks' scorers and radio-free runs, shared by both stages
    heading = choose_heading_tau(walks, labels, grid, base, folds, search)
    tau, noise = heading["heading_tau_s"], heading["heading_noise_deg"]
    gyro = heading["heading_gyro_dps"]
    errs = settings_errors(folds, grid, search, (tau, gyro), noise, with_heading_noise,
                           fingerprints, venue_with_heading)
    table = []
    for (win, k, rad, per_dev, sig, gate, cg, own), e in errs.items():
        sc = competition_score([x for _, x in e])
        table.append({"windows_s": dict(win), "k": k, "per_device_k": per_dev,
                      "knn_radius_m": None if not np.isfinite(rad) else rad,
                      "fix_sigma_m": None if not np.isfinite(sig) else sig, "hde_gate_deg": gate,
                      "corridor_gate_m": cg, "own_path_gate_m": own, "heading_tau_s": tau,
                      "heading_gyro_dps": gyro,
                      "heading_noise_deg": list(noise), "p75_m": sc["p75_m"],
                      "floor_hit": sc["floor_hit"], "n_points": sc["n_points"]})
    best, chosen, se = one_se(errs, table, rts)
    return {"protocol": f"leave-route-out over {len(rts)} routes of {len(walks)} survey walks; "
                        "the step heading first, on the dead reckoning alone (heading_tau_s: "
                        f"{tau:g} s, heading_gyro_dps: {gyro:g} deg/s) and the heading noise pair ({noise[0]:g}, {noise[1]:g} deg), "
                        "then every other setting with them; each time the simplest "
                        "setting within one standard error of the lowest pooled p75 wins (best "
                        f"{table[best]['p75_m']:.3f} m, standard error {se:.3f} m from "
                        f"{SE_BOOTSTRAP} route bootstrap draws)",
            "grid": grid.to_dict(), "chosen": table[chosen], "best": table[best],
            "standard_error_m": se, "table": table, "heading": heading}


def build_venue(walks: Sequence[Walk], frame: LocalFrame | None = None,
                documented: dict[str, dict[str, Any]] | None = None,
                grid: BuildGrid = BuildGrid(), survey_info: Sequence[dict[str, Any]] = ()
                ) -> Venue:
    """The venue of the survey walks (module docstring)."""
    sw = _survey(walks)
    labels = routes(sw)
    notes: list[str] = []
    base = VenueEkfParams()
    if len(set(labels)) >= 2:
        cv = choose_settings(sw, labels, grid, base)
        ch = cv["chosen"]
        windows, k = ch["windows_s"], int(ch["k"])
        sig = float("inf") if ch["fix_sigma_m"] is None else float(ch["fix_sigma_m"])
        params = replace(with_heading_noise(base, ch["heading_noise_deg"]), fix_sigma_m=sig,
                         hde_gate_rad=float(np.radians(ch["hde_gate_deg"])),
                         corridor_gate_m=float(ch["corridor_gate_m"]),
                         own_path_gate_m=float(ch["own_path_gate_m"]),
                         knn_radius_m=float("inf") if ch["knn_radius_m"] is None
                         else float(ch["knn_radius_m"]))
    else:
        cv = {"protocol": "none: a single route, nothing to cross-validate (defaults kept)"}
        notes.append("venue built from a single route: the filter's settings are the defaults, "
                     "not chosen by cross-validation")
        windows, k, params = dict(grid.windows[-1]), grid.k[len(grid.k) // 2], base
    tau = float(cv["chosen"].get("heading_tau_s", 0.0)) if "chosen" in cv else 0.0
    gyro = float(cv["chosen"].get("heading_gyro_dps", 0.0)) if "chosen" in cv else 0.0
    v = venue_from(sw, windows, k, params, frame, heading_tau_s=tau, heading_gyro_dps=gyro)
    if not cv.get("chosen", {}).get("per_device_k", False):
        v.per_device = {}  # the leave-route-out chose one constant for every phone
    kinds = sorted({k for w in sw for k, sc in w.session.wifi.items() if len(sc)})
    tx_fp = fingerprints(sw, {k: TX_WINDOW_S for k in kinds}, 1) if kinds else None
    if v.fingerprints is not None and tx_fp is not None:
        v.transmitters = transmitter_table(tx_fp, documented)
        for f in sorted(v.levels_hpa):
            n = sum(1 for t in v.transmitters.values() if t["floor"] == f)
            if n < MIN_TX_PER_FLOOR:
                notes.append(f"floor {f}: only {n} transmitter(s) heard strongest there (< "
                             f"{MIN_TX_PER_FLOOR}): radio positions on it are weak")
    else:
        notes.append("no WiFi or BLE in the survey: the venue has no fingerprint map")
    v.cv, v.notes = cv, notes + [f"{w.name}: {n}" for w in walks for n in w.notes]
    v.survey = [dict(info, route=lab) for info, lab in
                zip(survey_info or [{"name": w.name} for w in sw], labels, strict=False)]
    v.config = {"pocketnav_version": __version__, "route_tol_m": ROUTE_TOL_M}
    # the venue as its file holds it (RSS to 0.01 dB, positions to 1 mm): a walk tracked with
    # the venue in memory (the leave-route-out study, a batch) equals one tracked with the file
    return Venue.from_dict(v.to_dict())
