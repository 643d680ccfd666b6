"""Leave-route-out study of the radio-only fingerprint baseline on the IPIN 2023 Track 3 logfiles.

Protocol (``docs/real_venue.md``): the route of a logfile is its ``TrainingTrialNN``; every
repetition of one route is left out together. For each left-out route:

1. the fingerprint maps (:class:`pocketnav.rss.fingerprint.FingerprintMap`) are built from the other
   routes' logfiles only: one per-epoch RSS vector per 1 s epoch (causal windows,
   :func:`pocketnav.rss.fingerprint.epoch_rss`) at the landmark reference position of the vector's
   mean measurement time (:func:`pocketnav.reference.step_reference_positions`, advancing with the
   hand-held steps between presses, as the venue's fingerprint map does), with the floor of the press nearest in time (a stair segment between presses on two
   floors changes floor at its middle);
2. ``k`` and the windows of each method are chosen by an inner leave-route-out over those training
   routes only (each training route in turn tracked with a map of the remaining ones; the setting
   with the lowest pooled competition score wins, ties to the first in grid order);
3. each logfile of the left-out route is tracked causally, one estimate per epoch, and scored with
   :func:`pocketnav.metrics.landmark_errors` (skip=1: the first landmark starts the track; 15 m per
   floor of error) and :func:`pocketnav.metrics.competition_score`.

Methods: ``start`` holds the first landmark's position and floor; ``knn-wifi`` uses the WiFi
BSSIDs, ``knn-wifi-ble`` the BSSIDs and the BLE beacons. A kNN track starts at the first landmark
(at its press time) and then takes the fix of every epoch whose vector hears a transmitter of the
map (an epoch without one keeps the previous estimate, as the scoring's causal rule does).

Usage::

    .venv/bin/python scripts/real_venue_study.py [--data ../shared/data/ipin2023] [--out DIR]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np

import pocketnav
from pocketnav.datasets import ipin2023
from pocketnav.metrics import FLOOR_PENALTY_M, competition_score, landmark_errors
from pocketnav.records import Landmarks
from pocketnav.reference import step_reference_positions
from pocketnav.rss.fingerprint import (
    EPS_DB,
    MISSING_DBM,
    EpochRss,
    FingerprintMap,
    align_columns,
    epoch_rss,
    scan_interval_s,
)
from pocketnav.venue import prepare

DEFAULT_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "ipin2023"
ROUTE = re.compile(r"TrainingTrial(\d+)")
METHODS = ("start", "knn-wifi", "knn-wifi-ble")
STAT_KEYS = ("p75_m", "cep50_m", "cep95_m", "floor_hit", "n_points", "n_missing")


@dataclass(frozen=True)
class Grid:
    """The settings the inner leave-route-out chooses from (per kNN method)."""

    k: tuple[int, ...] = (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64)
    wifi_window_s: tuple[float, ...] = (2.0, 4.0, 6.0, 8.0, 12.0)
    ble_window_s: tuple[float, ...] = (1.0, 2.0, 4.0, 8.0)

    def windows(self, method: str) -> list[dict[str, float]]:
        if method == "knn-wifi":
            return [{"wifi": w} for w in self.wifi_window_s]
        return [{"wifi": w, "ble": b} for w, b in product(self.wifi_window_s, self.ble_window_s)]


@dataclass
class Trial:
    """One logfile: its landmarks and its per-epoch RSS vectors per window setting."""

    name: str
    route: str
    path: Path
    t_lm: np.ndarray
    xy_lm: np.ndarray
    floor_lm: np.ndarray
    facts: dict[str, Any]
    steps_t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The hand-held steps (:func:`pocketnav.venue.prepare`), which the reference advances with."""
    vectors: dict[tuple[tuple[str, float], ...], EpochRss] = field(default_factory=dict)


def route_of(name: str) -> str:
    m = ROUTE.search(name)
    if m is None:
        raise ValueError(f"{name}: no TrainingTrialNN in the logfile name")
    return m.group(1)


