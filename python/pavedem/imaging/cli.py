"""``pavedem images analyze`` and ``pavedem samples generate`` (typer). Heavy imports inside the commands."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

images_app = typer.Typer(help="Aggregate images -> particle contours and shape indices.", no_args_is_help=True)
samples_app = typer.Typer(help="A labelled, generated set of aggregate images.", no_args_is_help=True)


def _fail(msg: str) -> None:
    typer.echo(f"Error: {msg}", err=True)
    raise typer.Exit(code=2)


@images_app.command("analyze")
def analyze(
    path: Path = typer.Argument(..., help="An image file (PNG, JPEG, TIFF) or a folder of images."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
    mm_per_px: Optional[float] = typer.Option(
        None, "--mm-per-px", help="Pixel size in mm; default: read from a CSV beside the images."
    ),
    use_masks: bool = typer.Option(
        False, "--use-masks", help="Take particles from '<stem>_mask.tif' instance masks instead of segmenting."
    ),
    method: str = typer.Option(
        "threshold", help="'threshold' (Otsu; backlit/high-contrast images) or 'texture' (packed-bed photographs)."
    ),
    split: bool = typer.Option(True, "--split/--no-split", help="Split touching particles (watershed)."),
    exclude_border: bool = typer.Option(True, "--exclude-border/--keep-border", help="Drop particles cut by the border."),
    min_area_px: int = typer.Option(64, "--min-area-px", min=1, help="Smallest particle kept, px^2."),
    polarity: str = typer.Option("auto", help="Particles 'dark' or 'light' on the background, or 'auto'."),
    n_points: int = typer.Option(180, "--n-points", min=24, help="Boundary points of the index sampling."),
    ga_pixel: bool = typer.Option(False, "--ga-pixel", help="Also compute the AIMS-style pixel GA (ga_pixel)."),
    ga_class_factor: Optional[float] = typer.Option(
        None, help="Scale GA (degrees) to the AIMS 0-10000 scale for the UNCONFIRMED GA classes; default: no GA class."
    ),
    overlays: bool = typer.Option(True, "--overlays/--no-overlays", help="Write overlay PNGs."),
) -> None:
    """Segment PATH, write particles.csv/.parquet, contours.npz, overlays/, summary.png and manifest.json."""
    import warnings

    from pavedem.imaging.analyze import run_analysis
    from pavedem.imaging.io import ImageReadError
    from pavedem.imaging.segment import SegmentConfig
    from pavedem.shape.indices import ShapeConfig

    if not path.exists():
        _fail(f"{path}: no such file or folder")
    if mm_per_px is not None and not mm_per_px > 0:
        raise typer.BadParameter(f"must be > 0, got {mm_per_px}", param_hint="--mm-per-px")
    try:
        scfg = SegmentConfig(
            method=method, polarity=polarity, min_area_px=min_area_px, split=split, exclude_border=exclude_border
        )
        shcfg = ShapeConfig(n_points=n_points, ga_class_factor=ga_class_factor)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        try:
            result, paths = run_analysis(
                path, out, mm_per_px, use_masks=use_masks, segment_config=scfg, shape_config=shcfg,
                ga_pixel=ga_pixel, overlays=overlays, progress=True,
            )  # fmt: skip
        except (ImageReadError, ValueError, FileNotFoundError) as exc:
            _fail(str(exc))
    for w in result.warnings:
        typer.echo(f"Warning: {w}", err=True)
    n_img = sum(1 for r in result.images if "error" not in r)
    typer.echo(f"{len(result.rows)} particles from {n_img} image(s) -> {out}")


@samples_app.command("generate")
def generate(
    out: Path = typer.Option(..., "--out", "-o", help="Output folder for the images, labels.csv, true_outlines.npz."),
    n: int = typer.Option(660, "--n", min=32, help="Particles (even): half before, half after abrasion."),
    seed: int = typer.Option(20240601, help="Seed of every random choice."),
    per_image: int = typer.Option(12, "--per-image", min=1, max=48, help="Particles per image."),
) -> None:
    """Generate backlit images of crushed basalt and greywacke, 4 size classes, before/after LA abrasion."""
    import time

    from pavedem.imaging.samples import generate_samples
    from pavedem.manifest import write_manifest

    if n % 2:
        raise typer.BadParameter(f"must be even, got {n}", param_hint="--n")
    t0 = time.perf_counter()
    info = generate_samples(out, n_particles=n, seed=seed, per_image=per_image, progress=True)
    dt = time.perf_counter() - t0
    write_manifest(
        out,
        "pavedem samples generate",
        seed,
        info["config"],
        {"generate": dt},
        extra={"images": info["images"], "particles": info["particles"], "median_mass_loss": info["median_mass_loss"]},
    )
    typer.echo(f"{info['particles']} particles in {info['images']} images -> {out} ({dt:.1f} s)")
