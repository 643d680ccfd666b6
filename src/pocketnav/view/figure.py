"""The plotly figure of a map: the floor plan's traces and a scene's tracks, reference, landmark
errors and time markers, as plain plotly.js trace dicts.

Every trace carries a ``meta`` mapping (``role``, ``floor``, ``trial``, ``method``) that the page's
script (:mod:`pocketnav.view.page`) reads to show one trial and one floor at a time and to move
the markers. Numeric arrays are plotly.js typed-array specs (``{"dtype": "f4", "bdata": ...}``:
little-endian float32 in base64, about 7 digits, a quarter of the text of decimal JSON), and no
trace or element gets a random id, so the same scene gives the same bytes.
"""

from __future__ import annotations

import base64
from typing import Any

import numpy as np

from pocketnav.view.runs import Scene, Trial

PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#ad494a", "#637939", "#843c39",
           "#7b4173", "#e7ba52", "#3182bd", "#31a354")
"""Method colours, in the scene's method order (plotly's and d3's categorical colours)."""

REFERENCE_COLOR = "#000000"


def f4(a: Any) -> dict[str, Any]:
    """A plotly.js typed-array spec of ``a`` as float32 (NaN stays NaN: a gap in a line)."""
    arr = np.ascontiguousarray(np.asarray(a, dtype="<f4"))
    spec: dict[str, Any] = {"dtype": "f4", "bdata": base64.b64encode(arr.tobytes()).decode()}
    if arr.ndim == 2:
        spec["shape"] = f"{arr.shape[0]}, {arr.shape[1]}"
    return spec


def _line(points: list[list[list[float]]]) -> tuple[list[float | None], list[float | None]]:
    """Polylines joined with ``None`` gaps (one trace draws them all)."""
    xs: list[float | None] = []
    ys: list[float | None] = []
    for pl in points:
        xs += [p[0] for p in pl] + [None]
        ys += [p[1] for p in pl] + [None]
    return xs, ys


def plan_traces(plan: dict[str, Any]) -> list[dict[str, Any]]:
    """The plan's traces, per floor: outline, walls, corridors, landmarks, transmitters."""
    out: list[dict[str, Any]] = []
    for fl in plan["floors"]:
        f = fl["floor"]

        def tr(kind: str, f: int = f, **kw: Any) -> dict[str, Any]:
            return {"type": "scatter", "name": kind, "legendgroup": f"plan:{kind}",
                    "visible": False, "meta": {"role": "plan", "floor": f}, **kw}

        if fl.get("outline"):
            pts = list(fl["outline"]) + [fl["outline"][0]]
            x, y = _line([pts])
            out.append(tr("outline", mode="lines", x=x, y=y, hoverinfo="skip",
                          line={"color": "#222222", "width": 2}))
        if fl.get("walls"):
            x, y = _line(fl["walls"])
            out.append(tr("walls", mode="lines", x=x, y=y, hoverinfo="skip",
                          line={"color": "#888888", "width": 1.5}))
        if fl.get("corridors"):
            x, y = _line(fl["corridors"])
            out.append(tr("corridors", mode="lines", x=x, y=y, hoverinfo="skip",
                          line={"color": "#9ecae1", "width": 6}, opacity=0.6))
        if fl.get("landmarks"):
            lm = fl["landmarks"]
            out.append(tr("survey landmarks", mode="markers", x=[p["x_m"] for p in lm],
                          y=[p["y_m"] for p in lm], text=[p["id"] for p in lm],
                          hovertemplate="landmark %{text}<br>(%{x:.1f}, %{y:.1f}) m<extra></extra>",
                          marker={"symbol": "diamond-open", "size": 8, "color": "#555555"}))
        if fl.get("transmitters"):
            tx = fl["transmitters"]
            out.append(tr("transmitters", mode="markers", x=[p["x_m"] for p in tx],
                          y=[p["y_m"] for p in tx],
                          text=[f"{p['id']} ({p.get('source', '')})" for p in tx],
                          hovertemplate="%{text}<br>(%{x:.1f}, %{y:.1f}) m<extra></extra>",
                          marker={"symbol": "triangle-up", "size": 9, "color": "#e6550d",
                                  "line": {"width": 0}}))
    return out


def methods_of(scene: Scene) -> list[str]:
    """Every method of the scene, in first-seen order (the colours' order)."""
    seen: dict[str, None] = {}
    for tr in scene.trials:
        for m in tr.tracks:
            seen.setdefault(m, None)
    return list(seen)


def trial_floors(tr: Trial) -> list[int]:
    fl = {int(v) for t in tr.tracks.values() for v in np.unique(np.round(t.floor[np.isfinite(
        t.floor)]))}
    if tr.landmarks_floor is not None:
        fl |= {int(v) for v in tr.landmarks_floor}
    return sorted(fl) or [0]


def _lm_text(tr: Trial, k: int) -> str:
    parts = [f"landmark {k + 1}, t {tr.landmarks.t_s[k]:.1f} s" if tr.landmarks is not None
             else f"landmark {k + 1}"]
    for m, e in tr.lm_errors.items():
        j = np.flatnonzero(e["index"] == k)
        if len(j) and np.isfinite(e["error_m"][j[0]]):
            parts.append(f"{m}: {e['error_m'][j[0]]:.2f} m")
    if len(parts) == 1:
        parts.append("not scored (the start)")
    return "<br>".join(parts)


