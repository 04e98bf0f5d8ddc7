"""pavedem.gan: a conditional GAN (ACWGAN-gp) that expands the aggregate database, with its baselines.

Pipeline: database (or analysis-folder) outlines -> silhouettes (:mod:`pavedem.gan.data`, normalisation documented
there) -> training (:mod:`pavedem.gan.train`) -> sampling through the imaging pipeline and a quality filter into
the database (:mod:`pavedem.gan.sample`, :mod:`pavedem.gan.pipeline`) -> validation report
(:mod:`pavedem.gan.validate`).

Modules:

=============== ==================================================================================================
``data``        outlines rendered to labelled silhouettes, the holdout split
``pipeline``    the quality filter and the imaging of silhouettes
``config``      :class:`TrainConfig`, the settings of a run, and their reading from a dict
``models``      networks and losses (ACWGAN-gp, WGAN-gp, DCGAN, ACGAN)
``augment``     the 8 flips/quarter turns shown to the critic and the classifier
``trainer``     :class:`Trainer`, the seeded, exactly resumable training loop
``checkpoint``  checkpoint files: :func:`read_checkpoint` (checked on load), :func:`write_checkpoint`
``plots``       loss curves
``train``       :func:`run_training`, the ``pavedem gan train`` workflow (run folder, database record)
``sample``      :class:`GanModel`, :func:`sample_to_database`, the ``pavedem gan sample`` workflow
``validate``    :func:`validate`, the ``pavedem gan validate`` report
``classifier``  the independent silhouette classifier and the distribution metrics of the validation
``cli``         the ``pavedem gan`` commands
=============== ==================================================================================================

The classes and functions named in the table are importable from ``pavedem.gan`` directly (they load lazily), except
:func:`~pavedem.gan.validate.validate`, whose module has its name. torch is imported only inside the
functions that need it, so ``import pavedem`` and ``import pavedem.gan`` stay fast and work without torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pavedem._lazy import attach

if TYPE_CHECKING:  # the lazy names for type checkers (``X as X`` marks a re-export)
    from pavedem.gan.checkpoint import CheckpointError as CheckpointError
    from pavedem.gan.checkpoint import read_checkpoint as read_checkpoint
    from pavedem.gan.checkpoint import weights_digest as weights_digest
    from pavedem.gan.checkpoint import write_checkpoint as write_checkpoint
    from pavedem.gan.config import TrainConfig as TrainConfig
    from pavedem.gan.sample import GanModel as GanModel
    from pavedem.gan.sample import sample_to_database as sample_to_database
    from pavedem.gan.train import TrainingInterrupted as TrainingInterrupted
    from pavedem.gan.train import run_training as run_training
    from pavedem.gan.trainer import Trainer as Trainer

#: Public name -> the submodule that defines it (imported on first use).
_API = {
    "TrainConfig": "config",
    "Trainer": "trainer",
    "CheckpointError": "checkpoint",
    "read_checkpoint": "checkpoint",
    "write_checkpoint": "checkpoint",
    "weights_digest": "checkpoint",
    "run_training": "train",
    "TrainingInterrupted": "train",
    "GanModel": "sample",
    "sample_to_database": "sample",
}

__all__ = sorted(_API)


__getattr__, __dir__ = attach(__name__, _API, __all__)
