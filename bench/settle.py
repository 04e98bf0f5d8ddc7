"""Peer benchmark "settle" / "dense" (``bench/README.md``): pavedem throughput and end state.

Reproduces both scenarios exactly from the LAMMPS data files: discs of areal density 2650 kg/m^2, the contact
law of LAMMPS gran/hooke/history (kn 1e6, kt 5e5, gamma_n 4450 1/s mass-proportional, no tangential dashpot,
mu 0.7, normal force not clipped), flat frictional floor and side walls, gravity 9.81, dt 1.5e-5 s, skin 0.5 mm;
"dense" adds a lid moving down at 5 mm/s from the top of the settled bed. Prints one line per case:

    scenario=settle N=10000 threads=1 steps=20000 particle_steps_per_s=... peak_rss_mb=... Z=... bed_height_m=...

``particle_steps_per_cpu_s`` divides by the CPU time of the process during the loop (all its threads), the
figure to read on a shared machine.

The data files are made on first use in ``bench/data/`` (``bench/peer_data.py``): the initial lattice by
``bench/gen_lattice.py``; the settled bed of "dense" by LAMMPS when ``lmp`` is on the PATH (the peer's bed), else
by pavedem (``--bed-engine``; printed as ``bed=...``).

Usage: python bench/settle.py [--data bench/data] [--scenario settle,dense] [--n 1000,10000,40000]
       [--threads 1,2] [--steps K] [--dump-after K FILE] [--bed-engine lammps|pavedem] [--record]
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
import peer_data  # noqa: E402
from _record import add_record_options, write_record  # noqa: E402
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
    return float(np.mean(np.sort(top)[-max(1, len(top) // 20) :]))


def dump(path: Path, ids, w: World) -> None:
    pos, vel = w.positions, w._w.velocities()
    with open(path, "w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(["id", "x", "y", "vx", "vy", "omega"])
        for k, i in enumerate(ids):
            out.writerow([int(i)] + [repr(float(v)) for v in (pos[k, 0], pos[k, 1], vel[k, 0], vel[k, 1], vel[k, 2])])


def run_case(
    datadir: Path,
    scenario: str,
    n: int,
    threads: int | None,
    steps: int | None,
    dump_after=None,
    bed_engine: str | None = None,
) -> dict:
    if scenario == "settle":
        path = peer_data.settle_file(datadir, n)
    elif scenario == "dense":
        path = peer_data.bed_file(datadir, n, bed_engine)
    else:
        raise ValueError(f"scenario {scenario!r} unknown: use 'settle' or 'dense'")
    data = read_lammps_data(path)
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
    t0, c0 = time.perf_counter(), time.process_time()
    w.run(steps=steps, chunk=steps)
    loop, loop_cpu = time.perf_counter() - t0, time.process_time() - c0
    return {
        "scenario": scenario,
        **({"bed": peer_data.bed_engine(path)} if scenario == "dense" else {}),
        "N": n,
        "threads": w.threads,
        "steps": steps,
        "particle_steps_per_s": n * steps / loop,
        "loop_s": loop,
        "loop_cpu_s": loop_cpu,
        "particle_steps_per_cpu_s": n * steps / loop_cpu,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "Z": w.coordination_number(),
        "bed_height_m": bed_height(w),
        "ke_j": sum(w.kinetic_energy()),
        "neighbor_builds": w._w.neighbor_builds,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--data",
        type=Path,
        default=peer_data.DATA,
        help="folder of settle_N.data and bed_N.data, made there on first use (default bench/data)",
    )
    ap.add_argument("--scenario", default="settle,dense")
    ap.add_argument("--n", default="1000,10000,40000")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--steps", type=int, default=None, help="override the scenario's step count")
    ap.add_argument(
        "--dump-after",
        nargs=2,
        metavar=("K", "FILE"),
        default=None,
        help="write id, x, y, vx, vy, omega of every disc after K steps as CSV and stop",
    )
    ap.add_argument(
        "--bed-engine",
        choices=("lammps", "pavedem"),
        default=None,
        help="engine that settles a missing bed_N.data (default: lammps if lmp is on the PATH, else pavedem)",
    )
    add_record_options(ap)
    args = ap.parse_args(argv)
    results = []
    for scenario in args.scenario.split(","):
        for n in map(int, args.n.split(",")):
            if args.dump_after:
                r = run_case(args.data, scenario, n, 1, None, args.dump_after, args.bed_engine)
                print(f"scenario={scenario} N={n} dumped={r['dumped']} after={r['steps']}")
                continue
            for threads in map(int, args.threads.split(",")):
                r = run_case(args.data, scenario, n, threads, args.steps, bed_engine=args.bed_engine)
                results.append(r)
                print(
                    " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()), flush=True
                )
    if args.record and results:
        write_record("settle", {"cases": results}, args.record_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
