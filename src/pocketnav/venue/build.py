"""Learning a venue from survey walks (``pocketnav venue build``).

A survey walk is a recording with landmark presses (position and floor at every turn). From the
walks this module learns (every quantity named in :mod:`pocketnav.venue.model`):

Routes
    Walks whose landmark sequences agree (same positions within ``ROUTE_TOL_M`` and floors) are one
    route: repetitions of a route are never split between fitting and scoring.
Step length and heading (:func:`calibrate_pdr`)
    ``K`` = total landmark-segment length / total Weinberg factor of the steps inside them;
    heading offset = the length-weighted circular mean of ``segment direction - mean yaw`` over
    straight segments with a coherent yaw (:func:`pocketnav.imu.handheld.segment_heading_offsets`);
    dominant direction = ``arg(sum L exp(4 i psi_seg)) / 4`` over the segments.
Floor levels (:func:`floor_levels`)
    Every walk that changes floor gives the median pressure at each floor's presses; levels and a
    per-walk offset are solved by least squares, the highest floor at 0.
    Without a walk that changes floor, levels follow the standard atmosphere (0.12 hPa/m) at
    ``DEFAULT_FLOOR_HEIGHT_M`` per floor number, and the venue says so.
Fingerprints (:func:`fingerprints`)
    Every walk's per-epoch RSS vectors between its first and last press, on its landmark reference.
Transmitters (:func:`transmitter_table`)
    Per transmitter, its floor (where it is heard strongest) and position: the centroid of the map
    positions of that floor weighted by ``10^(RSS/10)`` over its ``TX_TOP`` strongest measurements,
    with the weighted spread as its uncertainty. A documented beacon position is kept as the
    position and the distance to the estimate is reported.
Filter settings (:func:`choose_settings`)
    The fingerprint windows, ``k``, the fix sigma and the building-direction gate of the fused
    filter are chosen by leave-route-out over the survey walks: each route is tracked with a venue
    learnt from the other routes only, and the setting with the lowest pooled competition score
    (p75 of the landmark errors, :func:`pocketnav.metrics.competition_score`) wins. With a single
    route there is nothing to cross-validate: the defaults are kept and the venue says so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from itertools import product
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.errors import InputError
from pocketnav.fusion.venue_ekf import VenueEkfParams, run_venue_ekf
from pocketnav.geo import LocalFrame
from pocketnav.imu.handheld import (
    fit_heading_offset,
    fit_weinberg_k,
    segment_heading_offsets,
    segment_steps,
)
from pocketnav.metrics import competition_score, landmark_errors
from pocketnav.rss.fingerprint import align_columns
from pocketnav.venue.model import Fingerprints, Venue
from pocketnav.venue.track import _events, knn_fixes, output_grid, sample, start_of
from pocketnav.venue.walk import Walk

ROUTE_TOL_M = 1.0
DEFAULT_FLOOR_HEIGHT_M = 4.0
HPA_PER_M = 0.12
TX_TOP = 10
MIN_TX_PER_FLOOR = 3


@dataclass(frozen=True)
class BuildGrid:
    """The settings :func:`choose_settings` chooses from."""

    windows: tuple[tuple[tuple[str, float], ...], ...] = (
        (("wifi", 4.0),), (("wifi", 8.0),), (("ble", 4.0), ("wifi", 8.0)))
    k: tuple[int, ...] = (4, 12, 24)
    fix_sigma_m: tuple[float, ...] = (6.0, 10.0, 16.0, float("inf"))
    hde_gate_deg: tuple[float, ...] = (0.0, 15.0, 25.0, 35.0)

    def to_dict(self) -> dict[str, Any]:
        return {"windows": [dict(w) for w in self.windows], "k": list(self.k),
                "fix_sigma_m": [None if not np.isfinite(s) else s for s in self.fix_sigma_m],
                "hde_gate_deg": list(self.hde_gate_deg)}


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


def calibrate_pdr(walks: Sequence[Walk]) -> dict[str, float]:
    """``weinberg_k``, ``heading_offset_rad``, ``heading_spread_rad``, ``dominant_rad`` (module
    docstring)."""
    lengths, wsum, phasors, dirs = [], [], [], []
    for w in walks:
        lm = w.landmarks
        assert lm is not None
        ln, ws = segment_steps(w.steps_t_s, w.weinberg, lm)
        lengths.append(ln)
        wsum.append(ws)
        if w.session.orientation is not None:
            phasors.append(segment_heading_offsets(w.session.orientation, lm))
        dirs.append(ln * np.exp(4j * np.arctan2(np.diff(lm.y_m), np.diff(lm.x_m))))
    k = fit_weinberg_k(np.concatenate(lengths), np.concatenate(wsum))
    c, spread = fit_heading_offset(np.concatenate(phasors) if phasors else np.zeros(0, complex))
    return {"weinberg_k": k, "heading_offset_rad": c, "heading_spread_rad": spread,
            "dominant_rad": float(np.angle(np.sum(np.concatenate(dirs))) / 4.0)}


def floor_levels(walks: Sequence[Walk]) -> tuple[dict[int, float], str]:
    """Floor -> pressure level (hPa, relative to the highest floor) and how it was found.

    Every walk that changes floor gives the median pressure ``m_wf`` at its presses on each floor
    ``f``; ``m_wf = level_f + offset_w`` (the weather and the phone shift a whole walk) is solved by
    least squares with ``level_top = 0``."""
    floors = sorted({int(f) for w in walks if w.landmarks_floor is not None
                     for f in w.landmarks_floor})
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
    if rows and seen == floors:
        top = max(floors)
        unk = [f for f in floors if f != top]
        a = np.zeros((len(rows), len(unk) + n_walks))
        b = np.array([m for _, _, m in rows])
        for i, (wi, f, _) in enumerate(rows):
            if f != top:
                a[i, unk.index(f)] = 1.0
            a[i, len(unk) + wi] = 1.0
        sol = np.linalg.lstsq(a, b, rcond=None)[0]
        levels = {top: 0.0} | {f: float(sol[j]) for j, f in enumerate(unk)}
        return levels, f"barometer at the presses of {n_walks} walk(s) that change floor"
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


def transmitter_table(fp: Fingerprints, documented: dict[str, dict[str, Any]] | None = None
                      ) -> dict[str, dict[str, Any]]:
    """Per transmitter: floor, position and spread (module docstring)."""
    out: dict[str, dict[str, Any]] = {}
    for j, tx in enumerate(fp.transmitters):
        col = fp.rss_dbm[:, j]
        heard = np.flatnonzero(np.isfinite(col))
        if not len(heard):
            continue
        floors, counts = np.unique(fp.floor[heard], return_counts=True)
        best = heard[np.argsort(col[heard])[::-1]]
        fl = int(fp.floor[best[0]])
        top = best[fp.floor[best] == fl][:TX_TOP]
        w = 10.0 ** (col[top] / 10.0)
        p = (w[:, None] * fp.xy_m[top]).sum(axis=0) / w.sum()
        spread = float(np.sqrt(np.sum(w * np.sum((fp.xy_m[top] - p) ** 2, axis=1)) / w.sum()))
        e: dict[str, Any] = {"floor": fl, "x_m": round(float(p[0]), 2),
                             "y_m": round(float(p[1]), 2), "sigma_m": round(spread, 2),
                             "n_heard": int(len(heard)), "max_rss_dbm": float(col[best[0]]),
                             "source": "estimated (RSS-weighted centroid)"}
        doc = (documented or {}).get(tx)
        if doc is not None:
            d = float(np.hypot(doc["x_m"] - p[0], doc["y_m"] - p[1]))
            e.update({"x_m": doc["x_m"], "y_m": doc["y_m"], "floor": int(doc["floor"]),
                      "source": "documented", "estimate_xy_m": [round(float(v), 2) for v in p],
                      "estimate_floor": fl, "documented_vs_estimate_m": round(d, 2)})
        out[tx] = e
    return out


def venue_from(walks: Sequence[Walk], windows: dict[str, float], k: int,
               params: VenueEkfParams, frame: LocalFrame | None = None) -> Venue:
    """A venue of these survey walks with given settings (no cross-validation)."""
    cal = calibrate_pdr(walks)
    levels, src = floor_levels(walks)
    return Venue(frame, levels, src, cal["weinberg_k"], cal["heading_offset_rad"],
                 cal["heading_spread_rad"], cal["dominant_rad"],
                 fingerprints(walks, windows, k), params)


def score_walk(walk: Walk, ev: dict[str, Any]) -> dict[str, Any]:
    """Competition landmark errors of an event track sampled at 2 Hz (the first press started
    it)."""
    lm = walk.landmarks
    assert lm is not None
    s = sample(ev, output_grid(walk))
    return landmark_errors(s["t_s"], s["xy_m"], s["floor"], lm.t_s,
                           np.column_stack([lm.x_m, lm.y_m]), walk.landmarks_floor, skip=1)


def choose_settings(walks: Sequence[Walk], labels: Sequence[str], grid: BuildGrid,
                    base: VenueEkfParams = VenueEkfParams()) -> dict[str, Any]:
    """Leave-route-out choice of the fused filter's settings (module docstring)."""
    from pocketnav.venue.track import baro_floors

    rts = sorted(set(labels))
    errs: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rts:
        train = [w for w, lab in zip(walks, labels, strict=True) if lab != r]
        test = [w for w, lab in zip(walks, labels, strict=True) if lab == r]
        for win in grid.windows:
            base_v = venue_from(train, dict(win), grid.k[0], base)
            if base_v.fingerprints is None:
                continue
            for k in grid.k:
                v = replace(base_v, fingerprints=replace(base_v.fingerprints, k=k))
                maps = v.fingerprints.maps()  # type: ignore[union-attr]
                for w in test:
                    t0, p0, _ = start_of(w)
                    ft, fxy, _ = knn_fixes(w, v, maps, t0, floors="baro")
                    t, kind, length, psi, xy = _events(w, v, t0, ft, fxy)
                    tt = np.concatenate([[t0], t])
                    fl = baro_floors(w, v, tt)
                    for sig, gate in product(grid.fix_sigma_m, grid.hde_gate_deg):
                        prm = replace(base, fix_sigma_m=sig, hde_gate_rad=float(np.radians(gate)))
                        run = run_venue_ekf(t, kind, length, psi, xy,
                                            np.array([p0[0], p0[1], 0.0]), v.dominant_rad, prm)
                        ev = {"t_s": tt, "xy_m": np.vstack([p0, run.x[:, :2]]), "floor": fl,
                              "cov_m2": np.zeros((len(tt), 2, 2))}
                        errs.setdefault((win, k, sig, gate), []).append(score_walk(w, ev))
    table = []
    for (win, k, sig, gate), e in errs.items():
        sc = competition_score(e)
        table.append({"windows_s": dict(win), "k": k,
                      "fix_sigma_m": None if not np.isfinite(sig) else sig, "hde_gate_deg": gate,
                      "p75_m": sc["p75_m"], "floor_hit": sc["floor_hit"],
                      "n_points": sc["n_points"]})
    ok = [r for r in table if r["p75_m"] is not None]
    if not ok:
        raise InputError("venue build: no setting could be scored in the leave-route-out")
    best = min(ok, key=lambda r: r["p75_m"])  # ties: the first in grid order
    return {"protocol": f"leave-route-out over {len(rts)} routes of {len(walks)} survey walks; "
                        "the setting with the lowest pooled p75 wins",
            "grid": grid.to_dict(), "chosen": best, "table": table}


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
        params = replace(base, fix_sigma_m=sig, hde_gate_rad=float(np.radians(ch["hde_gate_deg"])))
    else:
        cv = {"protocol": "none: a single route, nothing to cross-validate (defaults kept)"}
        notes.append("venue built from a single route: the filter's settings are the defaults, "
                     "not chosen by cross-validation")
        windows, k, params = dict(grid.windows[-1]), grid.k[len(grid.k) // 2], base
    v = venue_from(sw, windows, k, params, frame)
    if v.fingerprints is not None:
        v.transmitters = transmitter_table(v.fingerprints, documented)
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
    v.config = {"pocketnav_version": __version__, "route_tol_m": ROUTE_TOL_M,
                "tx_top": TX_TOP}
    return v
