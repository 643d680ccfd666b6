"""Figures of the report (matplotlib, Agg backend): each function takes records and returns a Figure.

- :func:`fig_tracks`: floor plan (outline and walls), anchors, landmarks, reference path and the
  methods' tracks (the paper's Figures 5-7), one panel per receiver set plus one for the best
  method beyond the paper; legends below the panels, never over the building.
- :func:`fig_cdf`: error CDFs of the methods on one path (Figures 8-10).
- :func:`fig_anchor_hist`: distinct anchors per epoch, phone vs phone + watch (Figure 4).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from pocketnav.lazy import pyplot
from pocketnav.metrics import error_cdf, track_errors
from pocketnav.records import Trajectory
from pocketnav.reference import reference_positions
from pocketnav.session import Session

STYLE = {
    "imu": dict(color="tab:orange", lw=1.2),
    "wls-phone": dict(color="tab:blue", lw=0, marker=".", ms=3, alpha=0.55),
    "ekf-phone": dict(color="tab:blue", lw=1.4),
    "wls-smart": dict(color="tab:green", lw=0, marker=".", ms=3, alpha=0.55),
    "ekf-smart": dict(color="tab:red", lw=1.6),
}
BEST_STYLE = (dict(color="tab:purple", lw=1.6), dict(color="tab:cyan", lw=1.4, ls="-."))
"""Style of the best causal method beyond the paper and of its smoothed track."""
LABEL = {"imu": "IMU", "wls-phone": "WLS-phone", "ekf-phone": "EKF-phone", "wls-smart": "WLS-smart",
         "ekf-smart": "EKF-smart"}
PAPER = tuple(LABEL)
"""The paper's five methods (the others in a track mapping are the best beyond the paper and its
smoothed track)."""
FONT_PT = 8
"""Smallest font of the figures (anchor ids, legends)."""


def _plt():
    return pyplot("the report's figures", "--no-report")


def draw_floor(ax: Any, floor: Mapping[str, Any] | None) -> None:
    """Draw a floor plan given as ``{"outline": (k, 2), "walls": [((x0, y0), (x1, y1)), ...]}``."""
    if not floor:
        return
    outline = floor.get("outline")
    if outline is not None and len(outline):
        o = np.asarray(outline, float)
        o = np.vstack([o, o[:1]])
        ax.plot(o[:, 0], o[:, 1], color="0.3", lw=1.0, zorder=1)
    for seg in floor.get("walls", []) or []:
        s = np.asarray(seg, float).reshape(-1, 2)
        ax.plot(s[:, 0], s[:, 1], color="0.6", lw=0.8, zorder=1)


def _anchors(ax: Any, session: Session) -> None:
    a = session.anchors
    if a is None:
        return
    ax.plot(a.x_m, a.y_m, "k^", ms=7, mfc="gold", label="anchors", zorder=5)
    for i, aid in enumerate(a.anchor_id):
        ax.annotate(str(aid), (a.x_m[i], a.y_m[i]), fontsize=FONT_PT, xytext=(4, 4),
                    textcoords="offset points", zorder=6,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.75))


def _style(name: str, tracks: Mapping[str, Any]) -> dict[str, Any]:
    """A method's line style; the methods beyond the paper's five take :data:`BEST_STYLE` in order."""
    if name in STYLE:
        return dict(STYLE[name])
    others = [m for m in tracks if m not in STYLE]
    return dict(BEST_STYLE[min(others.index(name), len(BEST_STYLE) - 1)])


def _legend_below(ax: Any, ncol: int = 2) -> None:
    """The legend under the axes (off the building), at :data:`FONT_PT`."""
    ax.legend(fontsize=FONT_PT, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=ncol,
              borderaxespad=3.6,  # in font sizes: below the tick labels and the x label
              frameon=False)


def fig_tracks(session: Session, tracks: Mapping[str, Trajectory], title: str = "",
               floor: Mapping[str, Any] | None = None):
    """Panels phone only, phone + watch (reference path, IMU, WLS fixes and EKF track) and, when
    ``tracks`` holds methods beyond the paper's five (the best causal one and its smoothed track),
    one panel with those beside the IMU. The floor plan (outline and walls) is under every panel;
    legends are below the panels."""
    plt = _plt()
    best = tuple(m for m in tracks if m not in PAPER)
    groups: list[tuple[str, tuple[str, ...]]] = [
        ("phone only", ("imu", "wls-phone", "ekf-phone")),
        ("phone + watch", ("imu", "wls-smart", "ekf-smart"))]
    if best:
        groups.append(("best beyond the paper", ("imu", *best)))
    panel_w_in, legend_in, title_in = 6.5, 1.5, 0.45
    fig, axes = plt.subplots(1, len(groups), figsize=(panel_w_in * len(groups), 6.0), sharex=True,
                             sharey=True)
    lm = session.landmarks
    for ax, (gname, names) in zip(axes, groups, strict=True):
        draw_floor(ax, floor)
        _anchors(ax, session)
        if session.truth is not None:
            tr = session.truth
            ax.plot(tr.x_m, tr.y_m, color="0.75", lw=3.0, label="truth", zorder=2)
        if lm is not None and len(lm) >= 2:
            ax.plot(lm.x_m, lm.y_m, "k--", lw=1.0, label="reference (landmarks)", zorder=3)
            ax.plot(lm.x_m, lm.y_m, "ks", ms=3, zorder=3)
        for nm in names:
            if nm in tracks:
                t = tracks[nm]
                ax.plot(t.x_m, t.y_m, label=LABEL.get(nm, nm), zorder=4, **_style(nm, tracks))
        ax.set_title(f"{title} — {gname}" if title else gname)
        ax.set_aspect("equal", adjustable="box", anchor="N")
        ax.set_xlabel("x (m, east)")
        ax.grid(alpha=0.3)
        _legend_below(ax)
    axes[0].set_ylabel("y (m, north)")
    # the figure's height follows the building's shape; a fixed band below holds the legends
    (x0, y0), (x1, y1) = axes[0].dataLim.get_points()
    axes_h_in = float(np.clip(0.8 * panel_w_in * (y1 - y0) / max(x1 - x0, 1e-9), 2.5, 9.0))
    height_in = axes_h_in + legend_in + title_in
    fig.set_size_inches(panel_w_in * len(groups), height_in)
    fig.subplots_adjust(left=0.06, right=0.99, top=1 - title_in / height_in,
                        bottom=legend_in / height_in, wspace=0.12)
    return fig


def method_errors(session: Session, tracks: Mapping[str, Trajectory]) -> dict[str, np.ndarray]:
    """Per-epoch errors against the landmark reference inside [first, last press]."""
    lm = session.landmarks
    if lm is None:
        return {}
    out = {}
    for nm, t in tracks.items():
        inside = (t.t_s >= lm.t_s[0]) & (t.t_s <= lm.t_s[-1])
        e = track_errors(t, reference_positions(lm, t.t_s))
        out[nm] = e[inside & np.isfinite(e)]
    return out


def fig_cdf(errors: Mapping[str, np.ndarray], title: str = "", paper_p90_m: float | None = None):
    """Empirical error CDF of each method (the paper's Figures 8-10)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for nm, e in errors.items():
        x, p = error_cdf(e)
        st: dict[str, Any] = _style(nm, errors)
        st.pop("marker", None), st.pop("ms", None), st.pop("alpha", None)
        st["lw"] = max(float(st.get("lw", 1.0)), 1.2)
        st.setdefault("ls", ":" if nm.startswith("wls") else "-")
        ax.step(x, p, where="post", label=LABEL.get(nm, nm), **st)
    ax.axhline(0.9, color="0.5", lw=0.8, ls="--")
    if paper_p90_m is not None:
        ax.plot([paper_p90_m], [0.9], "kx", ms=8, label=f"paper EKF-smart p90 ({paper_p90_m:g} m)")
    ax.set_xlabel("error (m) vs landmark reference")
    ax.set_ylabel("CDF")
    ax.set_ylim(0, 1.01)
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=FONT_PT, loc="lower right")
    ax.set_title(title)
    fig.tight_layout()
    return fig


