"""Shared small data for the GAN tests: labelled synthetic outlines made here (no other stage needed)."""

from __future__ import annotations

import numpy as np
import pytest
import torch  # the GAN tests need the gan extra (pip install -e '.[test,gan]'): fail, never skip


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


@pytest.fixture(scope="session")
def tiny_checkpoints(tiny_set, tmp_path_factory):
    """A one-step checkpoint of :func:`tiny_set` (32 px) and one whose generator draws nothing (all background)."""
    from pavedem.gan.checkpoint import read_checkpoint, write_checkpoint
    from pavedem.gan.config import TrainConfig
    from pavedem.gan.trainer import Trainer

    root = tmp_path_factory.mktemp("tiny_checkpoints")
    cfg = TrainConfig(size=32, dim=8, z_dim=16, batch=8, steps=1, threads=1)
    good = Trainer(cfg, tiny_set).run(progress=False).save(root / "model.pt")
    ck = read_checkpoint(good)
    for key in ("generator", "generator_ema"):  # zero weights, a large negative last bias: tanh gives -1 everywhere
        sd = ck[key]
        for name, v in sd.items():
            if v.is_floating_point():
                sd[name] = torch.zeros_like(v)
        last_bias = [n for n in sd if n.endswith("bias")][-1]
        sd[last_bias] = torch.full_like(sd[last_bias], -50.0)
    empty = write_checkpoint(ck, root / "empty.pt")
    return good, empty
