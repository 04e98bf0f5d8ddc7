"""Data files of the peer benchmarks "settle" and "dense", made on first use in ``bench/data/``.

* ``settle_N.data``: the initial lattice, written by :func:`gen_lattice.write_settle` (deterministic; the same
  bytes on every machine).
* ``bed_N.data``: the settled bed that "dense" starts from, i.e. the state at the end of "settle" (20 000
  steps). The peer's bed is the LAMMPS state (``bench/lammps/in.settle -var writebed 1``); it is made that way
  when LAMMPS (``lmp``) is on the PATH. Without LAMMPS the bed is settled by pavedem itself with the same law
  (``engine="pavedem"``): an equally settled bed, not the same bits (the end state of a settling run depends
  on the order of force sums). The first line of the file names the engine that made it.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

from gen_lattice import write_settle

HERE = Path(__file__).resolve().parent
DATA = HERE / "data"
LAMMPS_INPUTS = HERE / "lammps"
SETTLE_STEPS = 20_000


def settle_file(datadir: Path, n: int) -> Path:
    """``datadir/settle_N.data``, written first if missing."""
    path = Path(datadir) / f"settle_{n}.data"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        write_settle(n, tmp)
        tmp.replace(path)
    return path


def bed_engine(path: Path) -> str:
    """``"lammps"`` or ``"pavedem"``: which engine settled the bed in ``path`` (from its first line)."""
    with Path(path).open() as fh:
        first = fh.readline()
    return "lammps" if first.startswith("LAMMPS data file") else "pavedem"


def bed_file(datadir: Path, n: int, engine: str | None = None) -> Path:
    """``datadir/bed_N.data``, settled first if missing (or if it was made by another ``engine`` than asked).

    ``engine``: ``"lammps"``, ``"pavedem"`` or ``None`` (LAMMPS when ``lmp`` is on the PATH, else pavedem).
    """
    path = Path(datadir) / f"bed_{n}.data"
    if path.exists() and (engine is None or bed_engine(path) == engine):
        return path
    engine = engine or ("lammps" if shutil.which("lmp") else "pavedem")
    if engine not in ("lammps", "pavedem"):
        raise ValueError(f"bed engine {engine!r} unknown: use 'lammps' or 'pavedem'")
    start = settle_file(datadir, n)
    print(f"# settling bed_{n}.data with {engine} ({SETTLE_STEPS} steps of 'settle'; once)", flush=True)
    if engine == "lammps":
        _bed_lammps(start, path, n)
    else:
        _bed_pavedem(start, path, n)
    return path


def _bed_lammps(start: Path, out: Path, n: int) -> None:
    if shutil.which("lmp") is None:
        raise RuntimeError("LAMMPS not found (binary lmp): apt-get install lammps, or use engine='pavedem'")
    with tempfile.TemporaryDirectory(prefix="pavedem-bed-") as tmp:
        work = Path(tmp)
        shutil.copytree(LAMMPS_INPUTS, work / "lammps")
        (work / "data").mkdir()
        shutil.copy(start, work / "data" / start.name)
        cmd = ["lmp", "-in", "in.settle", "-log", "none", "-var", "N", str(n), "-var", "steps", str(SETTLE_STEPS),
               "-var", "writebed", "1"]  # fmt: skip
        res = subprocess.run(cmd, cwd=work / "lammps", capture_output=True, text=True, check=False,
                             env={"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"})  # fmt: skip
        if res.returncode != 0:
            raise RuntimeError(f"lmp failed making bed_{n}.data: {res.stderr[-2000:]}{res.stdout[-2000:]}")
        shutil.copy(work / "data" / f"bed_{n}.data", out)


def _bed_pavedem(start: Path, out: Path, n: int) -> None:
    import settle  # the benchmark's own scenario builder
    from lammps_data import read_lammps_data

    data = read_lammps_data(start)
    w = settle.build("settle", data, threads=None)
    w.run(steps=SETTLE_STEPS, chunk=SETTLE_STEPS)
    pos, vel = w.positions, w._w.velocities()
    box = data["box"]
    lines = [f"2D dense benchmark bed: settled by pavedem from {start.name}, {SETTLE_STEPS} steps of 'settle'\n\n",
             f"{n} atoms\n1 atom types\n\n",
             f"{box['x'][0]!r} {box['x'][1]!r} xlo xhi\n{box['y'][0]!r} {box['y'][1]!r} ylo yhi\n-0.5 0.5 zlo zhi\n\n",
             "Atoms # sphere\n\n"]  # fmt: skip
    for k, i in enumerate(data["id"]):
        lines.append(f"{int(i):d} 1 {2 * data['r'][k]:.17g} 2650 {pos[k, 0]:.17g} {pos[k, 1]:.17g} 0\n")
    lines.append("\nVelocities\n\n")
    for k, i in enumerate(data["id"]):
        lines.append(f"{int(i):d} {vel[k, 0]:.17g} {vel[k, 1]:.17g} 0 0 0 {vel[k, 2]:.17g}\n")
    tmp = out.with_suffix(".tmp")
    tmp.write_text("".join(lines))
    tmp.replace(out)
