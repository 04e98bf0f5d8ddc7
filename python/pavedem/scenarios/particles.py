"""The scenario's ``[particles]`` table turned into bodies: gradation, sizes, templates, placement.

This module only joins the scenario data to :mod:`pavedem.scenarios.gradation` and
:mod:`pavedem.scenarios.generate`, which do the work.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from pavedem.scenarios.registry import Problem

if TYPE_CHECKING:  # pragma: no cover
    from pavedem.scenarios.schema import ParticlesConfig, Scenario


def gradation_of(scenario: Scenario):
    """The resolved :class:`~pavedem.scenarios.gradation.Gradation` of ``[particles]``."""
    from pavedem.scenarios.gradation import resolve_gradation

    p = scenario.particles
    assert p is not None
    value: Any = p.gradation if isinstance(p.gradation, str) else p.gradation.model_dump()
    return resolve_gradation(value, scenario.base_dir)


def largest_size_m(scenario: Scenario) -> float | None:
    """The largest particle size [m] of the scenario's gradation (None when there is none or it does not resolve:
    :func:`particle_problems` reports that)."""
    if scenario.particles is None:
        return None
    try:
        return max(gradation_of(scenario).sieves_mm) * 1e-3
    except (ValueError, OSError):
        return None


def database_path(scenario: Scenario) -> Path | None:
    """The database file of ``[particles]`` (building the built-in sample database on first use)."""
    p = scenario.particles
    if p is None or p.kind != "clumps":
        return None
    if p.database == "sample":
        from pavedem.scenarios.generate import sample_database

        return sample_database()
    return scenario.resolve_path(p.database)


def particle_problems(scenario: Scenario) -> list[Problem]:
    """Problems of ``[particles]``: a gradation that does not resolve, a database that cannot serve it."""
    p: ParticlesConfig = scenario.particles  # type: ignore[assignment]
    try:
        gradation = gradation_of(scenario)
    except (ValueError, OSError) as exc:
        return [Problem("gradation", p.gradation if isinstance(p.gradation, str) else "{inline}", str(exc))]
    problems = []
    top = max(gradation.sieves_mm)
    if p.cutoff_mm >= top:
        problems.append(Problem("cutoff_mm", p.cutoff_mm, f"expected below the largest sieve {top} mm"))
    if p.kind == "clumps" and not problems:
        from pavedem.scenarios.generate import check_database, sample_database

        if p.database != "sample":
            db = scenario.resolve_path(p.database)
            if not db.is_file():
                return [
                    Problem(
                        "database",
                        p.database,
                        f"no such file {db}; give an aggregate database (pavedem db import) or 'sample'",
                    )
                ]
        else:
            db = sample_database()
        for msg in check_database(
            db,
            gradation=gradation,
            cutoff_mm=p.cutoff_mm,
            where=p.where or None,
            method=p.method,
            class_match=p.class_match,
        ):
            problems.append(Problem("database", p.database, msg))
    return problems
