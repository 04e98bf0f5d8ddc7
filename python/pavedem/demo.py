"""``pavedem demo``: every stage of the pipeline, in order, on the embedded default data.

1. images: a labelled, generated sample set of aggregate silhouettes -> contours and shape indices
2. database: every particle with its clump template into an SQLite database, with a gallery and statistics
3. gan: a short (documented as short) ACWGAN-gp training on the database, samples back into it, validation
4. dem: a few thousand discs poured into a box by the Rust engine

Each stage writes into its own folder under OUT; OUT/manifest.json records version, seed, configuration
hash, timings and each stage's headline figures, OUT/summary.txt the same for people.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from pavedem.manifest import Timings, atomic_write_text, write_manifest


def _say(msg: str) -> None:
    print(msg, flush=True)


def run_demo(out: Path, seed: int = 20240601, quick: bool = False, stages: tuple[str, ...] | None = None) -> dict:
    """Run the demo; returns the per-stage figures (also written to ``out/manifest.json``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    timings = Timings()
    results: dict[str, dict] = {}
    wanted = stages or ("images", "database", "gan", "dem")

    if "images" in wanted:
        from pavedem.imaging.demo import demo_stage as images_stage

        _say("[1/4] images: generating and analysing the labelled sample set ...")
        with timings("images"):
            results["images"] = images_stage(out / "1_images", seed, quick)
        _say(f"      {results['images']['particles_analysed']} particles analysed, median IoU vs true outline "
             f"{results['images']['median_true_outline_iou']:.3f}")

    if "database" in wanted:
        from pavedem.database.demo import demo_stage as database_stage

        _say("[2/4] database: importing particles and building clump templates ...")
        analysis = Path(results["images"]["paths"]["analysis"])
        with timings("database"):
            results["database"] = database_stage(out / "2_database", analysis, seed, quick)

    if "gan" in wanted:
        if importlib.util.find_spec("torch") is None:
            _say("[3/4] gan: skipped, PyTorch is not installed (pip install 'pavedem[gan]')")
            results["gan"] = {"skipped": "torch not installed"}
        else:
            from pavedem.gan.demo import demo_stage as gan_stage

            _say("[3/4] gan: short ACWGAN-gp training, sampling into the database, validation ...")
            db = out / "2_database" / "aggregates.sqlite"
            with timings("gan"):
                results["gan"] = gan_stage(out / "3_gan", db, seed, quick)

    if "dem" in wanted:
        from pavedem.dem.demo import demo_stage as dem_stage

        _say("[4/4] dem: pouring discs into a box ...")
        with timings("dem"):
            results["dem"] = dem_stage(out / "4_dem", seed, quick)
        d = results["dem"]
        _say(f"      {d['discs']} discs, {d['steps']} steps, Z = {d['coordination_number']:.2f}, "
             f"{d['particle_steps_per_s']:.3g} particle-steps/s")

    write_manifest(out, "pavedem demo", seed, {"quick": quick, "stages": list(wanted)}, timings,
                   extra={"stages": results})
    lines = [f"pavedem demo (seed {seed}{', quick' if quick else ''})", ""]
    for name, figures in results.items():
        lines.append(f"[{name}]  {timings.seconds.get(name, 0.0):.1f} s")
        for k, v in figures.items():
            if k != "paths" and not isinstance(v, dict):
                lines.append(f"  {k}: {v}")
        for k, v in figures.get("paths", {}).items():
            lines.append(f"  -> {k}: {v}")
        lines.append("")
    atomic_write_text(out / "summary.txt", "\n".join(lines))
    _say(f"done in {sum(timings.seconds.values()):.0f} s: see {out / 'summary.txt'}")
    return results
