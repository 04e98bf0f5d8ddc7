"""The run context: what stages and analyses see of a running scenario.

It owns the world, the names of the walls, the particles of the fill, the recorders, a scratch ``state``
that survives ``--resume``, and :meth:`RunContext.advance`, which runs the engine in chunks aligned to the
frame period (so frames fall on the same steps whatever drives the run) and shows progress.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from pavedem.dem.motion import FIXED, Motion
from pavedem.dem.output import FrameWriter
from pavedem.dem.world import SimulationError, World
from pavedem.scenarios.schema import MAX_STEPS, Scenario

__all__ = ["RunContext"]

#: Steps per engine call when nothing else sets the chunk (large enough that Python costs nothing).
CHUNK = 5000


class RunContext:
    """State of one run, handed to every geometry builder, stage and analysis."""

    def __init__(self, scenario: Scenario, world: World, out: Path, progress: bool = True) -> None:
        self.scenario = scenario
        self.world = world
        self.out = Path(out)
        self.progress = progress
        self.walls: dict[str, int] = {}
        self.particles: Any = None
        self.body_ids = np.zeros(0, dtype=np.int64)
        #: Scratch values kept across stages and ``--resume`` (NumPy arrays and JSON values).
        self.state: dict[str, Any] = {}
        self.recorder_ids: dict[str, int] = {}
        self.stage_index = -1
        self.stage_label = ""
        self.frames: FrameWriter | None = FrameWriter(self.out / "frames") if scenario.outputs.frames else None
        self._next_frame_t: float | None = None
        self.dt_ready = False

    # ------------------------------------------------------------------ geometry
    def add_wall(
        self,
        name: str,
        vertices,
        material: str = "wall",
        motion: Motion = FIXED,
        closed: bool = False,
        pivot: tuple[float, float] | None = None,
    ) -> int:
        """Add a named wall [m]; names are unique within a run."""
        if name in self.walls:
            raise ValueError(f"a wall named {name!r} exists already; give each wall its own name")
        self.walls[name] = self.world.add_wall(vertices, material=material, closed=closed, motion=motion, pivot=pivot)
        return self.walls[name]

    def wall(self, name: str) -> int:
        try:
            return self.walls[name]
        except KeyError:
            raise ValueError(f"no wall named {name!r}; the walls are {sorted(self.walls)}") from None

    def set_motion(self, name: str, motion: Motion) -> None:
        self.world.set_wall_motion(self.wall(name), motion)

    # ------------------------------------------------------------------ randomness
    def rng(self, stage: int | None = None) -> np.random.Generator:
        """A generator seeded by the scenario's seed and the stage index (the same on resume)."""
        index = self.stage_index if stage is None else stage
        return np.random.default_rng([self.scenario.seed, index + 1])

    def seed_for(self, stage: int | None = None) -> int:
        """An integer seed derived like :meth:`rng`, for APIs that take an int."""
        return int(self.rng(stage).integers(0, 2**31 - 1))

    # ------------------------------------------------------------------ time step and recorders
    def ensure_dt(self) -> float:
        """Fix the time step (``engine.dt`` or ``dt_factor`` x critical) and start the recorders, once."""
        if self.dt_ready:
            return self.world.dt
        eng = self.scenario.engine
        if self.world.n_bodies == 0:
            raise SimulationError("the world has no bodies yet: a fill stage (or bodies) must come before running")
        critical = self.world.critical_dt()
        dt = eng.dt if eng.dt is not None else eng.dt_factor * critical
        if dt > critical:
            raise SimulationError(
                f"engine.dt = {dt:.4g} s exceeds the critical estimate {critical:.4g} s; "
                f"lower engine.dt or use engine.dt_factor"
            )
        self.world.configure(dt=dt)
        self.state["dt_s"] = dt
        self.state["critical_dt_s"] = critical
        rec = self.scenario.recorders
        for kind in ("walls", "energy", "contacts", "bodies"):
            cfg = getattr(rec, kind)
            if cfg is not None:
                self.recorder_ids[kind] = self.world.add_recorder(kind, every=cfg.steps(dt))
        period = self.scenario.outputs.frames_period
        self._next_frame_t = (self.world.time + period) if period else None
        self.dt_ready = True
        return dt

    def series(self, kind: str) -> dict[str, np.ndarray]:
        """Everything a recorder (``walls``, ``energy``, ``contacts``, ``bodies``) has recorded so far."""
        if kind not in self.recorder_ids:
            raise ValueError(f"no {kind!r} recorder in this run; enable it under [recorders]")
        return self.world.recorder(self.recorder_ids[kind])

    def wall_series(self, name: str) -> dict[str, np.ndarray]:
        """The walls recorder's rows of one named wall."""
        return self.world.wall_series(self.recorder_ids["walls"], self.wall(name))

    # ------------------------------------------------------------------ running
    def frame(self) -> None:
        if self.frames is not None:
            self.frames(self.world)

    def advance(
        self,
        steps: int | None = None,
        seconds: float | None = None,
        until: Callable[[World], bool] | None = None,
        check_every: int | None = None,
        max_seconds: float | None = None,
        label: str = "",
    ) -> float:
        """Run the engine; returns the simulation time advanced [s].

        Give ``steps`` or ``seconds`` (a fixed length), or ``until`` (a criterion on the world checked every
        ``check_every`` steps, failing with :class:`SimulationError` after ``max_seconds``).
        """
        w = self.world
        dt = self.ensure_dt()
        if until is None and (steps is None) == (seconds is None):
            raise ValueError("advance: give steps or seconds (or an until criterion)")
        if seconds is not None:
            steps = max(0, math.ceil(round(seconds / dt, 9)))
        every = int(check_every or max(1, round(0.01 / dt)))  # steps between checks of `until`
        if until is None:
            assert steps is not None  # given, or from seconds
            total = int(steps)
        else:
            total = math.ceil(round((max_seconds or 10.0) / dt, 9)) if steps is None else int(steps)
        if total > MAX_STEPS:  # a length in seconds is only a step count once dt is known: bounded here
            raise SimulationError(
                f"{label or self.stage_label}: {total * dt:.3g} s of simulated time is {total:.3g} time steps at "
                f"dt = {dt:.3g} s, more than the {MAX_STEPS:.0e} one stage may run; shorten the stage"
            )
        t0 = w.time
        period = self.scenario.outputs.frames_period or 0.0  # set whenever _next_frame_t is
        bar = None
        if self.progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=total, unit="step", desc=label or self.stage_label, leave=False, mininterval=1.0)
        try:
            done = 0
            while done < total:
                # stop at the next criterion check (every `every` steps from the start) and the next frame
                k = total - done
                k = min(k, CHUNK) if until is None else min(k, every - done % every)
                if self._next_frame_t is not None:
                    k = max(1, min(k, math.ceil(round((self._next_frame_t - w.time) / dt, 9))))
                w.run(steps=k)
                done += k
                if bar is not None:
                    bar.update(k)
                if self._next_frame_t is not None and w.time >= self._next_frame_t - 0.5 * dt:
                    self.frame()
                    self._next_frame_t += period
                if until is not None and done % every == 0 and until(w):
                    return w.time - t0
            if until is not None:
                raise SimulationError(
                    f"{label or self.stage_label}: criterion not met within {max_seconds} s of "
                    "simulated time; raise max_seconds or relax the criterion"
                )
        finally:
            if bar is not None:
                bar.close()
        return w.time - t0

    def kinetic_ratio(self) -> float:
        """Kinetic energy over the bodies' potential-energy scale sum(m g d) (dimensionless)."""
        w = self.world
        kt, kr = w.kinetic_energy()
        g = math.hypot(*self.scenario.engine.gravity) or 9.81
        el = w.elements
        d = 2.0 * float(np.median(el[:, 2])) if len(el) else 1.0
        scale = float(np.sum(w.masses)) * g * d
        return (kt + kr) / scale if scale > 0 else 0.0

    def settle(
        self,
        ke_ratio: float = 1e-6,
        max_seconds: float = 10.0,
        min_seconds: float = 0.0,
        check_seconds: float = 0.01,
        label: str = "",
    ) -> float:
        """Run until the kinetic energy falls below ``ke_ratio`` x sum(m g d); returns the time taken [s]."""
        dt = self.ensure_dt()
        t0 = self.world.time
        if min_seconds > 0:
            self.advance(seconds=min_seconds, label=label)
        check = max(1, round(check_seconds / dt))
        remaining = max(max_seconds - (self.world.time - t0), check * dt)
        try:
            self.advance(
                until=lambda w: self.kinetic_ratio() < ke_ratio, check_every=check, max_seconds=remaining, label=label
            )
        except SimulationError as exc:
            if "criterion not met" not in str(exc):
                raise
            raise SimulationError(
                f"{label or self.stage_label}: not settled within {max_seconds} s of simulated time "
                f"(kinetic ratio {self.kinetic_ratio():.2e} > ke_ratio {ke_ratio:g}); raise "
                "max_seconds, add rolling resistance or relax ke_ratio"
            ) from None
        return self.world.time - t0

    # ------------------------------------------------------------------ outputs
    def figure_path(self, name: str) -> Path:
        path = self.out / "figures" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        return path
