"""Real venues: learn a building from survey walks, track recordings in it, score them.

:mod:`.walk` prepares a recording (steps, yaw, pressure, RSS vectors), :mod:`.build` learns a
:class:`~pocketnav.venue.model.Venue` from survey walks (``pocketnav venue build``), :mod:`.track`
tracks a recording in it (``pocketnav track LOGFILE --venue``) and :mod:`.evaluate` scores many
(``pocketnav ipin-eval``). The filter itself is :mod:`pocketnav.fusion.venue_ekf`.

The names below are imported on first use (PEP 562, as :mod:`pocketnav.batch` does): the CLI's
``--method`` help reads the venue methods' names (:mod:`.names`) for every command, and a
``pocketnav track`` without a venue then imports none of the venue's modules (~0.05 s).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pocketnav.lazy import lazy_exports

if TYPE_CHECKING:
    from pocketnav.venue.build import BuildGrid, build_venue, routes
    from pocketnav.venue.model import Venue
    from pocketnav.venue.names import CAUSAL, METHODS
    from pocketnav.venue.track import track_walk
    from pocketnav.venue.walk import Walk, prepare

__all__ = ["Venue", "Walk", "prepare", "build_venue", "BuildGrid", "routes", "track_walk",
           "METHODS", "CAUSAL"]

_WHERE = {"Venue": "model", "Walk": "walk", "prepare": "walk", "build_venue": "build",
          "BuildGrid": "build", "routes": "build", "track_walk": "track", "METHODS": "names",
          "CAUSAL": "names"}


__getattr__, __dir__ = lazy_exports(__name__, _WHERE, __all__)
