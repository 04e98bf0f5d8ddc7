"""pavedem.gan: a conditional GAN (ACWGAN-gp) that expands the aggregate database, with its baselines.

Pipeline: database (or analysis-folder) outlines -> silhouettes (:mod:`pavedem.gan.data`, normalisation documented
there) -> training (:mod:`pavedem.gan.train`, models and losses in :mod:`pavedem.gan.models`) -> sampling through
the imaging pipeline and a quality filter into the database (:mod:`pavedem.gan.sample`,
:mod:`pavedem.gan.pipeline`) -> validation report (:mod:`pavedem.gan.validate`).

Command line: ``pavedem gan train | sample | validate`` (:mod:`pavedem.gan.cli`). torch is imported only inside
the functions that need it, so ``import pavedem`` and ``import pavedem.gan`` stay fast and work without torch.
"""
