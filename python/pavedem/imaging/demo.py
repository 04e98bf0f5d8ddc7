"""The imaging stage of ``pavedem demo``: generate the labelled sample set, analyse it, report headlines."""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np

__all__ = ["demo_stage"]


def demo_stage(out: Path, seed: int, quick: bool) -> dict:
    """Generate samples into ``out/"samples"`` and analyse them into ``out/"analysis"``.

    Parameters
    ----------
    out : Path
        Stage folder.
    seed : int
        Seed of the sample generator.
    quick : bool
        80 particles instead of 660 (about 10 s instead of about a minute on one core).

    Returns
    -------
    dict
        ``particles_generated``, ``particles_analysed``, ``images``, ``median_true_outline_iou``,
        ``median_ga`` and ``median_form2d`` per ``"<mineral> <size_class> <abrasion>"``,
        ``median_ga_by_abrasion``, ``median_mass_loss`` per mineral, ``seconds`` (generate, analyse),
        ``particles_per_s`` (analysis) and ``paths`` (samples, analysis, particles_csv,
        particles_parquet, contours_npz, summary_png, manifest).
    """
    from pavedem.imaging.analyze import run_analysis
    from pavedem.imaging.samples import generate_samples
    from pavedem.manifest import write_manifest

    out = Path(out)
    n = 80 if quick else 660
    t0 = time.perf_counter()
    info = generate_samples(out / "samples", n_particles=n, seed=seed)
    t_gen = time.perf_counter() - t0
    write_manifest(out / "samples", "pavedem demo (samples)", seed, info["config"], {"generate": t_gen})
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result, paths = run_analysis(out / "samples", out / "analysis", progress=False, command="pavedem demo (images)")
    t_an = time.perf_counter() - t0
    rows = result.rows

    def medians(key: str, group) -> dict:
        g: dict[str, list[float]] = {}
        for r in rows:
            g.setdefault(group(r), []).append(r[key])
        return {k: float(np.median(v)) for k, v in sorted(g.items())}

    ious = [r["true_outline_iou"] for r in rows if r["true_outline_iou"] is not None]
    by_class = lambda r: f"{r['mineral']} {r['size_class']} {r['abrasion']}"  # noqa: E731
    return {
        "particles_generated": info["particles"],
        "particles_analysed": len(rows),
        "images": info["images"],
        "median_true_outline_iou": float(np.median(ious)) if ious else None,
        "median_ga": medians("ga", by_class),
        "median_form2d": medians("form2d", by_class),
        "median_ga_by_abrasion": medians("ga", lambda r: r["abrasion"]),
        "median_mass_loss": info["median_mass_loss"],
        "seconds": {"generate": t_gen, "analyse": t_an},
        "particles_per_s": len(rows) / t_an if t_an > 0 else None,
        "paths": {
            "samples": out / "samples",
            "analysis": out / "analysis",
            "particles_csv": paths["csv"],
            "particles_parquet": paths["parquet"],
            "contours_npz": paths["npz"],
            "summary_png": paths.get("summary"),
            "manifest": paths["manifest"],
        },
    }
