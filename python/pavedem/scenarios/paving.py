"""Paver pre-compaction in 2D: a tamper bar and a screed plate pass over a loose aggregate layer.

The model follows the paper's section 5 (a 2D paving model in which a paver's tamper and screed pre-compact a
loose layer; forces on both tools recorded against time, the work done as the area under them) with the tool
geometry of a Vögele-type screed (see ``docs/paving.md`` for every source):

* a rigid base plate at y = 0 carries the loose layer, laid between x = 0 and x = ``layer_length``;
* the paver moves in +x at the paving speed. The tamper bar (width ``tamper_width`` in the paving direction,
  chamfered leading bottom edge) leads and oscillates vertically with the stroke ``tamper_stroke`` at
  ``tamper_frequency``; the screed plate (length ``screed_length``) follows, its leading edge raised by
  ``attack_rise`` over its length (the angle of attack);
* the screed is either held at a set height (its trailing edge at ``screed_height``) or floats: it is
  force-controlled under its weight per metre of width (the engine's servo wall) with the paving speed
  superposed, and the tamper follows its height.

Everything is per metre of width (the engine's bodies are 1 m thick, as in PFC2D), in SI units.

The engine-level pieces (:func:`tool_polygons`, :class:`PaverKinematics`, the measurements) work on a plain
:class:`pavedem.dem.World`; the scenario plug-ins at the end of the module (:class:`Paver`, :class:`Pave`,
:class:`Paving`) wire them to the scenario runner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pavedem.dem import Servo, Velocity, World, constant, sine
from pavedem.scenarios.measure import SurfaceProfile, surface_profile

#: Paving speed of the shipped scenarios before scaling [m/s] (5 m/min; 3-6 m/min in practice).
REAL_PAVING_SPEED = 5.0 / 60.0


# ---------------------------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class ToolGeometry:
    """Shapes of the two tools in the paving direction (+x), in metres.

    Attributes
    ----------
    screed_length : float
        Plate depth in the paving direction [m].
    screed_thickness : float
        Plate body height drawn above the plate bottom [m] (only its outline matters).
    attack_rise : float
        Height of the plate's leading edge above its trailing edge [m] (the angle of attack).
    nose_radius : float
        Radius of the rounded leading edge of the plate [m].
    tamper_width : float
        Tamper bar width in the paving direction [m].
    tamper_height : float
        Drawn height of the bar [m].
    chamfer_width, chamfer_height : float
        The chamfer cut from the bar's leading bottom corner [m].
    gap : float
        Clear gap between the bar's rear face and the plate's leading edge [m].
    """

    screed_length: float
    screed_thickness: float
    attack_rise: float
    nose_radius: float
    tamper_width: float
    tamper_height: float
    chamfer_width: float
    chamfer_height: float
    gap: float

    @property
    def attack_angle(self) -> float:
        """Angle of attack [rad]."""
        return math.atan2(self.attack_rise, self.screed_length)

    @property
    def paver_length(self) -> float:
        """From the plate's trailing edge to the bar's leading face [m]."""
        return self.screed_length + self.gap + self.tamper_width

    def screed_polygon(self, x_trailing: float, y_trailing: float) -> np.ndarray:
        """Closed outline of the plate (counter-clockwise, first vertex not repeated), trailing edge bottom at
        ``(x_trailing, y_trailing)``: a straight inclined bottom, a rounded nose, a flat top."""
        x0, y0 = x_trailing, y_trailing
        x1, y1 = x0 + self.screed_length, y0 + self.attack_rise
        top = y1 + self.screed_thickness
        r = min(self.nose_radius, 0.5 * self.screed_thickness)
        pts = [(x0, y0), (x1 - r, y1 - r * math.tan(self.attack_angle))]
        # quarter circle from the bottom of the nose to its front, then up the front face
        cx, cy = x1 - r, y1 - r * math.tan(self.attack_angle) + r
        for a in np.linspace(-0.5 * math.pi, 0.0, 7)[1:]:
            pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
        pts += [(x1, top), (x0, top)]
        return np.asarray(pts, dtype=np.float64)

    def tamper_polygon(self, x_rear: float, y_bottom: float) -> np.ndarray:
        """Closed outline of the bar (counter-clockwise), rear face at ``x_rear``, flat bottom at ``y_bottom``,
        the chamfer on the leading (+x) bottom corner."""
        x0, x1 = x_rear, x_rear + self.tamper_width
        y0, y1 = y_bottom, y_bottom + self.tamper_height
        return np.asarray(
            [(x0, y0), (x1 - self.chamfer_width, y0), (x1, y0 + self.chamfer_height), (x1, y1), (x0, y1)],
            dtype=np.float64,
        )


def impacts_per_position(frequency: float, tamper_width: float, speed: float) -> float:
    """Tamper impacts each point of the layer receives: n = f w / v (frequency, bar width, paving speed)."""
    return frequency * tamper_width / speed


# ---------------------------------------------------------------------------------------------- kinematics
@dataclass
class PaverKinematics:
    """The walls of one paver and their motions, in a :class:`World`.

    Build with :meth:`add`; call :meth:`start` at the beginning of the pass and :meth:`follow` between engine
    calls (it keeps the tamper's mean height on a floating screed).

    Attributes
    ----------
    speed : float
        Paving speed [m/s].
    frequency : float
        Tamper frequency [Hz].
    stroke : float
        Tamper stroke (peak to peak) [m].
    floating : bool
        Screed force-controlled under ``screed_weight`` instead of held at its height.
    screed_weight : float
        Weight of the floating screed per metre of width [N/m].
    servo_gain, servo_max_speed : float
        Servo law of the floating screed: vertical speed = gain x (weight - reaction), clipped [m/(s N), m/s].
    """

    geometry: ToolGeometry
    speed: float
    frequency: float
    stroke: float
    screed_height: float
    tamper_below_screed: float
    floating: bool = False
    screed_weight: float = 0.0
    servo_gain: float = 1e-6
    servo_max_speed: float = 0.05
    screed_vibration_amplitude: float = 0.0
    screed_vibration_frequency: float = 0.0
    tamper: int = -1
    screed: int = -1
    x_start: float = 0.0
    t_start: float = 0.0
    _tamper_vy_offset: float = field(default=0.0, repr=False)

    @property
    def tamper_bdc(self) -> float:
        """Height of the bar's bottom at its bottom dead centre, at the start [m]: the plate's leading edge
        height minus ``tamper_below_screed``."""
        return self.screed_height + self.geometry.attack_rise - self.tamper_below_screed

    def add(self, world: World, x_trailing: float, material: str = "wall", add_wall=None) -> tuple[int, int]:
        """Add the screed (trailing edge at ``x_trailing``) and the tamper bar (top dead centre), fixed for now.

        ``add_wall(name, vertices, material, closed)`` may replace ``world.add_wall`` (the runner's context).
        Returns (tamper, screed) wall ids.
        """
        g = self.geometry
        self.x_start = x_trailing
        screed = g.screed_polygon(x_trailing, self.screed_height)
        tamper = g.tamper_polygon(x_trailing + g.screed_length + g.gap, self.tamper_bdc + self.stroke)
        if add_wall is None:
            self.screed = world.add_wall(screed, material, closed=True)
            self.tamper = world.add_wall(tamper, material, closed=True)
        else:
            self.screed = add_wall("screed", screed, material, True)
            self.tamper = add_wall("tamper", tamper, material, True)
        return self.tamper, self.screed

    def _tamper_motion(self, extra_vy: float = 0.0) -> Velocity:
        # y(t) - y(t0) = A (cos(w (t - t0)) - 1): starts at top dead centre; vy = A w sin(w (t - t0) + pi)
        w = 2.0 * math.pi * self.frequency
        amp = 0.5 * self.stroke * w
        vy = sine(amp, self.frequency, math.pi - w * self.t_start)
        if extra_vy:
            vy = vy + constant(extra_vy)
        return Velocity(vx=constant(self.speed), vy=vy)

    def _screed_motion(self):
        vib = None
        if self.screed_vibration_amplitude > 0 and self.screed_vibration_frequency > 0:
            w = 2.0 * math.pi * self.screed_vibration_frequency
            vib = sine(self.screed_vibration_amplitude * w, self.screed_vibration_frequency, -w * self.t_start)
        if self.floating:
            return Servo(
                axis=(0.0, -1.0),
                target=self.screed_weight,
                gain=self.servo_gain,
                max_speed=self.servo_max_speed,
                base_vx=constant(self.speed),
                base_vy=vib if vib is not None else 0.0,
            )
        return Velocity(vx=constant(self.speed), vy=vib if vib is not None else 0.0)

    def start(self, world: World, set_motion=None) -> None:
        """Set both tools moving from the world's current time."""
        self.t_start = world.time
        set_motion = set_motion or (lambda wall, m: world.set_wall_motion(wall, m))
        set_motion(self.tamper, self._tamper_motion())
        set_motion(self.screed, self._screed_motion())

    def tamper_oscillation(self, t: float) -> float:
        """The bar's prescribed vertical displacement from its start at time t [m]."""
        return 0.5 * self.stroke * (math.cos(2.0 * math.pi * self.frequency * (t - self.t_start)) - 1.0)

    def follow(self, world: World, horizon: float, set_motion=None) -> None:
        """On a floating screed, steer the bar's mean height onto the screed's over the next ``horizon`` seconds
        (a constant correction velocity on top of the oscillation). Does nothing for a held screed."""
        if not self.floating:
            return
        set_motion = set_motion or (lambda wall, m: world.set_wall_motion(wall, m))
        screed_dy = world.wall_state(self.screed)["dy"]
        t = world.time
        # where the bar will be at t + horizon without correction, against where it should be
        tamper_dy = world.wall_state(self.tamper)["dy"]
        mean_now = tamper_dy - self.tamper_oscillation(t)
        vib_dy = 0.0
        if self.screed_vibration_amplitude > 0 and self.screed_vibration_frequency > 0:
            vib_dy = self.screed_vibration_amplitude * math.sin(
                2.0 * math.pi * self.screed_vibration_frequency * (t - self.t_start)
            )
        err = (screed_dy - vib_dy) - mean_now
        self._tamper_vy_offset = err / horizon
        set_motion(self.tamper, self._tamper_motion(self._tamper_vy_offset))

    def trailing_x(self, world: World) -> float:
        """Current x of the plate's trailing edge [m]."""
        return self.x_start + world.wall_state(self.screed)["dx"]


# ---------------------------------------------------------------------------------------------- measurements
def raster_solid(world: World, x0: float, x1: float, y0: float, y1: float, cell: float) -> np.ndarray:
    """Boolean raster (rows = y, cols = x) of the union of all contact elements in a window, cell size ``cell``."""
    nx = max(1, int(math.ceil((x1 - x0) / cell)))
    ny = max(1, int(math.ceil((y1 - y0) / cell)))
    img = np.zeros((ny, nx), dtype=bool)
    el = world.elements
    sel = (
        (el[:, 0] + el[:, 2] > x0)
        & (el[:, 0] - el[:, 2] < x1)
        & (el[:, 1] + el[:, 2] > y0)
        & (el[:, 1] - el[:, 2] < y1)
    )
    xs = x0 + (np.arange(nx) + 0.5) * cell
    ys = y0 + (np.arange(ny) + 0.5) * cell
    for x, y, r in el[sel, :3]:
        i0 = max(0, int((x - r - x0) / cell))
        i1 = min(nx, int((x + r - x0) / cell) + 2)
        j0 = max(0, int((y - r - y0) / cell))
        j1 = min(ny, int((y + r - y0) / cell) + 2)
        if i0 >= i1 or j0 >= j1:
            continue
        dx = xs[i0:i1] - x
        dy = ys[j0:j1, None] - y
        img[j0:j1, i0:i1] |= dx[None, :] ** 2 + dy**2 <= r * r
    return img


def _surface(world: World, x0: float, x1: float, bin_width: float) -> SurfaceProfile | None:
    """The surface profile of the world's elements over [x0, x1] (:mod:`pavedem.scenarios.measure`); None when
    the range is empty (x1 <= x0)."""
    if not x1 > x0:
        return None
    el = world.elements
    return surface_profile(el[:, 0], el[:, 1] + el[:, 2], x0, x1, bin_width)


def layer_window(world: World, x0: float, x1: float, bin_width: float, cell: float, base_y: float = 0.0) -> dict:
    """Solid fraction and thickness of the layer between x0 and x1.

    The thickness is the mean surface height (top of the highest element per bin of about ``bin_width``, the
    bins of :func:`pavedem.scenarios.measure.surface_profile`); the solid fraction is the solid area of the
    elements (their union, rasterised at ``cell``) under that surface divided by the area under it. All NaN for
    an empty range or one without elements.
    """
    p = _surface(world, x0, x1, bin_width)
    if p is None or p.empty.all():
        return {"solid_fraction": float("nan"), "thickness_m": float("nan"), "thickness_std_m": float("nan")}
    xc, h = p.centres, p.top - base_y
    hmax = float(np.nanmax(h))
    img = raster_solid(world, x0, x1, base_y, base_y + hmax, cell)
    ny, nx = img.shape
    xs = x0 + (np.arange(nx) + 0.5) * cell
    ys = (np.arange(ny) + 0.5) * cell
    hx = np.interp(xs, xc[np.isfinite(h)], h[np.isfinite(h)])
    under = ys[:, None] <= hx[None, :]
    return {
        "solid_fraction": float((img & under).sum() / max(1, under.sum())),
        "thickness_m": float(np.nanmean(h)),
        "thickness_std_m": float(np.nanstd(h)),
    }


def work_measures(
    t: np.ndarray, step: np.ndarray, fx: np.ndarray, fy: np.ndarray, work: np.ndarray, work0: float | None = None
) -> dict:
    """Work a tool did over a record: engine work (integral of F . v dt, J per metre of width) and the paper's
    measure, the area under the contact-force magnitude against the time step (N x steps per metre), plus the
    impulse of that magnitude (integral |F| dt, N s per metre), which does not depend on the time step.

    Forces are sampled every few steps; each sample stands for the steps since the previous one. ``work0`` is
    the tool's accumulated work at the start (default: the first record's).
    """
    f = np.hypot(fx, fy)
    if len(t) == 0:
        return {"work_j_per_m": 0.0, "force_step_area": 0.0, "impulse_n_s_per_m": 0.0, "peak_force_n_per_m": 0.0}
    dstep = np.diff(np.concatenate([[step[0] - (step[1] - step[0]) if len(step) > 1 else step[0]], step]))
    dt = np.diff(np.concatenate([[t[0] - (t[1] - t[0]) if len(t) > 1 else t[0]], t]))
    return {
        "work_j_per_m": float(work[-1] - (work[0] if work0 is None else work0)),
        "force_step_area": float(np.sum(f * dstep)),
        "impulse_n_s_per_m": float(np.sum(f * dt)),
        "peak_force_n_per_m": float(f.max()),
    }


def smooth_bins(x: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Mean of ``y`` over the samples whose ``x`` falls in each bin of ``edges`` (NaN for empty bins)."""
    k = np.searchsorted(edges, x, side="right") - 1
    ok = (k >= 0) & (k < len(edges) - 1)
    s = np.bincount(k[ok], weights=y[ok], minlength=len(edges) - 1)
    c = np.bincount(k[ok], minlength=len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(c > 0, s / np.maximum(c, 1), np.nan)


def drift(values: np.ndarray) -> float:
    """Relative change between the means of the middle and the last third of a series (NaN-aware):
    |mean(last) - mean(middle)| / |mean(last)|. Near 0 once a series has flattened out."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if len(v) < 3:
        return float("nan")
    n = len(v) // 3
    mid, last = v[n : 2 * n], v[2 * n :]
    ref = abs(float(np.mean(last)))
    return float(abs(np.mean(last) - np.mean(mid)) / ref) if ref > 0 else float("nan")


# ============================================================================================== plug-ins
from typing import Any, Literal  # noqa: E402

from pydantic import Field, model_validator  # noqa: E402

from pavedem.dem.motion import FIXED  # noqa: E402
from pavedem.scenarios.particles import largest_size_m  # noqa: E402
from pavedem.scenarios.registry import AnalysisSpec, GeometrySpec, Problem, StageSpec, register  # noqa: E402

#: Key of the paver's settings in ``ctx.state`` (kept across ``--resume``).
PAVER_STATE = "paver"
#: Key of what the pave stage recorded for the analysis.
PASS_STATE = "paving_pass"


def _paver_of(scenario) -> Paver | None:
    for g in scenario.geometry:
        if getattr(g, "kind", "") == "paver":
            return g
    return None


@register
class Paver(GeometrySpec):
    """A paver over a base plate: the walls ``base``, ``start_wall`` / ``end_wall`` (they hold the loose layer
    while it is laid; the pave stage takes ``start_wall`` away), ``back_wall`` (fixed at the screed's trailing
    edge at the start: the material the paver leaves behind rests against it instead of slumping out to the
    left, as a paver starting on a finished joint), ``tamper`` and ``screed``.

    The layer is laid by a fill stage between x = 0 and ``layer_length`` on the base at y = 0. At the start the
    paver stands to the left of the layer (the tamper's leading face at ``start_x`` < 0) and moves in +x.
    Heights are above the base plate; lengths in the paving direction.
    """

    kind: Literal["paver"] = "paver"
    layer_length: float = Field(1.0, gt=0, description="length of the loose layer [m]")
    layer_thickness: float = Field(0.05, gt=0, description="loose layer thickness the fill lays [m]")
    side_height: float = Field(0.2, gt=0, description="height of the start and end walls [m]")
    base_margin: float = Field(0.05, ge=0, description="base plate beyond the layer end [m]")
    screed_height: float = Field(0.04, gt=0, description="height of the screed's trailing edge [m]")
    screed_length: float = Field(0.33, gt=0, description="screed plate depth in the paving direction [m]")
    screed_thickness: float = Field(0.03, gt=0, description="drawn height of the screed plate [m]")
    attack_rise: float = Field(0.004, ge=0, description="leading edge above trailing edge (angle of attack) [m]")
    nose_radius: float = Field(0.01, ge=0, description="radius of the screed's rounded leading edge [m]")
    tamper_width: float = Field(0.02, gt=0, description="tamper bar width in the paving direction [m]")
    tamper_height: float = Field(0.1, gt=0, description="drawn height of the tamper bar [m]")
    chamfer_width: float = Field(0.01, ge=0, description="chamfer of the bar's leading edge, horizontal [m]")
    chamfer_height: float = Field(0.01, ge=0, description="chamfer of the bar's leading edge, vertical [m]")
    tamper_gap: float = Field(0.005, ge=0, description="gap between tamper bar and screed plate [m]")
    tamper_stroke: float = Field(0.004, gt=0, description="tamper stroke, peak to peak [m]")
    tamper_below_screed: float = Field(
        0.0, description="bar bottom at bottom dead centre below the screed's leading edge [m]"
    )
    start_x: float = Field(-0.05, description="x of the tamper's leading face at the start [m]")
    material: str = Field("wall", description="material of every paver wall")

    @model_validator(mode="after")
    def _shapes(self) -> Paver:
        if self.chamfer_width >= self.tamper_width:
            raise ValueError(
                f"chamfer_width = {self.chamfer_width} m must be below tamper_width = {self.tamper_width} m"
            )
        if self.chamfer_height >= self.tamper_height:
            raise ValueError(
                f"chamfer_height = {self.chamfer_height} m must be below tamper_height = {self.tamper_height} m"
            )
        return self

    def geometry(self) -> ToolGeometry:
        return ToolGeometry(
            screed_length=self.screed_length,
            screed_thickness=self.screed_thickness,
            attack_rise=self.attack_rise,
            nose_radius=self.nose_radius,
            tamper_width=self.tamper_width,
            tamper_height=self.tamper_height,
            chamfer_width=self.chamfer_width,
            chamfer_height=self.chamfer_height,
            gap=self.tamper_gap,
        )

    def x_trailing0(self) -> float:
        """x of the screed's trailing edge at the start [m]."""
        return self.start_x - self.geometry().paver_length

    def tamper_bdc(self) -> float:
        return self.screed_height + self.attack_rise - self.tamper_below_screed

    def wall_names(self) -> list[str]:
        return ["base", "start_wall", "end_wall", "back_wall", "tamper", "screed"]

    def check(self, scenario) -> list[Problem]:
        p: list[Problem] = []
        if self.tamper_stroke >= self.screed_height:
            p.append(
                Problem(
                    "tamper_stroke",
                    self.tamper_stroke,
                    f"< screed_height = {self.screed_height:g} m: the stroke is larger than the layer "
                    "under the screed; lower the stroke or raise screed_height",
                )
            )
        if self.tamper_bdc() <= 0:
            p.append(
                Problem(
                    "tamper_below_screed",
                    self.tamper_below_screed,
                    f"< {self.screed_height + self.attack_rise:g} m: the tamper would strike the base plate",
                )
            )
        if self.screed_height >= self.layer_thickness:
            p.append(
                Problem(
                    "screed_height",
                    self.screed_height,
                    f"< layer_thickness = {self.layer_thickness:g} m: the screed would not touch the loose "
                    "layer; lower it or lay a thicker layer",
                )
            )
        if self.layer_thickness + 0.01 > self.side_height:
            p.append(
                Problem(
                    "side_height",
                    self.side_height,
                    f"> layer_thickness + 1 cm = {self.layer_thickness + 0.01:g} m to hold the fill",
                )
            )
        # the tools must start clear of the loose layer (to its left, or above it)
        x_rear = self.x_trailing0()
        lowest = min(self.screed_height, self.tamper_bdc() + self.tamper_stroke)
        if self.start_x > 0 and x_rear < self.layer_length and lowest < self.layer_thickness:
            p.append(
                Problem(
                    "start_x",
                    self.start_x,
                    f"<= 0: the paver (x {x_rear:.3g}..{self.start_x:.3g} m, bottom {lowest:.3g} m) starts "
                    f"inside the loose layer (x 0..{self.layer_length:g} m, {self.layer_thickness:g} m "
                    "thick); start it to the left of the layer",
                )
            )
        dmax = largest_size_m(scenario)
        if dmax is not None and self.screed_height < dmax:
            p.append(
                Problem(
                    "screed_height",
                    self.screed_height,
                    f">= the largest particle {dmax * 1e3:g} mm: the layer under the screed is thinner than one grain",
                )
            )
        for k, stage in enumerate(scenario.stages):
            if getattr(stage, "kind", "") != "fill":
                continue
            x0, x1 = stage.region[0], stage.region[1]
            if x0 < -1e-9 or x1 > self.layer_length + 1e-9:
                p.append(
                    Problem(
                        "layer_length",
                        self.layer_length,
                        f"a layer holding stages[{k}].region x {x0:g}..{x1:g} m: lay the fill between "
                        f"x = 0 and layer_length",
                    )
                )
            if stage.bed_height is not None and abs(stage.bed_height - self.layer_thickness) > 1e-9:
                p.append(
                    Problem(
                        "layer_thickness",
                        self.layer_thickness,
                        f"= stages[{k}].bed_height = {stage.bed_height:g} m (the loose thickness the fill lays)",
                    )
                )
        return p

    def build(self, ctx) -> None:
        L, H = self.layer_length, self.side_height
        g = self.geometry()
        x_rear = self.x_trailing0()
        ctx.add_wall("base", [[x_rear - 0.05, 0.0], [L + self.base_margin, 0.0]], material=self.material)
        ctx.add_wall("start_wall", [[0.0, H], [0.0, -0.01]], material=self.material)
        ctx.add_wall("end_wall", [[L, -0.01], [L, H]], material=self.material)
        ctx.add_wall("back_wall", [[x_rear, -0.01], [x_rear, H]], material=self.material)
        kin = PaverKinematics(
            g,
            speed=1.0,
            frequency=1.0,
            stroke=self.tamper_stroke,
            screed_height=self.screed_height,
            tamper_below_screed=self.tamper_below_screed,
        )
        kin.add(
            ctx.world,
            x_rear,
            self.material,
            add_wall=lambda name, v, m, closed: ctx.add_wall(name, v, material=m, closed=closed),
        )
        ctx.state[PAVER_STATE] = self.model_dump(mode="json")


def _kinematics(ctx, paver: Paver, stage: Pave) -> PaverKinematics:
    s = stage.speed_scale
    kin = PaverKinematics(
        paver.geometry(),
        speed=stage.paving_speed * s,
        frequency=stage.tamper_frequency * s,
        stroke=paver.tamper_stroke,
        screed_height=paver.screed_height,
        tamper_below_screed=paver.tamper_below_screed,
        floating=stage.screed == "floating",
        screed_weight=stage.screed_weight,
        servo_gain=stage.servo_gain,
        servo_max_speed=stage.servo_max_speed * s,
        screed_vibration_amplitude=stage.vibration_amplitude,
        screed_vibration_frequency=stage.vibration_frequency * s,
    )
    kin.tamper, kin.screed = ctx.wall("tamper"), ctx.wall("screed")
    kin.x_start = paver.x_trailing0()
    return kin


@register
class Pave(StageSpec):
    """One paving pass: remove the start wall and drive the paver over the layer.

    The tamper oscillates at ``tamper_frequency`` and the paver advances at ``paving_speed``, both multiplied
    by ``speed_scale`` (so the impacts per position, n = f w / v, stay those of the unscaled machine). The
    screed is held at its height (``screed = "held"``) or floats under ``screed_weight`` per metre of width.
    The pass ends when the tamper's leading face is ``ahead_length`` short of the layer end (or after
    ``travel``).
    """

    kind: Literal["pave"] = "pave"
    paving_speed: float = Field(REAL_PAVING_SPEED, gt=0, description="paving speed before scaling [m/s]")
    tamper_frequency: float = Field(20.0, gt=0, description="tamper frequency before scaling [Hz]")
    speed_scale: float = Field(1.0, gt=0, description="factor on paving speed and frequencies (time scaling)")
    screed: Literal["held", "floating"] = Field("held", description="screed held at its height or floating")
    screed_weight: float = Field(9810.0, gt=0, description="floating screed weight per metre of width [N/m]")
    servo_gain: float = Field(2e-6, gt=0, description="floating screed: speed per unbalanced force [m/(s N)]")
    servo_max_speed: float = Field(
        0.05, gt=0, description="floating screed: largest vertical speed before scaling [m/s]"
    )
    vibration_amplitude: float = Field(0.0, ge=0, description="screed vibration amplitude [m] (0 = off)")
    vibration_frequency: float = Field(0.0, ge=0, description="screed vibration frequency before scaling [Hz]")
    travel: float | None = Field(
        None, gt=0, description="distance the paver travels [m]; default: until ahead_length of loose layer is left"
    )
    ahead_length: float = Field(0.15, gt=0, description="loose layer left ahead of the tamper at the end [m]")
    follow_per_period: int = Field(4, ge=1, description="floating screed: tamper height updates per tamper period")

    def impacts_per_position(self, paver: Paver) -> float:
        return impacts_per_position(self.tamper_frequency, paver.tamper_width, self.paving_speed)

    def travel_of(self, paver: Paver) -> float:
        if self.travel is not None:
            return self.travel
        return paver.layer_length - self.ahead_length - paver.start_x

    def check(self, scenario) -> list[Problem]:
        paver = _paver_of(scenario)
        if paver is None:
            return [Problem("kind", self.kind, "a [[geometry]] item of kind 'paver'")]
        p = []
        travel = self.travel_of(paver)
        if travel <= 0:
            p.append(
                Problem(
                    "ahead_length",
                    self.ahead_length,
                    f"< layer_length - start_x = {paver.layer_length - paver.start_x:g} m: the paver would not move",
                )
            )
        elif paver.start_x + travel > paver.layer_length:
            p.append(
                Problem(
                    "travel",
                    travel,
                    f"<= {paver.layer_length - paver.start_x:g} m: the tamper would run past the layer end",
                )
            )
        if self.vibration_amplitude > 0 and self.vibration_frequency <= 0:
            p.append(Problem("vibration_frequency", self.vibration_frequency, "> 0 Hz with a vibration amplitude"))
        return p

    def run(self, ctx) -> dict[str, Any]:
        paver = Paver(**ctx.state[PAVER_STATE])
        w = ctx.world
        dt = ctx.ensure_dt()
        kin = _kinematics(ctx, paver, self)
        travel = self.travel_of(paver)
        x_te_end = kin.x_start + travel
        # the layer before the pass, in the windows the analysis measures
        L = paver.layer_length
        behind = (max(0.0, x_te_end - BEHIND_LENGTH_FRACTION * paver.screed_length), x_te_end - 0.01)
        d = _mean_size(ctx)
        before = layer_window(w, *behind, bin_width=d, cell=CELL_FRACTION * d)
        ctx.state[PASS_STATE] = {
            "t_start": w.time,
            "step_start": int(w.step),
            "x_trailing_start": kin.x_start,
            "x_trailing_end": x_te_end,
            "speed": kin.speed,
            "frequency": kin.frequency,
            "floating": kin.floating,
            "screed_weight": kin.screed_weight,
            "travel": travel,
            "behind_window": list(behind),
            "before_behind": before,
            "layer_length": L,
            "speed_scale": self.speed_scale,
            "paver_length": paver.geometry().paver_length,
            "ahead_length": self.ahead_length,
            "work0": {name: w.wall_state(ctx.wall(name))["work"] for name in ("tamper", "screed")},
        }
        ctx.state["paving_profile_before"] = solid_fraction_profile(w, L, PROFILE_BIN, d)
        ctx.state["paving_pos0"] = w.positions.copy()
        ctx.state["paving_energy0"] = w.energy()
        # the start wall moves away to the left (a jump would book the force on it times the jump as work)
        ctx.set_motion("start_wall", Velocity(vx=-max(kin.speed, START_WALL_SPEED)))
        kin.start(w, set_motion=lambda wall, m: w.set_wall_motion(wall, m))
        seconds = travel / kin.speed
        steps = int(math.ceil(round(seconds / dt, 9)))
        if not kin.floating:
            ctx.advance(steps=steps, label="pave")
        else:
            chunk = max(1, int(round(1.0 / (kin.frequency * self.follow_per_period) / dt)))
            done = 0
            show, ctx.progress = ctx.progress, False
            bar = None
            if show:
                from tqdm.auto import tqdm

                bar = tqdm(total=steps, unit="step", desc="pave", leave=False, mininterval=1.0)
            try:
                while done < steps:
                    k = min(chunk, steps - done)
                    ctx.advance(steps=k)
                    done += k
                    if bar is not None:
                        bar.update(k)
                    kin.follow(w, k * dt, set_motion=lambda wall, m: w.set_wall_motion(wall, m))
            finally:
                ctx.progress = show
                if bar is not None:
                    bar.close()
        for name in ("tamper", "screed", "start_wall"):
            ctx.set_motion(name, FIXED)
        st = ctx.state[PASS_STATE]
        st["t_end"] = w.time
        st["step_end"] = int(w.step)
        st["screed_dy"] = w.wall_state(kin.screed)["dy"]
        return {
            "travel_m": travel,
            "paving_speed_m_s": kin.speed,
            "tamper_frequency_hz": kin.frequency,
            "speed_scale": self.speed_scale,
            "impacts_per_position": self.impacts_per_position(paver),
            "screed_mode": self.screed,
            "pass_steps": steps,
            "pass_s": seconds,
            "screed_final_dy_m": st["screed_dy"],
        }


#: Smallest speed at which the start wall leaves at the beginning of the pass [m/s].
START_WALL_SPEED = 0.2
#: Width of the windows of the solid-fraction profile along the layer [m].
PROFILE_BIN = 0.05


def solid_fraction_profile(world: World, layer_length: float, width: float, d: float) -> np.ndarray:
    """(K, 3) rows x_centre, solid fraction, thickness of windows ``width`` wide along the layer."""
    edges = np.arange(0.0, layer_length + 1e-12, width)
    rows = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        m = layer_window(world, a, b, bin_width=d, cell=CELL_FRACTION * d)
        rows.append((0.5 * (a + b), m["solid_fraction"], m["thickness_m"]))
    return np.asarray(rows, dtype=np.float64).reshape(-1, 3)


#: The behind window spans this fraction of the screed length, ending at the final trailing edge.
BEHIND_LENGTH_FRACTION = 0.6
#: Raster cell of the solid-fraction measurement, as a fraction of the mean grain size.
CELL_FRACTION = 0.08


def _mean_size(ctx) -> float:
    sizes = np.asarray(ctx.state.get("fill_sizes_mm", []), dtype=np.float64) * 1e-3
    if sizes.size:
        return float(np.mean(sizes))
    el = ctx.world.elements
    return float(2.0 * np.mean(el[:, 2])) if len(el) else 0.005


def _tool_series(ctx, name: str, t_start: float) -> dict[str, np.ndarray]:
    s = ctx.wall_series(name)
    keep = s["t"] > t_start
    return {k: v[keep] for k, v in s.items()}


def _energy_balance(ctx, t_start: float, e0: dict) -> dict[str, float]:
    """Wall work over the pass against the change of mechanical energy plus the dissipation."""
    e1 = ctx.world.energy()
    work = e1["wall_work"] - e0["wall_work"]
    dmech = e1["mechanical"] - e0["mechanical"]
    diss = e1["dissipated"] - e0["dissipated"]
    return {
        "energy_wall_work_j_per_m": work,
        "energy_mechanical_change_j_per_m": dmech,
        "energy_dissipated_j_per_m": diss,
        "energy_balance_error": (work - dmech - diss) / abs(work) if work else float("nan"),
    }


@register
class Paving(AnalysisSpec):
    """What the pass did: tool forces and work, pre-compaction, layer thickness, steady state, figures.

    Work per metre of width is given twice: the engine's wall work (integral of F . v dt) and the paper's
    measure, the area under the force magnitude against the time step (N x steps), with the impulse
    (integral |F| dt), its time-step-free form. The solid fraction is measured in a window ahead of the
    paver (loose layer, at the end) and behind the screed (the last ``BEHIND_LENGTH_FRACTION`` screed
    lengths the screed passed), the latter also before the pass; the steady state is judged from the screed
    force and the surface height behind the screed over the last two thirds of the pass.

    Figures: ``forces.png`` (tamper and screed force against the time step, the paper's Figs. 12 and 13),
    ``displacement.png`` (particles coloured by displacement, Fig. 11; also ``displacement.vtu`` for
    ParaView), ``force_chains.png`` (Fig. 10), ``steady_state.png``, ``solid_fraction.png``.
    """

    kind: Literal["paving"] = "paving"
    ahead_gap: float = Field(0.03, ge=0, description="gap between the tamper and the ahead window [m]")
    edge_margin: float = Field(0.03, ge=0, description="layer end left out of the ahead window [m]")
    bin_sizes: float = Field(1.0, gt=0, description="surface-profile bins, in mean grain sizes")
    steady_bins: int = Field(12, ge=6, description="bins of paver position for the steady-state series")
    figures: bool = Field(True, description="write the figures")

    def check(self, scenario) -> list[Problem]:
        p = []
        if _paver_of(scenario) is None:
            p.append(Problem("kind", self.kind, "a [[geometry]] item of kind 'paver'"))
        if not any(getattr(s, "kind", "") == "pave" for s in scenario.stages):
            p.append(Problem("kind", self.kind, "a [[stages]] item of kind 'pave'"))
        if scenario.recorders.walls is None:
            p.append(Problem("kind", self.kind, "a walls recorder ([recorders] walls = { period = ... })"))
        return p

    def analyse(self, ctx) -> dict[str, Any]:
        st = ctx.state[PASS_STATE]
        paver = Paver(**ctx.state[PAVER_STATE])
        w = ctx.world
        d = _mean_size(ctx)
        dt = float(ctx.state.get("dt_s", w.dt))
        t0 = float(st["t_start"])
        out: dict[str, Any] = {}
        series = {}
        for name in ("tamper", "screed"):
            s = _tool_series(ctx, name, t0)
            series[name] = s
            m = work_measures(s["t"], s["step"], s["fx"], s["fy"], s["work"], work0=st["work0"][name])
            out.update({f"{name}_{k}": v for k, v in m.items()})
            f = np.hypot(s["fx"], s["fy"])
            out[f"{name}_contact_fraction"] = float(np.mean(f > 0)) if len(f) else 0.0
        out["work_ratio_tamper_over_screed"] = (
            out["tamper_work_j_per_m"] / out["screed_work_j_per_m"] if out["screed_work_j_per_m"] else float("nan")
        )
        # windows: behind the final screed position, ahead of the final tamper position
        x_te = st["x_trailing_end"]
        x_front = x_te + st["paver_length"]
        bw = (float(st["behind_window"][0]), float(st["behind_window"][1]))
        behind = layer_window(w, bw[0], bw[1], bin_width=self.bin_sizes * d, cell=CELL_FRACTION * d)
        aw = (x_front + self.ahead_gap, st["layer_length"] - self.edge_margin)
        ahead = (
            layer_window(w, aw[0], aw[1], bin_width=self.bin_sizes * d, cell=CELL_FRACTION * d)
            if aw[1] > aw[0]
            else {"solid_fraction": float("nan"), "thickness_m": float("nan"), "thickness_std_m": float("nan")}
        )
        before = st["before_behind"]
        out.update(
            {
                "solid_fraction_ahead": ahead["solid_fraction"],
                "solid_fraction_behind": behind["solid_fraction"],
                "solid_fraction_before_behind": before["solid_fraction"],
                "compaction_increase_ratio": behind["solid_fraction"] / before["solid_fraction"]
                if before["solid_fraction"]
                else float("nan"),
                "thickness_ahead_m": ahead["thickness_m"],
                "thickness_behind_m": behind["thickness_m"],
                "thickness_before_m": before["thickness_m"],
                "thickness_behind_std_m": behind["thickness_std_m"],
                "behind_window_m": list(bw),
                "ahead_window_m": list(aw),
            }
        )
        # steady state: screed force and surface height behind the screed against the trailing-edge position
        s = series["screed"]
        xs = st["x_trailing_start"] + s["dx"]
        lo = max(0.0, float(xs.min())) if len(xs) else 0.0
        edges = np.linspace(lo, x_te, self.steady_bins + 1)
        fbin = smooth_bins(xs, np.hypot(s["fx"], s["fy"]), edges)
        p = _surface(w, max(0.0, st["x_trailing_start"]), x_te, self.bin_sizes * d)
        xc, prof = (p.centres, p.top) if p is not None else (np.empty(0), np.empty(0))
        hbin = smooth_bins(xc[np.isfinite(prof)], prof[np.isfinite(prof)], edges)
        out["screed_force_drift"] = drift(fbin)
        out["thickness_drift"] = drift(hbin)
        if st["floating"]:
            out["screed_final_dy_m"] = float(st["screed_dy"])
            dy = s["dy"]
            out["screed_height_drift"] = drift(smooth_bins(xs, paver.screed_height + dy, edges))
            third = len(dy) // 3
            if third:
                out["screed_load_over_weight"] = float(np.mean(s["fy"][2 * third :]) / st["screed_weight"])
                out["screed_dy_last_third_m"] = float(dy[-1] - dy[2 * third])
                out["screed_dy_first_two_thirds_m"] = float(dy[2 * third] - dy[0])
        out.update(_energy_balance(ctx, t0, ctx.state["paving_energy0"]))
        # displacement since the pass started
        pos0 = np.asarray(ctx.state["paving_pos0"])
        disp = np.hypot(*(w.positions[: len(pos0)] - pos0).T)
        out["displacement_max_m"] = float(disp.max()) if len(disp) else 0.0
        moved = disp > 0.25 * d
        out["moved_fraction"] = float(np.mean(moved)) if len(disp) else 0.0
        if moved.any():
            out["moved_reach_ahead_m"] = float(np.max(pos0[moved, 0]) - x_front)
            out["moved_depth_m"] = float(np.min(pos0[moved, 1]))
        if self.figures:
            _figures(ctx, st, paver, series, disp, edges, fbin, hbin, xc, prof, bw, aw, dt, out)
        return out


def _figures(ctx, st, paver, series, disp, edges, fbin, hbin, xc, prof, bw, aw, dt, out) -> None:
    from pavedem.plotting import pyplot

    plt = pyplot()
    from matplotlib.collections import EllipseCollection, LineCollection

    from pavedem.atomic import atomic_write_bytes
    from pavedem.dem.output import _vtu
    from pavedem.plotting import save_figure

    w = ctx.world
    name = ctx.scenario.name
    grad = ""
    if ctx.scenario.particles is not None:
        g = ctx.scenario.particles.gradation
        grad = g if isinstance(g, str) else "inline gradation"

    def save(fig, fname):
        save_figure(fig, ctx.figure_path(fname), bbox_inches="tight", dpi=120)

    # forces against the time step (the paper's Figs. 12 and 13)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for ax, tool in zip(axes, ("tamper", "screed"), strict=True):
        s = series[tool]
        ax.plot(
            s["step"] - st["step_start"],
            np.hypot(s["fx"], s["fy"]) / 1e3,
            lw=0.5,
            color="tab:red" if tool == "tamper" else "tab:blue",
        )
        ax.set_ylabel(f"{tool} |F| [kN/m]")
        ax.set_title(
            f"{tool}: work {out[f'{tool}_work_j_per_m']:.3g} J/m (F.v dt), area "
            f"{out[f'{tool}_force_step_area']:.3g} N x steps",
            fontsize=9,
        )
    axes[1].set_xlabel(f"time step (dt = {dt:.3g} s)")
    fig.suptitle(f"{name} ({grad}): contact force between tool and material")
    save(fig, "forces.png")

    el = w.elements
    body = el[:, 3].astype(int)
    n0 = len(disp)
    ed = np.where(body < n0, disp[np.minimum(body, n0 - 1)], 0.0) * 1e3
    x_lo = max(-0.02, st["x_trailing_start"])
    x_hi = st["layer_length"] + 0.02
    for fname, chains in (("displacement.png", False), ("force_chains.png", True)):
        fig, ax = plt.subplots(figsize=(12, 3.6))
        dd = 2 * el[:, 2]
        coll = EllipseCollection(
            dd,
            dd,
            np.zeros(len(el)),
            units="xy",
            offsets=el[:, :2],
            offset_transform=ax.transData,
            cmap="viridis" if not chains else "Greys",
            edgecolors="none",
        )
        coll.set_array(ed if not chains else np.full(len(el), 0.3))
        if chains:
            coll.set_clim(0, 1)
        ax.add_collection(coll)
        if not chains:
            fig.colorbar(coll, ax=ax, label="displacement in the pass [mm]", shrink=0.8)
        else:
            c = w.contacts()
            if len(c):
                f = np.hypot(c[:, 4], c[:, 5])
                pos = w.positions
                i, j = c[:, 0].astype(int), c[:, 1].astype(int)
                segs = np.stack([pos[i], pos[j]], axis=1)
                lc = LineCollection(list(segs), linewidths=0.3 + 3.0 * f / max(f.max(), 1e-300), cmap="inferno_r")
                lc.set_array(f)
                ax.add_collection(lc)
                fig.colorbar(lc, ax=ax, label="contact force [N/m]", shrink=0.8)
        for k in range(w.n_walls):
            v = w.wall_vertices(k)
            if v[:, 0].max() < x_lo - 1 or v[:, 0].min() > x_hi + 1:
                continue
            ax.plot(v[:, 0], v[:, 1], color="tab:red", lw=1.2)
        for (a, b), lab in ((bw, "behind"), (aw, "ahead")):
            ax.axvspan(a, b, ymin=0, ymax=0.04, color="tab:orange", alpha=0.6)
            ax.text(0.5 * (a + b), -0.004, lab, ha="center", va="top", fontsize=7)
        ax.set_xlim(x_lo, x_hi)
        ax.set_ylim(-0.01, max(0.1, paver.layer_thickness * 2))
        ax.set_aspect("equal")
        ax.set_xlabel("x [m] (paving direction ->)")
        ax.set_ylabel("y [m]")
        ax.set_title(
            f"{name} ({grad}): "
            + ("force chains after the pass" if chains else "particle displacement during the pass"),
            fontsize=9,
        )
        save(fig, fname)
    data = {"radius": el[:, 2].copy(), "displacement": ed * 1e-3, "body_id": body.astype(np.int64)}
    atomic_write_bytes(
        ctx.figure_path("displacement.vtu"), _vtu(el[:, :2], data, [np.arange(len(el))] if len(el) else [], 2)
    )

    # steady state: screed force and layer height behind the screed against the trailing-edge position
    fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    xm = 0.5 * (edges[:-1] + edges[1:])
    ax[0].plot(xm, fbin / 1e3, "o-")
    ax[0].set_ylabel("screed |F| [kN/m]")
    ax[0].set_title(
        f"steady state: drift over the last third {out['screed_force_drift']:.1%} (force), "
        f"{out['thickness_drift']:.1%} (thickness)",
        fontsize=9,
    )
    ax[1].plot(xc, prof * 1e3, lw=0.6, color="0.5", label="surface (top grain per bin)")
    ax[1].plot(xm, hbin * 1e3, "o-", label="bin mean")
    ax[1].axhline(paver.screed_height * 1e3, color="k", ls=":", label="screed trailing edge (start)")
    ax[1].set_ylabel("layer height [mm]")
    ax[1].set_xlabel("x of the screed trailing edge / along the layer [m]")
    ax[1].legend(fontsize=7)
    save(fig, "steady_state.png")

    before = np.asarray(ctx.state["paving_profile_before"]).reshape(-1, 3)
    d = _mean_size(ctx)
    after = solid_fraction_profile(w, st["layer_length"], PROFILE_BIN, d)
    fig, ax = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    ax[0].plot(before[:, 0], before[:, 1], "o-", label="before the pass")
    ax[0].plot(after[:, 0], after[:, 1], "s-", label="after the pass")
    ax[0].set_ylabel("solid fraction")
    ax[0].legend(fontsize=7)
    ax[1].plot(before[:, 0], before[:, 2] * 1e3, "o-")
    ax[1].plot(after[:, 0], after[:, 2] * 1e3, "s-")
    ax[1].set_ylabel("layer thickness [mm]")
    for a in ax:
        a.axvline(st["x_trailing_end"], color="k", ls=":")
        a.axvline(st["x_trailing_end"] + st["paver_length"], color="k", ls="--")
    ax[1].set_xlabel("x [m] (dotted: screed trailing edge, dashed: tamper front at the end)")
    save(fig, "solid_fraction.png")


# ============================================================================================== benchmark
#: The shipped scenario of each gradation key.
SHIPPED = {"sma11": "paving-sma11", "ac11": "paving-ac11"}


def bench_runs(
    gradations: list[str], seeds: list[int], out, threads: int | None = None, overrides: tuple[str, ...] = ()
):
    """Run the shipped paving pass of each gradation key (``sma11``, ``ac11``) and seed; yield one dict of
    figures per run (the fields of ``bench/scenarios.py --case paving``), keeping the run records in ``out``."""
    import time
    from pathlib import Path

    from pavedem.scenarios import load_scenario, run, shipped

    for key in gradations:
        if key not in SHIPPED:
            raise ValueError(f"gradation {key!r}: expected one of {', '.join(SHIPPED)}")
        for seed in seeds:
            sc = load_scenario(shipped(SHIPPED[key]), overrides=[f"seed={seed}", *overrides])
            t0 = time.perf_counter()
            rec = run(sc, out=Path(out), threads=threads, progress=False)
            wall = time.perf_counter() - t0
            f = rec.figures
            fill = next(s for s in rec.manifest["stages"] if s["kind"] == "fill")
            yield {
                "case": "paving",
                "gradation": key,
                "seed": seed,
                "particles": int(fill["particles"]),
                "elements": int(f["elements"]),
                "steps": int(f["steps"]),
                "tamper_work_j_per_m": float(f["tamper_work_j_per_m"]),
                "screed_work_j_per_m": float(f["screed_work_j_per_m"]),
                "solid_fraction_ahead": float(f["solid_fraction_ahead"]),
                "solid_fraction_behind": float(f["solid_fraction_behind"]),
                "wall_s": wall,
                "element_steps_per_s": float(f["element_steps_per_s"]),
                "record": str(rec.path),
            }


# ============================================================================================== scaling study
def scaling_scenario(speed_scale: float, emod: float, seed: int, layer_length: float = 0.4) -> dict:
    """A small paving pass for the scaling study: discs of the 5/8 fraction laid 3 cm loose, a 8 cm screed
    held at 2.2 cm, a 1 cm tamper (3 mm stroke), the given time scaling and modulus (both contact pairs)."""

    def contact(pair, mu):
        return {"pair": pair, "law": "pfc-linear", "emod": emod, "kratio": 2.0, "damping_ratio": 0.2, "friction": mu}

    L = layer_length
    return {
        "name": f"pave-scaling-s{speed_scale:g}-E{emod / 1e6:g}MPa",
        "seed": seed,
        "engine": {"threads": 1, "track_energy": True},
        "contacts": [contact(["aggregate", "aggregate"], 0.7), contact(["aggregate", "wall"], 0.5)],
        "particles": {"kind": "discs", "gradation": "5/8"},
        "geometry": [
            {
                "kind": "paver",
                "layer_length": L,
                "layer_thickness": 0.03,
                "side_height": 0.1,
                "screed_height": 0.022,
                "screed_length": 0.08,
                "tamper_width": 0.01,
                "chamfer_width": 0.004,
                "chamfer_height": 0.004,
                "tamper_stroke": 0.003,
                "start_x": -0.02,
            }
        ],
        "stages": [
            {"kind": "fill", "region": [0.0, L, 0.0, 0.0], "bed_height": 0.03, "solid_fraction": 0.8, "ke_ratio": 1e-4},
            {"kind": "pave", "speed_scale": speed_scale, "ahead_length": 0.12},
        ],
        "recorders": {"walls": {"every": 20}, "energy": {"every": 500}, "contacts": None},
        "outputs": {"frames": False, "snapshots": False, "picture": False},
        "analyses": [{"kind": "paving", "steady_bins": 6, "figures": False}],
    }


#: Quantities shown by the scaling figure.
SCALING_KEYS = (
    "tamper_work_j_per_m",
    "screed_work_j_per_m",
    "tamper_impulse_n_s_per_m",
    "screed_impulse_n_s_per_m",
    "solid_fraction_behind",
    "thickness_behind_m",
)


def scaling_study(
    out,
    seeds: list[int],
    speed_scales=(1.0, 2.0, 4.0, 8.0),
    moduli=(5.5e6, 17e6, 55e6),
    ref_scale: float = 2.0,
    ref_modulus: float = 17e6,
):
    """Vary the time scaling (at ``ref_modulus``) and the modulus (at ``ref_scale``) on small disc passes;
    yield one dict per run and write ``runs.jsonl`` and ``scaling.png`` (mean and spread over the seeds) in
    ``out``. Runs already in ``runs.jsonl`` are reused."""
    import json
    import tempfile
    import time
    from pathlib import Path

    from pavedem.scenarios import run, scenario_from_dict

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "runs.jsonl"
    done = {}
    if log.is_file():
        for line in log.read_text().splitlines():
            r = json.loads(line)
            done[(r["speed_scale"], r["emod"], r["seed"])] = r
    points = [(s, ref_modulus) for s in speed_scales] + [(ref_scale, e) for e in moduli if e != ref_modulus]
    for seed in seeds:
        for s, e in points:
            key = (float(s), float(e), int(seed))
            if key in done:
                yield done[key]
                continue
            with tempfile.TemporaryDirectory(prefix="pavedem-scaling-") as tmp:
                t0 = time.perf_counter()
                rec = run(scenario_from_dict(scaling_scenario(s, e, seed), source="scaling"), out=tmp, progress=False)
                wall = time.perf_counter() - t0
            f = rec.figures
            row = {
                "speed_scale": float(s),
                "emod": float(e),
                "seed": int(seed),
                "steps": int(f["steps"]),
                "dt_s": float(f["dt_s"]),
                "wall_s": wall,
                **{k: float(f[k]) for k in SCALING_KEYS},
                "energy_balance_error": float(f["energy_balance_error"]),
            }
            with open(log, "a") as fh:
                fh.write(json.dumps(row) + "\n")
            done[key] = row
            yield row
    scaling_figure(list(done.values()), out / "scaling.png", ref_scale, ref_modulus)


def scaling_figure(rows: list[dict], path, ref_scale: float, ref_modulus: float) -> None:
    """Work, impulse, solid fraction and thickness against the time scaling and the modulus (mean +- std)."""
    from pavedem.plotting import pyplot

    plt = pyplot()

    fig, axes = plt.subplots(2, len(SCALING_KEYS), figsize=(3.1 * len(SCALING_KEYS), 6))
    for row_ax, (col, other, ref, label) in zip(
        axes,
        (("speed_scale", "emod", ref_modulus, "speed scale"), ("emod", "speed_scale", ref_scale, "modulus E [Pa]")),
        strict=True,
    ):
        sel = [r for r in rows if r[other] == ref]
        xs = sorted({r[col] for r in sel})
        for ax, k in zip(row_ax, SCALING_KEYS, strict=True):
            vals = [[r[k] for r in sel if r[col] == x] for x in xs]
            m = [np.mean(v) for v in vals]
            sd = [np.std(v, ddof=1) if len(v) > 1 else 0.0 for v in vals]
            for x, v in zip(xs, vals, strict=True):
                ax.plot([x] * len(v), v, ".", color="0.6")
            ax.errorbar(xs, m, yerr=sd, marker="o", capsize=3)
            ax.set_xscale("log")
            ax.minorticks_off()
            ax.set_xticks(xs, [f"{x:g}" if col == "speed_scale" else f"{x / 1e6:g}" for x in xs], fontsize=7)
            ax.set_xlabel(label if col == "speed_scale" else "modulus E [MPa]", fontsize=8)
            ax.set_title(k, fontsize=8)
            ax.axvline(ref_scale if col == "speed_scale" else ref_modulus, color="k", ls=":", lw=0.8)
    fig.suptitle(
        "small disc passes: reported figures against the time scaling (top, E = "
        f"{ref_modulus / 1e6:g} MPa) and the modulus (bottom, x{ref_scale:g}); dotted: shipped value",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: Overrides that make the demo's ``--quick`` pass: a 0.15 m layer without the grains below 4 mm (fewer,
#: heavier clumps and a longer time step), a 40 mm screed 1 cm behind the layer start, 0.11 m of travel (the
#: screed passes 35 mm of layer the tamper has worked), no ParaView frames. It shows every output of a pass in
#: under a minute of CPU; it is not the SMA / AC comparison (the shipped passes are).
QUICK_OVERRIDES = (
    "geometry[0].layer_length=0.15",
    "geometry[0].screed_length=0.04",
    "geometry[0].attack_rise=0.002",
    "geometry[0].start_x=-0.01",
    "stages[0].region=[0.0,0.15,0.0,0.0]",
    "stages[1].ahead_length=0.05",
    "particles.cutoff_mm=4.0",
    "analyses[0].ahead_gap=0.01",
    "analyses[0].edge_margin=0.01",
    "outputs.frames=false",
)

#: Overrides that make the full demo's pass: the shipped scenario (80 mm screed, full-size tools and speeds) on a
#: 0.24 m layer instead of 0.36 m, so 0.18 m of travel instead of 0.30 m (the last 0.075 m with the whole paver on
#: material it laid), and without the grains below 4 mm as in the quick pass (half the elements per metre of layer
#: and twice the time step). About a tenth of the shipped pass's element-steps, so that both gradations fit the
#: demo's half hour on two cores; the comparison of record is the shipped passes over three seeds
#: (``docs/paving.md``).
DEMO_OVERRIDES = (
    "geometry[0].layer_length=0.24",
    "stages[0].region=[0.0,0.24,0.0,0.0]",
    "particles.cutoff_mm=4.0",
)

#: Figures of each pass the demo reports.
DEMO_FIGURES = (
    "bodies",
    "elements",
    "steps",
    "tamper_work_j_per_m",
    "screed_work_j_per_m",
    "tamper_force_step_area",
    "screed_force_step_area",
    "solid_fraction_ahead",
    "solid_fraction_behind",
    "thickness_behind_m",
    "energy_balance_error",
)


def demo_stage(out, seed: int = 1, quick: bool = True, database=None) -> dict[str, Any]:
    """The demo's paving stage: an SMA 11 and an AC 11 pass with clumps from ``database`` and their comparison.

    The two passes run side by side (:func:`pavedem.scenarios.run_many`), shortened: :data:`QUICK_OVERRIDES`
    with ``quick``, else :data:`DEMO_OVERRIDES`. Run records go under ``out``, the comparison
    (:func:`pavedem.scenarios.compare.compare`) under ``out/compare``; returns the figures per gradation, the
    SMA / AC ratios and a one-line summary.
    """
    from pathlib import Path

    from pavedem.scenarios import load_scenario, run_many, shipped
    from pavedem.scenarios.compare import compare

    out = Path(out)
    figures: dict[str, Any] = {"quick": bool(quick)}
    gradations = ("sma11", "ac11")
    scenarios = []
    for g in gradations:
        over = [f"seed={seed}", *(QUICK_OVERRIDES if quick else DEMO_OVERRIDES)]
        if database is not None:
            over.append(f"particles.database='{database}'")
        scenarios.append(load_scenario(shipped(f"paving-{g}"), overrides=over))
    recs = run_many(scenarios, out)
    records = [rec.path for rec in recs]
    for g, rec in zip(gradations, recs, strict=True):
        figures[g] = {k: rec.figures.get(k) for k in DEMO_FIGURES}
        figures[g].update(record=str(rec.path), seconds=rec.manifest.get("wall_s"))
    ratios = compare(records, out / "compare").get("ratio", {}).get("values", {})
    for key in ("tamper_work_j_per_m", "screed_work_j_per_m", "tamper_force_step_area", "screed_force_step_area"):
        if key in ratios:
            figures[f"ratio_{key.replace('_j_per_m', '')}"] = ratios[key]["ratio"]
    nan = float("nan")
    figures["line"] = (
        f"SMA/AC work ratio (one seed, {'quick' if quick else 'shortened'} pass): tamper "
        f"{figures.get('ratio_tamper_work', nan):.2f}, screed {figures.get('ratio_screed_work', nan):.2f} "
        "(the paper: 1.64 and 1.22 on its force-step areas)"
    )
    return figures
