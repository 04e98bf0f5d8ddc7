"""``pavedem demo``: every stage of the pipeline, in order, on the embedded default data.

1. images: a labelled, generated sample set of aggregate silhouettes -> contours and shape indices
2. database: every particle with its clump template into an SQLite database, with a gallery and statistics
3. gan: a short (documented as short) ACWGAN-gp training on a copy of the database, its samples added to the
   copy (the GAN-expanded database), validation
4. dem: the shipped pour scenarios, discs and real-shape clumps drawn from the demo's database
5. repose: the hollow-cylinder repose-angle test, discs with rolling resistance and clumps, one size
6. paving: paver pre-compaction of SMA 11 and AC 11 layers of clumps from the GAN-expanded database
7. report: one self-contained HTML page of every stage (``report.html``)

Inputs
------
The stages are the functions of :mod:`pavedem.demo.stages`; each reads only the inputs it is given
(:data:`NEEDS`): the database stage an analysis folder, the gan, dem and repose stages a database, the paving
stage the GAN-expanded database. In a run of several stages an input comes from the stage that makes it
(:data:`MAKES`); a stage run without that stage must be given it (``run_demo(..., stages=("dem",),
database=...)``), else the run is refused before any work, naming the stage and the input. When the gan stage
is skipped (no PyTorch), the paving stage takes the database stage's database and says so.

Outputs
-------
The run is built in a staging folder beside ``out`` and renamed to ``out`` at the end
(:func:`pavedem.staging.staged_output`): an existing results folder is replaced only with ``overwrite``, and a
failure or an interrupt (Ctrl-C) leaves ``out`` exactly as it was, so a results folder never mixes two runs.
Each stage writes into its own folder ``<n>_<stage>``; the scenario stages write ordinary run records (see
:mod:`pavedem.scenarios.runner`). ``out/manifest.json`` records version, seed, configuration hash, timings
and each stage's figures, with paths relative to ``out``; ``out/summary.txt`` the same for people. The
manifests the stages write themselves name their inputs by the paths they had when they were read (inside
the staging folder, whose name ``out/manifest.json`` gives as ``staged_in``).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from pavedem.demo import stages as _stages

__all__ = ["STAGES", "NEEDS", "MAKES", "run_demo"]

STAGES = ("images", "database", "gan", "dem", "repose", "paving", "report")
#: The inputs of each stage (keyword arguments of its function in :mod:`pavedem.demo.stages`, and of
#: :func:`run_demo`), by the name :func:`run_demo` knows them.
NEEDS: dict[str, tuple[str, ...]] = {
    "images": (),
    "database": ("analysis",),
    "gan": ("database",),
    "dem": ("database",),
    "repose": ("database",),
    "paving": ("expanded_database",),
    "report": (),
}
#: What a stage makes for the later ones: input name -> key of the stage's ``paths``.
MAKES: dict[str, dict[str, str]] = {
    "images": {"analysis": "analysis"},
    "database": {"database": "db"},
    "gan": {"expanded_database": "db"},
}
#: The keyword each stage function takes an input by.
_ARGUMENT = {"analysis": "analysis", "database": "database", "expanded_database": "database"}
_KIND = {"analysis": "folder", "database": "file", "expanded_database": "file"}
_DESCRIPTION = {
    "analysis": "an analysis folder (pavedem images analyze)",
    "database": "an aggregate database",
    "expanded_database": "the GAN-expanded aggregate database",
}
_TEXT = {
    "images": "generating and analysing the labelled sample set",
    "database": "importing particles and building clump templates",
    "gan": "short ACWGAN-gp training, sampling into a copy of the database, validation",
    "dem": "pouring discs and database clumps into a box (scenario runner)",
    "repose": "repose-angle test, discs with rolling resistance and clumps",
    "paving": "paver pre-compaction of SMA 11 and AC 11 (clumps from the GAN-expanded database)",
    "report": "writing the HTML report",
}


def _say(msg: str) -> None:
    print(msg, flush=True)


def _f(value: Any, spec: str = ".2f") -> str:
    return format(value, spec) if isinstance(value, (int, float)) and not isinstance(value, bool) else "n/a"


def _line(name: str, r: Mapping[str, Any]) -> str:
    """The terminal line of a stage's figures."""
    if r.get("line"):
        return str(r["line"])
    if r.get("skipped"):
        return f"skipped: {r['skipped']}"
    if name == "images":
        return (f"{r['particles_analysed']} particles analysed, median IoU vs true outline "
                f"{_f(r.get('median_true_outline_iou'), '.3f')}")  # fmt: skip
    if name == "database":
        return f"{r['n_templates']} clump templates (median coverage {_f(r.get('coverage_median'), '.3f')})"
    if name == "gan":
        verdict = "passed" if r.get("passed") else "not passed"
        return (f"{r['sampled']} GAN particles added to the expanded database; pass marks {verdict}: classifier "
                f"ratio {_f(r.get('classifier_ratio'))} (>= 0.8), GA KS ratio {_f(r.get('ga_ks_max_ratio'))} "
                f"(<= 1), abrasion effect {r.get('abrasion_effect')} (short training)")  # fmt: skip
    if name == "dem":
        return "  ".join(
            f"{k}: {v['bodies']} bodies, solid fraction {_f(v.get('solid_fraction'), '.3f')}"
            for k, v in r.items()
            if isinstance(v, dict) and "bodies" in v
        )
    return str(r.get("html", "")) if name == "report" else ""


