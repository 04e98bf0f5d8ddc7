"""The stages of ``pavedem demo``, each a function of its folder, the seed, ``quick`` and its inputs.

A stage writes only into its own folder ``out`` and reads only the inputs it is given as arguments (paths),
so any stage can run alone once it is given what it needs (:func:`pavedem.demo.run_demo` checks that before
the first stage runs). Each returns a dict of JSON-serialisable figures, with a ``paths`` dict of what it
wrote (absolute ``Path`` objects), or ``{"skipped": reason}``. They call the public API of each subpackage.

==========  ==========================  ===================================================================
stage       inputs                      writes (under ``out``)
==========  ==========================  ===================================================================
images      --                          ``samples/`` (generated images, labels.csv), ``analysis/``
database    ``analysis`` (folder)       ``aggregates.sqlite``, ``template_gallery.png``, stats table / JSON
gan         ``database`` (file)         ``aggregates.sqlite`` (a copy of ``database`` plus the GAN
                                        particles: the GAN-expanded database), ``train/``, ``samples/``,
                                        ``validation/``
dem         ``database``                the pour run records ``pour-discs/``, ``pour-clumps/``
repose      ``database``                the repose run records (discs, clumps)
paving      ``database`` (the GAN-      the paving run records (SMA 11, AC 11) and their comparison
            expanded one)
==========  ==========================  ===================================================================
"""

from __future__ import annotations

import csv
import importlib.util
import io
import json
import sqlite3
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["images_stage", "database_stage", "gan_stage", "dem_stage", "repose_stage", "paving_stage"]


