"""Reader of the LAMMPS ``atom_style sphere`` data files of the peer benchmarks (id type diameter density x y z)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def read_lammps_data(path: Path) -> dict:
    """Return ids, x, y, radius (and vx, vy if present) and the box of a LAMMPS data file."""
    lines = Path(path).read_text().splitlines()
    box = {}
    atoms, vel = [], {}
    section = None
    for raw in lines:
        line = raw.split("#")[0].strip()
        if not line:
            continue
        parts = line.split()
        if line.endswith("xlo xhi"):
            box["x"] = (float(parts[0]), float(parts[1]))
            continue
        if line.endswith("ylo yhi"):
            box["y"] = (float(parts[0]), float(parts[1]))
            continue
        if parts[0][0].isalpha():
            section = parts[0]
            continue
        if section == "Atoms":
            atoms.append((int(parts[0]), float(parts[2]), float(parts[4]), float(parts[5])))
        elif section == "Velocities":
            vel[int(parts[0])] = (float(parts[1]), float(parts[2]))
    if not atoms:
        raise ValueError(f"{path}: no Atoms section")
    atoms.sort()
    a = np.array(atoms)
    ids = a[:, 0].astype(np.int64)
    v = np.array([vel.get(int(i), (0.0, 0.0)) for i in ids])
    return {"id": ids, "r": a[:, 1] / 2, "x": a[:, 2], "y": a[:, 3], "vx": v[:, 0], "vy": v[:, 1], "box": box}