def _report_stage(out: Path, seed: int, quick: bool) -> dict[str, Any]:
    from pavedem.report import write_report

    return {"html": write_report(out)}


_FUNCTIONS: dict[str, Callable[..., dict[str, Any]]] = {
    "images": _stages.images_stage,
    "database": _stages.database_stage,
    "gan": _stages.gan_stage,
    "dem": _stages.dem_stage,
    "repose": _stages.repose_stage,
    "paving": _stages.paving_stage,
    "report": _report_stage,
}


def folder_of(stage: str) -> str:
    """The folder of ``stage`` in a results folder (``"1_images"`` ...); the report goes to the top."""
    return "." if stage == "report" else f"{STAGES.index(stage) + 1}_{stage}"


def plan(stages: tuple[str, ...] | list[str] | None, given: Mapping[str, Path]) -> tuple[str, ...]:
    """The stages to run, in pipeline order, after checking that each has its inputs.

    Raises
    ------
    pavedem.errors.BadInputError
        An unknown stage, a stage whose input neither an earlier stage of the run makes nor ``given`` holds,
        a given input that does not exist or is of the wrong kind, or a report with nothing to report.
    """
    from pavedem.errors import BadInputError

    wanted = list(STAGES if stages is None else (stages,) if isinstance(stages, str) else stages)
    unknown = [s for s in wanted if s not in STAGES]
    if unknown or not wanted:
        raise BadInputError(f"unknown stage(s) {unknown}" if unknown else "no stage given", "stages",
                            f"choose from {', '.join(STAGES)}")  # fmt: skip
    ordered = tuple(s for s in STAGES if s in wanted)
    if ordered == ("report",):
        raise BadInputError("the report stage alone has nothing to report", "stages",
                            "run it with other stages, or run `pavedem report DIR` on a results folder")  # fmt: skip
    for name, path in given.items():
        if name not in _KIND:
            raise BadInputError(f"unknown input {name!r}", name, f"give one of {', '.join(_KIND)}")
        path = Path(path)
        ok = path.is_dir() if _KIND[name] == "folder" else path.is_file()
        if not ok:
            what = "does not exist" if not path.exists() else f"is not a {_KIND[name]}"
            raise BadInputError(what, f"{name} {path}", f"give {_DESCRIPTION[name]}")
    made: set[str] = set()
    for s in ordered:
        for need in NEEDS[s]:
            if need not in made and need not in given:
                maker = next(m for m, products in MAKES.items() if need in products)
                raise BadInputError(
                    f"the {s} stage needs {_DESCRIPTION[need]}, which the {maker} stage makes", "stages",
                    f"run the {maker} stage too, or give {need}=PATH",
                )  # fmt: skip
        made.update(MAKES.get(s, {}))
    return ordered


def _relative(value: Any, base: Path) -> Any:
    """``value`` with every path inside ``base`` (a ``Path`` or a string) made relative to it (POSIX form)."""
    if isinstance(value, Mapping):
        return {k: _relative(v, base) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_relative(v, base) for v in value]
    if isinstance(value, (str, Path)):
        text = str(value)
        prefix = str(base) + os.sep
        if text == str(base):
            return "."
        if text.startswith(prefix):
            return Path(text[len(prefix) :]).as_posix()
        return str(value) if isinstance(value, Path) else value
    return value


