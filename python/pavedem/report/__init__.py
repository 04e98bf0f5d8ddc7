"""``pavedem report``: one self-contained HTML page for a results folder.

:func:`write_report` finds the stages, figures, tables and scenario run records of a results folder
(:mod:`pavedem.report.collect`) and writes them as a single HTML file with every figure embedded
(:mod:`pavedem.report.html`), readable offline with no server. :func:`report_command` is the typer command
``pavedem report DIR [--out FILE]`` (in :mod:`pavedem.report.cli`). :mod:`pavedem.report.browser` opens a page in
headless Chromium (the tests use it to check that every image loads and nothing is logged as an error).
"""

from __future__ import annotations

from pathlib import Path

from pavedem._lazy import attach

__all__ = ["build_report", "write_report", "headline_figures", "report_command", "REPORT_NAME"]

#: File name of the page inside the results folder when no ``out`` is given.
REPORT_NAME = "report.html"


def build_report(folder: str | Path, out: str | Path | None = None) -> tuple[str, int]:
    """The report page of ``folder`` as HTML text, with links relative to ``out``'s folder.

    Parameters
    ----------
    folder : path
        A results folder (``pavedem demo --out``), a folder of run records, or one run record.
    out : path, optional
        Where the page will be written (default ``folder/report.html``); links are relative to its folder.

    Returns
    -------
    (str, int)
        The HTML and the number of embedded figures.
    """
    from pavedem.report.collect import collect
    from pavedem.report.html import render

    folder = Path(folder)
    out = Path(out) if out is not None else folder / REPORT_NAME
    page = collect(folder, out.parent)
    return render(page)


def headline_figures(folder: str | Path) -> list[tuple[str, str, str]]:
    """The figures at the top of the page, without building it: ``(label, value, detail)`` each.

    What a terminal summary shows first: particles analysed, templates, the GAN's pass marks, the DEM pour,
    the angles of repose, the SMA / AC ratios, the total time -- whichever the folder has.
    """
    from pavedem.report.collect import collect

    page = collect(Path(folder), Path(folder))
    return [(h.label, h.value, h.detail) for h in page.headlines]


def write_report(folder: str | Path, out: str | Path | None = None) -> Path:
    """Write the report page of ``folder`` (atomically: a temporary file, then a rename); return its path.

    Parameters
    ----------
    folder : path
        A results folder (``pavedem demo --out``), a folder of run records, or one run record.
    out : path, optional
        The HTML file to write (default ``folder/report.html``).

    Raises
    ------
    pavedem.errors.BadInputError
        When ``folder`` is not a folder or ``out`` is a folder.
    pavedem.errors.NothingProcessedError
        When the folder holds nothing to report (no stage, run record or figure).
    """
    from pavedem.atomic import atomic_write_text
    from pavedem.errors import BadInputError, NothingProcessedError

    folder = Path(folder)
    if not folder.exists():
        raise BadInputError("no such folder", input=folder, fix="give the folder `pavedem demo --out` wrote")
    if not folder.is_dir():
        raise BadInputError("not a folder", input=folder, fix="give the results folder, not a file in it")
    out = Path(out) if out is not None else folder / REPORT_NAME
    if out.is_dir():
        raise BadInputError("is a folder", input=out, fix=f"give a file name, e.g. {out / REPORT_NAME}")
    from pavedem.report.collect import collect
    from pavedem.report.html import render

    page = collect(folder, out.parent)
    if not page.sections:
        raise NothingProcessedError(
            "no demo stage, run record or figure found",
            input=folder,
            fix="give the folder `pavedem demo --out` or `pavedem run --out` wrote",
        )
    text, _ = render(page)
    atomic_write_text(out, text)
    return out


# the typer command, imported on use
__getattr__, __dir__ = attach(__name__, {"report_command": "cli"}, __all__)
