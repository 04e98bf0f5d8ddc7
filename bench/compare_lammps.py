"""Run LAMMPS (serial) and pavedem back to back on the peer scenarios and compare.

1. Trajectory check: every disc's position after K steps of "settle" (N = 1000 by default) against LAMMPS.
2. Throughput table: particle-steps/s of LAMMPS (1 thread) and pavedem (1 and 2 threads), same run, same machine,
   with the end-state coordination number and bed height of both. Each engine's rate per CPU-second of its loop
   is recorded too (LAMMPS' own "% CPU use" of the loop; pavedem's process CPU time), and their ratio
   (``cpu_ratio_vs_lammps``), which other jobs on the machine move far less than the wall-clock ratio.

Needs LAMMPS (`apt-get install lammps`, binary `lmp`). The LAMMPS inputs are ``bench/lammps/``; the data files are
made on first use in ``bench/data/`` (``bench/peer_data.py``), the settled beds of "dense" by LAMMPS, so both
engines start "dense" from the same bed:

    python bench/compare_lammps.py [--n 1000,10000,40000] [--scenario settle,dense] [--check-steps 5000] [--record]
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import peer_data  # noqa: E402
import settle  # noqa: E402
from _record import add_record_options, write_record  # noqa: E402


def lammps(workdir: Path, script: str, variables: dict) -> tuple[str, float]:
    cmd = ["lmp", "-in", script, "-log", "none"]
    for k, v in variables.items():
        cmd += ["-var", k, str(v)]
    t0 = time.perf_counter()
    out = subprocess.run(
        cmd, cwd=workdir, capture_output=True, text=True, env={"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"}
    )
    if out.returncode != 0:
        raise RuntimeError(f"lmp failed: {out.stderr[-2000:]}{out.stdout[-2000:]}")
    return out.stdout, time.perf_counter() - t0


def lammps_bed_height(dumpfile: Path) -> float:
    rows = np.loadtxt(dumpfile, skiprows=9)
    top = rows[:, 3] + rows[:, 4]
    return float(np.mean(np.sort(top)[-max(1, len(top) // 20) :]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--data",
        type=Path,
        default=peer_data.DATA,
        help="folder of settle_N.data and bed_N.data, made there on first use (default bench/data)",
    )
    ap.add_argument("--n", default="1000,10000,40000")
    ap.add_argument("--scenario", default="settle,dense")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--check-n", type=int, default=1000)
    ap.add_argument("--check-steps", type=int, default=5000)
    ap.add_argument("--skip-check", action="store_true")
    add_record_options(ap)
    args = ap.parse_args(argv)
    if shutil.which("lmp") is None:
        ap.error("LAMMPS not found: apt-get install lammps")
    scenarios = args.scenario.split(",")
    sizes = list(map(int, args.n.split(",")))
    for n in sorted(set(sizes + ([] if args.skip_check else [args.check_n]))):
        peer_data.settle_file(args.data, n)
        if "dense" in scenarios and n in sizes:
            peer_data.bed_file(args.data, n, engine="lammps")
    work = Path(tempfile.mkdtemp(prefix="pavedem-peer-"))
    shutil.copytree(peer_data.LAMMPS_INPUTS, work / "bench" / "lammps")
    shutil.copytree(args.data, work / "bench" / "data", ignore=shutil.ignore_patterns(".gitignore", "*.tmp"))
    lmpdir = work / "bench" / "lammps"
    data = work / "bench" / "data"
    figures = {"check": None, "cases": []}

    if not args.skip_check:
        k, n = args.check_steps, args.check_n
        text = (lmpdir / "in.settle").read_text()
        text = text.replace(
            "run ${steps}",
            f"dump d all custom {k} dump.check id x y vx vy omegaz\n"
            "dump_modify d format float %.17g sort id\nrun ${steps}",
        )
        (lmpdir / "in.check").write_text(text)
        lammps(lmpdir, "in.check", {"N": n, "steps": k})
        block = (lmpdir / "dump.check").read_text().split("ITEM: TIMESTEP")[-1].splitlines()
        ref = np.array([list(map(float, line.split())) for line in block[9:] if line.strip()])
        settle.run_case(data, "settle", n, 1, None, (k, work / "ours.csv"))  # writes the state after k steps
        mine = np.loadtxt(work / "ours.csv", delimiter=",", skiprows=1)
        assert np.array_equal(ref[:, 0], mine[:, 0])
        dpos = np.hypot(ref[:, 1] - mine[:, 1], ref[:, 2] - mine[:, 2])
        print(
            f"check scenario=settle N={n} steps={k} max_position_diff_m={dpos.max():.3e} "
            f"median_position_diff_m={np.median(dpos):.3e} pass={bool(dpos.max() < 1e-8)}",
            flush=True,
        )
        figures["check"] = {
            "scenario": "settle",
            "N": n,
            "steps": k,
            "max_position_diff_m": float(dpos.max()),
            "median_position_diff_m": float(np.median(dpos)),
            "pass": bool(dpos.max() < 1e-8),
        }

    for scenario in scenarios:
        for n in sizes:
            steps = settle.STEPS[scenario]
            script = "in.settle" if scenario == "settle" else "in.dense"
            if scenario == "settle":
                text = (lmpdir / "in.settle").read_text()
                text = text.replace("run ${steps}", "run ${steps}\nwrite_dump all custom final.dump id type x y radius")
                (lmpdir / "in.settle_final").write_text(text)
                script = "in.settle_final"
            out, wall = lammps(lmpdir, script, {"N": n, "steps": steps})
            loop = float(re.findall(r"Loop time of ([0-9.eE+-]+)", out)[-1])
            lcpu = loop * float(re.findall(r"([0-9.]+)% CPU use", out)[-1]) / 100.0
            z = float(re.search(r"Z=([0-9.]+)", out).group(1))
            bed = lammps_bed_height(lmpdir / "final.dump") if scenario == "settle" else float("nan")
            lrate = n * steps / loop
            print(
                f"engine=lammps scenario={scenario} N={n} threads=1 steps={steps} particle_steps_per_s={lrate:.4g} "
                f"Z={z:.4f} bed_height_m={bed:.5g}",
                flush=True,
            )
            for threads in map(int, args.threads.split(",")):
                r = settle.run_case(data, scenario, n, threads, steps)
                print(
                    f"engine=pavedem scenario={scenario} N={n} threads={threads} steps={steps} "
                    f"particle_steps_per_s={r['particle_steps_per_s']:.4g} "
                    f"ratio_vs_lammps={r['particle_steps_per_s'] / lrate:.2f} "
                    f"Z={r['Z']:.4f} dZ={(r['Z'] / z - 1) * 100:+.2f}% bed_height_m={r['bed_height_m']:.5g}"
                    + (f" dbed={(r['bed_height_m'] / bed - 1) * 100:+.2f}%" if scenario == "settle" else "")
                    + f" cpu_ratio_vs_lammps={r['particle_steps_per_cpu_s'] * lcpu / (n * steps):.2f}"
                    + f" peak_rss_mb={r['peak_rss_mb']:.0f}",
                    flush=True,
                )
                figures["cases"].append(
                    {
                        "scenario": scenario,
                        "N": n,
                        "steps": steps,
                        "threads": threads,
                        "lammps_particle_steps_per_s": lrate,
                        "lammps_Z": z,
                        "lammps_bed_height_m": bed,
                        "pavedem_particle_steps_per_s": r["particle_steps_per_s"],
                        "ratio_vs_lammps": r["particle_steps_per_s"] / lrate,
                        "lammps_particle_steps_per_cpu_s": n * steps / lcpu,
                        "pavedem_particle_steps_per_cpu_s": r["particle_steps_per_cpu_s"],
                        "cpu_ratio_vs_lammps": r["particle_steps_per_cpu_s"] * lcpu / (n * steps),
                        "pavedem_Z": r["Z"],
                        "pavedem_bed_height_m": r["bed_height_m"],
                        "peak_rss_mb": r["peak_rss_mb"],
                    }
                )
    if args.record:
        write_record("compare_lammps", figures, args.record_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
