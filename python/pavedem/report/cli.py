"""The typer command ``pavedem report DIR [--out FILE]`` (mounted on the ``pavedem`` app by ``pavedem.cli``)."""

from __future__ import annotations

from pathlib import Path

import typer

from pavedem.report import REPORT_NAME, write_report

__all__ = ["report_command"]


def report_command(
    folder: Path = typer.Argument(
        ...,
        help="Results folder: what `pavedem demo --out` (or `pavedem run --out`) wrote.",
        show_default=False,
        metavar="DIR",
    ),
    out: Path | None = typer.Option(
        None, "--out", "-o", help=f"HTML file to write (default: DIR/{REPORT_NAME}).", show_default=False
    ),
) -> None:
    """Write one self-contained HTML page for the results in DIR: every stage's figures and tables, embedded
    (no network, no server), with links to the run records."""
    path = write_report(folder, out)
    typer.echo(f"report: {path} ({path.stat().st_size / 1e6:.1f} MB)")
