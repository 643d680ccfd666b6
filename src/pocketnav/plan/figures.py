"""The planner's figure: one panel per map of a floor (the last receiver set), with the walls,
the transmitters and the added ones, and the diminishing-returns curve of a placement."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.lazy import pyplot
from pocketnav.plan.bounds import FloorMaps
from pocketnav.plan.building import Building, Transmitters


def _plt() -> Any:
    return pyplot("the planner's figures", "--no-figures")


def plot_floor(path: Path, b: Building, m: FloorMaps, tx: Transmitters, placement: Any) -> None:
    plt = _plt()
    s = len(m.sets) - 1
    panels = [("expected transmitters heard", m.heard[s], "viridis", None),
              ("share of epochs with >= 3 heard", m.p3[s], "viridis", (0.0, 1.0)),
              ("position bound (CRLB), m", m.crlb_m[s], "magma_r", (0.0, 15.0)),
              ("GDOP", m.gdop[s], "magma_r", (1.0, 4.0))]
    n = len(panels) + (1 if placement is not None else 0)
    fig, axes = plt.subplots((n + 1) // 2, 2, figsize=(11, 3.2 * ((n + 1) // 2) + 0.4))
    axes = np.atleast_1d(axes).ravel()
    f = b.floor(m.grid.level)
    ext = (m.grid.x_m[0] - m.grid.resolution_m / 2, m.grid.x_m[-1] + m.grid.resolution_m / 2,
           m.grid.y_m[0] - m.grid.resolution_m / 2, m.grid.y_m[-1] + m.grid.resolution_m / 2)
    on = tx.floor == m.grid.level
    new = np.array([i.startswith("NEW") for i in tx.ids], bool)
    for ax, (title, v, cmap, lim) in zip(axes, panels, strict=False):
        im = ax.imshow(v, origin="lower", extent=ext, cmap=cmap,
                       vmin=None if lim is None else lim[0], vmax=None if lim is None else lim[1],
                       interpolation="nearest")
        for x0, y0, x1, y1 in f.segments_m:
            ax.plot([x0, x1], [y0, y1], color="0.85", lw=0.6)
        for x0, y0, x1, y1 in f.corridors:
            ax.plot([x0, x1], [y0, y1], color="0.85", lw=0.6)
        ax.plot(tx.xy_m[on & ~new, 0], tx.xy_m[on & ~new, 1], "k^", ms=5, mfc="gold")
        if new.any():
            ax.plot(tx.xy_m[on & new, 0], tx.xy_m[on & new, 1], "ks", ms=5, mfc="red")
        ax.set_title(f"{title} ({m.sets[s]})", fontsize=9)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        fig.colorbar(im, ax=ax, shrink=0.8)
    if placement is not None:
        ax = axes[len(panels)]
        ax.plot(np.arange(len(placement.curve)), placement.curve, "o-", label="greedy")
        if placement.exchange is not None:  # the layout drawn is the exchanged one
            ax.plot([len(placement.curve) - 1], [placement.exchange["objective"]], "s",
                    color="red", label=f"after the exchange ({len(placement.exchange['swaps'])} "
                    "swaps)")
            ax.legend(fontsize=7)
        ax.set_xlabel("transmitters added", fontsize=8)
        ax.set_ylabel(f"{placement.objective} over the {placement.over}", fontsize=8)
        ax.set_title("placement: objective after each addition", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[n:]:
        ax.axis("off")
    fig.suptitle(f"{b.name}, floor {m.grid.level}: {int(on.sum())} transmitters"
                 + (f" ({int((on & new).sum())} added, red)" if new.any() else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
