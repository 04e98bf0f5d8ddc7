"""Peer benchmark "settle" / "dense" (../shared/bench/README.md): pavedem throughput and end state.

Reproduces both scenarios exactly from the LAMMPS data files: discs of areal density 2650 kg/m^2, the contact
law of LAMMPS gran/hooke/history (kn 1e6, kt 5e5, gamma_n 4450 1/s mass-proportional, no tangential dashpot,
mu 0.7, normal force not clipped), flat frictional floor and side walls, gravity 9.81, dt 1.5e-5 s, skin 0.5 mm;
"dense" adds a lid moving down at 5 mm/s from the top of the settled bed. Prints one line per case:

    scenario=settle N=10000 threads=1 steps=20000 particle_steps_per_s=... peak_rss_mb=... Z=... bed_height_m=...

Usage: python bench/settle.py --data ../shared/bench/data [--scenario settle,dense] [--n 1000,10000,40000]
       [--threads 1,2] [--steps K] [--dump-after K FILE]
"""

from __future__ import annotations

import argparse
import csv
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from lammps_data import read_lammps_data  # noqa: E402

from pavedem.dem import ContactModel, Velocity, World  # noqa: E402

STEPS = {"settle": 20_000, "dense": 10_000}
LAW = ContactModel(kn=1.0e6, ks=5.0e5, gamma_n=4450.0, gamma_t=0.0, friction=0.7)


def build(scenario: str, data: dict, threads: int) -> World:
    w = World(dt=1.5e-5, gravity=(0.0, -9.81), skin=5.0e-4, threads=threads)
    w.set_contact("disc", "disc", LAW)
    w.add_discs(data["x"], data["y"], data["r"], density=2650.0, material="disc")
    width = data["box"]["x"][1]
    far = 100.0
    # walls in LAMMPS' fix order (side walls, then floor): the force on a disc sums in the same order
    w.add_wall([[0.0, far], [0.0, -far]], material="disc")  # x = 0
    w.add_wall([[width, -far], [width, far]], material="disc")  # x = W
    w.add_wall([[-far, 0.0], [width + far, 0.0]], material="disc")  # floor, normal +y
    if scenario == "dense":
        y0 = float(np.max(data["y"] + data["r"]))
        w.add_wall([[width + far, y0], [-far, y0]], material="disc", motion=Velocity(vy=-0.005))
    return w


def bed_height(w: World) -> float:
    """Settled bed height: mean top of the discs in the upper 5 % of centres (robust to single high discs)."""
    el = w.elements
    top = el[:, 1] + el[:, 2]
    return float(np.mean(np.sort(top)[-max(1, len(top) // 20):]))


def dump(path: Path, ids, w: World) -> None:
    pos, vel = w.positions, w._w.velocities()
    with open(path, "w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(["id", "x", "y", "vx", "vy", "omega"])
        for k, i in enumerate(ids):
            out.writerow([int(i)] + [repr(float(v)) for v in (pos[k, 0], pos[k, 1], vel[k, 0], vel[k, 1], vel[k, 2])])


def run_case(datadir: Path, scenario: str, n: int, threads: int, steps: int | None, dump_after=None) -> dict:
    fname = f"{'settle' if scenario == 'settle' else 'bed'}_{n}.data"
    data = read_lammps_data(datadir / fname)
    if scenario == "dense":
        data["vx"][:] = 0.0
        data["vy"][:] = 0.0
    w = build(scenario, data, threads)
    steps = steps or STEPS[scenario]
    w.prepare()
    if dump_after is not None:
        k, path = dump_after
        w.run(steps=int(k))
        dump(Path(path), data["id"], w)
        return {"dumped": str(path), "steps": int(k)}
    t0 = time.perf_counter()
    w.run(steps=steps, chunk=steps)
    loop = time.perf_counter() - t0
    return {
        "scenario": scenario,
        "N": n,
        "threads": w.threads,
        "steps": steps,
        "particle_steps_per_s": n * steps / loop,
        "loop_s": loop,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "Z": w.coordination_number(),
        "bed_height_m": bed_height(w),
        "ke_j": sum(w.kinetic_energy()),
        "neighbor_builds": w._w.neighbor_builds,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared" / "bench" / "data",
                    help="folder with settle_N.data and bed_N.data (default ../shared/bench/data)")
    ap.add_argument("--scenario", default="settle,dense")
    ap.add_argument("--n", default="1000,10000,40000")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--steps", type=int, default=None, help="override the scenario's step count")
    ap.add_argument("--dump-after", nargs=2, metavar=("K", "FILE"), default=None,
                    help="write id, x, y, vx, vy, omega of every disc after K steps as CSV and stop")
    args = ap.parse_args(argv)
    if not args.data.is_dir():
        ap.error(f"data folder {args.data} not found: pass --data PATH/TO/shared/bench/data")
    for scenario in args.scenario.split(","):
        for n in map(int, args.n.split(",")):
            if args.dump_after:
                r = run_case(args.data, scenario, n, 1, None, args.dump_after)
                print(f"scenario={scenario} N={n} dumped={r['dumped']} after={r['steps']}")
                continue
            for threads in map(int, args.threads.split(",")):
                r = run_case(args.data, scenario, n, threads, args.steps)
                print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
