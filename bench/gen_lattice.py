#!/usr/bin/env python3
"""Deterministic initial state of the 2D "settle" DEM benchmark (a LAMMPS data file).

Writes a LAMMPS data file (``atom_style sphere``: id type diameter density x y z) that any engine can read
back: the numbers in it are the scenario.

Geometry (SI units):

* radii uniform in [R_MIN, 2 R_MIN] (R_MIN = 1 mm), drawn from Python's ``random.Random(seed)`` (Mersenne
  Twister); the file records them at 17 significant digits, so no engine needs to reproduce the generator;
* a square lattice with spacing S = 1.1 x (2 R_MAX) = 4.4 mm, ``rows`` rows (default 40),
  cols = ceil(N / rows) columns, filled row by row from the bottom, left to right, until N discs are placed;
* each disc gets a horizontal jitter uniform in [-0.1, 0.1] x R_MIN to break the lattice symmetry (never
  enough to create an initial overlap);
* floor y = 0, side walls x = 0 and x = W = cols x S; box top at (rows + 2) x S.

Only N grows: the depth of the layer is the same for every N, so the per-particle physics (contacts per
particle, wall fraction, settling time) does not change with N and particle-steps/s compare across N.

Provenance: the peer-benchmark generator written for this project together with the LAMMPS inputs in
``bench/lammps/`` (see ``bench/README.md``); it reproduces the original ``settle_N.data`` files byte for byte.

    python bench/gen_lattice.py --n 10000 --out bench/data/settle_10000.data
"""

from __future__ import annotations

import argparse
import math
import random
from pathlib import Path

R_MIN = 1.0e-3
R_MAX = 2.0e-3
SPACING = 1.1 * 2.0 * R_MAX
DENSITY = 2650.0


def write_settle(n: int, out: Path, rows: int = 40, seed: int = 20240601) -> str:
    """Write the initial state of N discs to ``out``; return a one-line description."""
    if n < 1 or rows < 1:
        raise ValueError(f"gen_lattice: n and rows must be >= 1, got n={n} rows={rows}")
    rng = random.Random(seed)
    cols = math.ceil(n / rows)
    width = cols * SPACING
    height = (rows + 2) * SPACING
    lines = []
    for k in range(n):
        row, col = divmod(k, cols)
        r = R_MIN + (R_MAX - R_MIN) * rng.random()
        jit = (rng.random() - 0.5) * 0.2 * R_MIN
        x = (col + 0.5) * SPACING + jit
        y = (row + 0.5) * SPACING
        lines.append(f"{k + 1:d} 1 {2 * r:.17g} {DENSITY:.17g} {x:.17g} {y:.17g} 0\n")
    with open(out, "w") as f:
        f.write(f"2D settle benchmark: N={n:d} rows={rows:d} cols={cols:d} seed={seed:d} spacing={SPACING:.17g}\n\n")
        f.write(f"{n:d} atoms\n1 atom types\n\n")
        f.write(f"0 {width:.17g} xlo xhi\n0 {height:.17g} ylo yhi\n-0.5 0.5 zlo zhi\n\n")
        f.write("Atoms # sphere\n\n")
        f.writelines(lines)
    return f"wrote {out}: N={n:d} cols={cols:d} rows={rows:d} W={width:.6g} m H={height:.6g} m"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, required=True)
    ap.add_argument("--rows", type=int, default=40)
    ap.add_argument("--seed", type=int, default=20240601)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    print(write_settle(a.n, Path(a.out), a.rows, a.seed))


if __name__ == "__main__":
    main()
