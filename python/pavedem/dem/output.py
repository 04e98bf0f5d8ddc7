"""ParaView output without libvtk (VTU frames + a .pvd index) and time-series tables (CSV, HDF5).

Each frame is an unstructured grid of points (one per contact element, with radius, velocity, angular velocity
and body id; view them with the "Point Gaussian" representation scaled by ``radius``), plus a second file with
the walls as poly-lines. Binary data are appended raw (little-endian, UInt64 headers), which ParaView reads.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pavedem.atomic import atomic_write_bytes, atomic_write_text


def _vtu(points: np.ndarray, point_data: Mapping[str, np.ndarray], cells: list[np.ndarray], cell_type: int) -> bytes:
    """Serialise an unstructured grid; ``cells`` are index arrays (one cell each)."""
    blocks: list[bytes] = []
    offsets = []

    def add(arr: np.ndarray) -> int:
        raw = np.ascontiguousarray(arr).tobytes()
        off = sum(len(b) for b in blocks)
        blocks.append(np.uint64(len(raw)).tobytes() + raw)
        offsets.append(off)
        return off

    n = len(points)
    pts3 = np.zeros((n, 3), dtype=np.float64)
    pts3[:, : points.shape[1]] = points
    conn = np.concatenate(cells).astype(np.int64) if cells else np.zeros(0, np.int64)
    offs = np.cumsum([len(c) for c in cells]).astype(np.int64) if cells else np.zeros(0, np.int64)
    types = np.full(len(cells), cell_type, dtype=np.uint8)

    head = io.StringIO()
    head.write(
        '<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" '
        'header_type="UInt64">\n<UnstructuredGrid>\n'
    )
    head.write(f'<Piece NumberOfPoints="{n}" NumberOfCells="{len(cells)}">\n<PointData>\n')
    for name, arr in point_data.items():
        arr = np.asarray(arr)
        vtype = {np.dtype("float64"): "Float64", np.dtype("int64"): "Int64"}[arr.dtype]
        comps = 1 if arr.ndim == 1 else arr.shape[1]
        head.write(
            f'<DataArray type="{vtype}" Name="{name}" NumberOfComponents="{comps}" format="appended" '
            f'offset="{add(arr)}"/>\n'
        )
    head.write("</PointData>\n<Points>\n")
    head.write(f'<DataArray type="Float64" NumberOfComponents="3" format="appended" offset="{add(pts3)}"/>\n')
    head.write("</Points>\n<Cells>\n")
    head.write(f'<DataArray type="Int64" Name="connectivity" format="appended" offset="{add(conn)}"/>\n')
    head.write(f'<DataArray type="Int64" Name="offsets" format="appended" offset="{add(offs)}"/>\n')
    head.write(f'<DataArray type="UInt8" Name="types" format="appended" offset="{add(types)}"/>\n')
    head.write('</Cells>\n</Piece>\n</UnstructuredGrid>\n<AppendedData encoding="raw">\n_')
    return head.getvalue().encode() + b"".join(blocks) + b"\n</AppendedData>\n</VTKFile>\n"


def particles_vtu(world) -> bytes:
    """VTU bytes of the contact elements of ``world`` (points with radius, velocity, omega, body id)."""
    el = world.elements
    body = el[:, 3].astype(np.int64)
    vel = world._w.velocities()
    poses = world._w.poses()
    # element velocity = body velocity + omega x offset
    off = el[:, :2] - poses[body, :2]
    v = np.column_stack(
        [vel[body, 0] - vel[body, 2] * off[:, 1], vel[body, 1] + vel[body, 2] * off[:, 0], np.zeros(len(el))]
    )
    n = len(el)
    data = {"radius": el[:, 2].copy(), "velocity": v, "omega": vel[body, 2].copy(), "body_id": body}
    # one VTK_POLY_VERTEX cell holding every point keeps the file small and ParaView happy
    return _vtu(el[:, :2], data, [np.arange(n)] if n else [], 2)


def walls_vtu(world) -> bytes:
    """VTU bytes of the walls as poly-lines (VTK_POLY_LINE), with the wall id per point."""
    pts, cells, ids = [], [], []
    start = 0
    for w in range(world.n_walls):
        v = world.wall_vertices(w)
        pts.append(v)
        cells.append(np.arange(start, start + len(v)))
        ids.append(np.full(len(v), w, dtype=np.int64))
        start += len(v)
    if not pts:
        return _vtu(np.zeros((0, 2)), {}, [], 4)
    return _vtu(np.vstack(pts), {"wall_id": np.concatenate(ids)}, cells, 4)


class FrameWriter:
    """Write numbered VTU frames of a world and keep the ``.pvd`` index up to date.

    >>> from pavedem.dem import ContactModel, World
    >>> world = World(dt=1e-5)
    >>> world.set_contact("aggregate", "aggregate", ContactModel(kn=1e6, ks=5e5, damping_n=0.2, friction=0.5))
    >>> ids = world.add_discs([0.0], [0.0], [0.001], density=2650.0)
    >>> world.run(steps=1000, chunk=500, callback=FrameWriter(Path("frames")))  # a frame after every chunk
    >>> sorted(p.name for p in Path("frames").iterdir())
    ['particles.pvd', 'particles_00000.vtu', 'particles_00001.vtu', 'walls_00000.vtu', 'walls_00001.vtu']
    """

    def __init__(self, folder: Path, name: str = "particles") -> None:
        self.folder = Path(folder)
        self.name = name
        self.entries: list[tuple[float, str, str]] = []

    def __call__(self, world) -> None:
        k = len(self.entries)
        pfile = f"{self.name}_{k:05d}.vtu"
        wfile = f"walls_{k:05d}.vtu"
        atomic_write_bytes(self.folder / pfile, particles_vtu(world))
        atomic_write_bytes(self.folder / wfile, walls_vtu(world))
        self.entries.append((world.time, pfile, wfile))
        self._write_pvd()

    def _write_pvd(self) -> None:
        rows = []
        for t, pfile, wfile in self.entries:
            rows.append(f'  <DataSet timestep="{t:.9g}" group="" part="0" file="{pfile}"/>')
            rows.append(f'  <DataSet timestep="{t:.9g}" group="" part="1" file="{wfile}"/>')
        text = (
            '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
            "<Collection>\n" + "\n".join(rows) + "\n</Collection>\n</VTKFile>\n"
        )
        atomic_write_text(self.folder / f"{self.name}.pvd", text)


def write_csv(path: Path, columns: Mapping[str, Sequence[Any] | np.ndarray]) -> Path:
    """Write equal-length columns as a CSV table (atomic)."""
    names = list(columns)
    n = {len(columns[k]) for k in names}
    if len(n) > 1:
        raise ValueError(f"columns of different lengths: { {k: len(columns[k]) for k in names} }")
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(names)
    for row in zip(*(columns[k] for k in names), strict=True):
        w.writerow([f"{v:.10g}" if isinstance(v, (float, np.floating)) else v for v in row])
    atomic_write_text(Path(path), buf.getvalue())
    return Path(path)


def write_hdf5(path: Path, columns: Mapping[str, np.ndarray]) -> Path:
    """Write arrays as datasets of an HDF5 file (for large time series; needs h5py)."""
    try:
        import h5py
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise RuntimeError("HDF5 output needs h5py: pip install 'pavedem[hdf5]'") from exc
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    with h5py.File(tmp, "w") as f:
        for k, v in columns.items():
            f.create_dataset(k, data=np.asarray(v), compression="gzip")
    tmp.replace(path)
    return path
