"""``pavedem gan train``: the silhouettes of a source, a training run (new or resumed), its run folder and its
record in the database.

The run folder is written as a whole (:func:`pavedem.staging.staged_output`): into a staging folder beside it,
renamed into place at the end, so it never mixes two runs and a crash leaves nothing under its name. An
interrupted training (Ctrl-C) that has written at least one checkpoint is kept as a run folder of its own, marked
``"status": "interrupted"`` in its manifest and without ``model.pt``, so it can be resumed
(:class:`TrainingInterrupted` names the last checkpoint); interrupted before its first checkpoint, it leaves
nothing.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

from pavedem.gan.checkpoint import read_checkpoint
from pavedem.gan.config import TrainConfig
from pavedem.gan.data import MAX_SIZE_RATIO, SilhouetteSet
from pavedem.gan.plots import plot_losses
from pavedem.gan.trainer import Trainer

__all__ = ["TrainingInterrupted", "run_training"]


class TrainingInterrupted(KeyboardInterrupt):
    """:func:`run_training` was interrupted after writing checkpoints; the run folder keeps them.

    Attributes
    ----------
    out : Path
        The run folder.
    step : int
        The step the training had reached.
    last_checkpoint : Path
        The latest checkpoint in ``out``, to resume from.
    terminated : bool
        The interrupt was a SIGTERM (:class:`pavedem.errors.Terminated`), not Ctrl-C: the CLI exits 143.
    """

    def __init__(self, out: Path, step: int, last_checkpoint: Path, terminated: bool = False) -> None:
        self.out, self.step, self.last_checkpoint = Path(out), int(step), Path(last_checkpoint)
        self.terminated = bool(terminated)
        super().__init__(
            f"{out}: training interrupted at step {step}; the folder keeps the checkpoints up to "
            f"{last_checkpoint.name}: continue with --resume {last_checkpoint} (with --overwrite to reuse the folder)"
        )

    def __str__(self) -> str:
        return str(self.args[0])


def run_training(
    source: Path,
    out: Path,
    resume: Path | None = None,
    holdout: float = 0.25,
    split_seed: int = 0,
    db: Path | None = None,
    progress: bool = True,
    data: tuple[SilhouetteSet, Any, Any] | None = None,
    blur: float = 0.0,
    max_size_ratio: float | None = MAX_SIZE_RATIO,
    overwrite: bool = True,
    **config: Any,
) -> dict[str, Any]:
    """Train (or resume) a model on the silhouettes of ``source``, write its run folder, record it in ``db``.

    Parameters
    ----------
    source : Path
        Database file or ``pavedem images analyze`` folder of labelled particles.
    out : Path
        The run folder: ``checkpoints/step_*.pt``, ``model.pt`` (the final checkpoint), ``losses.csv``,
        ``losses.png`` and ``manifest.json``; the model is recorded in ``db`` once the folder is in place.
    resume : Path, optional
        A checkpoint to continue: its configuration and rendering are kept; ``steps`` (if given) sets the new
        end, ``threads`` and ``device`` apply.
    holdout, split_seed : float, int
        Share of the particles held out for validation, and the seed of that split. The split depends on
        ``split_seed`` only, not on the training seed, so models trained on one source with different seeds (or
        baselines) share their held-out particles.
    db : Path, optional
        Database whose models table records the model (default: ``source`` when it is a database file).
    progress : bool
        Progress bar.
    data : (SilhouetteSet, train, holdout), optional
        Ready silhouettes and split instead of reading ``source``.
    blur, max_size_ratio : float, float or None
        Gaussian blur (pixels) of the rendered training images (:func:`pavedem.gan.data.render_silhouette`) and
        the cap of the drawn size range within a class (:func:`pavedem.gan.data.build_silhouettes`); validation
        renders the held-out real images the same way.
    overwrite : bool
        Replace an earlier run folder at ``out`` (``pavedem gan train --overwrite``); a folder of other files is
        never replaced.
    **config
        Settings of :class:`~pavedem.gan.config.TrainConfig` (``None`` values are left at their defaults).

    Returns
    -------
    dict
        The run's figures (also in the manifest): ``model``, ``steps``, ``n_train``, ``n_holdout``,
        ``model_path``, ``model_id``, ``train_s``, ``critic_images_per_s``, ``last`` (the last log row).

    Raises
    ------
    BadInputError
        An unknown setting, an unusable ``out`` (checked before any work), a bad checkpoint to resume.
    TrainingInterrupted
        Interrupted after the first checkpoint (see the module notes); a plain ``KeyboardInterrupt`` before it.
    """
    from pavedem.errors import Terminated
    from pavedem.gan.data import training_set
    from pavedem.manifest import Timings, write_manifest
    from pavedem.staging import check_output_dir, staged_output

    out = Path(out)
    timings = Timings()
    cfg = TrainConfig.from_dict({k: v for k, v in config.items() if v is not None}, origin="run_training")
    check_output_dir(out, overwrite=overwrite)
    size = cfg.size
    ck = None
    if resume is not None:  # the checkpoint's rendering, whatever ``size``, ``blur`` and ``max_size_ratio`` say
        ck = read_checkpoint(resume)
        blur, size = float(ck["data"]["blur"]), int(ck["config"]["size"])
        max_size_ratio = ck["data"]["max_size_ratio"]
    with timings("data"):
        if data is None:
            data = training_set(source, size=size, holdout=holdout, seed=split_seed, blur=blur,
                                max_size_ratio=max_size_ratio)  # fmt: skip
        full, train, hold = data
        tdata = full.subset(train)
    if ck is not None:
        end = {"steps": config["steps"]} if config.get("steps") is not None else {}  # default: the checkpoint's end
        trainer = Trainer.resume(ck, tdata, threads=cfg.threads, device=cfg.device, **end)
    else:
        trainer = Trainer(cfg, tdata)
    start = trainer.step
    db = db if db is not None else (Path(source) if Path(source).is_file() else None)
    interrupted_at, terminated = None, False
    with staged_output(out, overwrite=overwrite) as stage:
        with timings("train"):
            try:
                trainer.run(out_dir=stage, progress=progress)
            except KeyboardInterrupt as exc:
                if not sorted((stage / "checkpoints").glob("step_*.pt")):
                    raise  # nothing worth keeping: the staging folder goes
                interrupted_at = trainer.step
                terminated = isinstance(exc, Terminated)
        if interrupted_at is None:
            trainer.save(stage / "model.pt")
        trainer.write_log(stage / "losses.csv")
        if trainer.history:
            plot_losses(trainer.history, stage / "losses.png", title=trainer.cfg.model)
        train_s = timings.seconds["train"]
        steps_run = trainer.step - start
        figures = {
            "model": trainer.cfg.model,
            "steps": trainer.step,
            "n_train": len(train),
            "n_holdout": len(hold),
            "model_path": str(out / "model.pt") if interrupted_at is None else None,
            "model_id": None,
            "train_s": train_s,
            "critic_images_per_s": steps_run * trainer.n_critic * trainer.cfg.batch / train_s if steps_run else None,
            "last": trainer.history[-1] if trainer.history else None,
        }
        last = sorted((stage / "checkpoints").glob("step_*.pt"))
        last_checkpoint = out / "checkpoints" / last[-1].name if last else None
        status = {"status": "complete" if interrupted_at is None else "interrupted",
                  "last_checkpoint": str(last_checkpoint) if last_checkpoint else None}  # fmt: skip
        run_config = {**asdict(trainer.cfg), "source": str(source), "holdout": holdout, "split_seed": split_seed,
                      "blur": blur, "max_size_ratio": max_size_ratio,
                      "resume": str(resume) if resume else None}  # fmt: skip

        def manifest(folder: Path) -> None:
            extra = {**status, "figures": figures, "data": trainer.data_meta() | {"holdout_keys": len(hold)}}
            write_manifest(folder, "pavedem gan train", trainer.cfg.seed, run_config, timings, extra=extra)

        manifest(stage)
    if interrupted_at is not None:
        assert last_checkpoint is not None  # an interrupted run is kept only with a checkpoint
        raise TrainingInterrupted(out, interrupted_at, last_checkpoint, terminated=terminated)
    if db is not None:  # after the run folder is in place: a database failure does not cost the training
        from pavedem.gan.sample import GanModel, register

        figures["model_id"] = register(GanModel.load(out / "model.pt"), db)
        manifest(out)
    return figures
