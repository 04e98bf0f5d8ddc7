"""Throughput of the imaging chain (read, segment, contours, all shape indices) on one core.

Prints ``dataset=... particles=... particles_per_s=...`` lines for the generated sample set and the real
ImageGrains photographs (segmented, and with their instance masks). Overlays, file output and the comparison
with the reference outlines are not timed (the comparison runs in a second, untimed pass; its median and
smallest IoU are printed as ``median_iou`` and ``min_iou``, the particles at IoU >= 0.5 as ``iou_ge_half``).
``particles_per_cpu_s`` divides by the process CPU time, which is the fairer figure on a shared machine.
The generated set is the default one (``pavedem samples generate``, seed 20240601) unless ``--seed`` says otherwise.

A last, untimed pass compares the classical segmentation of the photographs (``threshold`` and ``texture``, the
smallest particle 30 px) with their hand-made instance masks (:func:`pavedem.imaging.mask_agreement`): lines
``agreement=METHOD grains=... segmented=... found=... median_iou=...`` (a grain is found at pixel IoU >= 0.5).

    PYTHONPATH=python python bench/imaging.py [--n 660] [--seed S] [--real tests/data/imagegrains-fh/FH] [--record]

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
from pavedem.imaging.analyze import analyze_path, mask_agreement  # noqa: E402
from pavedem.imaging.io import list_images, mask_for, read_image, read_mask  # noqa: E402
from pavedem.imaging.segment import SegmentConfig, segment  # noqa: E402
from pavedem.imaging.synthetic import generate_samples  # noqa: E402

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
    iou = (
        f" median_iou={np.median(ious):.4f} min_iou={min(ious):.4f} iou_ge_half={sum(v >= 0.5 for v in ious)}"
        if ious
        else ""
    )
    print(
        f"dataset={name} particles={len(rows)} seconds={dt:.2f} particles_per_s={len(rows) / dt:.1f} "
        f"particles_per_cpu_s={len(rows) / dc:.1f} median_feret_px={d:.0f}{iou}"
    )
    return {
        "dataset": name,
        "particles": len(rows),
        "seconds": round(dt, 2),
        "particles_per_s": round(len(rows) / dt, 1),
        "particles_per_cpu_s": round(len(rows) / dc, 1),
        "median_feret_px": round(float(d)),
        "median_iou": round(float(np.median(ious)), 4) if ious else None,
        "min_iou": round(float(min(ious)), 4) if ious else None,
        "iou_ge_half": sum(v >= 0.5 for v in ious) if ious else None,
    }


def agreement(method: str, folders: list[Path], min_area_px: int = 30) -> dict:
    """Classical segmentation of the photographs in ``folders`` against their instance masks, summed over images."""
    cfg = SegmentConfig(method=method, min_area_px=min_area_px)
    grains = segmented = 0
    ious: list[float] = []
    for folder in folders:
        for f in list_images(folder):
            grey, _ = read_image(f)
            a = mask_agreement(segment(grey, cfg).full_labels(), read_mask(mask_for(f)))
            grains += a["in_mask"]
            segmented += a["segmented"]
            ious += a["ious"]
    med = round(float(np.median(ious)), 4) if ious else None
    print(f"agreement={method} min_area_px={min_area_px} grains={grains} segmented={segmented} found={len(ious)} "
          f"median_iou={med}")  # fmt: skip
    return {"method": method, "min_area_px": min_area_px, "grains": grains, "segmented": segmented,
            "found": len(ious), "median_iou": med}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=660, help="generated particles")
    ap.add_argument("--seed", type=int, default=20240601, help="seed of the generated set (default: the default set)")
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
        generate_samples(Path(tmp), n_particles=a.n, seed=a.seed)
        gen_s = time.perf_counter() - t0
        print(f"dataset=generate particles={a.n} seconds={gen_s:.2f}")
        results.append({"dataset": "generate", "particles": a.n, "seconds": round(gen_s, 2)})
        results.append(run("generated", [Path(tmp)]))
    real = [a.real / "train", a.real / "test"]
    results.append(run("real-threshold", real))
    results.append(run("real-texture", real, segment_config=SegmentConfig(method="texture", min_area_px=30)))
    results.append(run("real-masks", real, use_masks=True))
    agreements = [agreement(method, real) for method in ("threshold", "texture")]
    if a.record:
        figures = {"seed": a.seed, "datasets": results, "mask_agreement": agreements}
        write_record("imaging", figures, a.record_dir, notes="one core (sched_setaffinity)")


if __name__ == "__main__":
    main()
