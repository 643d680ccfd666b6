"""What a tracker runs on: a learnt venue (``venue.json``, :class:`pocketnav.venue.model.Venue`)
or a calibrated model (``model.json``, :class:`pocketnav.model.PositioningModel`), read by one
loader.

The two files are one concept (what pocketnav knows about a building: its transmitters, its step
and heading calibration, the filter's settings), a venue learnt from survey walks and a model
calibrated on a session with surveyed anchors. :func:`load_source` reads the JSON once and returns
the typed object by its ``"format"``, so that its callers (the live tracker, the viewer) branch on
the type, not on a string they sniff themselves.
"""

from __future__ import annotations

from pathlib import Path

from pocketnav.csvio import read_json
from pocketnav.errors import InputError
from pocketnav.model import FORMAT_NAME as MODEL_FORMAT
from pocketnav.model import PositioningModel
from pocketnav.venue.model import FORMAT_NAME as VENUE_FORMAT
from pocketnav.venue.model import Venue

Source = Venue | PositioningModel


def load_source(path: str | Path) -> Source:
    """The venue or the model in ``path`` (InputError naming the file on anything else)."""
    p = Path(path)
    doc = read_json(p, "a venue or model file")
    fmt = doc.get("format") if isinstance(doc, dict) else None
    if fmt == VENUE_FORMAT:
        return Venue.from_dict(doc, p)
    if fmt == MODEL_FORMAT:
        return PositioningModel.from_dict(doc, p)
    raise InputError(f"expected a venue file (\"format\": \"{VENUE_FORMAT}\") or a model file "
                     f"(\"format\": \"{MODEL_FORMAT}\"), found format {fmt!r}", p)


__all__ = ["Source", "load_source"]
