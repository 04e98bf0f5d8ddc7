"""The error policy of the ``pavedem`` command line: one line, a documented exit code, no traceback.

An *expected* failure -- a bad path, a missing permission, a bad value, the wrong kind of file, a resource
limit, a run that processed nothing -- is reported on stderr as one line::

    pavedem: error: <input>: <problem>; <what to do>

and ends the process with an exit code (``docs/reliability.md``):

=====  =======================================================================================
code   meaning
=====  =======================================================================================
0      success
1      runtime failure: the input was acceptable but the work failed or produced nothing (every
       image unreadable, no sample passed the filter, ``db check`` found problems, the database
       is busy, the disk is full, an engine failure, an internal error)
2      usage or bad input: a bad option value, a missing / unreadable / wrong kind of file, an
       output that exists (without ``--overwrite``) or cannot be written; checked before the work
130    interrupted (Ctrl-C, SIGINT); outputs are written to temporary names, so nothing is half-written
143    terminated (SIGTERM, e.g. ``kill`` or a batch system's time limit); handled as an interrupt
=====  =======================================================================================

An interrupt prints one line ``pavedem: interrupted (...); <what was kept>`` instead of the error line.
No traceback is shown unless ``pavedem --debug COMMAND ...`` (or ``PAVEDEM_DEBUG=1``) is given, in which
case the original exception propagates with its traceback.

How it is applied: every command group is a :class:`PolicyGroup` (``typer.Typer(cls=PolicyGroup)``, see
:func:`policy_typer`), whose ``main`` runs the command and turns exceptions into the line above. The root
``pavedem`` app is one, so every command mounted on it -- present or future -- gets the policy without code of
its own; a stage's sub-app invoked alone (as the tests do) gets it too.

Exceptions are mapped by :func:`classify`: a :class:`PavedemError` carries its own code; the library's other
error types (``ValueError`` from validation, ``OSError`` from the file system, the engine's ``SnapshotError``
and ``SimulationError``, ``sqlite3`` errors, ``MemoryError``) are mapped by type. Anything else is an internal
error (exit 1, with a request to rerun with ``--debug`` and report it).

This module imports nothing heavy, so the CLI starts fast.
"""

from __future__ import annotations

import errno
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

__all__ = [
    "EXIT_OK", "EXIT_RUNTIME", "EXIT_USAGE", "EXIT_INTERRUPTED", "EXIT_TERMINATED",
    "PavedemError", "BadInputError", "RuntimeFailure", "NothingProcessedError", "OutputExistsError",
    "ResourceLimitError", "Terminated", "Interrupted", "sigterm_as_interrupt", "classify", "format_line",
    "PolicyGroup", "policy_typer",
]  # fmt: skip

EXIT_OK = 0
EXIT_RUNTIME = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 128 + signal.SIGTERM  # 143, as a shell reports a process ended by SIGTERM


class PavedemError(Exception):
    """An expected failure explained for the user: the input, the problem and what to do.

    Parameters
    ----------
    problem : str
        What is wrong (a whole message is fine when ``input`` and ``fix`` are not given separately).
    input : str or path, optional
        The file, folder, option or value concerned; printed first.
    fix : str, optional
        What to do about it; printed after a semicolon.

    Attributes
    ----------
    exit_code : int
        :data:`EXIT_USAGE` (2) here; subclasses for runtime failures use :data:`EXIT_RUNTIME` (1).
    """

    exit_code = EXIT_USAGE

    def __init__(self, problem: str = "", input: Any = None, fix: str | None = None) -> None:
        self.problem = str(problem)
        self.input = None if input is None else str(input)
        self.fix = fix
        super().__init__(self.__str__())

    def __str__(self) -> str:
        text = self.problem
        if self.input:
            text = f"{self.input}: {text}"
        if self.fix:
            text = f"{text}; {self.fix}"
        return text


class BadInputError(PavedemError, ValueError):
    """A bad value or input file (exit 2); also a ``ValueError`` for library callers."""


