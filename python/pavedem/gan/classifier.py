"""An independent silhouette classifier, trained here on real images only (never the critic, no downloaded weights).

It serves two validations: label fidelity (does a generated "8-11.2 mm, after abrasion" image look like one to a
network that never saw a generated image?) and a domain Frechet distance on its penultimate features (the
Inception network of FID is not available offline and knows nothing of aggregate silhouettes).

Network: 4 convolutions (kernel 3; 16-32-64-64 channels, stride 2 but the last), GroupNorm, ReLU,
global average pooling -> 64 features -> linear layer to the joint classes. Trained with Adam (1e-3), batch 64,
label smoothing 0.1, random flips/quarter turns, for a fixed number of steps.
"""

from __future__ import annotations

import numpy as np


def _net(n_classes: int):
    from torch import nn

    def block(cin, cout, stride):
        return [nn.Conv2d(cin, cout, 3, stride, 1), nn.GroupNorm(4, cout), nn.ReLU(inplace=True)]

    body = nn.Sequential(*block(1, 16, 2), *block(16, 32, 2), *block(32, 64, 2), *block(64, 64, 1),
                         nn.AdaptiveAvgPool2d(1), nn.Flatten())  # fmt: skip
    return body, nn.Linear(64, n_classes)


class SilhouetteClassifier:
    """Joint-class classifier of ``(N, S, S)`` silhouettes in [-1, 1]."""

    def __init__(self, n_classes: int, seed: int = 0):
        import torch

        torch.manual_seed(seed)
        self.n_classes = n_classes
        self.body, self.head = _net(n_classes)
        self.seed = seed

    def fit(self, images: np.ndarray, codes: np.ndarray, steps: int = 600, batch: int = 64) -> SilhouetteClassifier:
        import torch
        import torch.nn.functional as F

        from pavedem.gan.augment import random_dihedral

        x = torch.from_numpy(np.asarray(images, np.float32)[:, None])
        y = torch.from_numpy(np.asarray(codes, np.int64))
        params = list(self.body.parameters()) + list(self.head.parameters())
        opt = torch.optim.Adam(params, lr=1e-3)
        rng = torch.Generator().manual_seed(self.seed + 1)
        self.body.train()
        for _ in range(steps):
            idx = torch.randint(len(x), (min(batch, len(x)),), generator=rng)
            xb = random_dihedral(x[idx], rng)
            loss = F.cross_entropy(self.head(self.body(xb)), y[idx], label_smoothing=0.1)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        self.body.eval()
        return self

    def _run(self, images: np.ndarray, fn):
        import torch

        x = torch.from_numpy(np.asarray(images, np.float32)[:, None])
        with torch.no_grad():
            return (
                np.concatenate([fn(x[s : s + 256]).numpy() for s in range(0, len(x), 256)])
                if len(x)
                else np.zeros((0,))
            )

    def features(self, images: np.ndarray) -> np.ndarray:
        return self._run(images, self.body)

    def predict(self, images: np.ndarray) -> np.ndarray:
        return self._run(images, lambda x: self.head(self.body(x)).argmax(1))


def frechet_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Frechet distance between Gaussians fitted to two feature sets (the FID formula)."""
    from scipy import linalg

    mu1, mu2 = a.mean(0), b.mean(0)
    s1, s2 = np.cov(a, rowvar=False), np.cov(b, rowvar=False)
    eps = np.eye(len(s1)) * 1e-6  # keeps the product's square root finite for rank-deficient covariances
    covmean = linalg.sqrtm((s1 + eps) @ (s2 + eps))
    return float(((mu1 - mu2) ** 2).sum() + np.trace(s1 + s2 - 2.0 * np.real(covmean)))


def prdc(real: np.ndarray, fake: np.ndarray, k: int = 5) -> dict[str, float]:
    """Precision, recall, density and coverage (Naeem et al. 2020) with ``k`` nearest neighbours."""
    from scipy.spatial.distance import cdist

    rr = cdist(real, real)
    ff = cdist(fake, fake)
    rf = cdist(real, fake)
    r_rad = np.sort(rr, axis=1)[:, k]  # k-th neighbour, excluding self at column 0
    f_rad = np.sort(ff, axis=1)[:, k]
    inside_real = rf < r_rad[:, None]  # real i's ball contains fake j
    return {
        "precision": float(inside_real.any(axis=0).mean()),
        "recall": float((rf.T < f_rad[:, None]).any(axis=0).mean()),
        "density": float(inside_real.sum(axis=0).mean() / k),
        "coverage": float((rf.min(axis=1) < r_rad).mean()),
    }
