"""Throughput of the imaging chain (read, segment, contours, all shape indices) on one core.

Prints ``dataset=... particles=... particles_per_s=...`` lines for the generated sample set and the real
ImageGrains photographs (segmented, and with their instance masks). Overlays, file output and the comparison
with the reference outlines are not timed (the comparison runs in a second, untimed pass; its median IoU is
printed as ``median_iou``).
``particles_per_cpu_s`` divides by the process CPU time, which is the fairer figure on a shared machine.

    PYTHONPATH=python python bench/imaging.py [--n 660] [--real tests/data/imagegrains-fh/FH] [--record]

``--record`` also writes the figures as a JSON record under ``bench/records/`` (``bench/_record.py``).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402
from pavedem.imaging.analyze import analyze_path  # noqa: E402
from pavedem.imaging.samples import generate_samples  # noqa: E402
from pavedem.imaging.segment import SegmentConfig  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _record import add_record_options, write_record  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def run(name: str, folders: list[Path], **kw) -> dict:
    analyze_path(folders[0], **kw)  # warm-up (imports, caches)
    t0, c0 = time.perf_counter(), time.process_time()
    rows = []
    for f in folders:
        rows += analyze_path(f, references=False, **kw).rows
    dt, dc = time.perf_counter() - t0, time.process_time() - c0
    d = np.median([r["feret_max_mm"] / r["mm_per_px"] for r in rows]) if rows else 0
    checked = [r for f in folders for r in analyze_path(f, **kw).rows]
    ious = [r["true_outline_iou"] for r in checked if r.get("true_outline_iou") is not None]
    iou = f" median_iou={np.median(ious):.4f}" if ious else ""
    print(
        f"dataset={name} particles={len(rows)} seconds={dt:.2f} particles_per_s={len(rows) / dt:.1f} "
        f"particles_per_cpu_s={len(rows) / dc:.1f} median_feret_px={d:.0f}{iou}"
    )
    return {"dataset": name, "particles": len(rows), "seconds": round(dt, 2), "particles_per_s": round(len(rows) / dt, 1),
            "particles_per_cpu_s": round(len(rows) / dc, 1), "median_feret_px": round(float(d)),
            "median_iou": round(float(np.median(ious)), 4) if ious else None}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=660, help="generated particles")
    ap.add_argument("--real", type=Path, default=REPO / "tests/data/imagegrains-fh/FH", help="ImageGrains FH folder")
    add_record_options(ap)
    a = ap.parse_args()
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    except (AttributeError, OSError):
        pass
    warnings.simplefilter("ignore")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        generate_samples(Path(tmp), n_particles=a.n, seed=1)
        gen_s = time.perf_counter() - t0
        print(f"dataset=generate particles={a.n} seconds={gen_s:.2f}")
        results.append({"dataset": "generate", "particles": a.n, "seconds": round(gen_s, 2)})
        results.append(run("generated", [Path(tmp)]))
    real = [a.real / "train", a.real / "test"]
    results.append(run("real-threshold", real))
    results.append(run("real-texture", real, segment_config=SegmentConfig(method="texture", min_area_px=30)))
    results.append(run("real-masks", real, use_masks=True))
    if a.record:
        write_record("imaging", {"datasets": results}, a.record_dir, notes="one core (sched_setaffinity)")


if __name__ == "__main__":
    main()
