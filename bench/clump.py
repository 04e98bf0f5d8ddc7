"""Benchmark: clump templates per second, and the import of the 660-particle sample set.

Prints ``templates_per_s=...`` (bubble pack at the default settings, with mass properties and the
fidelity report, one core, over the 660 contours) and ``import_660_s=...`` (``import_analysis`` of the
analysed 660-particle sample set into a new database, templates included). The sample set is made with
``pavedem samples generate`` and ``pavedem images analyze`` unless ``--analysis DIR`` gives an existing
analysis folder.

    PYTHONPATH=python python bench/clump.py [--analysis DIR] [--keep DIR] [--record]

``--record`` also writes the figures as a JSON record under ``bench/records/`` (``bench/_record.py``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core, set before numpy is imported (in main)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _record import add_record_options, write_record  # noqa: E402


def make_sample_set(work: Path) -> Path:
    """``pavedem samples generate`` then ``pavedem images analyze``, in a subprocess."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "python")}
    code = (
        "import sys, typer; from pavedem.imaging.cli import images_app, samples_app; cli = typer.Typer(); "
        "cli.add_typer(samples_app, name='samples'); cli.add_typer(images_app, name='images'); cli(sys.argv[1:])"
    )
    for args in (
        ["samples", "generate", "--out", str(work / "samples")],
        ["images", "analyze", str(work / "samples"), "--out", str(work / "analysis")],
    ):
        subprocess.run(
            [sys.executable, "-c", code, *args], check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
        )
    return work / "analysis"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--analysis", type=Path, help="an existing `pavedem images analyze` folder of the sample set")
    parser.add_argument("--keep", type=Path, help="folder for the sample set and database (default: a temporary one)")
    add_record_options(parser)
    args = parser.parse_args()

    import numpy as np
    from pavedem.database import import_analysis
    from pavedem.shape.templates import make_template

    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        analysis = args.analysis or make_sample_set(work)
        setup_s = time.perf_counter() - t0
        with np.load(analysis / "contours.npz") as npz:
            contours = [npz[k] for k in npz.files]
        make_template(contours[0])  # warm imports
        t0 = time.perf_counter()
        templates = [make_template(c) for c in contours]
        dt = time.perf_counter() - t0
        cov = np.array([t.fidelity["coverage"] for t in templates])
        out = np.array([t.fidelity["outside_fraction"] for t in templates])
        peb = np.array([len(t.pebbles) for t in templates])

        db = work / "bench.sqlite"
        for suffix in ("", "-wal", "-shm"):
            Path(f"{db}{suffix}").unlink(missing_ok=True)
        t0 = time.perf_counter()
        report = import_analysis(db, analysis, progress=False)
        import_s = time.perf_counter() - t0

    print(
        f"particles={len(contours)} median_contour_points={int(np.median([len(c) for c in contours]))} "
        f"sample_set_setup_s={setup_s:.1f}"
    )
    print(
        f"pebbles_median={np.median(peb):.0f} coverage_min={cov.min():.4f} coverage_median={np.median(cov):.4f} "
        f"outside_fraction_max={out.max():.2e}"
    )
    print(f"templates_per_s={len(contours) / dt:.1f}")
    print(f"import_660_s={import_s:.2f} (particles={report.n_imported} templates={report.n_templates})")
    if args.record:
        write_record(
            "clump",
            {
                "particles": len(contours),
                "median_contour_points": int(np.median([len(c) for c in contours])),
                "sample_set_setup_s": round(setup_s, 1),
                "pebbles_median": float(np.median(peb)),
                "coverage_min": round(float(cov.min()), 4),
                "coverage_median": round(float(np.median(cov)), 4),
                "outside_fraction_max": float(f"{out.max():.2e}"),
                "templates_per_s": round(len(contours) / dt, 1),
                "import_660_s": round(import_s, 2),
                "imported": report.n_imported,
                "templates": report.n_templates,
            },
            args.record_dir,
        )


if __name__ == "__main__":
    main()
