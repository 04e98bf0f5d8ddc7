"""The database stage of ``pavedem demo``: the analysed sample set -> database, gallery, stats table."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["demo_stage"]


def demo_stage(out: Path, analysis_dir: Path, seed: int, quick: bool) -> dict[str, Any]:
    """Import an analysis folder into ``out/aggregates.sqlite`` and summarise it.

    Writes, in ``out``: ``aggregates.sqlite`` (recreated), ``template_gallery.png`` (outlines with
    their pebbles: 12 particles drawn with ``seed``, bubble pack; in full mode also the EDT templates
    of the first six, for comparison), ``database_stats.csv`` (particle counts per mineral / size class /
    abrasion state with the mean of each index and the templates' fidelity), ``database_stats.json``
    (:func:`pavedem.database.stats`) and ``manifest.json``.

    Parameters
    ----------
    out : Path
        Folder of this stage's results.
    analysis_dir : Path
        Output of ``pavedem images analyze`` (the demo's imaging stage).
    seed : int
        Seed of the gallery's choice of particles.
    quick : bool
        Bubble-pack templates only (full mode also builds EDT templates).

    Returns
    -------
    dict
        ``n_particles``, ``n_templates``, ``import_s``, ``import_particles_per_s`` (templates included), ``coverage_min``,
        ``coverage_median``, ``outside_fraction_max``, ``pebbles_median`` (bubble pack and EDT together
        in full mode), and ``paths``: ``db``, ``gallery``, ``stats_table``, ``stats_json``, ``manifest``.
    """
    from pavedem.database.read import get_particle, query, stats
    from pavedem.database.store import import_analysis
    from pavedem.manifest import Timings, atomic_write_text, write_manifest
    from pavedem.shape.clump import principal_frame
    from pavedem.shape.clump_plot import plot_templates

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    db = out / "aggregates.sqlite"
    for suffix in ("", "-wal", "-shm"):
        Path(f"{db}{suffix}").unlink(missing_ok=True)
    timings = Timings()
    methods = ["bubblepack"] if quick else ["bubblepack", "edt"]
    with timings("import"):
        report = import_analysis(db, analysis_dir, templates=methods, progress=False, command="pavedem demo")

    with timings("gallery"):
        uuids = [r["uuid"] for r in query(db)]
        rng = np.random.default_rng(seed)
        chosen = [uuids[i] for i in sorted(rng.choice(len(uuids), size=min(12, len(uuids)), replace=False))]
        items = []
        for k, u in enumerate(chosen):
            rec = get_particle(db, u)
            local, _ = principal_frame(rec["contour"])
            for t in rec["templates"]:
                if t["method"] == "bubblepack" or k < 6:
                    label = " ".join(str(v) for v in (rec["mineral"], rec["size_class"], rec["abrasion"]) if v)
                    items.append(
                        (
                            local,
                            t["pebbles"],
                            f"{label}\n{t['method']}: {t['n_pebbles']} pebbles, cov {t['coverage']:.3f}",
                        )
                    )
        gallery = plot_templates(items, out / "template_gallery.png", ncols=6)

    with timings("stats"):
        summary = stats(db)
        atomic_write_text(out / "database_stats.json", json.dumps(summary, indent=1) + "\n")
        stats_table = _stats_table(db, out / "database_stats.csv")

    n_tpl = report.n_templates
    result = {
        "n_particles": report.n_imported,
        "n_templates": n_tpl,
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
        {"analysis_dir": str(analysis_dir), "quick": quick, "methods": methods},
        timings,
        extra={"results": figures, "paths": {k: str(v) for k, v in result["paths"].items()}},
    )
    return result


def _size_key(size_class: str | None) -> tuple[float, str]:
    """Sort size classes such as ``"2-5.6"`` and ``"11.2-16"`` by their lower bound."""
    try:
        return float(str(size_class).split("-")[0]), str(size_class)
    except ValueError:
        return float("inf"), str(size_class)


def _stats_table(db: Path, path: Path) -> Path:
    """Per (mineral, size class, abrasion): particle count, index means and template fidelity."""
    from pavedem.database.schema import connect
    from pavedem.manifest import atomic_write_text

    con = connect(db, migrate=False)
    try:
        names = [r[0] for r in con.execute("SELECT DISTINCT name FROM indices ORDER BY name")]
        wanted = [n for n in ("ga", "form2d", "aspect_ratio", "circularity", "sieve_size_mm") if n in names] or names[
            :4
        ]
        means = ", ".join(
            f"(SELECT avg(x.value) FROM indices x JOIN particles q ON q.id = x.particle WHERE x.name = '{n}' "
            f'AND q.mineral IS p.mineral AND q.size_class IS p.size_class AND q.abrasion IS p.abrasion) AS "{n}"'
            for n in wanted
        )
        rows = con.execute(
            f"SELECT p.mineral, p.size_class, p.abrasion, count(DISTINCT p.id) AS n_particles, "
            f"{means + ',' if means else ''} avg(t.n_pebbles) AS pebbles_mean, min(t.coverage) AS coverage_min, "
            "avg(t.coverage) AS coverage_mean, max(t.outside_fraction) AS outside_fraction_max "
            "FROM particles p LEFT JOIN templates t ON t.particle = p.id AND t.method = 'bubblepack' "
            "GROUP BY p.mineral, p.size_class, p.abrasion"
        ).fetchall()
        rows.sort(
            key=lambda r: (str(r["mineral"]), _size_key(r["size_class"]), r["abrasion"] != "before", str(r["abrasion"]))
        )
    finally:
        con.close()
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = [
        "mineral",
        "size_class",
        "abrasion",
        "n_particles",
        *wanted,
        "pebbles_mean",
        "coverage_min",
        "coverage_mean",
        "outside_fraction_max",
    ]
    w.writerow(cols)
    for r in rows:
        w.writerow(["" if r[c] is None else (f"{r[c]:.6g}" if isinstance(r[c], float) else r[c]) for c in cols])
    atomic_write_text(path, buf.getvalue())
    return path
