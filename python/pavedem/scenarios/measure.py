"""Measurements of a packing that several scenarios share: the surface profile of a bed, a pile or a layer.

The surface is the top ``y + r`` of the highest contact element per bin of x. The bins are equal and tile the
measured range ``[x_lo, x_hi]`` exactly: ``round((x_hi - x_lo) / bin_width)`` of them (at least one), so a
bin is as close to ``bin_width`` as that tiling allows. Each bin holds the elements with
``edge_i <= x < edge_(i+1)``; the last one also holds ``x == x_hi``, so that every element of the closed range
``[x_lo, x_hi]`` counts once and nothing outside it counts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SurfaceProfile", "surface_profile"]


@dataclass(frozen=True)
class SurfaceProfile:
    """The surface per bin of x (see the module notes).

    Attributes
    ----------
    edges : ndarray, shape (n + 1,)
        Bin edges [m], ``edges[0] = x_lo``, ``edges[-1] = x_hi``.
    top : ndarray, shape (n,)
        Top of the highest element of each bin [m]; NaN where a bin is empty.
    x_top : ndarray, shape (n,)
        x of that element [m]; NaN where a bin is empty.
    """

    edges: np.ndarray
    top: np.ndarray
    x_top: np.ndarray

    @property
    def centres(self) -> np.ndarray:
        """Bin centres [m]."""
        return 0.5 * (self.edges[:-1] + self.edges[1:])

    @property
    def empty(self) -> np.ndarray:
        """Where a bin holds no element."""
        return np.isnan(self.top)


def surface_profile(x, top, x_lo: float, x_hi: float, bin_width: float) -> SurfaceProfile:
    """The highest top per bin of x over ``[x_lo, x_hi]`` (the bins of the module notes).

    Parameters
    ----------
    x, top : array_like
        Element centres and tops (``y + r``) [m].
    x_lo, x_hi : float
        The measured range [m], ``x_lo <= x_hi``.
    bin_width : float
        The wanted bin width [m], > 0; the range is cut into ``round((x_hi - x_lo) / bin_width)`` (at least one)
        equal bins.
    """
    if not bin_width > 0:
        raise ValueError(f"surface_profile: bin_width = {bin_width}; expected > 0 [m]")
    if not x_lo <= x_hi:
        raise ValueError(f"surface_profile: x_lo = {x_lo} > x_hi = {x_hi}; expected x_lo <= x_hi [m]")
    n = max(1, int(round((x_hi - x_lo) / bin_width)))
    edges = np.linspace(x_lo, x_hi, n + 1)
    x = np.asarray(x, dtype=np.float64)
    top = np.asarray(top, dtype=np.float64)
    inside = (x >= x_lo) & (x <= x_hi)
    xi, ti = x[inside], top[inside]
    k = np.clip(np.searchsorted(edges, xi, side="right") - 1, 0, n - 1)
    best_top = np.full(n, np.nan)
    best_x = np.full(n, np.nan)
    if len(xi):
        order = np.lexsort((ti, k))  # by bin, then by top: the last of each bin is its highest
        last = np.r_[k[order][1:] != k[order][:-1], True]
        best = order[last]
        best_top[k[best]] = ti[best]
        best_x[k[best]] = xi[best]
    return SurfaceProfile(edges, best_top, best_x)
