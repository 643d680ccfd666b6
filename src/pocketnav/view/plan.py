"""The floor plan a map draws: one JSON-ready mapping, the same for ``pocketnav view`` and the
positioning service's ``GET /venue/plan`` (schema: ``docs/view.md``).

::

    {"format": "pocketnav-plan", "version": 1, "kind": "venue" | "simulated",
     "source": "<the file it was made from>",
     "frame": {"lat0_deg": .., "lon0_deg": .., "h0_m": .., "origin": ".."} | null,
     "floors": [{"floor": 0,
                 "outline": [[x_m, y_m], ...] | null,
                 "walls": [[[x_m, y_m], ...], ...],
                 "corridors": [[[x0_m, y0_m], [x1_m, y1_m]], ...],
                 "landmarks": [{"id": "..", "x_m": .., "y_m": ..}, ...],
                 "transmitters": [{"id": "..", "x_m": .., "y_m": .., "source": ".."}, ...]},
                ...]}

Floors are sorted by number. A simulated building (the paper's replica, a scenario file) has one
floor 0 with its outline and walls; a learnt venue has no outline or walls (nothing in a survey
measures them) but its corridors (the straight segments between the survey's landmarks, what the
venue filter matches to), the landmarks that end them and the transmitters with a position.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pocketnav.errors import InputError

PLAN_FORMAT = "pocketnav-plan"
PLAN_VERSION = 1


def _r(v: float) -> float:
    return round(float(v), 3)


def _pts(pts: Any) -> list[list[float]]:
    return [[_r(p[0]), _r(p[1])] for p in pts]


def _floor(f: int) -> dict[str, Any]:
    return {"floor": int(f), "outline": None, "walls": [], "corridors": [], "landmarks": [],
            "transmitters": []}


def _plan(kind: str, source: str, frame: dict[str, Any] | None,
          floors: dict[int, dict[str, Any]]) -> dict[str, Any]:
    return {"format": PLAN_FORMAT, "version": PLAN_VERSION, "kind": kind, "source": source,
            "frame": frame, "floors": [floors[f] for f in sorted(floors)]}


def plan_of_venue(venue: Any, source: str) -> dict[str, Any]:
    """The plan of a learnt venue (:class:`pocketnav.venue.model.Venue`)."""
    floors: dict[int, dict[str, Any]] = {int(f): _floor(f) for f in venue.levels_hpa}
    seen: dict[int, set[tuple[float, float]]] = {}
    for row, f in zip(venue.corridors, venue.corridor_floor, strict=True):
        fl = floors.setdefault(int(f), _floor(f))
        a = (_r(row[0]), _r(row[1]))
        b = (_r(row[0] + row[2] * row[4]), _r(row[1] + row[3] * row[4]))
        fl["corridors"].append([list(a), list(b)])
        s = seen.setdefault(int(f), set())
        for p in (a, b):
            if p not in s:
                s.add(p)
                fl["landmarks"].append({"id": f"L{len(s)}", "x_m": p[0], "y_m": p[1]})
    for tid in sorted(venue.transmitters):
        t = venue.transmitters[tid]
        if "x_m" not in t or "y_m" not in t or t.get("floor") is None:
            continue
        fl = floors.setdefault(int(t["floor"]), _floor(t["floor"]))
        fl["transmitters"].append({"id": str(tid), "x_m": _r(t["x_m"]), "y_m": _r(t["y_m"]),
                                   "source": str(t.get("position_source", t.get("source", "")))})
    if not floors:
        floors[0] = _floor(0)
    frame = None if venue.frame is None else venue.frame.to_dict()
    return _plan("venue", source, frame, floors)


def plan_of_session(session: Any, source: str, floor_plan: dict[str, Any] | None = None
                    ) -> dict[str, Any]:
    """The plan of a simulated building from one of its sessions: the floor plan its
    ``meta.json`` carries (``floor_plan``: outline and walls), its anchors and landmarks."""
    fp = floor_plan if floor_plan is not None else (session.meta.get("floor_plan") or {})
    fl = _floor(0)
    if fp.get("outline"):
        fl["outline"] = _pts(fp["outline"])
    fl["walls"] = [_pts(w) for w in fp.get("walls", [])]
    a = session.anchors
    if a is not None:
        fl["transmitters"] = [{"id": str(i), "x_m": _r(x), "y_m": _r(y), "source": "scenario"}
                              for i, x, y in zip(a.anchor_id, a.x_m, a.y_m, strict=True)]
    lm = session.landmarks
    if lm is not None:
        seen: set[tuple[float, float]] = set()
        for x, y in zip(lm.x_m, lm.y_m, strict=True):
            p = (_r(x), _r(y))
            if p not in seen:
                seen.add(p)
                fl["landmarks"].append({"id": f"L{len(seen)}", "x_m": p[0], "y_m": p[1]})
    return _plan("simulated", source, None, {0: fl})


def _model_session(p: Path, inputs: list[dict[str, Any]]) -> Path:
    """The session folder a model was calibrated on (its ``inputs``, relative to the model)."""
    for inp in inputs or []:
        q = Path(str(inp.get("path", "")))
        for cand in (q, p.parent / q):
            if (cand / "meta.json").is_file():
                return cand
    raise InputError("the model names no calibration session folder that exists (its inputs' "
                     "path, relative to the model file): the plan is drawn from that session's "
                     "floor plan and anchors", p)


def plan_of(venue_or_model_path: str | Path) -> dict[str, Any]:
    """The plan (module docstring) of a venue file (``venue.json``), a calibrated model file
    (the demo's ``model.json``: the floor plan and anchors of the session it was calibrated on),
    a session folder or a ``pocketnav demo`` output folder.

    Raises
    ------
    InputError
        The path is none of these, naming what was expected.
    """
    from pocketnav.session import read_session

    p = Path(venue_or_model_path)
    if p.is_dir():
        if (p / "meta.json").is_file():
            return plan_of_session(read_session(p), str(p))
        if (p / "model.json").is_file():
            return plan_of(p / "model.json")
        raise InputError("expected a venue file, a model file, a session folder or a pocketnav "
                         "demo output folder (with model.json)", p)
    from pocketnav.venue.model import Venue
    from pocketnav.venue.source import load_source

    src = load_source(p)
    if isinstance(src, Venue):
        return plan_of_venue(src, str(p))
    return plan_of_session(read_session(_model_session(p, src.inputs)), str(p))
