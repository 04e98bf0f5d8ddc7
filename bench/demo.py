"""The whole system's benchmark: ``pavedem demo`` (and ``--quick``) timed end to end, stage by stage.

Runs the demo as a user does (``pavedem demo --out DIR``, a fresh temporary folder each time, the embedded
defaults) and prints one line per mode:

    case=demo mode=full wall_s=... cpu_s=... images_s=... database_s=... gan_s=... dem_s=... repose_s=...
    paving_s=... report_s=... seed=...      (one line)

``wall_s`` is the wall time of the whole command (start-up included), the stage times come from the results
folder's ``manifest.json``. ``cpu_s`` is the CPU time of the command and its children (every thread), the
figure to read on a shared machine. The issue's goals: ``--quick`` under 5 minutes, the full demo under 30, on
the 2-core machine.

Usage: python bench/demo.py [--modes quick,full] [--keep DIR] [--record]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _record import add_record_options, write_record  # noqa: E402

MODES = {"quick": ["--quick"], "full": []}


def run_demo(mode: str, out: Path) -> dict:
    """Run ``pavedem demo`` in ``mode`` into ``out``; its wall and CPU time and the manifest's stage times."""
    exe = shutil.which("pavedem") or str(Path(sys.executable).with_name("pavedem"))
    cmd = [exe, "demo", *MODES[mode], "--out", str(out)]
    before = os.times()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = os.times()
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["(no message)"]
        raise SystemExit(f"bench/demo.py: pavedem demo {' '.join(MODES[mode])} failed ({proc.returncode}): {tail[0]}")
    manifest = json.loads((out / "manifest.json").read_text())
    fields: dict = {"case": "demo", "mode": mode, "wall_s": wall}
    fields["cpu_s"] = (after.children_user - before.children_user) + (after.children_system - before.children_system)
    fields.update({f"{stage}_s": s for stage, s in manifest["timings_s"].items()})
    fields["seed"] = manifest["seed"]
    return fields


def fmt(fields: dict) -> str:
    return " ".join(f"{k}={v:.1f}" if isinstance(v, float) else f"{k}={v}" for k, v in fields.items())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--modes", default="quick,full", help="comma-separated: quick, full (default both)")
    p.add_argument("--keep", type=Path, default=None, help="keep the results folders under DIR (default: removed)")
    add_record_options(p)
    args = p.parse_args(argv)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    bad = [m for m in modes if m not in MODES]
    if bad:
        p.error(f"--modes: unknown mode {bad[0]!r}; expected quick or full")
    print(f"# load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    rows = {}
    with tempfile.TemporaryDirectory(prefix="pavedem-bench-demo-") as tmp:
        base = args.keep if args.keep is not None else Path(tmp)
        for mode in modes:
            fields = run_demo(mode, base / f"demo-{mode}")
            print(fmt(fields), flush=True)
            rows[mode] = fields
    if args.record:
        write_record("demo", rows, args.record_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
