"""The import path of :func:`pavedem.dem.plot.draw_world` that :mod:`pavedem.scenarios.runner` uses."""

from pavedem.dem.plot import draw_world

__all__ = ["draw_world"]