def reference_floor(t_lm: np.ndarray, floor_lm: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """Floor of the press nearest in time to each ``t_s`` (the floor changes at a stair segment's
    middle)."""
    i = np.clip(np.searchsorted(t_lm, t_s), 1, len(t_lm) - 1)
    nearer_left = (t_s - t_lm[i - 1]) <= (t_lm[i] - t_s)
    return np.where(nearer_left, floor_lm[i - 1], floor_lm[i]).astype(np.int64)


def _key(windows: dict[str, float]) -> tuple[tuple[str, float], ...]:
    return tuple(sorted(windows.items()))


def load_trials(root: Path, grid: Grid, routes: Sequence[str] | None = None,
                per_route: int | None = None) -> list[Trial]:
    """Read the logfiles (optionally some routes, the first ``per_route`` repetitions of each) and
    compute their vectors for every window setting of the grid."""
    infos = [i for i in ipin2023.discover(root) if ROUTE.search(i.trial_id)]
    if routes is not None:
        infos = [i for i in infos if route_of(i.trial_id) in set(routes)]
    if per_route is not None:
        by_route: dict[str, list[Any]] = {}
        for i in infos:
            by_route.setdefault(route_of(i.trial_id), []).append(i)
        infos = [i for group in by_route.values() for i in group[:per_route]]
    settings = {_key(w) for m in METHODS[1:] for w in grid.windows(m)}
    trials = []
    for info in infos:
        s = ipin2023.load(info)
        lm = s.landmarks
        if lm is None or len(lm) < 2:
            raise ValueError(f"{info.trial_id}: needs at least two POSI landmarks")
        wifi = s.wifi.get("wifi")
        ble = s.wifi.get("ble")
        facts = {
            "phone": s.meta["devices"]["phone"].get("model"),
            "floors": sorted(set(s.meta["landmarks_floor"])),
            "n_landmarks": len(lm),
            "wifi_scan_interval_s": None if wifi is None else scan_interval_s(wifi),
            "wifi_n_scans": 0 if wifi is None else wifi.n_scans,
            "wifi_n_bssids": 0 if wifi is None else int(np.unique(wifi.anchor_id).size),
            "ble_n_beacons": 0 if ble is None else int(np.unique(ble.anchor_id).size),
            "ble_adv_per_s": None if ble is None else round(len(ble) / (s.t_end_s - s.t_start_s),
                                                             3),
        }
        tr = Trial(info.trial_id, route_of(info.trial_id), info.path, lm.t_s.copy(),
                   np.column_stack([lm.x_m, lm.y_m]),
                   np.asarray(s.meta["landmarks_floor"], dtype=np.int64), facts,
                   prepare(s).steps_t_s)
        for key in settings:
            tr.vectors[key] = epoch_rss(s.wifi, dict(key), s.t_start_s, s.t_end_s)
        trials.append(tr)
    return trials


def map_rows(tr: Trial, key: tuple[tuple[str, float], ...]) -> tuple[np.ndarray, ...]:
    """The survey rows of a trial: vectors measured between its first and last press."""
    v = tr.vectors[key]
    ok = v.heard & (v.t_meas_s >= tr.t_lm[0]) & (v.t_meas_s <= tr.t_lm[-1])
    t = v.t_meas_s[ok]
    lm = Landmarks(tr.t_lm, tr.xy_lm[:, 0], tr.xy_lm[:, 1])
    return (v.rss_dbm[ok], step_reference_positions(lm, tr.steps_t_s, t),
            reference_floor(tr.t_lm, tr.floor_lm, t))


def build_map(train: Sequence[Trial], key: tuple[tuple[str, float], ...],
              k: int) -> FingerprintMap:
    parts = [map_rows(tr, key) for tr in train]
    cols = sorted({c for tr in train for c in tr.vectors[key].transmitters})
    rss = np.vstack([align_columns(p[0], tr.vectors[key].transmitters, cols)
                     for tr, p in zip(train, parts, strict=True)])
    heard = np.isfinite(rss).any(axis=0)  # transmitters heard on the survey stretch
    rss = rss[:, heard]
    keep = np.isfinite(rss).any(axis=1)
    return FingerprintMap(k=k).fit(rss[keep], np.vstack([p[1] for p in parts])[keep],
                                   np.concatenate([p[2] for p in parts])[keep],
                                   [c for c, h in zip(cols, heard, strict=True) if h])


def _score(tr: Trial, t: np.ndarray, xy: np.ndarray, fl: np.ndarray) -> dict[str, Any]:
    return landmark_errors(t, xy, fl, tr.t_lm, tr.xy_lm, tr.floor_lm, skip=1)


def start_track(tr: Trial) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return tr.t_lm[:1], tr.xy_lm[:1], tr.floor_lm[:1]


def knn_tracks(fmap: FingerprintMap, tr: Trial, key: tuple[tuple[str, float], ...],
               ks: Sequence[int], scored_only: bool = False,
               ) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Causal kNN track of a trial per ``k``: the start landmark, then one fix per epoch heard.

    ``scored_only``: keep only the fixes the scoring reads (the latest heard epoch at or before
    each press), which gives the same landmark errors for a fraction of the queries (the inner
    leave-route-out uses it)."""
    v = tr.vectors[key]
    assert fmap.transmitters_ is not None
    q = align_columns(v.rss_dbm, v.transmitters, fmap.transmitters_)
    ok = np.isfinite(q).any(axis=1)
    if scored_only:
        heard = np.flatnonzero(ok)
        last = np.searchsorted(v.t_s[heard], tr.t_lm[1:], side="right") - 1
        ok = np.zeros_like(ok)
        ok[heard[last[last >= 0]]] = True
    t_fix = v.t_s[ok]
    out = {}
    est = fmap.predict_ks(q[ok], ks) if ok.any() else {}
    for k in ks:
        xy, fl = (est[k][0], est[k][1]) if ok.any() else (np.zeros((0, 2)), np.zeros(0, int))
        t = np.concatenate([tr.t_lm[:1], t_fix])
        order = np.argsort(t, kind="stable")  # the start sorts before fixes at the same time
        out[k] = (t[order], np.vstack([tr.xy_lm[:1], xy])[order],
                  np.concatenate([tr.floor_lm[:1], fl])[order])
    return out


def choose(train: Sequence[Trial], method: str, grid: Grid) -> dict[str, Any]:
    """Inner leave-route-out over the training routes: the (windows, k) of lowest pooled p75."""
    routes = sorted({tr.route for tr in train})
    if len(routes) < 2:
        raise ValueError("choosing k needs at least two training routes")
    table = []
    for windows in grid.windows(method):
        key = _key(windows)
        errs: dict[int, list[dict[str, Any]]] = {k: [] for k in grid.k}
        for r in routes:
            fmap = build_map([tr for tr in train if tr.route != r], key, max(grid.k))
            for tr in (tr for tr in train if tr.route == r):
                for k, track in knn_tracks(fmap, tr, key, grid.k, scored_only=True).items():
                    errs[k].append(_score(tr, *track))
        for k in grid.k:
            sc = competition_score(errs[k])
            table.append({"windows_s": windows, "k": k, "p75_m": sc["p75_m"]})
    best = min(table, key=lambda row: np.inf if row["p75_m"] is None else row["p75_m"])
    return {"windows_s": best["windows_s"], "k": best["k"], "inner_p75_m": best["p75_m"],
            "table": table}


def coverage_m(fmap: FingerprintMap, tr: Trial) -> np.ndarray:
    """Distance from each scored landmark of ``tr`` to the nearest map position on its floor, m
    (inf when the map has none on that floor): how far the left-out route is from the survey."""
    out = np.full(len(tr.t_lm) - 1, np.inf)
    for i, (p, f) in enumerate(zip(tr.xy_lm[1:], tr.floor_lm[1:], strict=True)):
        same = fmap.floor_ == f
        if same.any():
            out[i] = float(np.min(np.hypot(*(fmap.xy_m_[same] - p).T)))
    return out


def _quantiles(d: np.ndarray) -> dict[str, float | None]:
    """Median, p75 and max of coverage distances (None where a landmark's floor has no map)."""
    ok = len(d) > 0 and bool(np.isfinite(d).all())
    return {"median": round(float(np.median(d)), 2) if ok else None,
            "p75": round(float(np.percentile(d, 75, method="hazen")), 2) if ok else None,
            "max": round(float(d.max()), 2) if ok else None,
            "n_no_floor": int(np.sum(~np.isfinite(d)))}


def _stats(errors: list[dict[str, Any]]) -> dict[str, Any]:
    sc = competition_score(errors)
    return {k: (round(sc[k], 4) if isinstance(sc[k], float) else sc[k]) for k in STAT_KEYS}


def run_study(trials: Sequence[Trial], grid: Grid = Grid(), log: Any = None) -> dict[str, Any]:
    """The leave-route-out study (module docstring) on loaded trials; returns the result dict."""
    routes = sorted({tr.route for tr in trials})
    per_trial: dict[str, dict[str, Any]] = {}
    errors: dict[str, dict[str, dict[str, Any]]] = {m: {} for m in METHODS}
    folds: dict[str, Any] = {}
    coverage: dict[str, np.ndarray] = {}
    for r in routes:
        t0 = time.perf_counter()
        train = [tr for tr in trials if tr.route != r]
        test = [tr for tr in trials if tr.route == r]
        for tr in test:
            errors["start"][tr.name] = _score(tr, *start_track(tr))
        fold: dict[str, Any] = {"train_routes": sorted({tr.route for tr in train}),
                                "test_logfiles": [tr.name for tr in test]}
        for method in METHODS[1:]:
            ch = choose(train, method, grid)
            fold[method] = {k: v for k, v in ch.items() if k != "table"}
            key = _key(ch["windows_s"])
            fmap = build_map(train, key, ch["k"])
            fold[method]["map_vectors"] = len(fmap.rss_)
            fold[method]["map_transmitters"] = len(fmap.transmitters_ or [])
            for tr in test:
                errors[method][tr.name] = _score(tr, *knn_tracks(fmap, tr, key, [ch["k"]])[ch["k"]])
                if method == "knn-wifi":
                    coverage[tr.name] = coverage_m(fmap, tr)
        folds[r] = fold
        if log is not None:
            log(f"route {r}: {len(test)} logfiles, {time.perf_counter() - t0:.1f} s, chosen "
                + ", ".join(f"{m} k={fold[m]['k']} windows={fold[m]['windows_s']}"
                            for m in METHODS[1:]))
    for tr in trials:
        per_trial[tr.name] = {
            "route": tr.route, "facts": tr.facts,
            "methods": {m: _stats([errors[m][tr.name]]) for m in METHODS},
            "coverage_m": _quantiles(coverage[tr.name]),
            "landmark_errors_m": {m: [None if not np.isfinite(e) else round(float(e), 3)
                                      for e in errors[m][tr.name]["error_m"]] for m in METHODS},
        }
    per_route = {r: {"logfiles": [tr.name for tr in trials if tr.route == r],
                     "methods": {m: _stats([errors[m][tr.name] for tr in trials if tr.route == r])
                                 for m in METHODS},
                     "coverage_m": _quantiles(np.concatenate(
                         [coverage[tr.name] for tr in trials if tr.route == r]))}
                 for r in routes}
    pooled = {m: _stats(list(errors[m].values())) for m in METHODS}
    stairs = [tr.name for tr in trials if len(tr.facts["floors"]) > 1]
    pooled_stairs = {m: _stats([errors[m][n] for n in stairs]) for m in METHODS} if stairs else None
    return {"trials": per_trial, "routes": per_route, "pooled": pooled,
            "pooled_stair_walks": pooled_stairs, "folds": folds}


def sensitivity(trials: Sequence[Trial], grid: Grid) -> dict[str, list[dict[str, Any]]]:
    """Pooled leave-route-out score of every fixed setting of the grid: NOT a result (each setting
    is scored on the routes it would be chosen for), only to show how much the window and k
    matter."""
    routes = sorted({tr.route for tr in trials})
    out: dict[str, list[dict[str, Any]]] = {}
    for method in METHODS[1:]:
        rows = []
        for windows in grid.windows(method):
            key = _key(windows)
            errs: dict[int, list[dict[str, Any]]] = {k: [] for k in grid.k}
            for r in routes:
                fmap = build_map([tr for tr in trials if tr.route != r], key, max(grid.k))
                for tr in (tr for tr in trials if tr.route == r):
                    for k, track in knn_tracks(fmap, tr, key, grid.k, scored_only=True).items():
                        errs[k].append(_score(tr, *track))
            rows += [{"windows_s": windows, "k": k} | _stats(errs[k]) for k in grid.k]
        out[method] = rows
    return out


def _git_state() -> dict[str, Any]:
    """The commit and the uncommitted changes under src/ and scripts/ (paths) when run."""
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=here, check=True)
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], capture_output=True,
                             text=True, cwd=here, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "src", "scripts"],
                               capture_output=True, text=True, cwd=top, check=True)
        return {"commit": out.stdout.strip(),
                "uncommitted": [ln[3:] for ln in dirty.stdout.splitlines() if ln.strip()]}
    except (OSError, subprocess.CalledProcessError):
        return {"commit": None, "uncommitted": None}


