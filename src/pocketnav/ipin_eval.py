"""``pocketnav ipin-eval``: track every logfile of a folder in a venue and score it like the IPIN
competition.

Every recording under ``DATA/logfiles`` (or ``DATA`` itself) is read in the venue's frame,
prepared once and tracked with every venue method (:data:`pocketnav.venue.track.METHODS`). Each
track is scored at the recording's landmark presses but the first, which started it
(:func:`pocketnav.metrics.landmark_errors`: the latest 2 Hz estimate at or before each press,
horizontal error + 15 m per floor of error; :func:`pocketnav.metrics.competition_score`: p75 with
MATLAB's ``quantile``, CEP50, CEP95, floor hit). A recording that cannot be read, or a method that
fails on it, gives that trial a note; nothing stops the batch. ``fused-rts`` is offline (it sees
the future) and is reported apart from the causal methods.

``OUT/`` holds ``ipin.json`` (per trial and pooled statistics, the venue, version and inputs with
their SHA-256), ``tracks/<stem>.<method>.csv``, ``report.md`` with the table, ``cdf.png`` (error CDF
per method) and ``tracks_floor<f>.png`` (the best causal method's tracks over the landmarks).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.csvio import atomic_dir, file_sha256
from pocketnav.errors import PocketnavError
from pocketnav.metrics import competition_score, landmark_errors
from pocketnav.venue.commands import track_text
from pocketnav.venue.io import expand, read_recording
from pocketnav.venue.io import site as site_files
from pocketnav.venue.model import Venue
from pocketnav.venue.track import CAUSAL, METHODS, track_walk
from pocketnav.venue.walk import prepare

STAT_KEYS = ("p75_m", "cep50_m", "cep95_m", "floor_hit", "n_points")


def _stats(errors: list[dict[str, Any]]) -> dict[str, Any]:
    sc = competition_score(errors)
    return {k: sc[k] for k in STAT_KEYS}


def evaluate_folder(venue_path: Path, data: Path, methods: tuple[str, ...] = METHODS,
                    venue: Venue | None = None
                    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """Track and score every recording (module docstring); returns ``ipin.json``'s content and
    the tracks (stem -> method -> Trajectory) with each walk. ``venue``: the venue file already
    read (default: read ``venue_path``)."""
    venue = Venue.load(venue_path) if venue is None else venue
    root = data / "logfiles" if (data / "logfiles").is_dir() else data
    recs = expand([root])
    _, locs, side = site_files(recs)
    trials: dict[str, Any] = {}
    pooled: dict[str, list[dict[str, Any]]] = {m: [] for m in methods}
    tracks: dict[str, dict[str, Any]] = {}
    inputs = []
    for p in recs:
        stem = p.stem if p.is_file() else p.name
        entry: dict[str, Any] = {"methods": {}, "notes": []}
        trials[stem] = entry
        inputs.append({"file": str(p), "sha256": file_sha256(p)})
        try:
            walk = prepare(read_recording(p, venue.frame, locs))
        except PocketnavError as exc:
            entry["notes"].append(f"not read: {exc}")
            entry["error"] = True
            continue
        entry["notes"] += walk.notes
        entry["placement"] = walk.carry.get("placement")
        entry["steps"] = walk.step_counts()
        lm = walk.landmarks
        tracks[stem] = {"walk": walk}
        for m in methods:
            try:
                tr = track_walk(walk, venue, m)
            except PocketnavError as exc:
                entry["notes"].append(f"{m}: not tracked ({exc})")
                continue
            tracks[stem][m] = tr
            if lm is None or len(lm) < 2:
                continue
            e = landmark_errors(tr.t_s, tr.xy_m, tr.extra["floor"], lm.t_s,
                                np.column_stack([lm.x_m, lm.y_m]), walk.landmarks_floor, skip=1)
            pooled[m].append(e)
            entry["methods"][m] = _stats([e]) | {"errors_m": [round(float(v), 3)
                                                              for v in e["error_m"]]}
        if lm is None or len(lm) < 2:
            entry["notes"].append("fewer than two landmarks: tracked, not scored")
    stats = {m: _stats(pooled[m]) for m in methods if pooled[m]}
    res: dict[str, Any] = {"trials": trials, "pooled": stats,
           "causal_methods": [m for m in methods if m in CAUSAL],
           "offline_methods": [m for m in methods if m not in CAUSAL],
           "venue": str(venue_path), "venue_sha256": file_sha256(venue_path), "data": str(data),
           "side_files": side, "inputs": inputs, "version": __version__,
           "scoring": "IPIN: latest 2 Hz estimate at or before each landmark press but the first; "
                      "horizontal error + 15 m per floor error; p75 with numpy method='hazen'"}
    ok = [m for m in methods if m in CAUSAL and stats.get(m, {}).get("p75_m") is not None]
    res["best_causal"] = min(ok, key=lambda m: stats[m]["p75_m"]) if ok else None
    return res, tracks


def _fmt(v: Any, pct: bool = False) -> str:
    if v is None:
        return "-"
    return f"{100 * v:.0f} %" if pct else (f"{v:.2f}" if isinstance(v, float) else str(v))


def report_md(res: dict[str, Any]) -> str:
    head = ["method", "p75 (m)", "CEP50 (m)", "CEP95 (m)", "floor hit", "landmarks"]
    rows = [[m + (" (offline)" if m in res["offline_methods"] else ""),
             _fmt(s["p75_m"]), _fmt(s["cep50_m"]), _fmt(s["cep95_m"]),
             _fmt(s["floor_hit"], True), _fmt(s["n_points"])] for m, s in res["pooled"].items()]
    lines = ["# ipin-eval", "", f"Venue `{res['venue']}`, data `{res['data']}`, pocketnav "
             f"{res['version']}. Best causal method: **{res['best_causal']}**.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += ["", "## Per trial (p75, m)", "",
              "| trial | " + " | ".join(res["pooled"]) + " | notes |",
              "|" + "---|" * (len(res["pooled"]) + 2)]
    for stem, t in res["trials"].items():
        cells = [_fmt(t["methods"].get(m, {}).get("p75_m")) for m in res["pooled"]]
        lines.append(f"| {stem} | " + " | ".join(cells) + " | " +
                     "; ".join(t["notes"]).replace("|", "/") + " |")
    lines += ["", "![error CDF](cdf.png)", ""]
    return "\n".join(lines) + "\n"


def _figures(res: dict[str, Any], tracks: dict[str, dict[str, Any]], tmp: Path) -> list[str]:
    from pocketnav.report import _png
    from pocketnav.report.figures import _plt, fig_cdf

    errs = {m: np.concatenate([np.asarray(t["methods"][m]["errors_m"]) for t in
                               res["trials"].values() if m in t["methods"]])
            for m in res["pooled"]}
    (tmp / "cdf.png").write_bytes(_png(fig_cdf(errs, "landmark error (horizontal + 15 m/floor)")))
    names = ["cdf.png"]
    best = res["best_causal"]
    if best is None:
        return names
    plt = _plt()
    floors = sorted({int(f) for d in tracks.values() if best in d
                     for f in np.unique(d[best].extra["floor"])})
    for f in floors:
        fig, ax = plt.subplots(figsize=(7.5, 5.5))
        for d in tracks.values():
            tr, w = d.get(best), d["walk"]
            if tr is None:
                continue
            on = tr.extra["floor"] == f
            ax.plot(np.where(on, tr.x_m, np.nan), np.where(on, tr.y_m, np.nan), lw=0.7)
            lm = w.landmarks
            if lm is not None and w.landmarks_floor is not None:
                m = w.landmarks_floor == f
                ax.plot(lm.x_m[m], lm.y_m[m], "k.", ms=3)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(f"floor {f}: {best} tracks (lines), landmarks (dots)")
        fig.tight_layout()
        name = f"tracks_floor{f}.png"
        (tmp / name).write_bytes(_png(fig))
        names.append(name)
    return names


def ipin_eval(venue_path: Path, data: Path, out: Path, force: bool = False,
              report: bool = True) -> dict[str, Any]:
    """Run the evaluation and write ``OUT`` atomically (module docstring)."""
    venue = Venue.load(venue_path)
    res, tracks = evaluate_folder(venue_path, data, venue=venue)
    with atomic_dir(out, overwrite=force) as tmp:
        (tmp / "tracks").mkdir()
        for stem, d in tracks.items():
            for m, tr in d.items():
                if m != "walk":
                    (tmp / "tracks" / f"{stem}.{m}.csv").write_text(
                        track_text(tr, venue, {"version": __version__, "method": m,
                                               "input": stem}), encoding="utf-8")
        (tmp / "ipin.json").write_text(json.dumps(res, indent=1, allow_nan=False) + "\n",
                                       encoding="utf-8")
        if report:
            res["figures"] = _figures(res, tracks, tmp)
            (tmp / "report.md").write_text(report_md(res), encoding="utf-8")
    return res
