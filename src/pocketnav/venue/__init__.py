"""Real venues: learn a building from survey walks, track recordings in it, score them.

:mod:`.walk` prepares a recording (steps, yaw, pressure, RSS vectors), :mod:`.build` learns a
:class:`~pocketnav.venue.model.Venue` from survey walks (``pocketnav venue build``), :mod:`.track`
tracks a recording in it (``pocketnav track LOGFILE --venue``) and :mod:`.evaluate` scores many
(``pocketnav ipin-eval``). The filter itself is :mod:`pocketnav.fusion.venue_ekf`.
"""

from pocketnav.venue.build import BuildGrid, build_venue, routes
from pocketnav.venue.model import Venue
from pocketnav.venue.track import CAUSAL, METHODS, track_walk
from pocketnav.venue.walk import Walk, prepare

__all__ = ["Venue", "Walk", "prepare", "build_venue", "BuildGrid", "routes", "track_walk",
           "METHODS", "CAUSAL"]
