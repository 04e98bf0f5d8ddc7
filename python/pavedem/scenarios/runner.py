"""Run a scenario and write its run record.

A run record is one folder, ``OUT/<name>-<UTC time>-<hash8>/``::

    manifest.json     version, git revision, machine, resolved scenario and its hash, seed, time step,
                      timings per stage, every stage's and analysis's figures, the scaling notes
    summary.json      the figures alone
    scenario.json     the resolved scenario (what --resume and sweeps read back)
    series/           walls, energy, contacts (and bodies) recorders as Parquet, and CSV when small
    frames/           ParaView frames (particles_*.vtu, walls_*.vtu, particles.pvd)
    snapshots/        the engine state at every stage end (``--resume`` continues from the last one)
    figures/          final.png and the analyses' figures

It is written under ``OUT/.<folder>.partial`` and renamed when the run completes, so a folder without the
``.partial`` suffix is always a complete record. An interrupted run is continued with
``run_scenario(..., resume=PARTIAL_FOLDER)`` (``pavedem run --resume``), bitwise as if never interrupted.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pavedem import __version__
from pavedem.atomic import atomic_write_bytes, atomic_write_text
from pavedem.dem.output import write_csv
from pavedem.dem.world import World
from pavedem.manifest import library_versions
from pavedem.scenarios.context import RunContext
from pavedem.scenarios.schema import Scenario, ScenarioError, preflight, scenario_from_dict

__all__ = ["RunRecord", "run_scenario", "machine_info", "git_revision"]

PROGRESS = "progress.json"


@dataclass
class RunRecord:
    """A finished run: its folder, manifest and figures; series are read on demand."""

    path: Path
    manifest: dict[str, Any] = field(repr=False)

    @property
    def figures(self) -> dict[str, Any]:
        return self.manifest["figures"]

    @property
    def scenario_hash(self) -> str:
        return self.manifest["scenario_sha256"]

    def series(self, name: str) -> dict[str, np.ndarray]:
        """A recorded series (``walls``, ``energy``, ``contacts``, ``bodies``) as columns."""
        import pyarrow.parquet as pq

        f = self.path / "series" / f"{name}.parquet"
        if not f.is_file():
            raise FileNotFoundError(
                f"{self.path}: no {name} series (recorded: "
                f"{sorted(p.stem for p in (self.path / 'series').glob('*.parquet'))})"
            )
        table = pq.read_table(f)
        return {c: table.column(c).to_numpy() for c in table.column_names}

    def world(self, stage: str | None = None) -> World:
        """The engine state at the end of a stage (default: the last)."""
        snaps = sorted((self.path / "snapshots").glob("*.snapshot"))
        if stage is not None:
            snaps = [s for s in snaps if s.stem.split("_", 1)[1] == stage]
        if not snaps:
            raise FileNotFoundError(f"{self.path}: no snapshot{' of stage ' + stage if stage else ''}")
        return World.load(snaps[-1])

    @classmethod
    def load(cls, path: str | Path) -> RunRecord:
        path = Path(path)
        try:
            manifest = json.loads((path / "manifest.json").read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: not a complete run record ({exc}); run it again or --resume it") from None
        return cls(path, manifest)


def git_revision() -> str | None:
    """The git revision of the package source, when it is a checkout (``+dirty`` with local changes)."""
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        if rev.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        return rev.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def machine_info() -> dict[str, Any]:
    """CPU model, core count, platform and Python version of this machine."""
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "host": platform.node(),
    }


def _jsonable(v: Any) -> Any:
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def _save_state(ctx: RunContext, folder: Path) -> None:
    arrays = {k: v for k, v in ctx.state.items() if isinstance(v, np.ndarray)}
    values = {k: _jsonable(v) for k, v in ctx.state.items() if not isinstance(v, np.ndarray)}
    import io

    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]  # numpy types **kwds against allow_pickle (a bool)
    atomic_write_bytes(folder / "state.npz", buf.getvalue())
    atomic_write_text(folder / "state.json", json.dumps(values, indent=1))


def _load_state(folder: Path) -> dict[str, Any]:
    state: dict[str, Any] = json.loads((folder / "state.json").read_text())
    with np.load(folder / "state.npz") as z:
        state.update({k: z[k] for k in z.files})
    return state


def _new_world(scenario: Scenario, threads: int | None) -> World:
    eng = scenario.engine
    w = World(
        dt=1.0,
        gravity=eng.gravity,
        thickness=eng.thickness,
        domain=eng.domain,
        max_overlap=eng.max_overlap,
        track_energy=eng.track_energy,
        threads=threads if threads is not None else (eng.threads or None),
        sort_every=eng.sort_every,
    )
    for c in scenario.contacts:
        w.set_contact(c.pair[0], c.pair[1], c.model())
    return w


def _record_name(scenario: Scenario) -> str:
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    return f"{scenario.name}-{stamp}-{scenario.hash()[:8]}"


def run_scenario(
    scenario: Scenario,
    out: str | Path = "runs",
    *,
    threads: int | None = None,
    progress: bool = True,
    resume: str | Path | None = None,
    stop_after: int | None = None,
    record_name: str | None = None,
) -> RunRecord:
    """Run ``scenario`` and write its run record under ``out``.

    Parameters
    ----------
    scenario : Scenario
        From :func:`~pavedem.scenarios.load_scenario` (checked again here before anything runs).
    out : path
        Folder that receives the record folder.
    threads : int, optional
        Worker threads (results are bitwise the same for any count).
    progress : bool
        Progress bars on the terminal.
    resume : path, optional
        The ``.partial`` folder of an interrupted run: continue after its last completed stage.
    stop_after : int, optional
        Stop after this stage index, leaving the ``.partial`` folder (what an interruption leaves).
    record_name : str, optional
        Folder name instead of ``<name>-<time>-<hash8>`` (sweeps name their points).

    Returns
    -------
    RunRecord
    """
    problems = preflight(scenario, scenario.name)
    if problems:
        raise ScenarioError(problems)
    if resume is not None:
        partial = Path(resume)
        final = partial.with_name(partial.name.lstrip(".").removesuffix(".partial"))
        done = json.loads((partial / PROGRESS).read_text())
    else:
        out = Path(out)
        name = record_name or _record_name(scenario)
        final = out / name
        if final.exists():
            raise FileExistsError(f"{final}: a run record of that name exists; remove it or choose another name")
        partial = out / f".{name}.partial"
        if partial.exists():
            raise FileExistsError(
                f"{partial}: an interrupted run of that name exists; resume it with --resume {partial}"
            )
        partial.mkdir(parents=True)
        done = {"completed": [], "stages": [], "timings_s": {}, "frames": []}
        atomic_write_text(
            partial / "scenario.json", json.dumps({**scenario.resolved(), "base_dir": str(scenario.base_dir)}, indent=1)
        )

    t_wall: dict[str, float] = dict(done["timings_s"])
    if resume is None:
        world = _new_world(scenario, threads)
        ctx = RunContext(scenario, world, partial, progress)
        t0 = time.perf_counter()
        for g in scenario.geometry:
            g.build(ctx)
        t_wall["geometry"] = time.perf_counter() - t0
    else:
        last = done["completed"][-1]
        world = World.load(partial / "snapshots" / f"{last:02d}_{scenario.stage_label(last)}.snapshot")
        if threads is not None:
            world.configure(threads=threads)
        ctx = RunContext(scenario, world, partial, progress)
        st = done["context"]
        ctx.walls = dict(st["walls"])
        ctx.recorder_ids = dict(st["recorder_ids"])
        ctx.dt_ready = bool(st["dt_ready"])
        ctx._next_frame_t = st["next_frame_t"]
        ctx.state = _load_state(partial)
        ctx.body_ids = np.asarray(ctx.state.get("body_ids", np.zeros(0)), dtype=np.int64)
        if ctx.frames is not None:
            ctx.frames.entries = [tuple(e) for e in done["frames"]]

    for k, stage in enumerate(scenario.stages):
        if k in done["completed"]:
            continue
        label = scenario.stage_label(k)
        ctx.stage_index, ctx.stage_label = k, label
        t0 = time.perf_counter()
        step0 = world.step
        figures = stage.run(ctx) or {}
        figures = {
            "stage": label,
            "kind": stage.kind,
            "steps": world.step - step0,
            "t_end_s": world.time,
            **_jsonable(figures),
        }
        t_wall[f"stage:{label}"] = time.perf_counter() - t0
        if ctx.frames is not None and (not ctx.frames.entries or ctx.frames.entries[-1][0] != world.time):
            ctx.frame()
        ctx.state["body_ids"] = ctx.body_ids
        if scenario.outputs.snapshots:
            world.save(partial / "snapshots" / f"{k:02d}_{label}.snapshot")
            _save_state(ctx, partial)
        done["completed"].append(k)
        done["stages"].append(figures)
        done["timings_s"] = t_wall
        done["frames"] = [list(e) for e in (ctx.frames.entries if ctx.frames else [])]
        done["context"] = {
            "walls": ctx.walls,
            "recorder_ids": ctx.recorder_ids,
            "dt_ready": ctx.dt_ready,
            "next_frame_t": ctx._next_frame_t,
        }
        atomic_write_text(partial / PROGRESS, json.dumps(done, indent=1))
        if stop_after is not None and k >= stop_after:
            return RunRecord(partial, {"figures": {}, "scenario_sha256": scenario.hash(), "partial": True})

    t0 = time.perf_counter()
    analysis_figures: dict[str, Any] = {}
    for k, a in enumerate(scenario.analyses):
        ctx.stage_index, ctx.stage_label = len(scenario.stages) + k, a.kind
        analysis_figures.update(_jsonable(a.analyse(ctx) or {}))
    t_wall["analyses"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    series_rows = _write_series(ctx, partial)
    if scenario.outputs.picture and world.n_bodies:
        from pavedem.dem.plot import draw_world

        draw_world(world, ctx.figure_path("final.png"), title=f"{scenario.name}: t = {world.time:.3f} s")
    t_wall["outputs"] = time.perf_counter() - t0

    elements = int(len(world.elements))
    engine_s = sum(v for k, v in t_wall.items() if k.startswith("stage:"))
    figures = {
        "bodies": world.n_bodies,
        "elements": elements,
        "steps": world.step,
        "t_end_s": world.time,
        "dt_s": ctx.state.get("dt_s"),
        "critical_dt_s": ctx.state.get("critical_dt_s"),
        "element_steps_per_s": elements * world.step / engine_s if engine_s > 0 else None,
        **analysis_figures,
    }
    manifest = {
        "pavedem_version": __version__,
        "git_revision": git_revision(),
        "machine": machine_info(),
        "libraries": library_versions(),
        "command": "pavedem run",
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "scenario": scenario.resolved(),
        "scenario_sha256": scenario.hash(),
        "seed": scenario.seed,
        "threads": world.threads,
        "scaling": scenario.scaling,
        "timings_s": t_wall,
        "wall_s": sum(t_wall.values()),
        "engine_timers_s": world.timers(),
        "stages": done["stages"],
        "figures": figures,
        "series_rows": series_rows,
        "resumed": resume is not None,
    }
    atomic_write_text(
        partial / "summary.json",
        json.dumps({"figures": figures, "stages": done["stages"]}, indent=1, default=str) + "\n",
    )
    atomic_write_text(partial / "manifest.json", json.dumps(manifest, indent=1, default=str) + "\n")
    (partial / PROGRESS).unlink(missing_ok=True)
    os.replace(partial, final)
    return RunRecord(final, manifest)


def _write_series(ctx: RunContext, folder: Path) -> dict[str, int]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = {}
    names = {v: k for k, v in ctx.walls.items()}
    for kind in ctx.recorder_ids:
        cols = ctx.series(kind)
        if kind == "walls" and "wall" in cols:
            cols = {**cols, "wall_name": np.array([names.get(int(i), str(int(i))) for i in cols["wall"]])}
        n = len(next(iter(cols.values()))) if cols else 0
        rows[kind] = n
        table = pa.table({k: np.asarray(v) for k, v in cols.items()})
        path = folder / "series" / f"{kind}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        pq.write_table(table, tmp)
        tmp.replace(path)
        if n <= ctx.scenario.outputs.csv_max_rows:
            write_csv(folder / "series" / f"{kind}.csv", cols)
    return rows


def resume_scenario(partial: str | Path, threads: int | None = None, progress: bool = True) -> RunRecord:
    """Continue an interrupted run from its ``.partial`` folder."""
    partial = Path(partial)
    if not (partial / PROGRESS).is_file():
        if (partial / "manifest.json").is_file():
            raise ValueError(f"{partial}: this run is complete; nothing to resume")
        raise ValueError(f"{partial}: not an interrupted run record (no {PROGRESS}); give the .partial folder")
    data = json.loads((partial / "scenario.json").read_text())
    base = Path(data.pop("base_dir", "."))
    scenario = scenario_from_dict(data, source=f"{partial.name}/scenario.json", base_dir=base)
    return run_scenario(scenario, threads=threads, progress=progress, resume=partial)