def _track_trace(m: str, t: Any, on: np.ndarray, c: str, i: int, f: int) -> dict[str, Any]:
    """A method's track on floor ``f`` (NaN elsewhere: a gap), hover with time and error."""
    return {"type": "scatter", "mode": "lines", "name": m, "legendgroup": m,
            "visible": False, "x": f4(np.where(on, t.x_m, np.nan)),
            "y": f4(np.where(on, t.y_m, np.nan)),
            "customdata": f4(np.column_stack([t.t_s, t.err_m])),
            "hovertemplate": (f"{m}<br>t %{{customdata[0]:.1f}} s<br>error "
                              "%{customdata[1]:.2f} m<extra></extra>"),
            "line": {"color": c, "width": 1.5},
            "meta": {"role": "track", "trial": i, "floor": f, "method": m}}


def _lmerr_trace(m: str, e: dict[str, Any], lm: Any, lf: Any, c: str, i: int, f: int
                 ) -> dict[str, Any] | None:
    """Segments from each scored landmark on floor ``f`` to the estimate it was scored on (which
    may be on another floor: the error then holds 15 m per floor); None without any."""
    k = e["index"].astype(int)
    ok = np.isfinite(e["x_m"]) & ((lf[k] == f) if lf is not None else True)
    if not ok.any():
        return None
    segs = [[[float(lm.x_m[kk]), float(lm.y_m[kk])], [float(ex), float(ey)]]
            for kk, ex, ey in zip(k[ok], e["x_m"][ok], e["y_m"][ok], strict=True)]
    txt = [f"{m}: landmark {kk + 1} error {ev:.2f} m"
           for kk, ev in zip(k[ok], e["error_m"][ok], strict=True)]
    sx, sy = _line(segs)
    return {"type": "scatter", "mode": "lines+markers", "name": m, "legendgroup": m,
            "showlegend": False, "visible": False,
            "x": [None if v is None else round(v, 3) for v in sx],
            "y": [None if v is None else round(v, 3) for v in sy],
            "text": [s for s in txt for _ in range(3)], "hovertemplate": "%{text}<extra></extra>",
            "line": {"color": c, "width": 1}, "marker": {"size": 3, "color": c},
            "meta": {"role": "lmerr", "trial": i, "floor": f, "method": m}}


def trial_traces(tr: Trial, i: int, colors: dict[str, str]) -> list[dict[str, Any]]:
    """One trial's traces: per floor the reference (the landmarks joined in press order) and per
    method its track and landmark-error segments; per method a time marker."""
    out: list[dict[str, Any]] = []
    lm, lf = tr.landmarks, tr.landmarks_floor
    for f in trial_floors(tr):
        if lm is not None and len(lm):
            on = np.ones(len(lm), bool) if lf is None else (lf == f)
            if on.any():
                x = np.where(on, lm.x_m, np.nan)
                y = np.where(on, lm.y_m, np.nan)
                out.append({"type": "scatter", "mode": "lines+markers", "name": "reference",
                            "legendgroup": "reference", "visible": False,
                            "x": f4(x), "y": f4(y),
                            "text": [_lm_text(tr, k) for k in range(len(lm))],
                            "hovertemplate": "%{text}<extra>reference</extra>",
                            "line": {"color": REFERENCE_COLOR, "width": 1, "dash": "dot"},
                            "marker": {"color": REFERENCE_COLOR, "size": 7, "symbol": "circle"},
                            "meta": {"role": "ref", "trial": i, "floor": f}})
        for m, t in tr.tracks.items():
            on = np.round(t.floor) == f
            if on.any():
                out.append(_track_trace(m, t, on, colors[m], i, f))
            e = tr.lm_errors.get(m)
            if e is not None and lm is not None:
                seg = _lmerr_trace(m, e, lm, lf, colors[m], i, f)
                if seg is not None:
                    seg["showlegend"] = not on.any()  # the legend entry when no track is here
                    out.append(seg)
    for m in tr.tracks:
        out.append({"type": "scatter", "mode": "markers", "name": m, "legendgroup": m,
                    "showlegend": False, "visible": False, "x": [None], "y": [None],
                    "hovertemplate": f"{m} at the slider's time<extra></extra>",
                    "marker": {"size": 13, "color": colors[m], "line": {"color": "#ffffff",
                                                                        "width": 2}},
                    "meta": {"role": "marker", "trial": i, "method": m}})
    if lm is not None and len(lm) >= 2:
        out.append({"type": "scatter", "mode": "markers", "name": "reference",
                    "legendgroup": "reference", "showlegend": False, "visible": False,
                    "x": [None], "y": [None],
                    "hovertemplate": "reference at the slider's time<extra></extra>",
                    "marker": {"size": 13, "color": REFERENCE_COLOR, "symbol": "x"},
                    "meta": {"role": "refmarker", "trial": i}})
    return out


def layout(title: str | None) -> dict[str, Any]:
    """The map's axes: metres, equal scale."""
    return {**({"title": {"text": title, "x": 0.01}} if title else {}), "height": 720,
            "hovermode": "closest", "margin": {"l": 60, "r": 20, "t": 30, "b": 50}, "plot_bgcolor": "#ffffff",
            "xaxis": {"title": {"text": "x (m)"}, "gridcolor": "#eeeeee", "zeroline": False},
            "yaxis": {"title": {"text": "y (m)"}, "gridcolor": "#eeeeee", "zeroline": False,
                      "scaleanchor": "x", "scaleratio": 1},
            "uirevision": "pocketnav"}
