"""Gallery figures of clump templates: each outline with its pebbles (matplotlib, headless)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["plot_templates"]


def plot_templates(
    items: Sequence[tuple[np.ndarray, np.ndarray, str]],
    path: str | Path,
    ncols: int = 6,
    dpi: int = 110,
) -> Path:
    """Draw templates in a grid and save a PNG (atomically).

    Parameters
    ----------
    items : sequence of (outline (K, 2), pebbles (P, 3), title)
        Outline and pebbles in the same frame and unit (mm in the database).
    path : str or Path
        PNG to write.
    ncols : int
        Panels per row.
    dpi : int
        Resolution.

    Returns
    -------
    Path
        The PNG.
    """
    from pavedem.plotting import pyplot

    plt = pyplot()
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    from pavedem.plotting import save_figure

    if not items:
        raise ValueError("no templates to plot")
    ncols = max(1, min(ncols, len(items)))
    nrows = int(np.ceil(len(items) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(2.2 * ncols, 2.2 * nrows), squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for ax, (outline, pebbles, title) in zip(axes.ravel(), items, strict=False):  # more panels than items
        ring = np.vstack([outline, outline[:1]])
        circles = [Circle((x, y), r) for x, y, r in pebbles]
        ax.add_collection(PatchCollection(circles, facecolor="tab:orange", edgecolor="saddlebrown", alpha=0.45, lw=0.5))
        ax.plot(ring[:, 0], ring[:, 1], color="k", lw=0.9)
        ax.set_aspect("equal")
        ext = np.abs(ring).max() * 1.08
        ax.set_xlim(-ext, ext)
        ax.set_ylim(-ext, ext)
        ax.set_title(title, fontsize=7)
    fig.tight_layout()
    return save_figure(fig, Path(path), dpi=dpi)
