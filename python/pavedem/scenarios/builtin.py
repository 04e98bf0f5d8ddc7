"""The general building blocks every scenario can use.

Geometry: ``box`` (an open-topped box, one polyline wall), ``wall`` (any polyline with a motion).
Stages: ``fill`` (generate the particles, rain them in, settle), ``settle``, ``run``, ``move``.
Analyses: ``bed`` (bed height, solid fraction, coordination, the load a wall carries over the weight).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from pavedem.dem.motion import FIXED, Velocity
from pavedem.scenarios.measure import surface_profile
from pavedem.scenarios.motion_spec import MotionSpec
from pavedem.scenarios.registry import AnalysisSpec, GeometrySpec, Problem, StageSpec, register


def wall_names(scenario) -> set[str]:
    """Names of the walls the scenario's geometry declares."""
    names: set[str] = set()
    for g in scenario.geometry:
        names.update(g.wall_names() if hasattr(g, "wall_names") else [])
    return names


def _missing_walls(scenario, walls: list[str], key: str) -> list[Problem]:
    known = wall_names(scenario)
    return [
        Problem(key, w, f"a wall named in [[geometry]] ({', '.join(sorted(known)) or 'none'})")
        for w in walls
        if w not in known
    ]


# ------------------------------------------------------------------------------------------ geometry


@register
class Box(GeometrySpec):
    """An open-topped box: left side, floor and right side as one polyline wall."""

    kind: Literal["box"] = "box"
    name: str = "box"
    width: float = Field(gt=0, description="inner width [m]")
    height: float = Field(gt=0, description="side height [m]")
    origin: tuple[float, float] = Field((0.0, 0.0), description="lower-left inner corner [m]")
    material: str = "wall"

    def wall_names(self) -> list[str]:
        return [self.name]

    def build(self, ctx) -> None:
        x0, y0 = self.origin
        ctx.add_wall(
            self.name,
            [[x0, y0 + self.height], [x0, y0], [x0 + self.width, y0], [x0 + self.width, y0 + self.height]],
            material=self.material,
        )


@register
class Wall(GeometrySpec):
    """A polyline wall [m] with an optional motion (fixed by default)."""

    kind: Literal["wall"] = "wall"
    name: str
    vertices: list[tuple[float, float]] = Field(min_length=2, description="polyline vertices [m]")
    material: str = "wall"
    closed: bool = False
    pivot: tuple[float, float] | None = Field(None, description="rotation centre [m]")
    motion: MotionSpec | None = None

    def wall_names(self) -> list[str]:
        return [self.name]

    def build(self, ctx) -> None:
        motion = self.motion.motion() if self.motion is not None else FIXED
        ctx.add_wall(
            self.name, self.vertices, material=self.material, motion=motion, closed=self.closed, pivot=self.pivot
        )


# ------------------------------------------------------------------------------------------ stages


