"""The HTML pages: ``pocketnav view``'s map of a run and the positioning service's live page.

Each is one self-contained file: plotly.js is embedded (:func:`plotly.io.to_html` with
``include_plotlyjs=True``), the figure and the scene are inline JSON, the scripts are
:mod:`pocketnav.view._js`; nothing is fetched, so the page opens offline (the live page's only
request is its event stream). The plot's element id is fixed (:data:`DIV_ID`) and nothing random
goes in, so the same inputs give the same bytes.
"""

from __future__ import annotations

import html
import json
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.view import _js
from pocketnav.view.figure import (
    PALETTE,
    f4,
    layout,
    methods_of,
    plan_traces,
    trial_floors,
    trial_traces,
)
from pocketnav.view.runs import Scene, Trial

DIV_ID = "pocketnav-map"
GENERATOR = '<meta name="generator" content="pocketnav view">'
"""The signature that marks a page pocketnav wrote (:data:`pocketnav.outputs.FILE_SIGNATURES`)."""

_CONFIG = {"displaylogo": False, "responsive": True, "scrollZoom": True}

_STYLE = """body{font-family:system-ui,sans-serif;margin:12px;color:#222;overflow-x:hidden}
#pn-controls{display:flex;gap:18px;align-items:center;flex-wrap:wrap;margin:6px 0}
#pn-time{width:420px}#pn-notes{color:#a33;font-size:90%}
table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}
td:first-child,th:first-child{text-align:left}.pn-small{color:#666;font-size:85%}"""


def _json_script(obj: Any) -> str:
    """JSON safe inside a ``<script>`` element."""
    return json.dumps(obj, allow_nan=False, sort_keys=True, separators=(",", ":")).replace(
        "</", "<\\/")


def _plot_html(fig: dict[str, Any], post_script: str) -> str:
    """The plot's element and script; ``post_script`` runs once the plot is drawn and the whole
    page is parsed (it reads elements placed after the plot)."""
    import plotly.io as pio

    post_script = ("var pnGo = function () { " + post_script + " }; if (document.readyState === "
                   "'loading') { document.addEventListener('DOMContentLoaded', pnGo); } else "
                   "{ pnGo(); }")
    return str(pio.to_html(fig, config=_CONFIG, include_plotlyjs=True, full_html=False,
                           div_id=DIV_ID, validate=False, post_script=post_script,
                           default_height="720px"))


def _page(title: str, body: str) -> str:
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"{GENERATOR}\n<meta name=\"pocketnav-version\" content=\"{__version__}\">\n"
            "<link rel=\"icon\" href=\"data:,\">\n"
            f"<title>{html.escape(title)}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
            f"{body}\n</body>\n</html>\n")


def _r(v: float) -> float | None:
    return None if not np.isfinite(v) else round(float(v), 2)


def _stats(tr: Trial) -> list[dict[str, Any]]:
    out = []
    for m, e in tr.lm_errors.items():
        v = e["error_m"][np.isfinite(e["error_m"])]
        out.append({"method": m, "n": int(len(v)),
                    "mean_m": _r(float(v.mean())) if len(v) else None,
                    "p75_m": _r(float(np.percentile(v, 75, method="hazen"))) if len(v) else None,
                    "max_m": _r(float(v.max())) if len(v) else None})
    return out


def _trial_blob(tr: Trial) -> dict[str, Any]:
    ts = [t.t_s for t in tr.tracks.values() if len(t.t_s)]
    t0 = min(float(t[0]) for t in ts) if ts else 0.0
    t1 = max(float(t[-1]) for t in ts) if ts else 0.0
    lm, lf = tr.landmarks, tr.landmarks_floor
    floors = trial_floors(tr)
    if lf is not None and len(lf):
        floor0 = int(lf[0])
    else:
        fl = [t.floor[np.isfinite(t.floor)] for t in tr.tracks.values()]
        fl = [v for v in fl if len(v)]
        floor0 = int(round(fl[0][0])) if fl else floors[0]
    lm_blob = {"t": [], "x": [], "y": [], "f": []} if lm is None else {
        "t": [round(float(v), 3) for v in lm.t_s], "x": [round(float(v), 3) for v in lm.x_m],
        "y": [round(float(v), 3) for v in lm.y_m],
        "f": [int(v) for v in (lf if lf is not None else np.zeros(len(lm), int))]}
    return {"name": tr.name, "t0": round(t0, 3), "t1": round(t1, 3), "floors": floors,
            "floor0": floor0, "lm": lm_blob, "notes": tr.notes, "stats": _stats(tr)}


