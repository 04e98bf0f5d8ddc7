"""Scenario benchmarks: one ``--case`` per scenario family, each printing one line per run.

Usage: python bench/scenarios.py --case NAME [case options]    (``--list`` shows the cases)

A case is a function registered with :func:`case`; it may add its own options to the parser (``options=``)
and returns a process exit code. Cases live here or in a module ``bench/_<name>_cases.py`` that defines
``register(case, format_line)`` (found and called at start-up, in name order), so each family keeps its
cases in its own file. Lines are ``key=value`` pairs separated by spaces, so they can be grepped
and parsed back (:func:`parse_line`). Timings are wall-clock seconds of this process; the machine is shared,
so read them with the load in mind (the load average is printed first).

``--record`` (any case) also writes a JSON record under ``bench/records/`` (``bench/_record.py``) named
``scenarios-<case>``: every printed ``key=value`` line becomes a row of its figures (values as printed, read back
as numbers where they are numbers), the ``#`` lines are kept as comments. A case that fails writes no record.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _record import add_record_options, write_record  # noqa: E402


@dataclass(frozen=True)
class Case:
    name: str
    help: str
    run: Callable[[argparse.Namespace], int]
    options: Callable[[argparse.ArgumentParser], None] | None = None


CASES: dict[str, Case] = {}


def case(name: str, help: str, options: Callable[[argparse.ArgumentParser], None] | None = None):
    """Register a benchmark case under ``name`` (decorator of ``run(args) -> exit code``)."""

    def deco(fn: Callable[[argparse.Namespace], int]):
        if name in CASES:
            raise ValueError(f"bench case {name!r} registered twice")
        CASES[name] = Case(name, help, fn, options)
        return fn

    return deco


def format_line(fields: dict) -> str:
    """``key=value`` pairs in order; floats with 4 significant digits (angles with 2 decimals)."""
    parts = []
    for k, v in fields.items():
        if isinstance(v, float):
            v = f"{v:.2f}" if k.endswith("_deg") or k.endswith("_s") else f"{v:.4g}"
        parts.append(f"{k}={v}")
    return " ".join(parts)


def parse_line(line: str) -> dict[str, str]:
    """Inverse of :func:`format_line` (values as strings)."""
    return dict(p.split("=", 1) for p in line.split() if "=" in p)


def typed(value: str) -> int | float | bool | str:
    """A printed value read back: an int, a float, ``True`` / ``False``, or the string itself."""
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    return {"True": True, "False": False}.get(value, value)


class _Tee(io.TextIOBase):
    """Text stream that writes through to ``stream`` and keeps a copy of every complete line."""

    def __init__(self, stream):
        self.stream, self.lines, self._part = stream, [], ""

    def write(self, text: str) -> int:
        self.stream.write(text)
        self._part += text
        *done, self._part = self._part.split("\n")
        self.lines += done
        return len(text)

    def flush(self) -> None:
        self.stream.flush()

    def __getattr__(self, name):  # fileno, encoding, isatty, ... of the real stream
        return getattr(self.stream, name)


def record_rows(lines: list[str]) -> dict:
    """The figures of a record from printed lines: ``rows`` (one dict per ``key=value`` line) and ``comments``."""
    rows = [
        {k: typed(v) for k, v in parse_line(line).items()} for line in lines if "=" in line and not line.startswith("#")
    ]
    return {"rows": [r for r in rows if r], "comments": [line for line in lines if line.startswith("#")]}


def load_line() -> str:
    try:
        la = os.getloadavg()
        return f"# load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} on {os.cpu_count()} cores"
    except OSError:  # pragma: no cover
        return "# load average unknown"


# ---------------------------------------------------------------------------------------------------- repose
def _repose_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", default="1", help="comma-separated seeds (default 1)")
    p.add_argument("--size", default="5/8", help="sieve fraction(s), comma-separated: 5/8,8/11")
    p.add_argument("--database", default=None, help="clump database path (default: the scenario's, 'sample')")
    p.add_argument(
        "--sweep",
        default=None,
        metavar="DIR",
        help="instead: the whole comparison (2 sizes x (4 mu_r + clumps) x seeds) as sweeps into DIR",
    )
    p.add_argument("--workers", type=int, default=None, help="sweep workers (default: the cores)")
    p.add_argument("--mu-r", default="0.25,1.0", help="rolling-resistance coefficients of the disc runs")
    p.add_argument("--no-clumps", action="store_true", help="discs only")
    p.add_argument("--threads", type=int, default=0, help="engine threads per run (default 0: all cores)")
    p.add_argument("--figures", default=None, help="folder for the pile figures (default: none)")


@case("repose", "the repose-angle test: discs at two mu_r and clumps, one line per run", _repose_options)
def bench_repose(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pavedem.scenarios.repose import repose_runs

    print(load_line(), flush=True)
    seeds = [int(s) for s in args.seeds.split(",")]
    mus = [float(m) for m in args.mu_r.split(",")]
    figs = Path(args.figures) if args.figures else None
    if args.sweep:
        from pavedem.scenarios.repose import comparison

        res = comparison(Path(args.sweep), seeds, workers=args.workers, database=args.database)
        for r in res["rows"]:
            print(format_line({"case": "repose", **r}), flush=True)
        print(
            format_line(
                {
                    "case": "repose-sweep",
                    "runs": len(res["rows"]),
                    **{f"{k}_wall_s": v for k, v in res["sweep_wall_s"].items()},
                    "wall_s": res["total_wall_s"],
                }
            ),
            flush=True,
        )
        return 0
    total = 0.0
    for size in args.size.split(","):
        for fields in repose_runs(
            size, seeds, mus, clumps=not args.no_clumps, threads=args.threads, figures=figs, database=args.database
        ):
            total += float(fields["wall_s"])
            print(format_line(fields), flush=True)
    print(f"# total wall_s={total:.1f}", flush=True)
    return 0


def _scaling_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", default="1,2,3")
    p.add_argument("--out", default="results/bench/repose_scaling", help="folder of runs.jsonl and the figure")
    p.add_argument("--quick", action="store_true", help="one seed, fewer points")


@case(
    "repose-scaling",
    "repose angle vs modulus and lift speed (each varied 10x), discs mu_r 0.5, 5/8 mm",
    _scaling_options,
)
def bench_repose_scaling(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pavedem.scenarios.repose import scaling_study

    print(load_line(), flush=True)
    seeds = [int(s) for s in args.seeds.split(",")][: 1 if args.quick else None]
    for fields in scaling_study(Path(args.out), seeds, quick=args.quick):
        print(format_line(fields), flush=True)
    return 0


# ---------------------------------------------------------------------------------------------------- sweep
def _sweep_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--points", type=int, default=30, help="points of the grid (mu_r values x seeds)")
    p.add_argument("--seeds", type=int, default=3, help="seeds per mu_r value")
    p.add_argument("--count", type=int, default=30, help="discs per point (a pour of the 5/8 fraction)")
    p.add_argument(
        "--workers",
        default="1,2",
        help="local worker counts to time, comma-separated; the first is the reference of the speedup",
    )


@case(
    "sweep", "a sweep of small disc pours on a LocalCluster of 1 and 2 workers: wall time and speedup", _sweep_options
)
def bench_sweep(args: argparse.Namespace) -> int:
    import tempfile

    import numpy as np
    from pavedem.scenarios import shipped
    from pavedem.scenarios.sweeps import sweep

    print(load_line(), flush=True)
    n_mu = max(1, args.points // args.seeds)
    vary = {"rolling_friction": [round(float(m), 4) for m in np.linspace(0.2, 1.0, n_mu)]}
    over = [
        f"stages[0].count={args.count}",
        "stages[0].region=[0.0, 0.2, 0.01, 0.07]",
        "stages[0].max_seconds=5.0",
        "outputs.frames=false",
        "outputs.picture=false",
        "outputs.snapshots=false",
    ]
    reference = None
    for workers in (int(w) for w in args.workers.split(",")):
        with tempfile.TemporaryDirectory(prefix="pavedem-bench-sweep-") as tmp:
            rec = sweep(
                shipped("pour-discs"),
                vary,
                args.seeds,
                tmp,
                workers=workers,
                threads_per_worker=1,
                progress=False,
                overrides=over,
            )
        t = rec.manifest["timings_s"]
        reference = reference or (t["run"], t["total"])
        print(
            format_line(
                {
                    "case": "sweep",
                    "points": rec.manifest["points"],
                    "workers": workers,
                    "wall_s": t["total"],
                    "run_s": t["run"],
                    "cluster_start_s": t["cluster_start"],
                    "point_wall_s": float(np.mean([p["wall_s"] for p in rec.points])),
                    "failed": rec.manifest["counts"]["failed"],
                    "speedup": reference[0] / t["run"],
                    "speedup_wall": reference[1] / t["total"],
                }
            ),
            flush=True,
        )
    return 0


# ---------------------------------------------------------------------------------------------------- paving
def _paving_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gradations", default="sma11,ac11", help="shipped passes to run: sma11, ac11 (comma-separated)")
    p.add_argument("--seeds", default="1", help="comma-separated seeds (default 1)")
    p.add_argument("--threads", type=int, default=None, help="engine threads (default: all cores)")
    p.add_argument("--out", default="results/bench/paving", help="folder that keeps the run records")
    p.add_argument("--set", dest="overrides", action="append", default=[], help="scenario override KEY=VALUE")


@case("paving", "the shipped paving pass (scenarios/paving-*.toml) per gradation, one line per run", _paving_options)
def bench_paving(args: argparse.Namespace) -> int:
    from pavedem.scenarios.paving import bench_runs

    print(load_line(), flush=True)
    seeds = [int(s) for s in args.seeds.split(",")]
    for fields in bench_runs(
        args.gradations.split(","), seeds, args.out, threads=args.threads, overrides=tuple(args.overrides)
    ):
        record = fields.pop("record")
        print(format_line(fields), flush=True)
        print(f"# record {record}", flush=True)
    return 0


# ---------------------------------------------------------------------------------------------------- main
def load_case_modules() -> None:
    """Import every ``bench/_*_cases.py`` and let it register its cases."""
    import importlib

    here = Path(__file__).resolve().parent
    if str(here) not in sys.path:
        sys.path.insert(0, str(here))
    for path in sorted(here.glob("_*_cases.py")):
        importlib.import_module(path.stem).register(case, format_line)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    load_case_modules()
    first = argparse.ArgumentParser(add_help=False)
    first.add_argument("--case")
    first.add_argument("--list", action="store_true")
    known, _ = first.parse_known_args(argv)
    if known.list or not known.case:
        for c in CASES.values():
            print(f"{c.name:18s} {c.help}")
        return 0 if known.list else 2
    if known.case not in CASES:
        print(f"bench/scenarios.py: unknown case {known.case!r}; known: {', '.join(CASES)}", file=sys.stderr)
        return 2
    c = CASES[known.case]
    parser = argparse.ArgumentParser(prog=f"bench/scenarios.py --case {c.name}", description=c.help)
    parser.add_argument("--case", required=True)
    add_record_options(parser)
    if c.options is not None:
        c.options(parser)
    args = parser.parse_args(argv)
    if not args.record:
        return c.run(args)
    tee = _Tee(sys.stdout)
    with contextlib.redirect_stdout(tee):
        code = c.run(args)
    figures = record_rows(tee.lines + ([tee._part] if tee._part else []))
    if code != 0 or not figures["rows"]:
        why = f"exit code {code}" if code != 0 else "no key=value line printed"
        print(f"bench/scenarios.py: no record written for case {c.name!r} ({why})", file=sys.stderr)
        return code or 1
    write_record(f"scenarios-{c.name}", {"case": c.name, **figures}, args.record_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
