"""Shared small data for the GAN tests: labelled synthetic outlines made here (no other stage needed)."""

from __future__ import annotations

import numpy as np
import pytest
import torch  # noqa: F401  the GAN tests need the gan extra (pip install -e '.[test,gan]'): fail, never skip


def blob(rng, radius, n_lobes, roughness, aspect=1.0, k=96):
    """A star-shaped outline (mm): a smooth base of ``n_lobes`` harmonics plus fine roughness, CCW."""
    t = np.linspace(0.0, 2 * np.pi, k, endpoint=False)
    r = 1.0 + 0.08 * np.cos(n_lobes * t + rng.uniform(0, 2 * np.pi))
    r += roughness * rng.standard_normal(k)
    phi = rng.uniform(0, np.pi)
    x, y = aspect * r * np.cos(t), r * np.sin(t)
    c, s = np.cos(phi), np.sin(phi)
    return radius * np.stack([c * x - s * y, s * x + c * y], axis=1)


def square(rng, half):
    t = np.linspace(-1, 1, 24, endpoint=False)
    one = np.ones_like(t)
    pts = np.concatenate(
        [np.stack([one, t], 1), np.stack([-t, one], 1), np.stack([-one, -t], 1), np.stack([t, -one], 1)]
    )
    phi = rng.uniform(0, np.pi / 2)
    c, s = np.cos(phi), np.sin(phi)
    return half * pts @ np.array([[c, s], [-s, c]])


@pytest.fixture(scope="session")
def labelled_outlines():
    """64 outlines: 2 size classes x 2 'abrasion' states (rough vs smooth), sizes varying within a class."""
    rng = np.random.default_rng(7)
    contours, size_class, abrasion = [], [], []
    for sc, (lo, hi) in {"small": (2.0, 3.0), "large": (5.0, 8.0)}.items():
        for ab, rough in {"before": 0.05, "after": 0.0}.items():
            for _ in range(16):
                contours.append(blob(rng, rng.uniform(lo, hi) / 2, 3, rough, aspect=rng.uniform(1.0, 1.6)))
                size_class.append(sc)
                abrasion.append(ab)
    return contours, {"size_class": size_class, "abrasion": abrasion}


@pytest.fixture(scope="session")
def tiny_set(labelled_outlines):
    from pavedem.gan.data import build_silhouettes

    contours, labels = labelled_outlines
    return build_silhouettes(contours, labels, size=32)


@pytest.fixture(scope="session")
def square_outline():
    """:func:`square`, for tests (a conftest is not importable by name when several folders have one)."""
    return square
