"""Several scenarios side by side, each in its own worker process (the demo's paired runs).

A DEM step of a few thousand elements is too short to keep two engine threads busy without waiting for each
other (and one busy neighbour on the machine stalls both), so two independent runs on two cores finish sooner as
two single-threaded processes than one after the other with two threads each. :func:`run_many` does that;
:func:`pavedem.scenarios.sweep` is the tool for grids of points and clusters.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pavedem.scenarios.runner import RunRecord, run_scenario
from pavedem.scenarios.schema import Scenario

__all__ = ["run_many"]


def run_many(
    scenarios: Sequence[Scenario],
    out: str | Path = "runs",
    *,
    workers: int | None = None,
    record_names: Sequence[str | None] | None = None,
) -> list[RunRecord]:
    """Run ``scenarios`` at the same time and return their run records in the same order.

    Parameters
    ----------
    scenarios : sequence of Scenario
        From :func:`~pavedem.scenarios.load_scenario`; each is written under ``out`` as by
        :func:`~pavedem.scenarios.run` (no progress bars).
    out : path
        Folder that receives the record folders.
    workers : int, optional
        Processes at once (default: one per scenario, at most one per core). The cores are shared out: each
        run gets ``cores // workers`` engine threads (at least one). Results do not depend on it (the engine
        is bitwise the same for any thread count). With one worker the runs go one after the other in this
        process.
    record_names : sequence, optional
        Folder names, one per scenario (``None`` for the default ``<name>-<time>-<hash8>``).

    Raises
    ------
    Exception
        The first failure of a run, as raised by it (the other runs are stopped). An interrupt (Ctrl-C,
        SIGTERM as :class:`pavedem.errors.Terminated`) stops every worker; a stopped run leaves only its
        ``.partial`` folder under ``out``.
    """
    names = list(record_names) if record_names is not None else [None] * len(scenarios)
    if len(names) != len(scenarios):
        raise ValueError(f"run_many: {len(names)} record names for {len(scenarios)} scenarios")
    cores = os.cpu_count() or 1
    workers = max(1, min(len(scenarios), workers or cores))
    if workers == 1:
        return [run_scenario(s, out, progress=False, record_name=n) for s, n in zip(scenarios, names, strict=True)]
    threads = max(1, cores // workers)
    # spawn: a fresh interpreter, not a fork of one that may hold engine or PyTorch thread pools
    with multiprocessing.get_context("spawn").Pool(workers, initializer=_ignore_sigint) as pool:
        pending = [
            pool.apply_async(_run_one, (s.model_dump(mode="json"), str(out), threads, n))
            for s, n in zip(scenarios, names, strict=True)
        ]
        # leaving the block terminates the pool, also when a run failed or the caller was interrupted
        return [p.get() for p in pending]


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which stops them all (no traceback from each worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_one(data: dict[str, Any], out: str, threads: int, record_name: str | None) -> RunRecord:
    """Run a scenario given as data (the validated model's dump: the scenario classes are built at run time and
    do not pickle) in a worker."""
    from pavedem.scenarios.schema import scenario_from_dict

    try:
        base_dir = Path(data.pop("base_dir", "."))
        scenario = scenario_from_dict(data, source=str(data.get("name")), base_dir=base_dir, check=False)
        return run_scenario(scenario, out, threads=threads, progress=False, record_name=record_name)
    except Exception as exc:
        raise _picklable(exc) from None


def _picklable(exc: Exception) -> Exception:
    """``exc`` if it survives the trip to the parent process, else a RuntimeError with its type and message."""
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")
    return exc
