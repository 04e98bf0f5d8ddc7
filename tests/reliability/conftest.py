"""Shared inputs of the bad-input suite, made here (small, seconds to build), and the helpers that check
that a failed command changed nothing on disk."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest
from reliability_helpers import tree_digest


# --------------------------------------------------------------------------------------------------
# shared inputs (session scope: built once, never modified -- the cases check that)
# --------------------------------------------------------------------------------------------------
@dataclass
class Inputs:
    root: Path
    images: Path  # a generated sample set (4 images, labels.csv, true_outlines.npz)
    analysis: Path  # an analysis folder (particles.parquet/.csv, contours.npz, manifest.json)
    db: Path  # a database built from it
    checkpoint: Path | None = None
    empty_checkpoint: Path | None = None

    def digest(self) -> str:
        return tree_digest(self.root)


@pytest.fixture(scope="session")
def inputs(tmp_path_factory) -> Inputs:
    from pavedem.database.store import import_analysis
    from pavedem.imaging.synthetic import generate_samples
    from synthetic_analysis import labelled_outlines, write_analysis_dir

    root = tmp_path_factory.mktemp("reliability_inputs")
    images = root / "images"
    generate_samples(images, n_particles=32, seed=3, per_image=8)
    outlines, labels = labelled_outlines(8, seed=1)
    analysis = write_analysis_dir(root / "analysis", outlines, labels, per_image=4, tag="rel")
    db = root / "db" / "aggregates.sqlite"
    import_analysis(db, analysis, progress=False)
    return Inputs(root, images, analysis, db)


@pytest.fixture(scope="session")
def gan_inputs(inputs, tmp_path_factory) -> Inputs:
    """``inputs`` plus a tiny GAN checkpoint (one step) and one whose generator draws nothing (all background)."""
    import torch
    from pavedem.gan import TrainConfig, Trainer, weights_digest
    from pavedem.gan.data import build_silhouettes
    from synthetic_analysis import labelled_outlines

    root = tmp_path_factory.mktemp("reliability_gan")
    outlines, labels = labelled_outlines(24, seed=5)
    lab = {k: [str(r[k]) for r in labels] for k in ("size_class", "abrasion")}
    data = build_silhouettes(outlines, lab, size=32)
    torch.manual_seed(0)
    t = Trainer(TrainConfig(size=32, dim=8, z_dim=16, batch=8, steps=1, threads=1), data).run(progress=False)
    ck = t.save(root / "model.pt")
    # a generator whose last layer outputs -1 everywhere: every sample is empty, none passes the filter
    state = torch.load(ck, map_location="cpu", weights_only=True)
    for key in ("generator", "generator_ema"):
        if key in state:
            for name, v in state[key].items():
                if v.is_floating_point():
                    state[key][name] = torch.zeros_like(v)
            last_bias = [n for n in state[key] if n.endswith("bias")][-1]
            state[key][last_bias] = torch.full_like(state[key][last_bias], -50.0)
    state["weights_sha256"] = weights_digest(state)
    torch.save(state, root / "empty.pt")
    shutil.copy(ck, inputs.root / "model.pt")
    shutil.copy(root / "empty.pt", inputs.root / "empty.pt")
    inputs.checkpoint = inputs.root / "model.pt"
    inputs.empty_checkpoint = inputs.root / "empty.pt"
    return inputs