def _summary(results: Mapping[str, Mapping[str, Any]], seconds: Mapping[str, float], seed: int, quick: bool) -> str:
    lines = [f"pavedem demo (seed {seed}{', quick' if quick else ''})", ""]
    for name, figures in results.items():
        lines.append(f"[{name}]  {seconds.get(name, 0.0):.1f} s")
        for k, v in figures.items():
            if k == "paths":
                continue
            if isinstance(v, Mapping):
                lines.append(f"  {k}: " + ", ".join(f"{a}={b}" for a, b in v.items() if not isinstance(b, Mapping)))
            else:
                lines.append(f"  {k}: {v}")
        for k, v in (figures.get("paths") or {}).items():
            lines.append(f"  -> {k}: {v}")
        lines.append("")
    return "\n".join(lines)


def run_demo(
    out: Path,
    seed: int = 20240601,
    quick: bool = False,
    stages: tuple[str, ...] | list[str] | None = None,
    *,
    overwrite: bool = False,
    analysis: Path | None = None,
    database: Path | None = None,
    expanded_database: Path | None = None,
) -> dict[str, dict[str, Any]]:
    """Run the demo into ``out`` (see the module notes); returns the per-stage figures.

    Parameters
    ----------
    out : Path
        The results folder (made; an earlier results folder is replaced only with ``overwrite``).
    seed : int
        Seed of every random choice (>= 0).
    quick : bool
        The smaller, faster run of the tests (fewer particles, shorter training, shortened paver passes).
    stages : sequence of str, optional
        Stages to run (any of :data:`STAGES`; default all), always in pipeline order.
    overwrite : bool
        Replace an earlier results folder at ``out``.
    analysis, database, expanded_database : Path, optional
        Inputs of stages whose maker is not among ``stages`` (:data:`NEEDS`); only read. An input made by a
        stage of the run is taken from it, not from these.

    Returns
    -------
    dict
        Stage name -> its figures, as in ``out/manifest.json`` (paths relative to ``out``).

    Raises
    ------
    pavedem.errors.BadInputError
        Before any work: a bad seed or stage list, a missing input, an unusable ``out`` or an earlier results
        folder there without ``overwrite`` (``OutputExistsError``).
    """
    from pavedem.atomic import atomic_write_text
    from pavedem.errors import BadInputError
    from pavedem.manifest import Timings, write_manifest
    from pavedem.staging import check_output_dir, staged_output

    out = Path(out)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise BadInputError(f"must be a whole number >= 0; got {seed!r}", "--seed")
    given = {
        k: Path(v).resolve()
        for k, v in (("analysis", analysis), ("database", database), ("expanded_database", expanded_database))
        if v is not None
    }
    wanted = plan(stages, given)
    check_output_dir(out, overwrite=overwrite, option="--out")
    timings = Timings()
    results: dict[str, dict[str, Any]] = {}
    config = {"quick": quick, "stages": list(wanted), "inputs": {k: str(v) for k, v in given.items()}}

    with staged_output(out, overwrite=overwrite, option="--out") as staging:
        root = staging.resolve()

        def write_record() -> None:
            rel = {k: _relative(v, root) for k, v in results.items()}
            extra = {"stages": rel, "staged_in": root.name}
            write_manifest(root, "pavedem demo", seed, config, timings, extra=extra)
            atomic_write_text(root / "summary.txt", _summary(rel, timings.seconds, seed, quick))

        available: dict[str, Path] = dict(given)
        for i, name in enumerate(wanted, start=1):
            _say(f"[{i}/{len(wanted)}] {name}: {_TEXT[name]} ...")
            kwargs, note = {}, None
            for need in NEEDS[name]:
                path = available.get(need)
                if path is None and need == "expanded_database":  # the gan stage was skipped
                    path = available["database"]
                    note = "the gan stage was skipped: clumps from the database stage's database, not expanded"
                kwargs[_ARGUMENT[need]] = path
            if name == "report":
                write_record()  # the page shows the run's manifest and summary
            with timings(name):
                results[name] = _FUNCTIONS[name](root / folder_of(name), seed, quick, **kwargs)
            if note is not None:
                results[name]["database_note"] = note
            for product, key in MAKES.get(name, {}).items():
                made = (results[name].get("paths") or {}).get(key)
                if made is not None:
                    available[product] = Path(made)
            _say(f"      {_line(name, _relative(results[name], root))}")
        write_record()
    relative = {k: _relative(v, root) for k, v in results.items()}
    _say(
        f"done in {sum(timings.seconds.values()):.0f} s: see {out / 'summary.txt'}"
        + (f" and {out / relative['report']['html']}" if "report" in relative else "")
    )
    return relative
