"""``pavedem demo``: every stage of the pipeline, in order, on the embedded default data.

1. images: a labelled, generated sample set of aggregate silhouettes -> contours and shape indices
2. database: every particle with its clump template into an SQLite database, with a gallery and statistics
3. gan: a short (documented as short) ACWGAN-gp training on the database, samples back into it, validation
4. dem: the shipped pour scenarios, discs and real-shape clumps drawn from the demo's own database
5. repose: the hollow-cylinder repose-angle test, discs with rolling resistance and clumps, one size
6. paving: paver pre-compaction of SMA 11 and AC 11 layers of clumps from the GAN-expanded database
7. report: one self-contained HTML page of every stage (``report.html``)

Each stage writes into its own folder under OUT; the scenario stages write ordinary run records (see
:mod:`pavedem.scenarios.runner`). OUT/manifest.json records version, seed, configuration hash, timings and each
stage's headline figures, OUT/summary.txt the same for people.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pavedem.manifest import Timings, atomic_write_text, write_manifest

STAGES = ("images", "database", "gan", "dem", "repose", "paving", "report")


def _say(msg: str) -> None:
    print(msg, flush=True)


def _scenario(name: str, out: Path, overrides: list[str], record_name: str):
    """Run a shipped scenario with overrides into ``out/record_name``."""
    from pavedem.scenarios import load_scenario, run, shipped

    return run(load_scenario(shipped(name), overrides=overrides), out=out, progress=False, record_name=record_name)


def dem_stage(out: Path, seed: int, quick: bool, db: Path) -> dict[str, Any]:
    """The pour scenarios: discs, and clumps from the demo database, of the same sizes."""
    count = 150 if quick else 600
    figures: dict[str, Any] = {}
    for kind in ("discs", "clumps"):
        over = [f"seed={seed}", f"stages[0].count={count}"]
        if kind == "clumps":
            over.append(f"particles.database='{db}'")
        rec = _scenario(f"pour-{kind}", out, over, f"pour-{kind}")
        f = rec.figures
        figures[kind] = {
            k: f.get(k)
            for k in (
                "bodies",
                "elements",
                "steps",
                "solid_fraction",
                "coordination_number",
                "load_over_weight",
                "element_steps_per_s",
            )
        }
        figures[kind]["record"] = str(rec.path)
    return figures


def paving_stage(out: Path, seed: int, quick: bool, db: Path) -> dict[str, Any]:
    """SMA 11 and AC 11 passes with clumps from the (GAN-expanded) demo database, and their comparison.

    A clump paving pass takes minutes of CPU even shortened (docs/paving.md), so ``quick`` does not run it and
    says so; the full demo runs the shipped passes.
    """
    from pavedem.scenarios.compare import compare

    if quick:
        return {
            "skipped": "not in --quick: a clump paving pass takes several minutes; run pavedem demo, or "
            "pavedem run scenarios/paving-sma11.toml and scenarios/paving-ac11.toml",
            "line": "skipped in --quick (several minutes per clump pass)",
        }

    figures: dict[str, Any] = {}
    records = []
    for g in ("sma11", "ac11"):
        over = [f"seed={seed}", f"particles.database='{db}'"]
        rec = _scenario(f"paving-{g}", out, over, f"paving-{g}")
        records.append(rec.path)
        f = rec.figures
        figures[g] = {
            k: f.get(k)
            for k in (
                "particles",
                "elements",
                "steps",
                "tamper_work_j_per_m",
                "screed_work_j_per_m",
                "tamper_force_step_area",
                "screed_force_step_area",
                "solid_fraction_ahead",
                "solid_fraction_behind",
                "thickness_behind_m",
                "energy_balance_error",
            )
        }
        figures[g]["record"] = str(rec.path)
    summary = compare(records, out / "compare")
    ratios = summary.get("ratio", {}).get("values", {})
    for key in ("tamper_work_j_per_m", "screed_work_j_per_m", "tamper_force_step_area", "screed_force_step_area"):
        if key in ratios:
            figures[f"ratio_{key.replace('_j_per_m', '')}"] = ratios[key]["ratio"]
    figures["line"] = (
        f"SMA/AC work ratio: tamper {figures.get('ratio_tamper_work', float('nan')):.2f}, screed "
        f"{figures.get('ratio_screed_work', float('nan')):.2f} (the paper: 1.64 and 1.22)"
    )
    return figures


def run_demo(out: Path, seed: int = 20240601, quick: bool = False, stages: tuple[str, ...] | None = None) -> dict:
    """Run the demo; returns the per-stage figures (also written to ``out/manifest.json``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    timings = Timings()
    results: dict[str, dict] = {}
    wanted = stages or STAGES
    db = out / "2_database" / "aggregates.sqlite"
    n = len(wanted)
    step = iter(range(1, n + 1))

    def stage(name: str, text: str, fn: Callable[[], dict], line: Callable[[dict], str] | None = None) -> None:
        if name not in wanted:
            return
        _say(f"[{next(step)}/{n}] {name}: {text} ...")
        with timings(name):
            results[name] = fn()
        if line is not None:
            _say(f"      {line(results[name])}")

    def images() -> dict:
        from pavedem.imaging.demo import demo_stage

        return demo_stage(out / "1_images", seed, quick)

    def database() -> dict:
        from pavedem.database.demo import demo_stage

        return demo_stage(out / "2_database", out / "1_images" / "analysis", seed, quick)

    def gan() -> dict:
        if importlib.util.find_spec("torch") is None:
            return {"skipped": "PyTorch is not installed (pip install 'pavedem[gan]')"}
        from pavedem.gan.demo import demo_stage

        return demo_stage(out / "3_gan", db, seed, quick)

    def repose() -> dict:
        from pavedem.scenarios.repose import demo_stage

        figures = demo_stage(out / "5_repose", seed, quick, database=db)
        figures["line"] = "  ".join(
            f"{k}: {v['angle_deg']:.1f} deg ({v['particles']} particles)" for k, v in figures.items()
        )
        return figures

    def paving() -> dict:
        return paving_stage(out / "6_paving", seed, quick, db)

    def report() -> dict:
        from pavedem.report import write_report

        return {"html": str(write_report(out))}

    stage(
        "images",
        "generating and analysing the labelled sample set",
        images,
        lambda r: (
            f"{r['particles_analysed']} particles analysed, median IoU vs true outline "
            f"{r['median_true_outline_iou']:.3f}"
        ),
    )
    stage(
        "database",
        "importing particles and building clump templates",
        database,
        lambda r: f"{r['n_templates']} clump templates",
    )
    stage(
        "gan",
        "short ACWGAN-gp training, sampling into the database, validation",
        gan,
        lambda r: (
            r.get("skipped")
            or f"{r['sampled']} GAN particles imported, validation "
            f"{'passed' if r['passed'] else 'not passed'} (GA KS ratio "
            f"{r['ga_ks_max_ratio']:.2f}, short training)"
        ),
    )
    stage(
        "dem",
        "pouring discs and database clumps into a box (scenario runner)",
        lambda: dem_stage(out / "4_dem", seed, quick, db),
        lambda r: "  ".join(
            f"{k}: {v['bodies']} bodies, solid fraction {v['solid_fraction']:.3f}" for k, v in r.items()
        ),
    )
    stage("repose", "repose-angle test, discs with rolling resistance and clumps", repose, lambda r: r.get("line", ""))
    stage("paving", "paver pre-compaction of SMA 11 and AC 11", paving, lambda r: r.get("line", ""))
    stage("report", "writing the HTML report", report, lambda r: r["html"])

    write_manifest(
        out, "pavedem demo", seed, {"quick": quick, "stages": list(wanted)}, timings, extra={"stages": results}
    )
    lines = [f"pavedem demo (seed {seed}{', quick' if quick else ''})", ""]
    for name, figures in results.items():
        lines.append(f"[{name}]  {timings.seconds.get(name, 0.0):.1f} s")
        for k, v in figures.items():
            if k != "paths" and not isinstance(v, dict):
                lines.append(f"  {k}: {v}")
            elif isinstance(v, dict) and k != "paths":
                lines.append(f"  {k}: " + ", ".join(f"{a}={b}" for a, b in v.items() if not isinstance(b, dict)))
        for k, v in figures.get("paths", {}).items():
            lines.append(f"  -> {k}: {v}")
        lines.append("")
    atomic_write_text(out / "summary.txt", "\n".join(lines))
    _say(
        f"done in {sum(timings.seconds.values()):.0f} s: see {out / 'summary.txt'}"
        + (f" and {results['report']['html']}" if "report" in results else "")
    )
    return results