@register
class Fill(StageSpec):
    """Generate the ``[particles]`` (sizes from the gradation, by mass), place them without overlap in
    ``region`` above the bed (a rain-in, as a lab pour) and let them settle under gravity.

    The target is one of ``count``, ``solid_area_m2`` (solid area per unit thickness) or ``bed_height``
    (solid area = region width x bed_height x ``solid_fraction``).
    """

    kind: Literal["fill"] = "fill"
    region: tuple[float, float, float, float] = Field(
        description="xmin, xmax, ymin, ymax of the rain-in [m]; ymax = 0 sizes it to the particles"
    )
    count: int | None = Field(None, gt=0, description="number of particles")
    solid_area_m2: float | None = Field(None, gt=0, description="solid area per unit thickness [m^2]")
    bed_height: float | None = Field(None, gt=0, description="settled bed height aimed at [m]")
    solid_fraction: float = Field(0.8, gt=0, lt=1, description="assumed solid fraction of the settled bed")
    settle: bool = Field(True, description="settle after the rain-in")
    ke_ratio: float = Field(1e-6, gt=0, description="settled when kinetic energy < ke_ratio x sum(m g d)")
    max_seconds: float = Field(10.0, gt=0, description="simulated time allowed for settling [s]")

    @model_validator(mode="after")
    def _one_target(self) -> Fill:
        given = [k for k in ("count", "solid_area_m2", "bed_height") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one target of count, solid_area_m2, bed_height (got {given or 'none'})")
        x0, x1, y0, y1 = self.region
        if not x1 > x0 or not (y1 == 0 or y1 > y0):
            raise ValueError(f"region {list(self.region)}: expected xmin < xmax and ymin < ymax (or ymax = 0)")
        return self

    def target_area(self) -> float | None:
        if self.solid_area_m2 is not None:
            return self.solid_area_m2
        if self.bed_height is not None:
            return (self.region[1] - self.region[0]) * self.bed_height * self.solid_fraction
        return None

    def run(self, ctx) -> dict[str, Any]:
        from pavedem.scenarios.generate import add_particles, draw_sizes, make_particles, place_particles
        from pavedem.scenarios.particles import database_path, gradation_of

        sc = ctx.scenario
        p = sc.particles
        gradation = gradation_of(sc)
        rng = ctx.rng()
        size_seed, template_seed, place_seed = (int(s) for s in rng.integers(0, 2**31 - 1, size=3))
        sizes, info = draw_sizes(
            gradation,
            size_seed,
            count=self.count,
            solid_area_m2=self.target_area(),
            cutoff_mm=p.cutoff_mm,
            area_factor=p.area_factor,
            return_info=True,
        )
        pset = make_particles(
            p.kind,
            sizes,
            seed=template_seed,
            density=sc.density(p.material),
            thickness=sc.engine.thickness,
            database=database_path(sc),
            where=p.where or None,
            method=p.method,
            class_match=p.class_match,
            cutoff_mm=p.cutoff_mm,
            dropped_mass_fraction=info["dropped_fraction"],
        )
        x0, x1, y0, y1 = self.region
        if y1 == 0:
            # a loose rain-in (random placement jams near 0.5 in 2D), and at least two layers of the largest grain
            loose = float(np.sum(np.pi * pset.radius_m**2)) / 0.45
            y1 = y0 + max(loose / (x1 - x0), 4.0 * float(np.max(pset.radius_m)))
        x, y, theta = place_particles(pset, (x0, x1, y0, y1), place_seed)
        ids = add_particles(ctx.world, pset, x, y, theta, p.material)
        ctx.particles = pset
        ctx.body_ids = np.concatenate([ctx.body_ids, np.asarray(ids, dtype=np.int64)])
        ctx.state["fill_sizes_mm"] = np.asarray(sizes, dtype=np.float64)
        ctx.ensure_dt()
        ctx.frame()
        figures: dict[str, Any] = {
            "particles": int(len(sizes)),
            "elements": int(len(ctx.world.elements)),
            "solid_mass_kg": float(np.sum(pset.mass_kg)),
            "cutoff_mm": float(p.cutoff_mm),
            "dropped_mass_fraction": float(pset.dropped_mass_fraction),
            "rain_in_top_m": float(y1),
            "d_max_mm": float(np.max(sizes)),
            "d_min_mm": float(np.min(sizes)),
            "particles_sha256": pset.sha256(x, y, theta),
        }
        if self.settle:
            figures["settle_s"] = ctx.settle(self.ke_ratio, self.max_seconds, min_seconds=0.05)
        return figures


@register
class Settle(StageSpec):
    """Run until the kinetic energy falls below ``ke_ratio`` x sum(m g d)."""

    kind: Literal["settle"] = "settle"
    ke_ratio: float = Field(1e-6, gt=0, description="kinetic energy over sum(m g d)")
    max_seconds: float = Field(10.0, gt=0, description="simulated time allowed [s]")
    min_seconds: float = Field(0.0, ge=0, description="run at least this long first [s]")

    def run(self, ctx) -> dict[str, Any]:
        return {"settle_s": ctx.settle(self.ke_ratio, self.max_seconds, self.min_seconds)}


@register
class Run(StageSpec):
    """Run for a fixed simulated time or number of steps."""

    kind: Literal["run"] = "run"
    seconds: float | None = Field(None, gt=0, description="simulated time [s]")
    steps: int | None = Field(None, gt=0, description="time steps")

    @model_validator(mode="after")
    def _one(self) -> Run:
        if (self.seconds is None) == (self.steps is None):
            raise ValueError("give seconds or steps, exactly one")
        return self

    def run(self, ctx) -> dict[str, Any]:
        return {"run_s": ctx.advance(steps=self.steps, seconds=self.seconds)}


@register
class Move(StageSpec):
    """Move walls at a constant velocity for a distance or a time, then stop them (``stop = true``)."""

    kind: Literal["move"] = "move"
    walls: list[str] = Field(min_length=1)
    velocity: tuple[float, float] = Field((0.0, 0.0), description="wall velocity [m/s]")
    omega: float = Field(0.0, description="angular velocity [rad/s]")
    distance: float | None = Field(None, gt=0, description="distance travelled [m]")
    seconds: float | None = Field(None, gt=0, description="duration [s]")
    stop: bool = True

    @model_validator(mode="after")
    def _one(self) -> Move:
        if (self.distance is None) == (self.seconds is None):
            raise ValueError("give distance or seconds, exactly one")
        if self.distance is not None and math.hypot(*self.velocity) == 0:
            raise ValueError("a distance needs a non-zero velocity")
        return self

    def check(self, scenario) -> list[Problem]:
        return _missing_walls(scenario, self.walls, "walls")

    def run(self, ctx) -> dict[str, Any]:
        motion = Velocity(vx=self.velocity[0], vy=self.velocity[1], omega=self.omega)
        for name in self.walls:
            ctx.set_motion(name, motion)
        if self.seconds is not None:
            seconds = self.seconds
        else:
            assert self.distance is not None  # validated: a distance or a duration
            seconds = self.distance / math.hypot(*self.velocity)
        ran = ctx.advance(seconds=seconds)
        if self.stop:
            for name in self.walls:
                ctx.set_motion(name, FIXED)
        return {"move_s": ran}


# ------------------------------------------------------------------------------------------ analyses


@register
class Bed(AnalysisSpec):
    """A settled bed: its height, solid fraction and coordination, and the load a wall carries."""

    kind: Literal["bed"] = "bed"
    wall: str | None = Field(None, description="wall whose vertical load is compared with the weight")
    window: tuple[float, float] | None = Field(None, description="x range measured [m]; default all")
    bins: int = Field(20, ge=2, description="columns of the surface profile")

    def check(self, scenario) -> list[Problem]:
        problems = _missing_walls(scenario, [self.wall], "wall") if self.wall else []
        if self.window is not None and not self.window[0] < self.window[1]:
            problems.append(Problem("window", list(self.window), "expected x0 < x1 [m]"))
        return problems

    def analyse(self, ctx) -> dict[str, Any]:
        w = ctx.world
        el = w.elements
        x0, x1 = self.window or (float(el[:, 0].min()), float(el[:, 0].max()))
        # self.bins columns (one when every element has the same x)
        top = surface_profile(el[:, 0], el[:, 1] + el[:, 2], x0, x1, (x1 - x0) / self.bins if x1 > x0 else 1.0).top
        height = float(np.nanmedian(top))
        floor = float(np.min(el[:, 1] - el[:, 2]))
        pos = w.positions
        inside = (pos[:, 0] >= x0) & (pos[:, 0] <= x1) & (pos[:, 1] <= height)
        density = ctx.scenario.density(ctx.scenario.particles.material) if ctx.scenario.particles else 2650.0
        solid = float(np.sum(w.masses[inside])) / (density * w.thickness)
        figures: dict[str, Any] = {
            "bed_height_m": height - floor,
            "solid_fraction": solid / max((x1 - x0) * (height - floor), 1e-300),
            "coordination_number": w.coordination_number(),
            "kinetic_ratio": ctx.kinetic_ratio(),
        }
        if self.wall:
            weight = float(np.sum(w.masses)) * math.hypot(*ctx.scenario.engine.gravity)
            figures["load_over_weight"] = -w.wall_state(ctx.wall(self.wall))["fy"] / weight if weight else math.nan
        return figures
