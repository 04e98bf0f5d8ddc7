"""pavedem.database: the DEM aggregate database (one SQLite file) and its clump templates.

Python API (every function takes the database file first):

Writing
    :func:`init_db` (create / migrate), :func:`import_analysis` (an ``pavedem images analyze`` folder,
    with clump templates, in one transaction), :func:`register_model` (a generative model, before
    importing its particles with ``source_override="gan", model_id=...``), :func:`import_json`.
Reading
    :func:`query`, :func:`get_particle`, :func:`stats`, :func:`check_db`, :func:`draw_templates`
    (seeded templates scaled to a gradation, SI units).
Exporting
    :func:`export` / :func:`export_json`, :func:`export_csv`, :func:`export_pfc2d`, :func:`export_yade`,
    :func:`export_gallery` (PNG).

Stored lengths are millimetres; :func:`draw_templates` returns metres. The submodules load lazily, so
importing this package (and the CLI) stays fast.

Examples
--------
Generated particles of a GAN (analyse its images with ``pavedem images analyze`` first)::

    from pavedem.database import import_analysis, register_model

    mid = register_model(
        "aggregates.sqlite",
        "acwgan-gp-64",
        "aggregates.sqlite, source=generated",
        {"latent_dim": 128, "epochs": 200},
        checkpoint_sha256,
    )
    report = import_analysis("aggregates.sqlite", "gan_analysis/", source_override="gan", model_id=mid)

Training silhouettes, by label (outlines in mm)::

    rows = query("aggregates.sqlite", where={"source": ["real", "generated"]}, contours=True)

Clumps for a scenario, one per drawn sieve size (SI units)::

    clumps = draw_templates("aggregates.sqlite", sizes_mm, seed=1, where={"mineral": "basalt"})
    mass = clumps[0].mass(density=2700.0, thickness=1.0)
"""

from __future__ import annotations

from pavedem._lazy import attach

_API = {
    "APPLICATION_ID": "schema",
    "SCHEMA_VERSION": "schema",
    "DatabaseError": "schema",
    "DuplicateImageError": "schema",
    "connect": "schema",
    "init_db": "schema",
    "ImportReport": "store",
    "import_analysis": "store",
    "read_analysis": "store",
    "register_model": "store",
    "CheckReport": "read",
    "DrawnClump": "read",
    "check_db": "read",
    "draw_templates": "read",
    "get_particle": "read",
    "query": "read",
    "stats": "read",
    "EXPORT_FORMATS": "exchange",
    "export": "exchange",
    "export_csv": "exchange",
    "export_json": "exchange",
    "export_gallery": "exchange",
    "export_pfc2d": "exchange",
    "export_yade": "exchange",
    "import_json": "exchange",
}

__all__ = sorted(_API)


__getattr__, __dir__ = attach(__name__, _API, __all__)