def fig_anchor_hist(anchor_stats: Sequence[Mapping[str, Any]], title: str = "",
                    paper_ge3: Mapping[str, float] | None = None):
    """Normalised histogram of distinct anchors per epoch, phone vs phone + watch (Figure 4),
    pooled over the given sessions' anchor statistics (:func:`pocketnav.metrics.anchor_stats`)."""
    plt = _plt()
    hp = _pool([s["phone_hist"] for s in anchor_stats])
    hc = _pool([s["combined_hist"] for s in anchor_stats])
    m = max(len(hp), len(hc))
    hp = np.pad(hp, (0, m - len(hp)))
    hc = np.pad(hc, (0, m - len(hc)))
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    k = np.arange(m)
    ax.bar(k - 0.2, hp / max(hp.sum(), 1), 0.4, label=f"phone (>=3: {100 * hp[3:].sum() / max(hp.sum(), 1):.0f} %)")
    ax.bar(k + 0.2, hc / max(hc.sum(), 1), 0.4,
           label=f"phone + watch (>=3: {100 * hc[3:].sum() / max(hc.sum(), 1):.0f} %)")
    if paper_ge3:
        ax.text(0.98, 0.75, f"paper: >=3 in {100 * paper_ge3['phone']:.0f} % (phone), "
                f"{100 * paper_ge3['combined']:.0f} % (phone + watch)", transform=ax.transAxes,
                ha="right", fontsize=8)
    ax.set_xlabel("distinct anchors heard in a 1 s epoch")
    ax.set_ylabel("share of epochs")
    ax.set_xticks(k)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    ax.set_title(title)
    fig.tight_layout()
    return fig


def _pool(hists: Sequence[Sequence[int]]) -> np.ndarray:
    m = max((len(h) for h in hists), default=1)
    out = np.zeros(m)
    for h in hists:
        out[: len(h)] += np.asarray(h, float)
    return out
