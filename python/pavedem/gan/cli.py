"""``pavedem gan``: train, sample and validate the ACWGAN-gp (and its baselines).

Every command writes its output folder atomically and refuses an existing result folder without ``--overwrite``
(exit 2), before any work; ``gan sample`` exits 1 when no generated particle passes the quality filter; an
interrupted ``gan train`` exits 130 (see :mod:`pavedem.gan.train` for what it keeps). torch is imported inside the
commands only, so ``pavedem --help`` stays fast and works without it.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from pavedem.errors import policy_typer
from pavedem.gan.data import MAX_SIZE_RATIO

gan_app = policy_typer(help="Conditional GAN (ACWGAN-gp) that expands the aggregate database.", no_args_is_help=True)


def _need_torch() -> None:
    import importlib.util

    from pavedem.errors import RuntimeFailure

    if importlib.util.find_spec("torch") is None:
        raise RuntimeFailure(
            "the GAN stage needs PyTorch", "torch", "pip install 'pavedem[gan]' (or pip install torch)"
        )


@gan_app.command("train")
def train_cmd(
    source: Path = typer.Argument(
        ..., help="Database file or `pavedem images analyze` folder with labelled particles."
    ),
    out: Path = typer.Option(Path("results/gan"), "--out", "-o", help="Run folder (checkpoints, losses, model.pt)."),
    model: str = typer.Option("acwgan-gp", help="acwgan-gp | wgan-gp | dcgan | acgan"),
    steps: int | None = typer.Option(
        None, help="Generator steps, each after n-critic critic steps (default: TrainConfig's, 750)."
    ),
    batch: int = typer.Option(32),
    size: int = typer.Option(64, help="Image side in pixels (power of two)."),
    dim: int | None = typer.Option(None, help="Base channel count of both networks (default: TrainConfig's, 24)."),
    upsample: str = typer.Option("nearest", help="Generator enlargement: nearest | bilinear (resize + conv) | deconv."),
    bilinear_for: str | None = typer.Option(
        None,
        help="'label=value' whose samples the generator enlarges bilinearly ('' for none; "
        "default: TrainConfig's, abrasion=after).",
    ),
    bilinear_weight: float | None = typer.Option(
        None,
        help="Share of the bilinear enlargement for those samples, the rest nearest (default: TrainConfig's, 0.5).",
    ),
    blur: float = typer.Option(0.0, help="Gaussian blur of the rendered training silhouettes, pixels."),
    max_size_ratio: float = typer.Option(
        MAX_SIZE_RATIO,
        help="Cap of the drawn size range within a size class (largest / smallest equivalent radius); 0: none.",
    ),
    n_critic: int | None = typer.Option(None, help="Critic steps per generator step (default 5 / 1)."),
    lr: float | None = typer.Option(None, help="Adam learning rate (default 4e-4 Wasserstein / 2e-4)."),
    ac_weight_g: float | None = typer.Option(
        None, help="Weight of the auxiliary CE on fakes in the generator loss (default: TrainConfig's, 1)."
    ),
    rough_weight: float | None = typer.Option(
        None,
        help="Weight of the per-class edge-roughness matching term in the generator loss (0: none; "
        "default: TrainConfig's).",
    ),
    ema: float | None = typer.Option(
        None, help="Decay of the generator weight average used for sampling (0: none; default: TrainConfig's)."
    ),
    projection: bool | None = typer.Option(
        None,
        "--projection/--no-projection",
        help="Projection critic (Miyato & Koyama 2018) on top of the auxiliary classifier (default: TrainConfig's).",
    ),
    holdout: float = typer.Option(0.25, help="Share of the real particles held out for validation."),
    checkpoint_every: int = typer.Option(250, min=1, help="Checkpoint every N steps."),
    seed: int = typer.Option(0, min=0),
    resume: Path | None = typer.Option(
        None, help="Continue this checkpoint (same source; its configuration is kept, --steps sets the new end)."
    ),
    threads: int | None = typer.Option(None, help="torch CPU threads (default: torch's choice)."),
    device: str = typer.Option("cpu", help="cpu | cuda | auto"),
    deterministic: bool = typer.Option(False, help="Force torch's deterministic algorithms (slower)."),
    db: Path | None = typer.Option(None, help="Database to record the model in (default: SOURCE if a database)."),
    progress: bool = typer.Option(True, help="Progress bar."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace the run folder of an earlier run in OUT."),
) -> None:
    """Train a model on the labelled silhouettes of SOURCE and record it in the database's models table."""
    _need_torch()
    from pavedem.errors import EXIT_INTERRUPTED, BadInputError, format_line
    from pavedem.staging import check_output_dir

    for name, value in (
        ("--steps", steps),
        ("--batch", batch),
        ("--size", size),
        ("--dim", dim),
        ("--threads", threads),
    ):
        if value is not None and value < 1:
            raise BadInputError(f"must be >= 1; got {value}", name)
    if not 0.0 <= holdout < 1.0:
        raise BadInputError(f"must be in [0, 1); got {holdout}", "--holdout")
    check_output_dir(out, overwrite=overwrite)
    record = db if db is not None else (source if source.is_file() and source.suffix.lower() != ".json" else None)
    if record is not None:
        from pavedem.database.schema import preflight

        preflight(record, write=True)  # before training: a junk, newer or read-only database is refused now
    from pavedem.gan.train import TrainingInterrupted, run_training

    try:
        res = run_training(
            source, out, model=model, steps=steps, batch=batch, size=size, dim=dim, upsample=upsample,
            bilinear_for=bilinear_for, bilinear_weight=bilinear_weight, blur=blur,
            max_size_ratio=max_size_ratio or None, n_critic=n_critic, lr=lr, ac_weight_g=ac_weight_g,
            rough_weight=rough_weight, ema=ema, projection=projection, holdout=holdout,
            checkpoint_every=checkpoint_every, seed=seed, resume=resume, threads=threads, device=device,
            deterministic=deterministic, db=db, progress=progress, overwrite=overwrite,
        )  # fmt: skip
    except TrainingInterrupted as exc:
        typer.echo(format_line(str(exc)), err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    typer.echo(json.dumps(res, indent=2, default=str))


@gan_app.command("sample")
def sample_cmd(
    model: Path = typer.Argument(..., help="Checkpoint (model.pt of a training run)."),
    db: Path = typer.Option(..., "--db", help="Database that receives the particles (source = gan)."),
    size_class: str | None = typer.Option(None, "--size-class", help="Size class, e.g. 8-11.2."),
    abrasion: str | None = typer.Option(None, "--abrasion", help="before | after"),
    n: int = typer.Option(500, "-n", min=1, help="Particles to add (after the quality filter)."),
    out: Path = typer.Option(Path("results/gan_samples"), "--out", "-o", help="Folder for images and the analysis."),
    seed: int = typer.Option(0, min=0),
    templates: str = typer.Option("bubblepack", help="Clump templates to build on import ('none' for none)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace the output folder of an earlier run in OUT."),
) -> None:
    """Generate N particles of one class, pass them through the imaging pipeline and add them to DB.

    Exit 1 when no generated particle passes the quality filter (nothing is written or imported)."""
    _need_torch()
    from pavedem.gan.sample import sample_to_database

    labels = {k: v for k, v in {"size_class": size_class, "abrasion": abrasion}.items() if v is not None}
    res = sample_to_database(model, db, out, n, labels, seed=seed, templates=None if templates == "none" else templates,
                             overwrite=overwrite)  # fmt: skip
    typer.echo(json.dumps(res, indent=2, default=str))


@gan_app.command("validate")
def validate_cmd(
    model: Path = typer.Argument(..., help="Checkpoint of the model under test."),
    source: Path = typer.Option(..., "--source", help="The database file or analysis folder it was trained on."),
    compare: list[Path] = typer.Option([], "--compare", help="Further checkpoints (baselines) to compare."),
    out: Path = typer.Option(Path("results/gan_validation"), "--out", "-o"),
    n_per_class: int = typer.Option(500, min=1, help="Generated images per class and model."),
    seed: int = typer.Option(0, min=0),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace the report folder of an earlier run in OUT."),
) -> None:
    """Write the validation report (figures + report.json): losses, per-class distributions, model comparison."""
    _need_torch()
    from pavedem.gan.checkpoint import read_checkpoint
    from pavedem.gan.validate import validate
    from pavedem.staging import check_output_dir

    for ck in (model, *compare):  # every checkpoint is checked before anything is written
        read_checkpoint(ck)
    if not source.exists():
        raise FileNotFoundError(f"{source}: neither a pavedem database file nor an analysis folder")
    check_output_dir(out, overwrite=overwrite)
    rep = validate([model, *compare], source, out, n_per_class=n_per_class, seed=seed, overwrite=overwrite)
    typer.echo(
        json.dumps({"pass": rep["pass"], "winners": rep["winners"], "report": str(out / "report.json")}, indent=2)
    )
