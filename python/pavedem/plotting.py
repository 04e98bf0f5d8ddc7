"""Figures shared by every stage: :func:`pyplot` gives matplotlib's pyplot on the file-only Agg backend, and
:func:`save_figure` writes a figure as a PNG file atomically.

Every stage that makes figures (the imaging summary, the clump gallery, the GAN's curves, the engine's frames,
the scenarios' plots) saves them with :func:`save_figure`, so an interrupted run never leaves a truncated PNG.
matplotlib is imported only when a figure is saved.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from pavedem.atomic import atomic_write_bytes

__all__ = ["pyplot", "save_figure"]


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend: figures are files, so no display (or GUI toolkit) is needed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path, **savefig: Any) -> Path:
    """Write a matplotlib figure as PNG atomically (:func:`pavedem.atomic.atomic_write_bytes`) and close it.

    ``savefig`` keywords (``dpi``, ``bbox_inches``, ...) go to :meth:`matplotlib.figure.Figure.savefig`.
    """
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", **savefig)
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())
    return Path(path)