class OutputExistsError(BadInputError):
    """The output folder or file exists and ``--overwrite`` was not given (exit 2)."""


class ResourceLimitError(BadInputError):
    """An input over a configured limit, e.g. an image with more pixels than allowed (exit 2)."""


class RuntimeFailure(PavedemError):
    """The input was acceptable but the work failed (exit 1)."""

    exit_code = EXIT_RUNTIME


class NothingProcessedError(RuntimeFailure):
    """A run that processed nothing: every input failed, or nothing passed a filter (exit 1)."""


# --------------------------------------------------------------------------------------------------
# interrupts: Ctrl-C (SIGINT) and SIGTERM
# --------------------------------------------------------------------------------------------------
#: What an interrupted command leaves, for the line it prints.
INTERRUPT_KEPT = (
    "nothing was half-written (result folders are staged under temporary names, removed on an interrupt; "
    "an interrupted `pavedem run` keeps OUT/.<name>.partial to continue with --resume)"
)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread by :func:`sigterm_as_interrupt`.

    A ``KeyboardInterrupt``, so that every clean-up written for Ctrl-C (the staging folders of
    :func:`pavedem.staging.staged_output`, database transactions, a run's ``.partial`` record) runs for a
    SIGTERM too, instead of the process dying where it stands.
    """


class Interrupted(BaseException):
    """A command ended by an interrupt, re-raised past typer by :class:`PolicyGroup`.

    typer turns a ``KeyboardInterrupt`` into a bare exit 130 before the group's ``main`` sees it; the
    group's ``invoke`` converts it into this instead (a ``BaseException`` typer lets through), so that
    ``main`` prints the interrupt line and exits 130 (SIGINT) or 143 (SIGTERM).
    """

    def __init__(self, terminated: bool = False) -> None:
        self.terminated = terminated
        super().__init__("SIGTERM" if terminated else "SIGINT")

    @property
    def exit_code(self) -> int:
        return EXIT_TERMINATED if self.terminated else EXIT_INTERRUPTED


def _raise_terminated(signum: int, frame: Any) -> None:
    raise Terminated()


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` in the main thread (see there).

    Does nothing outside the main thread (where Python cannot set handlers) or where a handler other than
    the default one is installed (the process's owner chose what SIGTERM does); the previous handler is put
    back at the end. Nesting is harmless.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGTERM)
    if previous not in (signal.SIG_DFL, None):
        yield
        return
    signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


# --------------------------------------------------------------------------------------------------
# mapping exceptions to (exit code, one line)
# --------------------------------------------------------------------------------------------------
def _one_line(text: str) -> str:
    parts = [p.strip() for p in str(text).splitlines() if p.strip()]
    return "; ".join(parts) if parts else ""


def _pydantic_text(exc: BaseException) -> str | None:
    errors = getattr(exc, "errors", None)
    if not callable(errors) or type(exc).__name__ != "ValidationError":
        return None
    try:
        items = errors()
    except Exception:  # noqa: BLE001  not a pydantic error after all
        return None
    bits = []
    for e in items:
        loc = ".".join(str(x) for x in e.get("loc", ()))
        bits.append(f"{loc}: {e.get('msg', '')} (got {e.get('input')!r})" if loc else str(e.get("msg", "")))
    return f"{getattr(exc, 'title', 'configuration')}: " + "; ".join(bits)


def classify(exc: BaseException, command: str = "pavedem") -> tuple[int, str]:
    """Exit code and one-line message (without the ``pavedem: error:`` prefix) for an exception.

    Parameters
    ----------
    exc : BaseException
        What a command raised.
    command : str
        The command line's command path (e.g. ``"pavedem images analyze"``), used in generic hints.

    Returns
    -------
    (int, str)
        The exit code (see the module notes) and the message.
    """
    import sqlite3

    name = type(exc).__name__
    help_hint = f"see `{command} --help`"
    if isinstance(exc, (KeyboardInterrupt, Interrupted)):
        terminated = isinstance(exc, Terminated) or getattr(exc, "terminated", False)
        how = "terminated (SIGTERM)" if terminated else "interrupted (SIGINT, Ctrl-C)"
        return (EXIT_TERMINATED if terminated else EXIT_INTERRUPTED), f"{how}; {INTERRUPT_KEPT}"
    if isinstance(exc, PavedemError):
        return exc.exit_code, _one_line(str(exc))
    # the engine's exceptions (created in Rust, so matched by name)
    if name == "SnapshotError":
        return EXIT_USAGE, _one_line(f"snapshot: {exc}; give a file written by World.save / World.snapshot")
    if name == "SimulationError":
        return EXIT_RUNTIME, _one_line(f"simulation failed: {exc}; check the scenario's time step and velocities")
    if name == "PanicException":
        return EXIT_RUNTIME, _one_line(f"internal error in the engine ({exc}); rerun with --debug and report it")
    # library errors of other stages that carry their own message
    if name in ("DatabaseError", "DuplicateImageError", "CheckpointError", "ImageReadError"):
        return getattr(exc, "exit_code", EXIT_USAGE), _one_line(str(exc))
    if isinstance(exc, sqlite3.Error):
        return EXIT_USAGE, _one_line(
            f"database: {exc}; the file is damaged, locked or not a database: run `pavedem db check FILE`"
        )
    if isinstance(exc, MemoryError):
        return EXIT_RUNTIME, "out of memory; use smaller inputs (or a lower image pixel limit) or more memory"
    if isinstance(exc, OSError) and exc.filename is None and exc.strerror is None:  # raised with a message
        msg = _one_line(str(exc)) or name
        code = EXIT_USAGE if isinstance(exc, (FileNotFoundError, PermissionError, IsADirectoryError,
                                              NotADirectoryError, FileExistsError)) else EXIT_RUNTIME  # fmt: skip
        return code, msg if ";" in msg else f"{msg}; check the path"
    if isinstance(exc, OSError):
        target = exc.filename if exc.filename is not None else "file"
        reason = exc.strerror or str(exc)
        if exc.filename2 is not None:
            target = f"{exc.filename} -> {exc.filename2}"
        if isinstance(exc, FileNotFoundError):
            return EXIT_USAGE, f"{target}: no such file or folder; check the path"
        if isinstance(exc, PermissionError):
            return (
                EXIT_USAGE,
                f"{target}: permission denied; choose a path you may read/write, or change its permissions",
            )
        if isinstance(exc, (IsADirectoryError, NotADirectoryError, FileExistsError)):
            return EXIT_USAGE, f"{target}: {reason}; check the path"
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            return EXIT_RUNTIME, f"{target}: {reason}; free some disk space and rerun (nothing was half-written)"
        if exc.errno == errno.EROFS:
            return EXIT_USAGE, f"{target}: read-only file system; write the output elsewhere"
        return EXIT_RUNTIME, _one_line(f"{target}: {reason}")
    text = _pydantic_text(exc)
    if text is not None:
        return EXIT_USAGE, _one_line(f"{text}; {help_hint}")
    if isinstance(exc, ValueError):
        msg = _one_line(str(exc)) or name
        return EXIT_USAGE, msg if ";" in msg else f"{msg}; {help_hint}"
    msg = _one_line(str(exc))
    return (
        EXIT_RUNTIME,
        f"internal error ({name}{': ' + msg if msg else ''}); rerun with `pavedem --debug ...` and report it",
    )


def format_line(message: str, code: int = EXIT_USAGE) -> str:
    """The printed form of a message: ``pavedem: error: ...``, or ``pavedem: ...`` for an interrupt (code
    130 or 143), which is the user's choice rather than an error."""
    if code in (EXIT_INTERRUPTED, EXIT_TERMINATED):
        return f"pavedem: {message}"
    return f"pavedem: error: {message}"


# --------------------------------------------------------------------------------------------------
# the click/typer group that applies the policy
# --------------------------------------------------------------------------------------------------
def debug_enabled(args: Sequence[str]) -> bool:
    """``--debug`` among the arguments, or ``PAVEDEM_DEBUG`` set to a true value in the environment."""
    return "--debug" in args or os.environ.get("PAVEDEM_DEBUG", "").lower() in ("1", "true", "yes", "on")


def _command_path(group: Any, prog: str, args: Sequence[str]) -> str:
    """``prog`` and the (sub)command names found at the start of ``args`` (options skipped)."""
    words, node = [prog], group
    for a in args:
        if a.startswith("-"):
            continue
        cmds = getattr(node, "commands", None)
        if not cmds or a not in cmds:
            break
        words.append(a)
        node = cmds[a]
    return " ".join(words)


def _typer_group_base():
    from typer.core import TyperGroup

    return TyperGroup


class _PolicyMixin:
    """``main`` of a command group: run it, turn every exception into one line and an exit code."""

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)  # type: ignore[misc]
        except KeyboardInterrupt as exc:  # typer would make it a silent exit 130: see Interrupted
            raise Interrupted(isinstance(exc, Terminated) or getattr(exc, "terminated", False)) from exc

    def main(self, args: Sequence[str] | None = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:  # fmt: skip
        from typer import _click
        from typer.exceptions import Abort, Exit

        argv = list(sys.argv[1:] if args is None else args)
        prog = prog_name or "pavedem"
        if prog_name is None:
            try:
                prog = _click.utils._detect_program_name()
            except Exception:  # noqa: BLE001
                prog = "pavedem"
        command = _command_path(self, prog, argv)
        debug = debug_enabled(argv)
        code, message = EXIT_OK, None
        try:
            with sigterm_as_interrupt():
                rv = super().main(argv, prog_name, complete_var, standalone_mode=False, **extra)  # type: ignore[misc]
            code = rv if isinstance(rv, int) and not isinstance(rv, bool) else EXIT_OK
        except Exit as exc:
            code = exc.exit_code
        except Abort:
            code, message = EXIT_INTERRUPTED, "interrupted"
        except _click.exceptions.NoArgsIsHelpError as exc:
            exc.show()  # the help text, as click prints it
            code = EXIT_USAGE
        except _click.exceptions.ClickException as exc:
            if debug:
                raise
            code = exc.exit_code if exc.exit_code in (EXIT_RUNTIME, EXIT_USAGE) else EXIT_USAGE
            message = f"{command}: {_one_line(exc.format_message()).rstrip('.')}; see `{command} --help`"
        except BaseException as exc:  # noqa: BLE001  the policy: nothing escapes without --debug
            if isinstance(exc, SystemExit):
                raise
            if debug:
                raise
            code, message = classify(exc, command)
        if message is not None:
            try:
                print(format_line(message, code), file=sys.stderr, flush=True)
            except OSError:  # a closed stderr (EPIPE): the exit code still tells
                pass
        if standalone_mode:
            sys.exit(code)
        return code


_POLICY_GROUP: type | None = None


def _policy_group_class() -> type:
    global _POLICY_GROUP
    if _POLICY_GROUP is None:
        _POLICY_GROUP = type("PolicyGroup", (_PolicyMixin, _typer_group_base()), {"__doc__": _PolicyMixin.__doc__})
    return _POLICY_GROUP


if TYPE_CHECKING:
    PolicyGroup: type  # built on first access by __getattr__ below, so that importing this module stays light


def __getattr__(name: str) -> Any:
    if name == "PolicyGroup":
        return _policy_group_class()
    raise AttributeError(f"module 'pavedem.errors' has no attribute {name!r}")


def policy_typer(**kwargs: Any):
    """A ``typer.Typer`` whose commands follow the error policy (``cls=PolicyGroup``); same arguments."""
    import typer

    kwargs.setdefault("cls", _policy_group_class())
    return typer.Typer(**kwargs)
