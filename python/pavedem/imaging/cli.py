"""``pavedem images analyze`` and ``pavedem samples generate`` (typer). Heavy imports inside the commands."""

from __future__ import annotations

from pathlib import Path

import typer

from pavedem.errors import policy_typer

images_app = policy_typer(help="Aggregate images -> particle contours and shape indices.", no_args_is_help=True)
samples_app = policy_typer(help="A labelled, generated set of aggregate images.", no_args_is_help=True)


def _fail(msg: str) -> None:
    """Stop with a bad-input error (exit 2, one line; see :mod:`pavedem.errors`)."""
    from pavedem.errors import BadInputError

    raise BadInputError(msg)


@images_app.command("analyze")
def analyze(
    path: Path = typer.Argument(..., help="An image file (PNG, JPEG, TIFF) or a folder of images."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
    mm_per_px: float | None = typer.Option(
        None, "--mm-per-px", help="Pixel size in mm; default: read from a CSV beside the images."
    ),
    use_masks: bool = typer.Option(
        False, "--use-masks", help="Take particles from '<stem>_mask.tif' instance masks instead of segmenting."
    ),
    method: str = typer.Option(
        "threshold", help="'threshold' (Otsu; backlit/high-contrast images) or 'texture' (packed-bed photographs)."
    ),
    split: bool = typer.Option(True, "--split/--no-split", help="Split touching particles (watershed)."),
    exclude_border: bool = typer.Option(
        True, "--exclude-border/--keep-border", help="Drop particles cut by the border."
    ),
    min_area_px: int = typer.Option(64, "--min-area-px", min=1, help="Smallest particle kept, px^2."),
    polarity: str = typer.Option("auto", help="Particles 'dark' or 'light' on the background, or 'auto'."),
    n_points: int = typer.Option(180, "--n-points", min=24, help="Boundary points of the index sampling."),
    ga_pixel: bool = typer.Option(False, "--ga-pixel", help="Also compute the AIMS-style pixel GA (ga_pixel)."),
    ga_class_factor: float | None = typer.Option(
        None, help="Scale GA (degrees) to the AIMS 0-10000 scale for the UNCONFIRMED GA classes; default: no GA class."
    ),
    overlays: bool = typer.Option(True, "--overlays/--no-overlays", help="Write overlay PNGs."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace the results of an earlier run in OUT."),
    max_pixels: int | None = typer.Option(
        None,
        "--max-pixels",
        min=1,
        help="Largest image read, width x height (default 100 million, or PAVEDEM_MAX_IMAGE_PIXELS).",
    ),
) -> None:
    """Segment PATH, write particles.csv/.parquet, contours.npz, overlays/, summary.png and manifest.json.

    OUT is written atomically (a staging folder renamed at the end); it may be PATH itself. Exit 1 when no
    particle is found in any image (nothing is written), 2 for bad input (see docs/reliability.md).
    """
    import math
    import warnings

    from pavedem.imaging import io
    from pavedem.imaging.analyze import run_analysis
    from pavedem.imaging.segment import SegmentConfig
    from pavedem.shape.indices import ShapeConfig

    if not path.exists():
        _fail(f"{path}: no such file or folder")
    if mm_per_px is not None and not (mm_per_px > 0 and math.isfinite(mm_per_px)):
        raise typer.BadParameter(f"must be a finite number > 0, got {mm_per_px}", param_hint="--mm-per-px")
    if ga_class_factor is not None and not (ga_class_factor > 0 and math.isfinite(ga_class_factor)):
        raise typer.BadParameter(f"must be a finite number > 0, got {ga_class_factor}", param_hint="--ga-class-factor")
    if max_pixels is not None:
        io.set_max_image_pixels(max_pixels)
    try:
        scfg = SegmentConfig(
            method=method, polarity=polarity, min_area_px=min_area_px, split=split, exclude_border=exclude_border
        )
        shcfg = ShapeConfig(n_points=n_points, ga_class_factor=ga_class_factor)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    try:
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always")
            result, paths = run_analysis(
                path, out, mm_per_px, use_masks=use_masks, segment_config=scfg, shape_config=shcfg,
                ga_pixel=ga_pixel, overlays=overlays, progress=True, overwrite=overwrite,
            )  # fmt: skip
    finally:
        io.set_max_image_pixels(None)
    for w in result.warnings:
        typer.echo(f"Warning: {w}", err=True)
    n_img = sum(1 for r in result.images if "error" not in r)
    typer.echo(f"{len(result.rows)} particles from {n_img} image(s) -> {out}")


@samples_app.command("generate")
def generate(
    out: Path = typer.Option(..., "--out", "-o", help="Output folder for the images, labels.csv, true_outlines.npz."),
    n: int = typer.Option(660, "--n", min=32, help="Particles (even): half before, half after abrasion."),
    seed: int = typer.Option(20240601, min=0, help="Seed of every random choice (>= 0)."),
    per_image: int = typer.Option(12, "--per-image", min=1, max=48, help="Particles per image."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace the sample set of an earlier run in OUT."),
) -> None:
    """Generate backlit images of crushed basalt and greywacke, 4 size classes, before/after LA abrasion.

    OUT is written atomically (a staging folder renamed at the end).
    """
    import time

    from pavedem.imaging.synthetic import generate_samples
    from pavedem.manifest import write_manifest
    from pavedem.staging import check_output_dir, staged_output

    if n % 2:
        raise typer.BadParameter(f"must be even, got {n}", param_hint="--n")
    check_output_dir(out, overwrite=overwrite)
    t0 = time.perf_counter()
    with staged_output(out, overwrite=overwrite) as stage:
        info = generate_samples(stage, n_particles=n, seed=seed, per_image=per_image, progress=True)
        dt = time.perf_counter() - t0
        write_manifest(
            stage,
            "pavedem samples generate",
            seed,
            info["config"],
            {"generate": dt},
            extra={
                "images": info["images"],
                "particles": info["particles"],
                "median_mass_loss": info["median_mass_loss"],
            },
        )
    typer.echo(f"{info['particles']} particles in {info['images']} images -> {out} ({dt:.1f} s)")
