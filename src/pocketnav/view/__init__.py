"""Interactive maps in the browser: ``pocketnav view RUN_DIR --out view.html`` and the positioning
service's live page (``docs/view.md``).

- :func:`write_view` / :func:`view_html`: one self-contained HTML file (plotly.js embedded; opens
  offline) of a ``pocketnav demo`` or ``pocketnav ipin-eval`` output (:func:`load_run` recognises
  which): the floor plan with a floor selector, every method's track and the landmark reference
  per trial, a time slider that moves a marker along each track, hover with time and error, and
  the error at each landmark.
- :func:`plan_of`: the floor plan of a venue or model file as one JSON-ready mapping (the
  service's ``GET /venue/plan``); :func:`live_page_html`: the page that draws it and moves the
  live estimate as Server-Sent Events arrive.

The layer sits beside :mod:`pocketnav.report` (it reads results, sessions and venue files; the
drivers and the service call it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pocketnav.view.page import GENERATOR, live_page_html, view_html
from pocketnav.view.plan import plan_of
from pocketnav.view.runs import EXPECTED, Scene, load_run


def write_view(run_dir: str | Path, out: str | Path, force: bool = False,
               venue: str | Path | None = None) -> dict[str, Any]:
    """Write the map of ``run_dir`` to ``out`` atomically (the output rule of
    :mod:`pocketnav.outputs`: an existing file pocketnav did not write is replaced only with
    ``force``; never the run folder or a file in it); ``venue``: :func:`load_run`'s; returns ``kind``, ``trials``, ``bytes``."""
    from pocketnav.csvio import atomic_write_text
    from pocketnav.outputs import check_output_file

    check_output_file(out, [run_dir], force)
    scene = load_run(run_dir, venue)
    text = view_html(scene)
    atomic_write_text(out, text)
    return {"kind": scene.kind, "trials": len(scene.trials), "bytes": len(text.encode("utf-8")),
            "out": str(out)}


__all__ = ["EXPECTED", "GENERATOR", "Scene", "live_page_html", "load_run", "plan_of", "view_html",
           "write_view"]
