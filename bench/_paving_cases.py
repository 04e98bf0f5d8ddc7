"""Benchmark cases of the paving scenario: ``paving-scaling`` (``paving`` itself is in bench/scenarios.py).

``paving-scaling``: small disc passes with the time scaling (paving speed and tamper frequency together) and the
contact modulus varied one at a time; prints one line per run and writes ``runs.jsonl`` and ``scaling.png``.
"""

from __future__ import annotations

import argparse


def register(case, format_line) -> None:
    def options(p: argparse.ArgumentParser) -> None:
        p.add_argument("--seeds", default="1,2,3", help="comma-separated seeds")
        p.add_argument("--out", default="results/bench/paving_scaling", help="folder of runs.jsonl and scaling.png")

    @case(
        "paving-scaling",
        "paving work and density vs time scaling (x1-x8) and modulus (5.5-55 MPa), small disc passes",
        options,
    )
    def bench_paving_scaling(args: argparse.Namespace) -> int:
        from pavedem.scenarios.paving import scaling_study

        seeds = [int(s) for s in args.seeds.split(",")]
        for row in scaling_study(args.out, seeds):
            print(format_line({"case": "paving-scaling", **row}), flush=True)
        return 0
