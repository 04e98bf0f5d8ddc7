"""Atomic output folders: a run writes into a staging folder beside its target and renames it at the end.

:func:`staged_output` is what every command that writes a result folder uses::

    with staged_output(out, overwrite=overwrite) as tmp:
        ...write every file under tmp...
    # here ``out`` holds exactly this run's files

* The checks come first, before any work: ``out`` must not be a file, its parent must be creatable and
  writable, and an existing result folder is replaced only with ``overwrite`` (a folder holding other files
  is never replaced: pavedem deletes only folders it wrote).
* The staging folder ``.<name>.tmp-XXXX`` lies beside ``out`` (same file system, so the final rename is
  atomic). If the block raises -- including ``KeyboardInterrupt`` -- the staging folder is removed and
  ``out`` is left exactly as it was: an interrupted run never leaves a folder mixing two runs. Within the
  block SIGTERM is raised as :class:`pavedem.errors.Terminated` (a ``KeyboardInterrupt``), so a ``kill``
  cleans up the same way instead of leaving the staging folder behind; while the result is moved into
  place, SIGINT and SIGTERM are held back (delivered right after), so an interrupt cannot fall between the
  renames and lose both the old and the new results.
* With ``overwrite`` the old folder is renamed away, the new one renamed in, then the old one deleted.
* ``in_place=True`` is for a target that is not a result folder of its own, such as an image folder that
  also receives its analysis (``pavedem images analyze DIR --out DIR``): the files ``replaces`` names are
  removed first (with ``overwrite``), then the staged files are moved in, so the folder never mixes the
  outputs of two runs (an interruption leaves at most part of the new run's outputs, never old ones).

A *result folder* is one holding a ``manifest.json`` written by pavedem (:func:`is_result_folder`).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from pavedem.atomic import process_umask
from pavedem.errors import BadInputError, OutputExistsError, sigterm_as_interrupt

__all__ = [
    "check_output_dir",
    "check_output_file",
    "check_writable_dir",
    "final_path",
    "is_result_folder",
    "staged_output",
]

#: The name of a staging folder beside its target: ``.<target name>.tmp-<random>`` (tempfile.mkdtemp).
_STAGE_NAME = re.compile(r"^\.(?P<name>.+)\.tmp-[A-Za-z0-9_]+$")
#: The name of a staging folder inside its target (``in_place``).
_IN_PLACE_STAGE = re.compile(r"^\.pavedem-tmp-[A-Za-z0-9_]+$")


def final_path(path: Path) -> Path:
    """Where ``path`` will be once the staged output holding it is moved into place.

    A path inside a staging folder of :func:`staged_output` (``.results.tmp-XXXX/report.html``) is given at
    its final place (``results/report.html``; every staging folder along the path), so that what a run
    writes about itself -- a report's subtitle, say -- names the folder the user will find, not the staging
    folder; any other path is returned as it is.
    """
    path = Path(path)
    parts = []
    for part in path.parts:
        m = _STAGE_NAME.match(part)
        if m:
            parts.append(m.group("name"))
        elif not _IN_PLACE_STAGE.match(part):
            parts.append(part)
    return Path(*parts) if parts else path


def is_result_folder(path: Path) -> bool:
    """True when ``path`` holds a ``manifest.json`` written by pavedem (it has a ``pavedem_version``)."""
    m = Path(path) / "manifest.json"
    if not m.is_file():
        return False
    try:
        doc = json.loads(m.read_text(encoding="utf-8"))
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    return isinstance(doc, dict) and "pavedem_version" in doc


def _writable_parent(path: Path, option: str) -> None:
    parent = path.parent
    probe = parent
    while not probe.exists():  # the first existing ancestor decides whether the folders can be made
        if probe == probe.parent:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise BadInputError(f"{probe} is a file, so no folder can be made under it", f"{option} {path}",
                            "give a path inside a folder")  # fmt: skip
    if not os.access(probe, os.W_OK | os.X_OK):
        raise BadInputError(f"{probe} is not writable", f"{option} {path}", "choose a folder you may write to")
    # root passes os.access everywhere: try for real (a read-only file system, for one)
    try:
        fd, tmp = tempfile.mkstemp(dir=probe, prefix=".pavedem-probe-")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise BadInputError(f"{probe} is not writable ({exc.strerror})", f"{option} {path}",
                            "choose a folder you may write to") from None  # fmt: skip


def check_writable_dir(path: Path, *, option: str = "--out") -> None:
    """Refuse a folder that cannot receive outputs: a file, a path under a file, an unwritable place.

    For outputs that are not staged result folders (a sweep or calibration folder, which a rerun extends);
    an existing folder is accepted whatever it holds. Raises ``BadInputError``.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise BadInputError(
            "is a file, not a folder", f"{option} {path}", "give a folder (new or existing) for the results"
        )
    _writable_parent(path / "x" if path.is_dir() else path, option)


