"""Reading a run folder for the map: a ``pocketnav demo`` output or a ``pocketnav ipin-eval`` output,
recognised by its result file, into one :class:`Scene` (the plan, and per trial the methods'
tracks, the landmark reference and the error at each landmark).

Errors along a track are against the landmark reference (constant speed between presses,
:func:`pocketnav.reference.reference_positions`), plus 15 m per floor of error for a venue with
floors; the error at each landmark is :func:`pocketnav.metrics.landmark_errors` (the latest
estimate at or before the press): for an ``ipin-eval`` output every press but the first, the
competition's rule and ``ipin.json``'s ``errors_m``; for the demo every press.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.csvio import read_json, read_text
from pocketnav.errors import InputError, PocketnavError
from pocketnav.metrics import FLOOR_PENALTY_M, landmark_errors
from pocketnav.records import Landmarks
from pocketnav.reference import reference_positions
from pocketnav.view.plan import plan_of_session, plan_of_venue

FloatArray = NDArray[np.float64]

EXPECTED = ("expected a pocketnav demo output (results.json, a folder of track_<method>.csv per "
            "path and sessions/) or a pocketnav ipin-eval output (ipin.json and tracks/)")


SHOWN_WITHIN = 2.0
"""An ``ipin-eval`` map opens with the methods whose pooled p75 is within this factor of the best
(the others, e.g. a fingerprint-only track at 20 m, are one legend click away)."""


@dataclass
class Track:
    """One method's track on one trial: times, positions, floor and error per epoch."""

    t_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    floor: FloatArray
    err_m: FloatArray


