"""The ``pavedem`` command line (typer).

Each pipeline stage owns its sub-command group in ``pavedem/<stage>/cli.py``; this module only
assembles them. Heavy imports happen inside the commands, so ``pavedem --help`` stays fast.

Errors follow one policy (:mod:`pavedem.errors`, ``docs/reliability.md``): ``app`` is a
:class:`pavedem.errors.PolicyGroup`, so every command added to it -- with ``@app.command()`` or
``app.add_typer`` -- prints an expected failure as one line ``pavedem: error: ...`` and exits 2 (usage or
bad input) or 1 (runtime failure), without a traceback unless ``pavedem --debug``. Commands only raise:
a :class:`pavedem.errors.PavedemError` (or the library's own error types) for an expected failure.
"""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path

import typer

from pavedem import __version__
from pavedem.errors import policy_typer

app = policy_typer(
    name="pavedem",
    help="Aggregate images -> shape indices -> DEM templates -> database -> GAN -> 2D DEM scenarios.",
    no_args_is_help=True,
    add_completion=False,
)

# (command group, module, attribute): each module defines a typer.Typer for its stage.
_GROUPS = [
    ("images", "pavedem.imaging.cli", "images_app"),
    ("samples", "pavedem.imaging.cli", "samples_app"),
    ("db", "pavedem.database.cli", "db_app"),
    ("gan", "pavedem.gan.cli", "gan_app"),
]

for _name, _module, _attr in _GROUPS:
    if importlib.util.find_spec(_module) is None:  # stage not built yet
        continue
    app.add_typer(getattr(importlib.import_module(_module), _attr), name=_name)

# (command, module, function): single commands of the scenario stage and the report.
_COMMANDS = [
    ("run", "pavedem.scenarios.cli", "run_command"),
    ("sweep", "pavedem.scenarios.sweeps", "sweep_command"),
    ("calibrate", "pavedem.scenarios.repose", "calibrate_command"),
    ("compare", "pavedem.scenarios.compare", "compare_command"),
    ("report", "pavedem.report", "report_command"),
]

for _name, _module, _attr in _COMMANDS:
    if importlib.util.find_spec(_module) is None:
        continue
    _fn = getattr(importlib.import_module(_module), _attr, None)
    if _fn is not None:
        app.command(_name)(_fn)


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"pavedem {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool | None = typer.Option(
        None, "--version", callback=_version_callback, is_eager=True, help="Show the version and exit."
    ),
    debug: bool = typer.Option(
        False, "--debug", help="Show the full traceback of a failure (also: PAVEDEM_DEBUG=1).", show_default=False
    ),
) -> None:
    """pavedem command line."""


@app.command()
def demo(
    out: Path = typer.Option(Path("results"), "--out", "-o", help="Folder for everything the demo writes."),
    seed: int = typer.Option(20240601, min=0, help="Seed for every random choice of the demo (>= 0)."),
    quick: bool = typer.Option(False, help="A smaller, faster run (used by the tests)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace the results of an earlier demo in OUT."),
) -> None:
    """Run the whole pipeline on the embedded default data and write RESULTS.

    OUT is written atomically (a staging folder renamed at the end): an interrupted or failed run leaves it as
    it was, and an earlier results folder is replaced only with --overwrite.
    """
    from pavedem.demo import run_demo

    run_demo(out, seed=seed, quick=quick, overwrite=overwrite)


if __name__ == "__main__":  # pragma: no cover
    app()
