"""Benchmark cases of the scenario runner itself: ``pile`` and ``runner``.

``pile``: a settled pile of database clumps against a pile of discs with the same number of contact
elements, element-steps per second on 1 and 2 threads (the clump overhead of the engine).
``runner``: the wall time of ``pavedem run`` (recorders and frames on) against the same steps through the
``World`` API (the cost of a run record).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def _settled(kind: str, count: int, seed: int, out: Path, extra=()):
    """A settled pour of ``count`` particles (5/8 mm) as a run record; returns it."""
    from pavedem.scenarios import load_scenario, run, shipped

    width = max(0.2, (count / 900.0) ** 0.5 * 0.45)
    over = [
        f"stages[0].count={count}",
        f"seed={seed}",
        f"geometry[0].width={width:.4f}",
        f"stages[0].region=[0.0, {width:.4f}, 0.01, 0.0]",
        f"geometry[0].height={2.5 * width:.4f}",
        "outputs.frames=false",
        "stages[0].max_seconds=20.0",
        *extra,
    ]
    return run(load_scenario(shipped(f"pour-{kind}"), overrides=over), out=out, progress=False)


def _time_steps(world, steps: int, threads: int) -> float:
    world.configure(threads=threads)
    world.run(steps=100)  # warm the lists and the pool
    t0 = time.perf_counter()
    world.run(steps=steps)
    return time.perf_counter() - t0


def _pile_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--clumps", type=int, default=2000, help="clumps in the pile (default 2000)")
    p.add_argument("--steps", type=int, default=2000, help="timed steps per run")
    p.add_argument("--seed", type=int, default=1)


def bench_pile(args: argparse.Namespace, format_line) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        clumps = _settled("clumps", args.clumps, args.seed, Path(tmp))
        n_el = clumps.figures["elements"]
        discs = _settled("discs", n_el, args.seed, Path(tmp))
        for threads in (1, 2):
            for model, rec in (("clumps", clumps), ("discs", discs)):
                w = rec.world()
                wall = _time_steps(w, args.steps, threads)
                el = len(w.elements)
                print(
                    format_line(
                        {
                            "case": "pile",
                            "model": model,
                            "threads": threads,
                            "particles": w.n_bodies,
                            "elements": el,
                            "steps": args.steps,
                            "wall_s": wall,
                            "particle_steps_per_s": w.n_bodies * args.steps / wall,
                            "element_steps_per_s": el * args.steps / wall,
                        }
                    ),
                    flush=True,
                )
    return 0


def _runner_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--count", type=int, default=2000, help="discs (default 2000)")
    p.add_argument("--steps", type=int, default=20000, help="steps of the timed stage")
    p.add_argument("--threads", type=int, default=2)


def bench_runner(args: argparse.Namespace, format_line) -> int:
    from pavedem.scenarios import load_scenario, run, shipped

    with tempfile.TemporaryDirectory() as tmp:
        over = [
            f"stages[0].count={args.count}",
            "stages[0].settle=false",
            "geometry[0].width=0.5",
            "stages[0].region=[0.0, 0.5, 0.01, 0.0]",
            "outputs.frames_period=0.02",
        ]
        s = load_scenario(shipped("pour-discs"), overrides=over)
        data = s.resolved()
        data["stages"].append({"kind": "run", "name": "timed", "steps": args.steps})
        from pavedem.scenarios import scenario_from_dict

        s = scenario_from_dict(data, base_dir=s.base_dir)
        rec = run(s, out=tmp, progress=False, threads=args.threads)
        t_run = rec.manifest["timings_s"]["stage:timed"]
        w = rec.world("fill")
        w.configure(threads=args.threads)
        t0 = time.perf_counter()
        w.run(steps=args.steps)
        t_api = time.perf_counter() - t0
        frames = len(list((rec.path / "frames").glob("particles_*.vtu")))
        print(
            format_line(
                {
                    "case": "runner",
                    "threads": args.threads,
                    "particles": w.n_bodies,
                    "steps": args.steps,
                    "frames": frames,
                    "run_wall_s": t_run,
                    "api_wall_s": t_api,
                    "overhead": t_run / t_api - 1.0,
                }
            ),
            flush=True,
        )
    return 0


def register(case, format_line) -> None:
    case("pile", "a settled pile of database clumps vs discs with as many elements, 1 and 2 threads", _pile_options)(
        lambda a: bench_pile(a, format_line)
    )
    case("runner", "pavedem run (recorders and frames on) vs the same steps through the World API", _runner_options)(
        lambda a: bench_runner(a, format_line)
    )
