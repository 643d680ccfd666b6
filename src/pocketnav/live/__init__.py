"""Live positioning: :class:`Tracker` is fed records as they arrive and gives the current
estimate (:mod:`pocketnav.live.tracker`); what it is fed and how it is reordered is in
:mod:`pocketnav.live.records`."""

from pocketnav.live.records import REORDER_S, records_of_session
from pocketnav.live.tracker import Tracker, load_source

__all__ = ["Tracker", "REORDER_S", "load_source", "records_of_session"]