def view_html(scene: Scene) -> str:
    """The map of a scene (:func:`pocketnav.view.runs.load_run`) as one HTML page."""
    methods = methods_of(scene)
    colors = {m: PALETTE[i % len(PALETTE)] for i, m in enumerate(methods)}
    traces = plan_traces(scene.plan)
    for i, tr in enumerate(scene.trials):
        traces += trial_traces(tr, i, colors)
    fig = {"data": traces, "layout": layout(None)}
    hidden = [] if scene.shown is None else [m for m in methods if m not in scene.shown]
    blob = {"kind": scene.kind, "trials": [_trial_blob(t) for t in scene.trials],
            "hidden": hidden}
    plot = _plot_html(fig, "pocketnavView(document.getElementById('{plot_id}'), "
                           "JSON.parse(document.getElementById('pn-scene').textContent));")
    body = (f"<h1 style=\"font-size:130%\">{html.escape(scene.title)}</h1>\n"
            "<div id=\"pn-controls\"><label>trial <select id=\"pn-trial\"></select></label>\n"
            "<label>floor <select id=\"pn-floor\"></select></label>\n"
            "<label>time <input type=\"range\" id=\"pn-time\" min=\"0\" max=\"1\" step=\"0.5\" "
            "value=\"0\"></label> <span id=\"pn-time-label\"></span></div>\n"
            "<div id=\"pn-notes\"></div>\n"
            f"<script type=\"application/json\" id=\"pn-scene\">{_json_script(blob)}</script>\n"
            f"<script>{_js.COMMON}{_js.VIEW}</script>\n{plot}\n"
            "<h2 style=\"font-size:110%\">Error at each landmark (this trial)</h2>\n"
            "<table><thead><tr><th>method</th><th>landmarks</th><th>mean (m)</th>"
            "<th>p75 (m)</th><th>max (m)</th></tr></thead><tbody id=\"pn-stats\"></tbody>"
            "</table>\n<p class=\"pn-small\">Lines: each method's track; black dots: the "
            "landmark reference (the presses, joined in order); thin segments: from each "
            "landmark to the estimate it was scored on (hover for the error); the slider moves "
            "a marker along each track (x: the reference). Click a legend entry to hide a "
            f"method. Source: {html.escape(scene.source)}; pocketnav {__version__}.</p>")
    return _page(scene.title, body)


def live_page_html(plan: dict[str, Any], events_url: str) -> str:
    """The positioning service's live page: the plan (:func:`pocketnav.view.plan_of`'s mapping)
    with the live estimate, its 95 % covariance ellipse and a trail, moved by the Server-Sent
    Events at ``events_url``. Each event's ``data:`` is one JSON estimate (``docs/view.md``):
    ``t_s``, ``x_m``, ``y_m``, ``floor``, ``cov`` (2 x 2, m^2), ``speed_mps``, ``heading_rad``,
    ``t_last_s`` (optional ``lat``, ``lon``)."""
    traces = plan_traces(plan)
    traces += [
        {"type": "scatter", "mode": "markers", "name": "estimate", "x": [None], "y": [None],
         "marker": {"size": 14, "color": "#d62728", "line": {"color": "#ffffff", "width": 2}},
         "hovertemplate": "estimate (%{x:.2f}, %{y:.2f}) m<extra></extra>",
         "meta": {"role": "live"}},
        {"type": "scatter", "mode": "lines", "name": "95 % ellipse", "x": [], "y": [],
         "line": {"color": "#d62728", "width": 1}, "fill": "toself",
         "fillcolor": "rgba(214,39,40,0.12)", "hoverinfo": "skip", "meta": {"role": "cov"}},
        {"type": "scatter", "mode": "lines", "name": "trail", "x": [], "y": [],
         "line": {"color": "#1f77b4", "width": 1.5}, "hoverinfo": "skip",
         "meta": {"role": "trail"}}]
    title = f"pocketnav live: {plan.get('source', '')}"
    fig = {"data": traces, "layout": layout(None)}
    plot = _plot_html(fig, f"pocketnavLive(document.getElementById('{{plot_id}}'), "
                           f"JSON.parse(document.getElementById('pn-plan').textContent), "
                           f"{_json_script(str(events_url))});")
    body = (f"<h1 style=\"font-size:130%\">{html.escape(title)}</h1>\n"
            "<div id=\"pn-controls\"><label>floor <select id=\"pn-floor\"></select></label>\n"
            "<label><input type=\"checkbox\" id=\"pn-follow\" checked> follow the estimate's "
            "floor</label> <span id=\"pn-status\">waiting for estimates</span></div>\n"
            f"<script type=\"application/json\" id=\"pn-plan\">{_json_script(plan)}</script>\n"
            f"<script>{_js.COMMON}{_js.LIVE}</script>\n{plot}\n")
    return _page(title, body)


__all__ = ["DIV_ID", "GENERATOR", "f4", "live_page_html", "view_html"]