def check_output_dir(path: Path, *, overwrite: bool = False, option: str = "--out",
                     in_place: bool = False, replaces: Iterable[str] = ()) -> None:  # fmt: skip
    """Refuse an unusable output folder before the work (see the module notes); raises ``BadInputError``.

    Parameters
    ----------
    path : Path
        The output folder.
    overwrite : bool
        Allow replacing an existing result folder (or, ``in_place``, the outputs named by ``replaces``).
    option : str
        How the user gave it (for the message).
    in_place : bool
        ``path`` is a folder of other files that receives the outputs beside them.
    replaces : iterable of str
        ``in_place``: names of the outputs that a run writes there.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise BadInputError(
            "is a file, not a folder", f"{option} {path}", "give a folder (new or empty) for the results"
        )
    check_writable_dir(path, option=option)
    if not path.is_dir() or not any(path.iterdir()):
        return
    if in_place:
        present = [n for n in replaces if (path / n).exists()]
        if present and not overwrite:
            raise OutputExistsError(
                f"holds the results of an earlier run ({', '.join(present[:4])})", f"{option} {path}",
                "pass --overwrite to replace them, or give another folder",
            )  # fmt: skip
        return
    if not is_result_folder(path):
        raise OutputExistsError(
            "exists and holds files pavedem did not write (no manifest.json)", f"{option} {path}",
            "give a new or empty folder; pavedem only replaces result folders it wrote",
        )  # fmt: skip
    if not overwrite:
        raise OutputExistsError("holds the results of an earlier run", f"{option} {path}",
                                "pass --overwrite to replace it, or give another folder")  # fmt: skip


def check_output_file(path: Path, *, overwrite: bool = True, option: str = "OUT") -> None:
    """Refuse an unusable output file before the work: a folder, an unwritable place, or (without
    ``overwrite``) an existing file; raises ``BadInputError``."""
    path = Path(path)
    if path.is_dir():
        raise BadInputError("is a folder", f"{option} {path}", "give a file name")
    if path.exists() and not overwrite:
        raise OutputExistsError("exists", f"{option} {path}", "pass --overwrite or give another name")
    _writable_parent(path, option)


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    else:
        p.unlink(missing_ok=True)


@contextmanager
def staged_output(path: Path, *, overwrite: bool = False, option: str = "--out", in_place: bool = False,
                  replaces: Iterable[str] = ()) -> Iterator[Path]:  # fmt: skip
    """Yield a staging folder that becomes ``path`` when the block ends without an exception.

    See the module notes; the checks of :func:`check_output_dir` run first (call it earlier yourself to
    refuse before expensive work; running it twice is harmless).
    """
    path = Path(path)
    replaces = list(replaces)
    check_output_dir(path, overwrite=overwrite, option=option, in_place=in_place, replaces=replaces)
    with sigterm_as_interrupt():
        yield from _staged(path, in_place, replaces)


def _staged(path: Path, in_place: bool, replaces: list[str]) -> Iterator[Path]:
    stage: Path | None = None
    try:
        with _interrupts_held():  # no interrupt between making the staging folder and knowing its name
            if in_place:
                path.mkdir(parents=True, exist_ok=True)
                stage = Path(tempfile.mkdtemp(dir=path, prefix=".pavedem-tmp-"))
            else:
                path.parent.mkdir(parents=True, exist_ok=True)
                stage = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.tmp-"))
        os.chmod(stage, 0o777 & ~process_umask())
        yield stage
        with _interrupts_held():
            _commit(stage, path, in_place, replaces)
    except BaseException:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        raise


def _commit(stage: Path, path: Path, in_place: bool, replaces: list[str]) -> None:
    """Move the staged outputs into place (see the module notes)."""
    if in_place:
        for name in replaces:  # the old run's outputs go first, so the folder never mixes two runs
            _remove(path / name)
        entries = sorted(stage.iterdir(), key=lambda p: p.name != "manifest.json")
        for entry in entries:
            _remove(path / entry.name)
            os.replace(entry, path / entry.name)
        stage.rmdir()
    elif path.exists():
        if any(path.iterdir()):
            old = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.old-"))
            os.replace(path, old / path.name)
            os.replace(stage, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            path.rmdir()
            os.replace(stage, path)
    else:
        os.replace(stage, path)


@contextmanager
def _interrupts_held() -> Iterator[None]:
    """SIGINT and SIGTERM wait (pending) until the block ends; only in the main thread, where Python runs
    its signal handlers, and where the platform can block signals."""
    held = {signal.SIGINT, signal.SIGTERM}
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
