"""Learning the venue's walkable space from survey walks (issue 19, docs/map_aware.md): the
corridors' width and the stairs (:func:`pocketnav.venue.walkable.survey_walkable`) and the weight
share of a particle off the corridors, ``off_walkable_p``, by leave-route-out
(:func:`choose_off_walkable`; the module docstring of :mod:`pocketnav.venue.walkable`).

Apart from :mod:`pocketnav.venue.walkable` because it tracks (:func:`pocketnav.venue.track.track_events`)
and the tracker imports that module for the ``pf`` method.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np

from pocketnav.metrics import competition_score, landmark_errors
from pocketnav.venue.build import corridor_segments, route_bootstrap_se, routes
from pocketnav.venue.model import Venue
from pocketnav.venue.track import baro_floors, start_of, track_events
from pocketnav.venue.walk import Walk
from pocketnav.venue.walkable import (
    DEFAULT_OFF_WALKABLE_P,
    OFF_WALKABLE_P,
    survey_walkable,
    track_pf,
)


def choose_off_walkable(venue: Venue, walks: Sequence[Walk],
                        candidates: Sequence[float] = OFF_WALKABLE_P,
                        parts: dict[int, Any] | None = None) -> dict[str, Any]:
    """Leave-route-out choice of ``off_walkable_p`` (module docstring): per candidate, the pooled
    p75 of every survey route tracked by ``pf`` in the other routes' corridors, width and stairs,
    without radio fixes. The step model and the filter's settings are the venue's (learnt from
    every survey walk). Chosen: the largest share (the corridors least binding) whose p75 is
    within one standard error (a bootstrap of whole routes, as the venue build's settings) of the
    best. Returns ``{"off_walkable_p", "cv"}``; with fewer than two routes the default.
    ``parts``: the walks' stretches and connectors with this venue
    (:func:`pocketnav.venue.walkable.survey_walkable`), when the caller has found them."""
    walks = [w for w in walks if w.landmarks is not None and len(w.landmarks) >= 2
             and w.landmarks_floor is not None]  # the survey walks (as the venue build's)
    labels = routes(walks)
    if len(set(labels)) < 2:
        return {"off_walkable_p": DEFAULT_OFF_WALKABLE_P,
                "cv": {"protocol": "none: a single route (default kept)"}}
    errs: dict[float, list[dict[str, Any]]] = {float(p): [] for p in candidates}
    order: list[str] = []  # the route of each scored walk
    prm = replace(venue.params, fix_sigma_m=float("inf"))
    rts = sorted(set(labels))
    parts = {} if parts is None else parts  # a walk's stretches are the same in every fold
    for r in rts:
        others = [w for w, lab in zip(walks, labels, strict=True) if lab != r]
        seg, seg_fl = corridor_segments(others)
        sub = replace(venue, corridors=seg, corridor_floor=seg_fl, config=dict(venue.config))
        info = survey_walkable(others, venue, parts)
        spaces: dict[tuple[int, ...], Any] = {}  # the fold's walkable space, whatever the share
        for w, lab in zip(walks, labels, strict=True):
            if lab != r:
                continue
            lm = w.landmarks
            assert lm is not None
            order.append(r)
            # track_events(w, sub, "pf", maps={}, params=prm) per share, with what does not
            # depend on the share made once: no map, so no fix; the pdr-hde track
            t0, p0, f0 = start_of(w)
            hde = track_events(w, sub, "pdr-hde", {}, prm)
            floors_at = partial(baro_floors, w, sub)
            for p in errs:
                sub.config["walkable"] = dict(info, off_walkable_p=p)
                ev = track_pf(w, sub, prm, (t0, p0, f0), np.zeros(0), np.zeros((0, 2)),
                              floors_at, hde, spaces=spaces)
                errs[p].append(landmark_errors(ev["t_s"], ev["xy_m"], ev["floor"], lm.t_s,
                                               np.column_stack([lm.x_m, lm.y_m]),
                                               w.landmarks_floor, skip=1))
    score = {p: competition_score(e)["p75_m"] for p, e in errs.items()}
    scored = [p for p in score if score[p] is not None]
    if not scored:
        return {"off_walkable_p": DEFAULT_OFF_WALKABLE_P,
                "cv": {"protocol": "none: no survey landmark could be scored (default kept)"}}
    best = min(scored, key=lambda p: (score[p], -p))
    se = route_bootstrap_se(errs[best], order, rts)
    chosen = max(p for p in scored if score[p] <= score[best] + se)  # the least map-bound
    return {"off_walkable_p": float(chosen),
            "cv": {"protocol": f"leave-route-out over {len(rts)} routes of {len(walks)} survey "
                               "walks, no radio fixes; the largest share within one standard "
                               "error (route bootstrap) of the best",
                   "p75_m": {str(p): score[p] for p in score}, "best": float(best),
                   "standard_error_m": se}}


def attach_walkable(venue: Venue, walks: Sequence[Walk]) -> dict[str, Any]:
    """Learn the walkable space's width and connectors from ``walks`` and the weight share off
    them (:func:`choose_off_walkable`) into ``venue.config["walkable"]`` (returned)."""
    parts: dict[int, Any] = {}  # each walk's stretches, found once for every fold
    info = survey_walkable(walks, venue, parts)
    venue.config["walkable"] = info
    info.update(choose_off_walkable(venue, walks, parts=parts))
    return info


__all__ = ["attach_walkable", "choose_off_walkable"]