@dataclass
class Trial:
    """One recording: its tracks (method -> Track), landmarks and their floor, and per method the
    scored landmarks' errors (``lm_errors[m]``: index of each scored landmark, error, and the
    estimate it was scored on)."""

    name: str
    tracks: dict[str, Track]
    landmarks: Landmarks | None = None
    landmarks_floor: NDArray[np.int64] | None = None
    lm_errors: dict[str, dict[str, FloatArray]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


@dataclass
class Scene:
    """What a map shows: ``kind`` (``"demo"`` or ``"ipin-eval"``), a title, the plan
    (:mod:`pocketnav.view.plan`) and the trials."""

    kind: str
    title: str
    plan: dict[str, Any]
    trials: list[Trial]
    source: str
    shown: list[str] | None = None
    """The methods drawn when the page opens (None: all; the others are one legend click away)."""


def read_track_csv(path: Path) -> dict[str, FloatArray]:
    """A pocketnav track CSV (``# key: value`` lines, then a headed numeric table) as columns."""
    lines = read_text(path, "a track CSV").splitlines()
    i = 0
    while i < len(lines) and lines[i].startswith("#"):
        i += 1
    if i >= len(lines):
        raise InputError("no header line after the '#' lines: expected a pocketnav track CSV "
                         "(t_s,x_m,y_m,...)", path, i + 1)
    head = [h.strip() for h in lines[i].split(",")]
    if head[:3] != ["t_s", "x_m", "y_m"]:
        raise InputError(f"expected a header starting t_s,x_m,y_m, found {lines[i][:60]!r}",
                         path, i + 1)
    body = [ln for ln in lines[i + 1:] if ln.strip()]
    try:  # numpy's parser; the loop below names the line of what it refuses
        a = np.loadtxt(body, delimiter=",", dtype=float, ndmin=2) if body else None
        if a is not None and a.shape[1] == len(head):
            if np.any(np.diff(a[:, 0]) < 0):
                raise ValueError
            return {h: a[:, k] for k, h in enumerate(head)}
    except ValueError:
        pass
    rows = []
    for j, ln in enumerate(lines[i + 1:], start=i + 2):
        if not ln.strip():
            continue
        f = ln.split(",")
        if len(f) != len(head):
            raise InputError(f"expected {len(head)} comma-separated fields, found {len(f)}",
                             path, j)
        try:
            rows.append([float(v) if v.strip() else np.nan for v in f])
        except ValueError:
            raise InputError("expected numbers", path, j) from None
    a = np.array(rows, dtype=float).reshape(-1, len(head))
    if len(a) and np.any(np.diff(a[:, 0]) < 0):
        raise InputError("t_s must not decrease", path, i + 2 + int(np.argmax(np.diff(a[:, 0]) < 0)))
    return {h: a[:, k] for k, h in enumerate(head)}


def _track(cols: dict[str, FloatArray], lm: Landmarks | None,
           lm_floor: NDArray[np.int64] | None) -> Track:
    t, x, y = cols["t_s"], cols["x_m"], cols["y_m"]
    fl = cols.get("floor", np.zeros(len(t)))
    err = np.full(len(t), np.nan)
    if lm is not None and len(lm) >= 2:
        ref = reference_positions(lm, t)
        err = np.hypot(x - ref[:, 0], y - ref[:, 1])
        if lm_floor is not None:
            k = np.clip(np.searchsorted(lm.t_s, t, side="right") - 1, 0, len(lm) - 1)
            err = err + FLOOR_PENALTY_M * np.abs(np.round(fl) - lm_floor[k])
    return Track(t, x, y, fl, err)


def _score(trial: Trial, skip: int) -> None:
    lm, lf = trial.landmarks, trial.landmarks_floor
    if lm is None or len(lm) <= skip:
        return
    for m, tr in trial.tracks.items():
        xy = np.column_stack([tr.x_m, tr.y_m])
        e = landmark_errors(tr.t_s, xy, None if lf is None else tr.floor, lm.t_s,
                            np.column_stack([lm.x_m, lm.y_m]), lf, skip=skip)
        ok = np.all(np.isfinite(xy), axis=1)
        t_ok, xy_ok = tr.t_s[ok], xy[ok]
        k = np.searchsorted(t_ok, lm.t_s[skip:], side="right") - 1
        est = np.where((k >= 0)[:, None], xy_ok[np.maximum(k, 0)] if len(t_ok) else np.nan,
                       np.nan)
        trial.lm_errors[m] = {"index": np.arange(skip, len(lm), dtype=float),
                              "error_m": e["error_m"], "x_m": est[:, 0], "y_m": est[:, 1]}


def _demo(run: Path, res: dict[str, Any]) -> Scene:
    from pocketnav.session import read_session

    names = (res.get("inputs") or {}).get("paths") or list(res.get("paths") or {})
    trials, plan = [], None
    for name in names:
        folder, sess = run / name, run / "sessions" / name
        if not folder.is_dir():
            raise InputError(f"results.json names path {name!r} but its folder is missing; "
                             + EXPECTED, folder)
        s = read_session(sess) if (sess / "meta.json").is_file() else None
        if plan is None and s is not None:
            plan = plan_of_session(s, str(sess))
        m = (res.get("paths") or {}).get(name) or {}
        order = list(m.get("methods") or {}) + list((m.get("beyond_paper") or {}).get("methods")
                                                    or {})
        files = {p.name[len("track_"):-len(".csv")]: p for p in sorted(folder.glob("track_*.csv"))}
        if not files:
            raise InputError("no track_<method>.csv in the path's folder; " + EXPECTED, folder)
        order = [o for o in order if o in files] + [f for f in files if f not in order]
        lm = None if s is None else s.landmarks
        tr = Trial(name, {o: _track(read_track_csv(files[o]), lm, None) for o in order}, lm)
        if s is None:
            tr.notes.append(f"no session folder {sess}: no landmarks, no errors")
        _score(tr, skip=0)
        trials.append(tr)
    if plan is None:
        raise InputError("no session folder under sessions/ for the floor plan; " + EXPECTED, run)
    from pocketnav.fusion.methods import TABLE

    best = res.get("best_causal") or {}
    shown = [m for m, spec in TABLE.items() if spec.paper] + [
        m for m in (best.get("method"), best.get("smoothed")) if m]
    scen = (res.get("scenario") or {}).get("name", "?")
    return Scene("demo", f"pocketnav demo: {scen} (seed {res.get('seed')})", plan, trials,
                 str(run), shown)


def _resolve(p: str, bases: list[Path]) -> Path:
    """``p`` as written when absolute, else the first of ``bases / p`` that exists."""
    q = Path(p)
    if q.is_absolute():
        return q
    for b in bases:
        if (b / q).exists():
            return b / q
    return q


def _ipin(run: Path, res: dict[str, Any], venue_path: str | Path | None) -> Scene:
    from pocketnav.readers.getsensordata import read_landmarks
    from pocketnav.session import read_session
    from pocketnav.venue.model import Venue

    named = Path(str(res.get("venue", "")))
    vpath = Path(venue_path) if venue_path is not None else _resolve(str(named), [Path.cwd(),
                                                                          run, run.parent])
    if not vpath.is_file():
        raise InputError("ipin.json names this venue file, which is missing (the map draws its "
                         "plan; pass --venue)", vpath)
    venue = Venue.load(vpath)
    plan = plan_of_venue(venue, str(vpath))
    bases = [Path.cwd(), run, run.parent]
    if not named.is_absolute():  # ipin-eval ran where the venue's relative name resolves
        bases.insert(0, vpath.resolve().parents[len(named.parts) - 1])
    inputs = {}
    for i in res.get("inputs", []):
        q = _resolve(str(i["file"]), bases)
        inputs[q.name if q.is_dir() else q.stem] = q
    methods = list(res.get("causal_methods", [])) + list(res.get("offline_methods", []))
    trials = []
    for stem in res["trials"]:
        found = {m: run / "tracks" / f"{stem}.{m}.csv" for m in methods}
        found = {m: p for m, p in found.items() if p.is_file()}
        if not found:
            continue
        lm, lf, notes = None, None, []
        src = inputs.get(stem)
        try:
            if src is None or not src.exists():
                raise InputError("the recording is missing: no landmarks, no errors", src)
            if src.is_dir():
                s = read_session(src)
                lm, fl = s.landmarks, s.meta.get("landmarks_floor")
            else:
                lm, fl = read_landmarks(src, venue.frame)
            lf = None if fl is None else np.asarray(fl, dtype=np.int64)
        except PocketnavError as exc:
            notes.append(f"landmarks not read: {exc}")
        tr = Trial(stem, {m: _track(read_track_csv(p), lm, lf) for m, p in found.items()}, lm,
                   lf, notes=notes)
        _score(tr, skip=1)
        trials.append(tr)
    if not trials:
        raise InputError("ipin.json has no trial with a track under tracks/; " + EXPECTED, run)
    p75 = {m: s["p75_m"] for m, s in (res.get("pooled") or {}).items()
           if s.get("p75_m") is not None}
    shown = None if not p75 else [m for m in methods if m not in p75 or
                                  p75[m] <= SHOWN_WITHIN * min(p75.values())]
    return Scene("ipin-eval", f"pocketnav ipin-eval: {len(trials)} trials in {vpath.name}",
                 plan, trials, str(run), shown)


def load_run(run_dir: str | Path, venue: str | Path | None = None) -> Scene:
    """Recognise and read a run folder (module docstring). ``venue``: the venue file of an
    ``ipin-eval`` output (default: the one its ``ipin.json`` names, relative to the working
    folder, the run folder or its parent); the recordings' relative names are resolved from where
    that name resolves.

    Raises
    ------
    InputError
        Not a folder, or neither kind (naming what was expected), or a file of it malformed.
    """
    run = Path(run_dir)
    if not run.is_dir():
        raise InputError("not a folder; " + EXPECTED, run)
    for name, kind in (("results.json", "demo"), ("ipin.json", "ipin-eval")):
        p = run / name
        if p.is_file():
            doc = read_json(p, "a JSON file")
            if kind == "demo" and isinstance(doc, dict) and "paths" in doc and "scenario" in doc:
                return _demo(run, doc)
            if kind == "ipin-eval" and isinstance(doc, dict) and "trials" in doc and "venue" in doc:
                return _ipin(run, doc, venue)
            raise InputError(f"{name} is not a pocketnav {kind} result (missing its "
                             f"{'paths/scenario' if kind == 'demo' else 'trials/venue'}); "
                             + EXPECTED, p)
    raise InputError("holds neither results.json nor ipin.json; " + EXPECTED, run)


__all__ = ["EXPECTED", "Scene", "Track", "Trial", "load_run", "read_track_csv"]
