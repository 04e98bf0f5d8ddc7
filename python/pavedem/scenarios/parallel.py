"""Several scenarios side by side, each in its own worker process (the demo's paired runs).

A DEM step of a few thousand elements is too short to keep two engine threads busy without waiting for each
other (and one busy neighbour on the machine stalls both), so two independent runs on two cores finish sooner as
two single-threaded processes than one after the other with two threads each. :func:`run_many` does that;
:func:`pavedem.scenarios.sweep` is the tool for grids of points and clusters.

Each worker is a fresh ``python -m pavedem.scenarios.parallel JOB`` process rather than a ``multiprocessing``
child, so the caller's script is never imported again in the worker (no ``if __name__ == "__main__"`` guard
needed, and it works the same from a notebook).
"""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import time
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
        The first failure of a run (in the order given), as raised by it; the other runs are stopped. An
        interrupt (Ctrl-C, or SIGTERM as :class:`pavedem.errors.Terminated`) stops every worker. A stopped run
        leaves only its ``.partial`` folder under ``out``.
    """
    names = list(record_names) if record_names is not None else [None] * len(scenarios)
    if len(names) != len(scenarios):
        raise ValueError(f"run_many: {len(names)} record names for {len(scenarios)} scenarios")
    cores = os.cpu_count() or 1
    workers = max(1, min(len(scenarios), workers or cores))
    if workers == 1:
        return [run_scenario(s, out, progress=False, record_name=n) for s, n in zip(scenarios, names, strict=True)]
    threads = max(1, cores // workers)
    with tempfile.TemporaryDirectory(prefix="pavedem-run-many-") as tmp:
        jobs = []
        for i, (s, n) in enumerate(zip(scenarios, names, strict=True)):
            job = Path(tmp) / f"job{i}.json"
            job.write_text(json.dumps({"scenario": s.model_dump(mode="json"), "out": str(out),
                                       "threads": threads, "record_name": n}))  # fmt: skip
            jobs.append(job)
        running: dict[int, subprocess.Popen] = {}
        results: dict[int, RunRecord] = {}
        try:
            queue = list(range(len(jobs)))
            while queue or running:
                while queue and len(running) < workers:
                    i = queue.pop(0)
                    running[i] = _start(jobs[i])
                i = _wait_any(running)
                del running[i]
                results[i] = _result(jobs[i])  # raises the run's failure
        finally:
            for p in running.values():
                p.terminate()
            for p in running.values():
                p.wait()
    return [results[i] for i in range(len(jobs))]


def _start(job: Path) -> subprocess.Popen:
    """A worker on ``job``, its output (warnings, a crash) in ``job.log``, read when it leaves no result."""
    with open(job.with_suffix(".log"), "wb") as log:  # the child holds its own copy of the descriptor
        return subprocess.Popen([sys.executable, "-m", "pavedem.scenarios.parallel", str(job)],
                                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)  # fmt: skip


def _wait_any(running: dict[int, subprocess.Popen]) -> int:
    """Index of a worker that has finished (polls: the runs take seconds to hours, a 0.2 s tick is nothing)."""
    while True:
        for i, p in running.items():
            if p.poll() is not None:
                return i
        time.sleep(0.2)


def _result(job: Path) -> RunRecord:
    """The record a worker wrote, or its failure raised here."""
    result = job.with_suffix(".result")
    if not result.is_file():
        tail = job.with_suffix(".log").read_text(errors="replace").strip().splitlines()[-5:]
        raise RuntimeError(f"run_many: a worker ended without a result; its last output: {' | '.join(tail)}")
    status, value = pickle.loads(result.read_bytes())
    if status == "error":
        raise value
    return value


def _picklable(exc: Exception) -> Exception:
    """``exc`` if it survives the trip to the parent process, else a RuntimeError with its type and message."""
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")
    return exc


def _worker(job: Path) -> int:
    """Run one job file (``python -m pavedem.scenarios.parallel JOB``) and pickle its record or failure beside it."""
    from pavedem.scenarios.schema import scenario_from_dict

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it stops the workers
    spec: dict[str, Any] = json.loads(job.read_text())
    data = spec["scenario"]
    try:
        base_dir = Path(data.pop("base_dir", "."))
        # the validated model's dump (the scenario classes are built at run time and do not pickle)
        scenario = scenario_from_dict(data, source=str(data.get("name")), base_dir=base_dir, check=False)
        rec = run_scenario(scenario, spec["out"], threads=spec["threads"], progress=False,
                           record_name=spec["record_name"])  # fmt: skip
        payload: tuple[str, Any] = ("ok", rec)
    except Exception as exc:
        payload = ("error", _picklable(exc))
    tmp = job.with_suffix(".result.tmp")
    tmp.write_bytes(pickle.dumps(payload))
    tmp.replace(job.with_suffix(".result"))
    return 0 if payload[0] == "ok" else 1


if __name__ == "__main__":
    sys.exit(_worker(Path(sys.argv[1])))