# --------------------------------------------------------------------------------------------------
# 1. images: the generated, labelled sample set and its analysis
# --------------------------------------------------------------------------------------------------
def images_stage(out: Path, seed: int, quick: bool) -> dict[str, Any]:
    """Generate the labelled sample set into ``out/"samples"`` and analyse it into ``out/"analysis"``.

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
    from pavedem.imaging import generate_samples, run_analysis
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

    def medians(key: str, group: Callable[[dict], str]) -> dict[str, float]:
        g: dict[str, list[float]] = {}
        for r in rows:
            g.setdefault(group(r), []).append(r[key])
        return {k: float(np.median(v)) for k, v in sorted(g.items())}

    def by_class(r: dict) -> str:
        return f"{r['mineral']} {r['size_class']} {r['abrasion']}"

    ious = [r["true_outline_iou"] for r in rows if r["true_outline_iou"] is not None]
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


# --------------------------------------------------------------------------------------------------
# 2. database: particles and clump templates, gallery, statistics
# --------------------------------------------------------------------------------------------------
def database_stage(out: Path, seed: int, quick: bool, analysis: Path) -> dict[str, Any]:
    """Import the analysis folder ``analysis`` into ``out/aggregates.sqlite`` (made anew) and summarise it.

    Writes, in ``out``: ``aggregates.sqlite``, ``template_gallery.png`` (outlines with their pebbles: 12
    particles drawn with ``seed``, bubble pack; in full mode also the EDT templates of the first six, for
    comparison), ``database_stats.csv`` (particle counts per mineral / size class / abrasion state with the mean
    of each index and the templates' fidelity), ``database_stats.json`` (:func:`pavedem.database.stats`) and
    ``manifest.json``.

    Parameters
    ----------
    out : Path
        Folder of this stage's results.
    analysis : Path
        Output folder of ``pavedem images analyze`` (the images stage's ``analysis``).
    seed : int
        Seed of the gallery's choice of particles.
    quick : bool
        Bubble-pack templates only (full mode also builds EDT templates).

    Returns
    -------
    dict
        ``n_particles``, ``n_templates``, ``import_s``, ``import_particles_per_s`` (templates included),
        ``coverage_min``, ``coverage_median``, ``outside_fraction_max``, ``pebbles_median`` (bubble pack and
        EDT together in full mode), and ``paths``: ``db``, ``gallery``, ``stats_table``, ``stats_json``,
        ``manifest``.
    """
    from pavedem.atomic import atomic_write_text
    from pavedem.database import get_particle, import_analysis, query, stats
    from pavedem.manifest import Timings, write_manifest
    from pavedem.shape.clump_plot import plot_templates
    from pavedem.shape.geometry import principal_frame

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    db = out / "aggregates.sqlite"
    for suffix in ("", "-wal", "-shm"):  # a database made anew, so that a rerun does not skip its images
        Path(f"{db}{suffix}").unlink(missing_ok=True)
    timings = Timings()
    methods = ["bubblepack"] if quick else ["bubblepack", "edt"]
    with timings("import"):
        report = import_analysis(db, analysis, templates=methods, progress=False, command="pavedem demo")

    with timings("gallery"):
        uuids = [r["uuid"] for r in query(db)]
        rng = np.random.default_rng(seed)
        chosen = [uuids[i] for i in sorted(rng.choice(len(uuids), size=min(12, len(uuids)), replace=False))]
        items = []
        for k, u in enumerate(chosen):
            rec = get_particle(db, u)
            local, _ = principal_frame(rec["contour"])
            label = " ".join(str(v) for v in (rec["mineral"], rec["size_class"], rec["abrasion"]) if v)
            for t in rec["templates"]:
                if t["method"] == "bubblepack" or k < 6:
                    caption = f"{label}\n{t['method']}: {t['n_pebbles']} pebbles, cov {t['coverage']:.3f}"
                    items.append((local, t["pebbles"], caption))
        gallery = plot_templates(items, out / "template_gallery.png", ncols=6)

    with timings("stats"):
        summary = stats(db)
        atomic_write_text(out / "database_stats.json", json.dumps(summary, indent=1) + "\n")
        stats_table = _stats_table(db, out / "database_stats.csv")

    result = {
        "n_particles": report.n_imported,
        "n_templates": report.n_templates,
        "import_s": report.seconds,
        "import_particles_per_s": report.n_imported / report.seconds if report.seconds > 0 else float("nan"),
        **report.fidelity,
        "paths": {
            "db": db,
            "gallery": gallery,
            "stats_table": stats_table,
            "stats_json": out / "database_stats.json",
            "manifest": out / "manifest.json",
        },
    }
    figures = {k: v for k, v in result.items() if k != "paths"}
    write_manifest(
        out,
        "pavedem demo (database stage)",
        seed,
        {"analysis_dir": str(analysis), "quick": quick, "methods": methods},
        timings,
        extra={"results": figures, "paths": {k: str(v) for k, v in result["paths"].items()}},
    )
    return result


#: Indices averaged in the statistics table (those the database holds, in this order).
STATS_INDICES = ("ga", "form2d", "aspect_ratio", "circularity", "sieve_size_mm")


def _size_key(size_class: object) -> tuple[float, str]:
    """Sort size classes such as ``"2-5.6"`` and ``"11.2-16"`` by their lower bound."""
    try:
        return float(str(size_class).split("-")[0]), str(size_class)
    except ValueError:
        return float("inf"), str(size_class)


def _stats_table(db: Path, path: Path) -> Path:
    """Per (mineral, size class, abrasion): particle count, index means and the bubble-pack templates' fidelity.

    Built from :func:`pavedem.database.export_csv` (one row per particle: labels, every index, the template's
    summary), so it shows exactly what the database export shows.
    """
    import tempfile

    from pavedem.atomic import atomic_write_text
    from pavedem.database import export_csv

    with tempfile.TemporaryDirectory(dir=path.parent, prefix=".stats-") as tmp:
        with open(export_csv(db, Path(tmp) / "particles.csv"), newline="", encoding="utf-8") as fh:
            particles = list(csv.DictReader(fh))
    columns = list(particles[0]) if particles else []
    wanted = [n for n in STATS_INDICES if n in columns]

    def num(v: str) -> float | None:
        return float(v) if v not in ("", None) else None

    groups: dict[tuple[str, str, str], list[dict[str, str]]] = {}
    for p in particles:
        groups.setdefault((p["mineral"], p["size_class"], p["abrasion"]), []).append(p)

    def mean(values: list[float | None]) -> float | None:
        v = [x for x in values if x is not None]
        return float(np.mean(v)) if v else None

    rows = []
    for (mineral, size_class, abrasion), ps in groups.items():
        cov = [num(p["template_coverage"]) for p in ps]
        out_frac = [x for x in (num(p["template_outside_fraction"]) for p in ps) if x is not None]
        covered = [x for x in cov if x is not None]
        rows.append(
            {
                "mineral": mineral,
                "size_class": size_class,
                "abrasion": abrasion,
                "n_particles": len(ps),
                **{n: mean([num(p[n]) for p in ps]) for n in wanted},
                "pebbles_mean": mean([num(p["template_n_pebbles"]) for p in ps]),
                "coverage_min": min(covered) if covered else None,
                "coverage_mean": mean(cov),
                "outside_fraction_max": max(out_frac) if out_frac else None,
            }
        )
    rows.sort(key=lambda r: (r["mineral"], _size_key(r["size_class"]), r["abrasion"] != "before", r["abrasion"]))
    cols = ["mineral", "size_class", "abrasion", "n_particles", *wanted, "pebbles_mean", "coverage_min",
            "coverage_mean", "outside_fraction_max"]  # fmt: skip
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r[c] is None else (f"{r[c]:.6g}" if isinstance(r[c], float) else r[c]) for c in cols])
    atomic_write_text(path, buf.getvalue())
    return path


# --------------------------------------------------------------------------------------------------
# 3. gan: a short training on a copy of the database, samples into the copy, validation
# --------------------------------------------------------------------------------------------------
def gan_stage(out: Path, seed: int, quick: bool, database: Path) -> dict[str, Any]:
    """Copy ``database`` to ``out/aggregates.sqlite``, train briefly on it, add generated particles, validate.

    The copy with its GAN particles (``source = "gan"``) is the *GAN-expanded database*; ``database`` itself is
    only read. The training is **short on purpose** (quick: 100 steps at 32 x 32 px with a raised learning rate
    of 1e-3, about half a minute; full: 350 steps of the default 64 x 64 px configuration): it shows the
    machinery end to end, and its validation figures are those of an under-trained model. ``pavedem gan
    train`` with its defaults (750 steps) is the real training.

    Writes, in ``out``: ``aggregates.sqlite``, ``train/`` (checkpoints, ``model.pt``, ``losses.csv``,
    ``losses.png``, manifest), ``samples/`` (the sampled images, their analysis folder, manifest),
    ``validation/`` (``report.json``, ``cdf_*.png``, ``tsne.png``, ``samples.png``, ``losses_*.png``,
    manifest) and ``manifest.json``.

    Returns
    -------
    dict
        ``model`` (path), ``model_id``, ``steps``, ``train_s``, ``critic_images_per_s``, ``sampled``
        (particles added), ``sample_labels``, ``acceptance`` (share of generated images passing the quality
        filter), ``report`` (path), ``passed``, ``classifier_ratio``, ``ga_ks_max_ratio`` (largest per-class
        GA KS over its 2x real-vs-real allowance, <= 1 passes), ``abrasion_effect`` (generated GA after <
        before in every size class), ``paths`` (``db``: the GAN-expanded database, ``model``, ``report``,
        ``manifest``); or ``{"skipped": reason}`` without PyTorch.
    """
    if importlib.util.find_spec("torch") is None:
        return {"skipped": "PyTorch is not installed (pip install 'pavedem[gan]')"}
    from pavedem.gan.sample import GanModel, sample_to_database
    from pavedem.gan.train import run_training
    from pavedem.gan.validate import validate
    from pavedem.manifest import Timings, write_manifest

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    db = out / "aggregates.sqlite"
    timings = Timings()
    with timings("copy"):
        copy_database(database, db)
    if quick:
        cfg: dict[str, Any] = dict(size=32, dim=16, batch=32, steps=100, lr=1e-3, checkpoint_every=100)
        n_sample, n_per_class, clf_steps = 16, 16, 100
    else:
        cfg = dict(steps=350, checkpoint_every=175)
        n_sample, n_per_class, clf_steps = 100, 100, 600
    with timings("train"):
        fig = run_training(db, out / "train", seed=seed, progress=False, db=db, **cfg)
    model = Path(fig["model_path"])
    vocab = GanModel.load(model).vocab
    labels = {"size_class": vocab["size_class"][-1], "abrasion": vocab["abrasion"][-1]}  # largest, after abrasion
    with timings("sample"):
        s = sample_to_database(model, db, out / "samples", n_sample, labels, seed=seed)
    with timings("validate"):
        rep = validate([model], db, out / "validation", n_per_class=n_per_class, seed=seed, classifier_steps=clf_steps)
    m = rep["models"][fig["model"]]
    ratios = [v["ga"]["ks"] / (2.0 * v["ga"]["ks_ref"]) for v in m["per_class"].values() if v["ga"]["ks_ref"]]
    result: dict[str, Any] = {
        "model": str(model),
        "model_id": fig["model_id"],
        "steps": fig["steps"],
        "train_s": fig["train_s"],
        "critic_images_per_s": fig["critic_images_per_s"],
        "sampled": s["imported"],
        "sample_labels": labels,
        "acceptance": s["acceptance"],
        "report": str(out / "validation" / "report.json"),
        "passed": rep["pass"]["passed"],
        "classifier_ratio": rep["pass"]["classifier_ratio"],
        "ga_ks_max_ratio": max(ratios) if ratios else None,
        "abrasion_effect": rep["pass"]["abrasion_effect_ok"],
        "note": "short demo training: figures of an under-trained model (see pavedem.demo.stages.gan_stage)",
    }
    write_manifest(out, "pavedem demo (gan stage)", seed, {"quick": quick, "db": str(database), **cfg}, timings,
                   extra={"figures": result})  # fmt: skip
    result["paths"] = {"db": db, "model": model, "report": out / "validation" / "report.json",
                       "manifest": out / "manifest.json"}  # fmt: skip
    return result


def copy_database(src: Path, dst: Path) -> Path:
    """A consistent copy of the SQLite database ``src`` at ``dst`` (SQLite's online backup; ``src`` is only read)."""
    src, dst = Path(src), Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    for suffix in ("", "-wal", "-shm"):
        Path(f"{dst}{suffix}").unlink(missing_ok=True)
    source = sqlite3.connect(f"{src.resolve().as_uri()}?mode=ro", uri=True)
    try:
        target = sqlite3.connect(dst)
        try:
            source.backup(target)
        finally:
            target.close()
    finally:
        source.close()
    return dst


# --------------------------------------------------------------------------------------------------
# 4.-6. the scenario stages
# --------------------------------------------------------------------------------------------------
def _scenario(name: str, out: Path, overrides: list[str], record_name: str):
    """Run a shipped scenario with overrides into ``out/record_name``; returns its run record."""
    from pavedem.scenarios import load_scenario, run, shipped

    return run(load_scenario(shipped(name), overrides=overrides), out=out, progress=False, record_name=record_name)


def _toml_string(path: Path) -> str:
    """``path`` as a TOML literal string for a ``--set`` override."""
    text = str(path)
    if "'" in text or "\n" in text:
        return json.dumps(text)  # a basic string (JSON escapes are TOML escapes)
    return f"'{text}'"


DEM_FIGURES = ("bodies", "elements", "steps", "solid_fraction", "coordination_number", "load_over_weight",
               "element_steps_per_s")  # fmt: skip


def dem_stage(out: Path, seed: int, quick: bool, database: Path) -> dict[str, Any]:
    """The pour scenarios (``pour-discs``, ``pour-clumps``): discs, and clumps from ``database``, of the same sizes.

    Returns the figures per kind (``discs``, ``clumps``: :data:`DEM_FIGURES` and the ``record`` path).
    """
    count = 150 if quick else 600
    figures: dict[str, Any] = {}
    for kind in ("discs", "clumps"):
        over = [f"seed={seed}", f"stages[0].count={count}"]
        if kind == "clumps":
            over.append(f"particles.database={_toml_string(database)}")
        rec = _scenario(f"pour-{kind}", out, over, f"pour-{kind}")
        figures[kind] = {k: rec.figures.get(k) for k in DEM_FIGURES}
        figures[kind]["record"] = str(rec.path)
    return figures


def repose_stage(out: Path, seed: int, quick: bool, database: Path) -> dict[str, Any]:
    """The repose-angle test (:func:`pavedem.scenarios.repose.demo_stage`): discs with rolling resistance, and
    clumps from ``database``; adds a ``line`` for the terminal."""
    from pavedem.scenarios.repose import demo_stage

    figures = demo_stage(out, seed, quick, database=database)
    figures["line"] = "  ".join(
        f"{k}: {v['angle_deg']:.1f} deg ({v['particles']} particles)"
        for k, v in figures.items()
        if isinstance(v, dict) and "angle_deg" in v
    )
    return figures


def paving_stage(out: Path, seed: int, quick: bool, database: Path) -> dict[str, Any]:
    """SMA 11 and AC 11 paver passes with clumps from ``database`` (the GAN-expanded one), and their comparison
    (:func:`pavedem.scenarios.paving.demo_stage`; ``quick`` shortens both passes); adds the ``database`` read."""
    from pavedem.scenarios.paving import demo_stage

    figures = demo_stage(out, seed, quick, database=database)
    figures["database"] = str(database)
    return figures