def _sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _table(rows: dict[str, dict[str, Any]], label: str) -> str:
    head = f"| {label} | " + " | ".join(f"{m} p75 / floor hit" for m in METHODS) + " |"
    lines = [head, "|---" * (len(METHODS) + 1) + "|"]
    for name, res in rows.items():
        cells = []
        for m in METHODS:
            s = res[m]
            cells.append("-" if s["p75_m"] is None else
                         f"{s['p75_m']:.1f} m / {100 * s['floor_hit']:.0f} % (n={s['n_points']})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def data_summary(trials: Sequence[Trial]) -> dict[str, Any]:
    """What the radio data hold: per phone the scan interval and transmitters; distinct totals."""
    cols = {c for tr in trials for v in tr.vectors.values() for c in v.transmitters}
    phones: dict[str, dict[str, Any]] = {}
    for tr in trials:
        f = tr.facts
        p = phones.setdefault(str(f["phone"]), {"logfiles": 0, "scan_s": [], "bssids": [],
                                                "beacons": [], "ble_adv_per_s": []})
        p["logfiles"] += 1
        p["scan_s"].append(f["wifi_scan_interval_s"])
        p["bssids"].append(f["wifi_n_bssids"])
        p["beacons"].append(f["ble_n_beacons"])
        p["ble_adv_per_s"].append(f["ble_adv_per_s"])
    return {"n_bssids_total": sum(c.startswith("wifi:") for c in cols),
            "n_ble_beacons_total": sum(c.startswith("ble:") for c in cols),
            "floors": sorted({int(x) for tr in trials for x in tr.floor_lm}),
            "phones": {k: {"logfiles": v["logfiles"],
                           "wifi_scan_interval_s_median": float(np.median(v["scan_s"])),
                           "wifi_bssids_per_logfile": [min(v["bssids"]), max(v["bssids"])],
                           "ble_beacons_per_logfile": [min(v["beacons"]), max(v["beacons"])],
                           "ble_adv_per_s_median": float(np.median(v["ble_adv_per_s"]))}
                       for k, v in sorted(phones.items())}}


def _fmt(v: Any, pct: bool = False) -> str:
    if v is None:
        return "-"
    return f"{100 * v:.0f} %" if pct else f"{v:.1f}"


def markdown(res: dict[str, Any]) -> str:
    """The per-route, pooled and chosen-setting tables of a result, as Markdown."""
    out = ["| route | logfiles | " + " | ".join(f"{m} p75 (m)" for m in METHODS) + " | "
           + " | ".join(f"{m} floor hit" for m in METHODS[1:])
           + " | knn-wifi CEP50 / CEP95 (m) | landmarks | coverage median / max (m) |",
           "|---" * (2 * len(METHODS) + 4) + "|"]
    rows = [(f"{r}", v["methods"], len(v["logfiles"]), v["coverage_m"])
            for r, v in res["routes"].items()]
    rows.append(("**pooled**", res["pooled"], len(res["trials"]), None))
    if res.get("pooled_stair_walks"):
        n = sum(len(set(u["facts"]["floors"])) > 1 for u in res["trials"].values())
        rows.append(("stair walks (51, 52)", res["pooled_stair_walks"], n, None))
    for name, st, n, cov in rows:
        w = st["knn-wifi"]
        out.append(f"| {name} | {n} | " + " | ".join(_fmt(st[m]["p75_m"]) for m in METHODS)
                   + " | " + " | ".join(_fmt(st[m]["floor_hit"], True) for m in METHODS[1:])
                   + f" | {_fmt(w['cep50_m'])} / {_fmt(w['cep95_m'])} | {w['n_points']} | "
                   + ("" if cov is None else f"{_fmt(cov['median'])} / {_fmt(cov['max'])}") + " |")
    out += ["", "| left-out route | " + " | ".join(f"{m}: windows (s), k, inner p75 (m)"
                                                  for m in METHODS[1:]) + " |",
            "|---" * len(METHODS) + "|"]
    for r, f in res["folds"].items():
        out.append(f"| {r} | " + " | ".join(
            ", ".join(f"{kind} {w:g}" for kind, w in f[m]["windows_s"].items())
            + f"; k = {f[m]['k']}; {_fmt(f[m]['inner_p75_m'])}" for m in METHODS[1:]) + " |")
    if "sensitivity" in res:
        out += ["", "| method | windows (s) | " + " | ".join(
            f"k={row['k']}" for row in res["sensitivity"]["knn-wifi"]
            if row["windows_s"] == res["sensitivity"]["knn-wifi"][0]["windows_s"]) + " |"]
        out.append("|---" * (2 + sum(row["windows_s"] == res["sensitivity"]["knn-wifi"][0][
            "windows_s"] for row in res["sensitivity"]["knn-wifi"])) + "|")
        for m, table in res["sensitivity"].items():
            seen: list[dict[str, float]] = []
            for row in table:
                if row["windows_s"] not in seen:
                    seen.append(row["windows_s"])
            for w in seen:
                out.append(f"| {m} | " + ", ".join(f"{kind} {v:g}" for kind, v in w.items())
                           + " | " + " | ".join(_fmt(row["p75_m"]) for row in table
                                                if row["windows_s"] == w) + " |")
    if "data" in res:
        d = res["data"]
        out += ["", f"Distinct transmitters over these logfiles: {d['n_bssids_total']} WiFi BSSIDs, "
                f"{d['n_ble_beacons_total']} BLE beacons; landmark floors {d['floors']}.", "",
                "| phone | logfiles | WiFi scan interval, median (s) | BSSIDs per logfile | "
                "beacons heard per logfile | BLE advertisements per s, median |",
                "|---|---|---|---|---|---|"]
        for ph, v in d["phones"].items():
            out.append(f"| {ph} | {v['logfiles']} | {v['wifi_scan_interval_s_median']:.2f} | "
                       f"{v['wifi_bssids_per_logfile'][0]}-{v['wifi_bssids_per_logfile'][1]} | "
                       f"{v['ble_beacons_per_logfile'][0]}-{v['ble_beacons_per_logfile'][1]} | "
                       f"{v['ble_adv_per_s_median']:.2f} |")
    return "\n".join(out) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the ipin2023 folder")
    ap.add_argument("--out", type=Path, default=None, help="output folder (default: a temp dir)")
    ap.add_argument("--routes", nargs="*", default=None, help="only these routes (e.g. 01 21)")
    ap.add_argument("--per-route", type=int, default=None, help="first N logfiles of each route")
    ap.add_argument("--sensitivity", action="store_true",
                    help="also score every fixed setting of the grid (explanation, not a result)")
    args = ap.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="real_venue_"))
    out.mkdir(parents=True, exist_ok=True)
    grid = Grid()
    t0 = time.perf_counter()
    trials = load_trials(args.data.resolve(), grid, args.routes, args.per_route)
    print(f"{len(trials)} logfiles, routes {sorted({t.route for t in trials})}, loaded in "
          f"{time.perf_counter() - t0:.1f} s", flush=True)
    res = run_study(trials, grid, log=lambda s: print(s, flush=True))
    res["data"] = data_summary(trials)
    if args.sensitivity:
        res["sensitivity"] = sensitivity(trials, grid)
        for method, rows in res["sensitivity"].items():
            for w in grid.windows(method):
                print(f"sensitivity {method} windows={w}: p75 by k "
                      + ", ".join(f"{r['k']}: {r['p75_m']:.1f}" for r in rows
                                  if r["windows_s"] == w and r["p75_m"] is not None))
    res["version"] = {"pocketnav": pocketnav.__version__} | _git_state()
    res["config"] = {"grid": {"k": list(grid.k), "wifi_window_s": list(grid.wifi_window_s),
                              "ble_window_s": list(grid.ble_window_s)},
                     "missing_dbm": MISSING_DBM, "eps_db": EPS_DB, "epoch_s": 1.0,
                     "floor_penalty_m": FLOOR_PENALTY_M, "skip": 1,
                     "selection": "inner leave-route-out over the training routes, lowest pooled "
                                  "p75 (hazen), ties to the first in grid order",
                     "command": " ".join([Path(sys.argv[0]).name, *(argv or sys.argv[1:])])}
    res["inputs"] = {"data": str(args.data.resolve()),
                     "logfiles": {t.name: {"sha256": _sha256(t.path)} for t in trials}}
    res["elapsed_s"] = round(time.perf_counter() - t0, 1)
    (out / "real_venue.json").write_text(json.dumps(res, indent=1, allow_nan=False))
    (out / "real_venue_tables.md").write_text(markdown(res))
    print(_table({r: v["methods"] for r, v in res["routes"].items()}, "route"))
    print(_table({"pooled": res["pooled"]}
                 | ({"stair walks": res["pooled_stair_walks"]} if res["pooled_stair_walks"] else {}),
                 "set"))
    print(f"wrote {out / 'real_venue.json'} ({res['elapsed_s']} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
