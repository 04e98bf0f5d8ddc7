"""Outlines with closed-form geometry for the shape tests (pure NumPy, deterministic)."""

from __future__ import annotations

import numpy as np


def rectangle(a: float, b: float, n_per_side: int = 40, centre=(0.0, 0.0), angle: float = 0.0) -> np.ndarray:
    """An ``a`` x ``b`` rectangle, CCW, ``n_per_side`` vertices on every side, rotated by ``angle`` (rad)."""
    t = np.linspace(0.0, 1.0, n_per_side, endpoint=False)
    z = np.zeros_like(t)
    pts = np.vstack(
        [
            np.column_stack([-a / 2 + a * t, -b / 2 + z]),
            np.column_stack([a / 2 + z, -b / 2 + b * t]),
            np.column_stack([a / 2 - a * t, b / 2 + z]),
            np.column_stack([-a / 2 + z, b / 2 - b * t]),
        ]
    )
    c, s = np.cos(angle), np.sin(angle)
    return pts @ np.array([[c, s], [-s, c]]) + np.asarray(centre)


def regular_polygon(n: int, radius: float, centre=(0.0, 0.0)) -> np.ndarray:
    """A regular n-gon of circumradius ``radius``, CCW, its first vertex on the +x axis."""
    t = 2 * np.pi * np.arange(n) / n
    return np.column_stack([radius * np.cos(t), radius * np.sin(t)]) + np.asarray(centre)


def l_shape() -> np.ndarray:
    """The L ``[0, 4] x [0, 1]`` united with ``[0, 1] x [1, 3]``."""
    return np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]], dtype=float)


def lobed(n: int = 97) -> np.ndarray:
    """A concave lobed outline, ``r = 1 + 0.3 sin 3t + 0.1 cos 7t`` stretched 1.7x along x, moved to (2.5, -1.25)."""
    t = 2 * np.pi * np.arange(n) / n
    r = 1 + 0.3 * np.sin(3 * t) + 0.1 * np.cos(7 * t)
    return np.column_stack([1.7 * r * np.cos(t) + 2.5, r * np.sin(t) - 1.25])
