"""The ``pavedem`` command line (typer).

Each pipeline stage owns its sub-command group in ``pavedem/<stage>/cli.py``; this module only
assembles them. Heavy imports happen inside the commands, so ``pavedem --help`` stays fast.
"""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path
from typing import Optional

import typer

from pavedem import __version__

app = typer.Typer(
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


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"pavedem {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Optional[bool] = typer.Option(
        None, "--version", callback=_version_callback, is_eager=True, help="Show the version and exit."
    ),
) -> None:
    """pavedem command line."""


@app.command()
def demo(
    out: Path = typer.Option(Path("results"), "--out", "-o", help="Folder for everything the demo writes."),
    seed: int = typer.Option(20240601, help="Seed for every random choice of the demo."),
    quick: bool = typer.Option(False, help="A smaller, faster run (used by the tests)."),
) -> None:
    """Run the whole pipeline on the embedded default data and write RESULTS."""
    from pavedem.demo import run_demo

    run_demo(out, seed=seed, quick=quick)


if __name__ == "__main__":  # pragma: no cover
    app()
