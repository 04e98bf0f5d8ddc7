"""Pictures of a :class:`pavedem.dem.World`: its elements, walls and contact-force chains."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pavedem.dem.world import World
from pavedem.plotting import save_figure

__all__ = ["draw_world"]


def draw_world(w: World, path: Path, title: str = "", chains: bool = True) -> Path:
    """PNG of the elements (coloured by radius), walls and contact-force chains (width ~ force)."""
    from pavedem.plotting import pyplot

    plt = pyplot()
    from matplotlib.collections import EllipseCollection, LineCollection

    el = w.elements
    fig, ax = plt.subplots(figsize=(10, 6), dpi=120)
    d = 2 * el[:, 2]
    coll = EllipseCollection(
        d,
        d,
        np.zeros(len(el)),
        units="xy",
        offsets=el[:, :2],
        offset_transform=ax.transData,
        cmap="YlOrBr",
        edgecolors="0.3",
        linewidths=0.2,
    )
    coll.set_array(el[:, 2] * 1e3)
    ax.add_collection(coll)
    fig.colorbar(coll, ax=ax, label="radius [mm]", shrink=0.7)
    if chains:
        c = w.contacts()
        if len(c):
            pos = w.positions
            i, j = c[:, 0].astype(int), c[:, 1].astype(int)
            f = np.hypot(c[:, 4], c[:, 5])
            segs = np.stack([pos[i], pos[j]], axis=1)
            lw = 3.0 * f / max(f.max(), 1e-300)
            ax.add_collection(LineCollection(list(segs), linewidths=lw, colors="k", alpha=0.8))
    for k in range(w.n_walls):
        v = w.wall_vertices(k)
        ax.plot(v[:, 0], v[:, 1], color="tab:blue", lw=2)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    return save_figure(fig, path, bbox_inches="tight")
