"""The repose-angle test of the paper's section 3.3: a 2D hollow cylinder filled, lifted, and the pile measured.

The laboratory test (Wang et al., section 3.3): aggregate is scooped into a 14 cm hollow cylinder standing on a
horizontal platform, the cylinder is raised slowly, the material runs out into a pile and, once at rest, the
slope is measured. In 2D the cylinder is two vertical walls ``width`` apart standing on a wider floor plate;
both walls rise at ``lift_speed`` and the pile is left to come to rest by a kinetic-energy criterion.

The angle is read off the surface profile by the published 2D-DEM method (``src/analyze_repose_angle.py`` of
the public repository DEM-valid by S. Takahashi): split the heap at the centre, leave out the crest and the
foot, take the highest particle per bin of x as the surface and fit one straight line per flank; the angle is
``atan |slope|``; both flanks, their mean and R^2 are reported. Repose slopes are not straight near their
boundaries (crest, toe, walls: Hardin & Hippley, *The Nature of Repose Slopes in Cohesionless Materials*),
which is why those parts are left out.

This module holds the measurement (:func:`measure_repose_angle`, a pure function on arrays), the pile figure
(:func:`draw_pile`), the engine-level pieces of the test (:func:`build_cylinder`, :func:`lift_walls`,
:func:`settle_until_still`), a driver on the engine's Python API (:func:`simulate_repose`) and the scenario
plug-ins (``hollow_cylinder`` geometry, ``lift`` stage, ``repose_angle`` analysis).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import typer
from pydantic import Field

from pavedem.plotting import save_figure
from pavedem.scenarios.measure import surface_profile
from pavedem.scenarios.particles import largest_size_m
from pavedem.scenarios.registry import (
    AnalysisSpec,
    GeometrySpec,
    Problem,
    StageSpec,
    register,
)

__all__ = [
    "Calibration",
    "FlankFit",
    "HollowCylinder",
    "Lift",
    "ReposeAngle",
    "ReposeMeasurement",
    "calibrate",
    "calibrate_command",
    "comparison",
    "draw_angle_vs_mu_r",
    "draw_pile",
    "measure_repose_angle",
    "scaling_study",
    "simulate_repose",
]


# ---------------------------------------------------------------------------------------------------- measuring
@dataclass(frozen=True)
class FlankFit:
    """The straight-line fit of one flank of the pile.

    Attributes
    ----------
    side : {"left", "right"}
    angle_deg : float
        ``atan |slope|`` in degrees, NaN when the flank could not be measured.
    slope, intercept : float
        The fitted surface ``y = slope * x + intercept`` [m] (NaN when not measured).
    r2 : float
        Coefficient of determination of the fit.
    points : int
        Surface points (bins) used by the fit.
    x_range : (float, float)
        The part of the flank the fit used [m].
    toe : float
        Where the flank ends: the first bin from the centre whose surface is below the toe height, or the end
        of the analysed width [m].
    at_boundary : bool
        The flank runs to the end of the analysed width (the pile touches a wall there).
    reason : str or None
        Why the flank has no angle (None when it has one).
    """

    side: str
    angle_deg: float = math.nan
    slope: float = math.nan
    intercept: float = math.nan
    r2: float = math.nan
    points: int = 0
    x_range: tuple[float, float] = (math.nan, math.nan)
    toe: float = math.nan
    at_boundary: bool = False
    reason: str | None = None

    @property
    def ok(self) -> bool:
        return self.reason is None


@dataclass(frozen=True)
class ReposeMeasurement:
    """Both flanks of a pile, their mean and the surface profile they came from.

    Attributes
    ----------
    left, right : FlankFit
    angle_deg : float
        Mean of the measured flanks (one flank when only one could be measured; NaN when none).
    crest_height : float
        Highest point of the surface above the floor [m].
    particle_size : float
        The particle size used for bins and the toe height [m].
    profile_x, profile_top : ndarray
        Bin centres [m] and the surface (top of the highest element per bin) [m]; empty bins hold the floor.
    x_centre, floor : float
    reason : str or None
        Why there is no angle at all ("no pile: ..."), or None.
    """

    left: FlankFit
    right: FlankFit
    angle_deg: float
    crest_height: float
    particle_size: float
    x_centre: float
    floor: float
    profile_x: np.ndarray = field(repr=False)
    profile_top: np.ndarray = field(repr=False)
    reason: str | None = None

    @property
    def is_pile(self) -> bool:
        return self.reason is None

    @property
    def flank_difference_deg(self) -> float:
        """|left - right| [deg] (NaN unless both flanks are measured)."""
        return abs(self.left.angle_deg - self.right.angle_deg)

    def figures(self) -> dict[str, Any]:
        """Flat figures for a run record: angles [deg], R^2, points used, fit spans [m], reasons."""
        out: dict[str, Any] = {
            "angle_deg": self.angle_deg,
            "angle_left_deg": self.left.angle_deg,
            "angle_right_deg": self.right.angle_deg,
            "flank_difference_deg": self.flank_difference_deg,
            "r2_left": self.left.r2,
            "r2_right": self.right.r2,
            "points_left": self.left.points,
            "points_right": self.right.points,
            "crest_height_m": self.crest_height,
            "toe_left_m": self.left.toe,
            "toe_right_m": self.right.toe,
            "particle_size_m": self.particle_size,
            "pile": self.is_pile,
        }
        for flank in (self.left, self.right):
            if flank.reason:
                out[f"reason_{flank.side}"] = flank.reason
        if self.reason:
            out["reason"] = self.reason
        return out


def _as_points(data, particle_size: float | None) -> tuple[np.ndarray, np.ndarray, float]:
    """(x, top) of the surface candidates and the particle size from elements (x, y, r[, body]) or (x, top)."""
    a = np.asarray(data, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] not in (2, 3, 4):
        raise ValueError(
            f"measure_repose_angle: data has shape {a.shape}; give elements (E, 3|4: x, y, r[, body]) "
            "or a surface (K, 2: x, top)"
        )
    if not np.isfinite(a).all():
        raise ValueError("measure_repose_angle: data contains NaN or infinite values; pass finite coordinates")
    if a.shape[1] == 2:
        if particle_size is None:
            raise ValueError(
                "measure_repose_angle: a surface (K, 2) needs particle_size= (the grain size [m]) for "
                "the bins and the toe height"
            )
        return a[:, 0], a[:, 1], float(particle_size)
    x, y, r = a[:, 0], a[:, 1], a[:, 2]
    if particle_size is None and len(a):
        if a.shape[1] == 4:
            body = a[:, 3].astype(np.int64)
            _, inv = np.unique(body, return_inverse=True)
            lo = np.full(inv.max() + 1, np.inf)
            hi = np.full(inv.max() + 1, -np.inf)
            np.minimum.at(lo, inv, x - r)
            np.maximum.at(hi, inv, x + r)
            particle_size = float(np.median(hi - lo))
        else:
            particle_size = float(np.median(2 * r))
    return x, y + r, float(particle_size or 0.0)


def _fit_flank(
    side: str, xs, hs, h_floor, toe_height, x_centre, edge, particle_size, crest_drop, toe_drop, min_points
) -> FlankFit:
    """Walk out from the centre to the toe, drop the crest and toe parts, fit a line (see measure_repose_angle)."""
    order = np.argsort(np.abs(xs - x_centre))
    sel = (xs <= x_centre) if side == "left" else (xs >= x_centre)
    idx = [i for i in order if sel[i]]
    idx.sort(key=lambda i: abs(xs[i] - x_centre))
    toe, at_boundary = edge, True
    for i in idx:
        if hs[i] - h_floor < toe_height:
            toe, at_boundary = float(xs[i]), False
            break
    length = abs(toe - x_centre)
    a = x_centre + math.copysign(crest_drop * length, -1 if side == "left" else 1)
    b = toe - math.copysign(toe_drop * length, toe - x_centre)
    lo, hi = min(a, b), max(a, b)
    use = (xs >= lo) & (xs <= hi) & (hs - h_floor >= toe_height)
    n = int(use.sum())
    base = dict(side=side, points=n, x_range=(lo, hi), toe=toe, at_boundary=at_boundary)
    if n < min_points:
        return FlankFit(
            **base,
            reason=f"{side} flank: {n} surface points between the crest and the toe "
            f"(need {min_points}); the flank is too short or missing",
        )
    slope, intercept = np.polyfit(xs[use], hs[use], 1)
    pred = slope * xs[use] + intercept
    ss_res = float(np.sum((hs[use] - pred) ** 2))
    ss_tot = float(np.sum((hs[use] - hs[use].mean()) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else 0.0
    angle = math.degrees(math.atan(abs(slope)))
    base.update(angle_deg=angle, slope=float(slope), intercept=float(intercept), r2=r2)
    rise = slope * (hi - lo) * (1 if side == "left" else -1)
    if rise < 0:
        return FlankFit(
            **{**base, "angle_deg": math.nan},
            reason=f"{side} flank: the surface falls towards the centre (slope {slope:+.3f})",
        )
    if rise < particle_size:
        return FlankFit(
            **{**base, "angle_deg": math.nan},
            reason=f"{side} flank: flat (rises {rise * 1e3:.1f} mm over {(hi - lo) * 1e3:.0f} mm, less "
            f"than one particle size {particle_size * 1e3:.1f} mm)",
        )
    return FlankFit(**base)


def measure_repose_angle(
    data,
    x_centre: float,
    width: float | None = None,
    *,
    floor: float = 0.0,
    particle_size: float | None = None,
    bin_width: float | None = None,
    toe_height: float | None = None,
    crest_drop: float = 0.2,
    toe_drop: float = 0.2,
    min_points: int = 4,
) -> ReposeMeasurement:
    """Angle of repose of both flanks of a pile from its particles or its surface profile.

    The published 2D-DEM method (``src/analyze_repose_angle.py`` of DEM-valid, S. Takahashi): split at the
    centre, leave out the central 20 % of the width and 10 % at each end, take the highest particle per bin
    of x as the surface, fit a line per flank, angle = atan |slope|. Here the flank runs from ``x_centre`` out
    to its toe, the first bin whose surface is lower than ``toe_height`` above the floor (or the end of the
    analysed ``width`` when the pile reaches it, e.g. a wall), and the fractions are taken of each flank's
    length: ``crest_drop = toe_drop = 0.2`` of a flank are the published 20 % / 10 % of a symmetric heap's
    width. The surface is the top (``y + r``) of the highest element per bin.

    Parameters
    ----------
    data : array_like
        Either elements ``(E, 3)`` / ``(E, 4)``: x, y, r [m] (and body id, as ``World.elements``), or a
        surface ``(K, 2)``: x, top [m] (then ``particle_size`` is required).
    x_centre : float
        Where the heap is split [m] (the cylinder's axis).
    width : float, optional
        Analysed width centred on ``x_centre`` [m] (a container's inner width); default: all the data.
    floor : float
        Height of the floor [m].
    particle_size : float, optional
        Grain size [m]; default: the median body extent in x (elements with body ids) or the median element
        diameter.
    bin_width : float, optional
        Bin width of the surface profile [m]; default ``particle_size`` (one surface grain per bin).
    toe_height : float, optional
        A bin lower than this above the floor is off the pile [m]; default 1.5 ``particle_size`` (a single
        layer of grains rolled out over the floor is not pile).
    crest_drop, toe_drop : float
        Fractions of each flank's length left out next to the crest and the toe.
    min_points : int
        Fewest surface points for a fit.

    Returns
    -------
    ReposeMeasurement
        Both flanks (angle, R^2, points, fitted span, toe), the mean angle, and ``reason`` when there is no
        pile at all. A flank that cannot be measured (too short, flat, falling towards the centre) has a NaN
        angle and its own ``reason``; the mean is then the other flank's angle.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(-0.2, 0.2, 81)
    >>> top = np.maximum(0.0, 0.2 - np.abs(x)) * np.tan(np.radians(30))
    >>> m = measure_repose_angle(np.column_stack([x, top]), 0.0, particle_size=0.005)
    >>> round(m.angle_deg, 6)
    30.0
    """
    if not 0 <= crest_drop < 1 or not 0 <= toe_drop < 1 or crest_drop + toe_drop >= 1:
        raise ValueError(
            f"measure_repose_angle: crest_drop = {crest_drop}, toe_drop = {toe_drop}; expected "
            "fractions in [0, 1) that leave part of the flank (sum < 1)"
        )
    if width is not None and not width > 0:
        raise ValueError(f"measure_repose_angle: width = {width}; expected > 0 [m] or None for all the data")
    x, top, size = _as_points(data, particle_size)
    if particle_size is not None and not particle_size > 0:
        raise ValueError(f"measure_repose_angle: particle_size = {particle_size}; expected > 0 [m]")
    empty: dict[str, Any] = dict(
        angle_deg=math.nan,
        crest_height=0.0,
        particle_size=size,
        x_centre=float(x_centre),
        floor=float(floor),
        profile_x=np.empty(0),
        profile_top=np.empty(0),
    )
    if len(x) == 0:
        return ReposeMeasurement(
            FlankFit("left", reason="left flank: no particles"),
            FlankFit("right", reason="right flank: no particles"),
            reason="no pile: no particles",
            **empty,
        )
    bw = float(bin_width) if bin_width is not None else size
    th = float(toe_height) if toe_height is not None else 1.5 * size
    if not bw > 0 or not th > 0:
        raise ValueError(f"measure_repose_angle: bin_width = {bw}, toe_height = {th}; expected > 0 [m]")
    if width is not None:
        x_lo, x_hi = x_centre - width / 2, x_centre + width / 2
    else:
        x_lo, x_hi = float(x.min()) - bw / 2, float(x.max()) + bw / 2
    if not x_lo < x_centre < x_hi:
        raise ValueError(
            f"measure_repose_angle: x_centre = {x_centre} lies outside the data ({x_lo:.4g} .. "
            f"{x_hi:.4g}); give the heap's centre"
        )
    # the split falls on a bin edge: bins of each side laid separately. A bin's point is its highest element
    # (its centre at the floor when it is empty)
    sides = [surface_profile(x, top, lo, hi, bw) for lo, hi in ((x_lo, x_centre), (x_centre, x_hi))]
    xs = np.concatenate([np.where(p.empty, p.centres, p.x_top) for p in sides])
    hs = np.concatenate([np.fmax(p.top, floor) for p in sides])
    crest = float(hs.max() - floor)
    common = dict(
        h_floor=floor,
        toe_height=th,
        x_centre=x_centre,
        particle_size=size,
        crest_drop=crest_drop,
        toe_drop=toe_drop,
        min_points=min_points,
    )
    if crest < th:
        reason: str | None = (
            f"no pile: nothing stands higher than the toe height {th * 1e3:.1f} mm above the floor "
            f"(crest {crest * 1e3:.1f} mm)"
        )
        return ReposeMeasurement(
            FlankFit("left", reason=reason),
            FlankFit("right", reason=reason),
            reason=reason,
            **{**empty, "crest_height": crest, "profile_x": xs, "profile_top": hs},
        )
    left = _fit_flank("left", xs, hs, edge=float(xs.min()), **common)
    right = _fit_flank("right", xs, hs, edge=float(xs.max()), **common)
    angles = [f.angle_deg for f in (left, right) if f.ok]
    reason = None
    if not angles:
        reason = f"no pile: {left.reason}; {right.reason}"
    return ReposeMeasurement(
        left,
        right,
        float(np.mean(angles)) if angles else math.nan,
        crest,
        size,
        float(x_centre),
        float(floor),
        xs,
        hs,
        reason,
    )


# ---------------------------------------------------------------------------------------------------- figures
def draw_pile(
    elements,
    measurement: ReposeMeasurement,
    path,
    *,
    walls: Sequence[np.ndarray] = (),
    title: str = "",
    lab_angle_deg: float | None = None,
) -> Path:
    """The pile like the paper's Fig. 4: elements, walls, the surface profile and the two fitted lines.

    Parameters
    ----------
    elements : (E, 3|4) array
        x, y, r [m] (and body id: elements of one body share a colour).
    measurement : ReposeMeasurement
    path : path of the PNG written (atomically)
    walls : sequence of (K, 2) arrays
        Wall polylines [m].
    lab_angle_deg : float, optional
        A laboratory angle drawn as a dotted line from the crest, for comparison.
    """
    from pavedem.plotting import pyplot

    plt = pyplot()
    from matplotlib.collections import EllipseCollection

    el = np.asarray(elements, dtype=np.float64)
    fig, ax = plt.subplots(figsize=(10, 4.2), dpi=130)
    if len(el):
        d = 2 * el[:, 2]
        coll = EllipseCollection(
            d,
            d,
            np.zeros(len(el)),
            units="xy",
            offsets=el[:, :2],
            offset_transform=ax.transData,
            edgecolors="0.35",
            linewidths=0.15,
        )
        if el.shape[1] > 3:
            rng = np.random.default_rng(0)
            shade = rng.uniform(0.35, 0.85, int(el[:, 3].max()) + 1)[el[:, 3].astype(int)]
            coll.set_facecolor(plt.cm.YlOrBr(shade))
        else:
            coll.set_facecolor("tan")
        ax.add_collection(coll)
    for v in walls:
        v = np.asarray(v)
        ax.plot(v[:, 0] * 1, v[:, 1], color="tab:blue", lw=1.5)
    m = measurement
    if len(m.profile_x):
        ax.plot(m.profile_x, m.profile_top, ".", color="0.3", ms=3, label="surface (highest per bin)")
    colours = {"left": "tab:red", "right": "tab:green"}
    for f in (m.left, m.right):
        if f.ok:
            xx = np.array(f.x_range)
            ax.plot(
                xx,
                f.slope * xx + f.intercept,
                "-",
                color=colours[f.side],
                lw=2.2,
                label=f"{f.side}: {f.angle_deg:.1f}° (R² {f.r2:.3f}, {f.points} pts)",
            )
    if lab_angle_deg is not None and m.is_pile:
        top = m.floor + m.crest_height
        run = m.crest_height / math.tan(math.radians(lab_angle_deg))
        ax.plot(
            [m.x_centre - run, m.x_centre, m.x_centre + run],
            [m.floor, top, m.floor],
            ":",
            color="k",
            lw=1.2,
            label=f"laboratory {lab_angle_deg:.1f}°",
        )
    head = f"mean {m.angle_deg:.1f}°" if m.is_pile else m.reason
    ax.set_title(f"{title}  —  {head}" if title else (head or ""), fontsize=10)
    ax.set_aspect("equal")
    ax.autoscale_view()
    if len(el):  # frame the pile, not the lifted walls or the whole plate
        span = float(el[:, 0].max() - el[:, 0].min())
        ax.set_xlim(float(el[:, 0].min()) - 0.1 * span, float(el[:, 0].max()) + 0.1 * span)
        top = float((el[:, 1] + el[:, 2]).max())
        ax.set_ylim(m.floor - 0.05 * (top - m.floor), m.floor + 1.5 * (top - m.floor))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper right", fontsize=7)
    return save_figure(fig, path, bbox_inches="tight")


# ---------------------------------------------------------------------------------------- the test on the engine
G = 9.81


@dataclass(frozen=True)
class Cylinder:
    """Wall ids and dimensions of a built hollow cylinder (see :func:`build_cylinder`)."""

    left: int
    right: int
    floor: int
    width: float
    wall_height: float
    plate_width: float
    x_centre: float = 0.0
    floor_y: float = 0.0


def cylinder_walls(
    width: float, wall_height: float, plate_width: float, rim_height: float, x_centre: float = 0.0, floor_y: float = 0.0
) -> dict[str, np.ndarray]:
    """Polylines [m] of the 2D hollow cylinder: two vertical walls ``width`` apart and a floor plate.

    The floor is ``plate_width`` wide, centred under the cylinder, with rims ``rim_height`` high at its ends
    (0 for none) so that grains rolling over the plate stay on it. The walls start on the floor and are
    directed so that their inner side faces the fill.
    """
    h, xl, xr = floor_y, x_centre - width / 2, x_centre + width / 2
    p = plate_width / 2
    floor = [[x_centre - p, h], [x_centre + p, h]]
    if rim_height > 0:
        floor = [[x_centre - p, h + rim_height]] + floor + [[x_centre + p, h + rim_height]]
    return {
        "left": np.array([[xl, h + wall_height], [xl, h]]),
        "right": np.array([[xr, h], [xr, h + wall_height]]),
        "floor": np.array(floor),
    }


def build_cylinder(
    world,
    width: float,
    wall_height: float,
    plate_width: float,
    rim_height: float = 0.0,
    cylinder_material: str = "cylinder",
    floor_material: str = "floor",
) -> Cylinder:
    """Add the hollow cylinder's walls (:func:`cylinder_walls`) to a :class:`pavedem.dem.World`."""
    v = cylinder_walls(width, wall_height, plate_width, rim_height)
    return Cylinder(
        left=world.add_wall(v["left"], material=cylinder_material),
        right=world.add_wall(v["right"], material=cylinder_material),
        floor=world.add_wall(v["floor"], material=floor_material),
        width=width,
        wall_height=wall_height,
        plate_width=plate_width,
    )


def mean_kinetic_energy(world) -> float:
    """Kinetic energy (translational + rotational) per body [J]."""
    return sum(world.kinetic_energy()) / max(1, world.n_bodies)


def settle_until_still(
    world, ke_per_body: float, max_time: float, check_every: int, min_time: float = 0.0, advance=None
) -> float:
    """Run until the kinetic energy per body is below ``ke_per_body`` [J]; return the time it took [s].

    ``advance(steps)`` runs the world (default ``world.run``). Raises :class:`pavedem.dem.SimulationError`
    naming the energy reached when ``max_time`` [s] passes first.
    """
    from pavedem.dem import SimulationError

    run = advance or (lambda steps: world.run(steps=steps))
    t0 = world.time
    while True:
        run(check_every)
        ke = mean_kinetic_energy(world)
        if world.time - t0 >= min_time and ke < ke_per_body:
            return world.time - t0
        if world.time - t0 >= max_time:
            raise SimulationError(
                f"the pile did not come to rest within {max_time:g} s: kinetic energy per body {ke:.3g} J > "
                f"{ke_per_body:.3g} J; raise the settle time or the threshold"
            )


def lift_walls(world, cyl: Cylinder, speed: float, height: float, advance=None) -> float:
    """Raise both cylinder walls at ``speed`` [m/s] by ``height`` [m], then hold them; return the time [s]."""
    from pavedem.dem import Velocity

    run = advance or (lambda steps: world.run(steps=steps))
    for wall in (cyl.left, cyl.right):
        world.set_wall_motion(wall, Velocity(vy=speed))
    steps = int(math.ceil(height / speed / world.dt))
    run(steps)
    for wall in (cyl.left, cyl.right):
        world.set_wall_motion(wall, Velocity())
    return steps * world.dt


def bodies_on_plate(world, cyl: Cylinder) -> int:
    """Bodies whose centre lies above the floor and within the plate."""
    pos = world.positions
    half = cyl.plate_width / 2
    return int(np.sum((np.abs(pos[:, 0] - cyl.x_centre) < half) & (pos[:, 1] > cyl.floor_y)))


def _contact(emod: float, kratio: float, damping: float, friction: float, rolling: float):
    from pavedem.dem import ContactModel

    return ContactModel(
        emod=emod, kratio=kratio, damping_n=damping, damping_s=damping, friction=friction, rolling_friction=rolling
    )


def simulate_repose(
    *,
    model: str = "discs",
    size_mm: tuple[float, float] = (5.0, 8.0),
    seed: int = 1,
    width: float = 0.14,
    fill_height: float = 0.14,
    plate_width: float = 0.8,
    rim_height: float = 0.02,
    density: float = 2650.0,
    emod: float = 5e6,
    kratio: float = 2.0,
    damping: float = 0.2,
    friction: float = 0.7,
    wall_friction: float = 0.5,
    rolling_friction: float = 0.0,
    lift_speed: float = 0.05,
    ke_ratio: float = 1e-5,
    solid_fraction: float = 0.8,
    dt_factor: float = 0.2,
    database=None,
    threads: int = 1,
    figure: Path | None = None,
) -> dict[str, Any]:
    """The whole test on the engine's Python API (fill, settle, lift, settle, measure); returns its figures.

    Sizes are uniform in diameter over ``size_mm`` (discs), or circumscribed diameters of clumps drawn from
    ``database`` (``pavedem.database.draw_templates``). The number of particles fills ``width x
    fill_height`` at ``solid_fraction``. Every contact uses one modulus ``emod`` [Pa] (PFC deformability),
    stiffness ratio, critical damping ratio; aggregate-aggregate ``friction``, aggregate-boundary
    ``wall_friction``; ``rolling_friction`` on both. The time step is ``dt_factor`` x the critical estimate.
    """
    import time

    from pavedem.dem import World, place_discs

    t_wall, t_cpu = time.perf_counter(), time.process_time()
    rng = np.random.default_rng(seed)
    d_mean = np.mean(size_mm) * 1e-3
    n = max(1, int(round(width * fill_height * solid_fraction / (math.pi * d_mean**2 / 4))))
    sizes = rng.uniform(size_mm[0], size_mm[1], n) * 1e-3
    w = World(dt=1.0, threads=threads)
    agg = _contact(emod, kratio, damping, friction, rolling_friction)
    bnd = _contact(emod, kratio, damping, wall_friction, rolling_friction)
    w.set_contact("aggregate", "aggregate", agg)
    w.set_contact("aggregate", "cylinder", bnd)
    w.set_contact("aggregate", "floor", bnd)
    if model == "discs":
        radii = np.sort(sizes / 2)[::-1]
        place_r = radii
        templates = None
    elif model == "clumps":
        if database is None:
            raise ValueError("simulate_repose: model='clumps' needs database= (an aggregate database path)")
        from pavedem.database import draw_templates

        drawn = draw_templates(database, np.sort(sizes)[::-1] * 1e3, seed=seed)
        templates = [(c.pebbles, c.mass(density), density * 1.0 * c.polar_inertia) for c in drawn]
        place_r = np.array([np.max(np.hypot(p[:, 0], p[:, 1]) + p[:, 2]) for p, _, _ in templates])
    else:
        raise ValueError(f"simulate_repose: model = {model!r}; expected 'discs' or 'clumps'")
    loose = float(np.sum(math.pi * place_r**2)) / (width * 0.4)
    gap = 0.05 * d_mean
    centres = place_discs(place_r, (-width / 2 + gap, width / 2 - gap, gap, gap + loose), seed=seed, max_attempts=20000)
    if templates is None:
        ids = w.add_discs(centres[:, 0], centres[:, 1], place_r, density)
    else:
        ids = w.add_clumps(centres[:, 0], centres[:, 1], rng.uniform(0, 2 * math.pi, n), templates, np.arange(n))
    cyl = build_cylinder(w, width, loose + 0.05, plate_width, rim_height)
    w.configure(dt=dt_factor * w.critical_dt())
    mass = float(np.mean(w.masses))
    ke = float(ke_ratio * mass * G * d_mean)
    check = max(1, int(round(0.01 / w.dt)))
    t_fill = settle_until_still(w, ke, max_time=5.0, check_every=check, min_time=0.1)
    el = w.elements
    top = float(np.max(el[:, 1] + el[:, 2]))
    n_before = bodies_on_plate(w, cyl)
    t_lift = lift_walls(w, cyl, lift_speed, top + 2 * size_mm[1] * 1e-3)
    t_rest = settle_until_still(w, ke, max_time=10.0, check_every=check, min_time=0.2)
    n_after = bodies_on_plate(w, cyl)
    el = w.elements
    m = measure_repose_angle(el, cyl.x_centre, floor=cyl.floor_y)
    out = {
        "model": model,
        "size_mm": f"{size_mm[0]:g}/{size_mm[1]:g}",
        "mu_r": rolling_friction,
        "seed": seed,
        "emod_pa": emod,
        "lift_speed_m_s": lift_speed,
        "particles": int(len(ids)),
        "elements": int(len(el)),
        "dt_s": w.dt,
        "steps": w.step,
        "fill_height_m": top,
        "t_fill_s": t_fill,
        "t_lift_s": t_lift,
        "t_rest_s": t_rest,
        "bodies_before": n_before,
        "bodies_after": n_after,
        "wall_s": time.perf_counter() - t_wall,
        "cpu_s": time.process_time() - t_cpu,
        **m.figures(),
    }
    if figure is not None:
        draw_pile(
            el,
            m,
            figure,
            walls=[w.wall_vertices(k) for k in (cyl.left, cyl.right, cyl.floor)],
            title=f"{model} {out['size_mm']} mm, mu_r = {rolling_friction:g}, seed {seed}",
        )
    return out


# ---------------------------------------------------------------------------------------------------- studies
#: The scaling study's points: (parameter, value) with everything else at the scaling base.
SCALING_BASE: dict[str, Any] = dict(model="discs", size_mm=(5.0, 8.0), rolling_friction=0.5, emod=5e6, lift_speed=0.03)
SCALING_POINTS = [("emod", e) for e in (0.5e6, 5e6, 50e6)] + [("lift_speed", v) for v in (0.01, 0.03, 0.1, 0.3, 1.0)]


def scaling_study(out: Path, seeds: Sequence[int], quick: bool = False):
    """Repose angle against the modulus and the lift speed, each varied 10x and more around the default.

    Runs :func:`simulate_repose` at :data:`SCALING_POINTS` for every seed (a point already in
    ``out/runs.jsonl`` is not run again), yields each run's figures, then writes ``out/scaling.png`` and
    ``out/scaling.md`` (mean, standard deviation and seed count per point).
    """
    import json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "runs.jsonl"
    done = {}  # (modulus, lift speed, seed) -> figures: a run serves every point it matches
    if log.exists():
        for line in log.read_text().splitlines():
            r = json.loads(line)
            done[(r["emod_pa"], r["lift_speed_m_s"], r["seed"])] = r
    points = SCALING_POINTS if not quick else [("emod", 5e6), ("emod", 50e6), ("lift_speed", 0.01)]
    for param, value in points:
        for seed in seeds:
            kw: dict[str, Any] = {**SCALING_BASE, param: value, "seed": seed}
            key = (kw["emod"], kw["lift_speed"], seed)
            if key not in done:
                r = simulate_repose(**kw)
                r = {k: v for k, v in r.items() if not isinstance(v, np.generic)}
                with log.open("a") as f:
                    f.write(json.dumps(r, default=float) + "\n")
                done[key] = r
            yield {
                "param": param,
                "value": value,
                **{
                    k: done[key][k]
                    for k in (
                        "seed",
                        "particles",
                        "steps",
                        "angle_left_deg",
                        "angle_right_deg",
                        "angle_deg",
                        "wall_s",
                        "cpu_s",
                    )
                },
            }
    write_scaling_report(list(done.values()), out, points)


#: Figure name of each scaled parameter in a run of :func:`simulate_repose`.
_RUN_KEY = {"emod": "emod_pa", "lift_speed": "lift_speed_m_s"}


def _at_point(runs, param: str, value: float) -> list[dict]:
    """The runs at ``param = value`` with every other scaled parameter at :data:`SCALING_BASE`."""
    want = {**{p: SCALING_BASE[p] for p in _RUN_KEY}, param: value}
    return [r for r in runs if all(math.isclose(r[_RUN_KEY[p]], v) for p, v in want.items())]


def write_scaling_report(runs: list[dict], out: Path, points=SCALING_POINTS) -> None:
    """``scaling.png`` (angle vs modulus, angle vs lift speed) and ``scaling.md`` (a table) from run figures:
    one entry per point of ``points`` that has runs."""
    from pavedem.plotting import pyplot

    plt = pyplot()

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), dpi=130, sharey=True)
    lines = [
        "| varied | value | seeds | angle mean [deg] | s.d. [deg] | per seed [deg] | left - right, mean [deg] | "
        "CPU s per run | wall s per run |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for ax, param, unit, scale, xlabel in (
        (axes[0], "emod", "MPa", 1e-6, "modulus E [MPa]"),
        (axes[1], "lift_speed", "m/s", 1.0, "lift speed [m/s]"),
    ):
        for v in sorted(v for p, v in points if p == param):
            sel = _at_point(runs, param, v)
            if not sel:
                continue
            a = np.array([r["angle_deg"] for r in sel])
            ax.plot(np.full(len(a), v * scale), a, "o", color="0.6", ms=4)
            ax.errorbar(v * scale, a.mean(), yerr=a.std(ddof=1) if len(a) > 1 else 0, fmt="s", color="k", capsize=4)
            diff = np.mean([r["angle_left_deg"] - r["angle_right_deg"] for r in sel])
            wall = np.mean([r["wall_s"] for r in sel])
            cpu = np.mean([r.get("cpu_s", math.nan) for r in sel])
            lines.append(
                f"| {param} | {v * scale:g} {unit} | {len(a)} | {a.mean():.1f} | "
                f"{a.std(ddof=1) if len(a) > 1 else float('nan'):.1f} | "
                f"{', '.join(f'{x:.1f}' for x in a)} | {diff:+.1f} | {cpu:.0f} | {wall:.0f} |"
            )
        ax.set_xscale("log")
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("repose angle [deg]")
    b = SCALING_BASE
    fig.suptitle(
        f"discs {b['size_mm'][0]:g}/{b['size_mm'][1]:g} mm, mu_r = {b['rolling_friction']}; base E = "
        f"{b['emod'] * 1e-6:g} MPa, lift {b['lift_speed']} m/s (grey: seeds, black: mean ± s.d.)",
        fontsize=9,
    )
    fig.savefig(Path(out) / "scaling.png", bbox_inches="tight")
    plt.close(fig)
    (Path(out) / "scaling.md").write_text("\n".join(lines) + "\n")


def small_overrides(height: float = 0.06) -> list[str]:
    """``--set`` overrides of a shipped repose scenario for a small, fast run (tests, demo)."""
    return [
        f"stages[0].bed_height={height}",
        "outputs.frames=false",
        "outputs.picture=false",
        "stages[1].min_rest_seconds=0.1",
    ]


def model_overrides(model: str, size: str, mu_r: float, seed: int, database: str | None = None) -> list[str]:
    """``--set`` overrides of a shipped repose scenario for one model, size, mu_r (both contacts) and seed."""
    over = [
        f"particles.gradation={size}",
        f"contacts[0].rolling_friction={mu_r}",
        f"contacts[1].rolling_friction={mu_r}",
        f"seed={seed}",
    ]
    if database is not None and model == "clumps":
        over.append(f"particles.database={database}")
    return over


def repose_runs(
    size: str,
    seeds: Sequence[int],
    mus: Sequence[float],
    clumps: bool = True,
    threads: int = 0,
    figures: Path | None = None,
    database: str | None = None,
    out: Path | None = None,
    extra: Sequence[str] = (),
):
    """The benchmark's runs of the shipped scenarios (discs at each ``mu_r``, then clumps at mu_r = 0).

    Each run goes through :func:`pavedem.scenarios.run` (a run record under ``out``, default a temporary
    folder); yields the fields of one benchmark line per run.
    """
    import shutil
    import tempfile
    import time

    from pavedem.scenarios import load_scenario, run, shipped

    cases = [("discs", mu) for mu in mus] + ([("clumps", 0.0)] if clumps else [])
    with tempfile.TemporaryDirectory() as tmp:
        where = Path(out) if out is not None else Path(tmp)
        for model, mu in cases:
            for seed in seeds:
                over = [
                    *model_overrides(model, size, mu, seed, database),
                    "outputs.frames=false",
                    f"engine.threads={threads}",
                    *extra,
                ]
                t0, c0 = time.perf_counter(), time.process_time()
                rec = run(load_scenario(shipped(f"repose-{model}"), overrides=over), out=where, progress=False)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                f = rec.figures
                if figures is not None and (rec.path / "figures" / "pile.png").exists():
                    Path(figures).mkdir(parents=True, exist_ok=True)
                    shutil.copy(
                        rec.path / "figures" / "pile.png",
                        Path(figures) / f"{model}_{size.replace('/', '-')}_mu{mu:g}_s{seed}.png",
                    )
                yield {
                    "case": "repose",
                    "model": model,
                    "size": size,
                    "mu_r": mu,
                    "seed": seed,
                    "particles": f["particles"],
                    "elements": f["elements"],
                    "steps": f["steps"],
                    "angle_left_deg": f["angle_left_deg"],
                    "angle_right_deg": f["angle_right_deg"],
                    "angle_deg": f["angle_deg"],
                    "wall_s": wall,
                    "cpu_s": cpu,
                }


#: The paper's comparison (section 3.3, Figs. 5-6): discs at these mu_r, clumps at mu_r = 0, both sizes.
PAPER_MU_R = (0.25, 0.5, 0.75, 1.0)
PAPER_SIZES = ("5/8", "8/11")


def comparison(
    out: Path,
    seeds: int | Sequence[int] = 3,
    workers: int | None = None,
    database: str | None = None,
    mus: Sequence[float] = PAPER_MU_R,
    sizes: Sequence[str] = PAPER_SIZES,
    overrides: Sequence[str] = (),
    progress: bool = False,
) -> dict[str, Any]:
    """The paper's comparison as two sweeps of the shipped scenarios (discs: size x mu_r; clumps: size).

    Writes ``out/discs`` and ``out/clumps`` (sweep records), ``out/angle_vs_mu_r.png``
    (:func:`draw_angle_vs_mu_r`) and ``out/comparison.json`` (rows, wall times); returns the latter.
    """
    import json
    import time

    from pavedem.scenarios import shipped
    from pavedem.scenarios.sweeps import sweep

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    walls: dict[str, float] = {}
    grids: tuple[tuple[str, dict[str, list[Any]]], ...] = (
        ("discs", {"size": list(sizes), "rolling_friction": list(mus)}),
        ("clumps", {"size": list(sizes)}),
    )
    for model, vary in grids:
        over = ["outputs.frames=false", *overrides]
        if model == "clumps" and database is not None:
            over.append(f"particles.database={database}")
        t0 = time.perf_counter()
        rec = sweep(
            shipped(f"repose-{model}"), vary, seeds, out / model, workers=workers, progress=progress, overrides=over
        )
        walls[model] = time.perf_counter() - t0
        for p in rec.points:
            rows.append(
                {
                    "model": model,
                    "size": p.get("size"),
                    "mu_r": float(p.get("rolling_friction", 0.0) or 0.0),
                    "seed": p.get("seed"),
                    "status": p.get("status"),
                    "angle_deg": p.get("angle_deg"),
                    "angle_left_deg": p.get("angle_left_deg"),
                    "angle_right_deg": p.get("angle_right_deg"),
                    "particles": p.get("particles"),
                    "bodies_lost": p.get("bodies_lost"),
                    "wall_s": p.get("wall_s"),
                }
            )
    result = {"rows": rows, "sweep_wall_s": walls, "total_wall_s": sum(walls.values())}
    (out / "comparison.json").write_text(json.dumps(result, indent=1, default=float))
    (out / "comparison.md").write_text(comparison_table(rows) + "\n")
    draw_angle_vs_mu_r(rows, out / "angle_vs_mu_r.png")
    return result


def comparison_table(rows: Sequence[dict]) -> str:
    """Markdown table of comparison rows (:func:`comparison`): one line per model, size and mu_r with the angle's
    mean, sample standard deviation and per-seed values, the mean |left - right| and the runs' sizes."""
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if r.get("status", "done") == "done" and r.get("angle_deg") is not None:
            groups.setdefault((r["model"], r["size"], float(r["mu_r"])), []).append(r)
    lines = [
        "| model | size | mu_r | seeds | angle mean [deg] | s.d. [deg] | per seed [deg] | mean abs(left - right) [deg] "
        "| particles | lost |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (model, size, mu), rs in sorted(groups.items(), key=lambda kv: (kv[0][0] != "discs", kv[0][1], kv[0][2])):
        rs = sorted(rs, key=lambda r: r["seed"])
        a = np.array([float(r["angle_deg"]) for r in rs])
        flanks = [
            abs(float(r["angle_left_deg"]) - float(r["angle_right_deg"]))
            for r in rs
            if r.get("angle_left_deg") is not None and r.get("angle_right_deg") is not None
        ]
        sd = f"{np.std(a, ddof=1):.1f}" if len(a) > 1 else "-"
        lines.append(
            f"| {model} | {size} | {mu:g} | {len(rs)} | {a.mean():.1f} | {sd} | {', '.join(f'{x:.1f}' for x in a)} "
            f"| {np.nanmean(flanks) if flanks else float('nan'):.1f} | {int(np.mean([r['particles'] for r in rs]))} "
            f"| {sum(int(r.get('bodies_lost') or 0) for r in rs)} |"
        )
    return "\n".join(lines)


def draw_angle_vs_mu_r(rows: Sequence[dict], path, lab: dict[str, float] | None = None) -> Path:
    """Figs. 5-6 of the paper: angle vs mu_r for discs per size, beside clumps (mu_r = 0) per size.

    ``rows`` hold ``model``, ``size``, ``mu_r``, ``angle_deg`` (one per run); seeds are drawn as dots and
    the mean with its standard deviation as a bar. ``lab`` maps a size to a laboratory angle (a dashed line).
    """
    from pavedem.plotting import pyplot

    plt = pyplot()

    ok = [r for r in rows if r.get("angle_deg") is not None and np.isfinite(r["angle_deg"])]
    sizes = sorted({r["size"] for r in ok})
    colours = dict(zip(sizes, ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"), strict=False))
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4), dpi=130, sharey=True, width_ratios=[3, 1.3])
    for k, size in enumerate(sizes):
        disc = [r for r in ok if r["model"] == "discs" and r["size"] == size]
        mus = sorted({r["mu_r"] for r in disc})
        means = [np.mean([r["angle_deg"] for r in disc if r["mu_r"] == m]) for m in mus]
        sds = [
            np.std([r["angle_deg"] for r in disc if r["mu_r"] == m], ddof=1)
            if sum(r["mu_r"] == m for r in disc) > 1
            else 0.0
            for m in mus
        ]
        off = (k - (len(sizes) - 1) / 2) * 0.02
        ax.plot([r["mu_r"] + off for r in disc], [r["angle_deg"] for r in disc], ".", color=colours[size], alpha=0.5)
        if mus:
            ax.errorbar(
                np.array(mus) + off, means, yerr=sds, fmt="o-", color=colours[size], capsize=3, label=f"discs {size} mm"
            )
        cl = [r["angle_deg"] for r in ok if r["model"] == "clumps" and r["size"] == size]
        if cl:
            bx.plot(np.full(len(cl), k), cl, ".", color=colours[size], alpha=0.5)
            bx.errorbar(
                k,
                np.mean(cl),
                yerr=np.std(cl, ddof=1) if len(cl) > 1 else 0,
                fmt="s",
                color=colours[size],
                capsize=4,
                label=f"clumps {size} mm",
            )
        if lab and size in lab:
            for a in (ax, bx):
                a.axhline(lab[size], ls="--", color=colours[size], lw=1)
    ax.set_xlabel("rolling resistance mu_r")
    ax.set_ylabel("angle of repose [deg]")
    ax.set_title("discs with rolling resistance", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    bx.set_xticks(range(len(sizes)), [f"{s} mm" for s in sizes])
    bx.set_xlim(-0.7, len(sizes) - 0.3)
    bx.set_title("real-shape clumps, mu_r = 0", fontsize=10)
    bx.grid(alpha=0.3)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------------------------------- plug-ins
#: The state key under which the hollow cylinder stores its dimensions for the lift and the analysis.
CYLINDER_STATE = "hollow_cylinder"


def _fill_stages(scenario) -> list[tuple[int, Any]]:
    return [(k, s) for k, s in enumerate(scenario.stages) if getattr(s, "kind", "") == "fill"]


@register
class HollowCylinder(GeometrySpec):
    """The 2D hollow cylinder: two vertical walls ``width`` apart standing on a wider floor plate.

    The walls are named ``left`` and ``right`` (a ``lift`` stage raises them), the plate ``floor``. The plate
    is ``plate_width`` wide, centred under the cylinder at ``floor_y``, with rims ``rim_height`` high at
    its ends so that grains rolling out over it stay on it (0 for no rims).
    """

    kind: Literal["hollow_cylinder"] = "hollow_cylinder"
    width: float = Field(0.14, gt=0, description="inner width of the cylinder [m]")
    wall_height: float = Field(0.5, gt=0, description="height of the cylinder walls above the floor [m]")
    plate_width: float = Field(1.0, gt=0, description="width of the floor plate [m]")
    rim_height: float = Field(0.02, ge=0, description="height of the rims at the plate's ends [m]")
    x_centre: float = Field(0.0, description="axis of the cylinder [m]")
    floor_y: float = Field(0.0, description="height of the floor plate [m]")
    material: str = Field("wall", description="material of the cylinder walls")
    floor_material: str | None = Field(None, description="material of the floor plate (default: material)")

    def wall_names(self) -> list[str]:
        return ["left", "right", "floor"]

    def check(self, scenario) -> list[Problem]:
        problems = []
        if not self.plate_width > self.width:
            problems.append(
                Problem(
                    "plate_width",
                    self.plate_width,
                    f"expected > width = {self.width:g} m: the plate must be "
                    "wider than the cylinder so the pile can spread",
                )
            )
        dmax = largest_size_m(scenario)
        if dmax is not None and not self.width > dmax:
            problems.append(
                Problem(
                    "width",
                    self.width,
                    f"expected > the largest particle {dmax * 1e3:g} mm (the walls "
                    "are closer than it); widen the cylinder",
                )
            )
        xl, xr = self.x_centre - self.width / 2, self.x_centre + self.width / 2
        for k, stage in _fill_stages(scenario):
            x0, x1, y0, y1 = stage.region
            if x0 < xl - 1e-12 or x1 > xr + 1e-12:
                problems.append(
                    Problem(
                        "width",
                        self.width,
                        f"expected a cylinder holding stages[{k}].region x {x0:g}..{x1:g}"
                        f" m: the fill region lies outside the walls "
                        f"({xl:g}..{xr:g} m)",
                    )
                )
            if stage.bed_height is not None and stage.bed_height >= self.wall_height:
                problems.append(
                    Problem(
                        "wall_height",
                        self.wall_height,
                        f"expected > stages[{k}].bed_height = {stage.bed_height:g} m (the fill is "
                        "higher than the walls); lower the fill or raise wall_height",
                    )
                )
            top = y1
            area = stage.target_area()
            if y1 == 0 and area is not None:
                top = y0 + area / 0.45 / (x1 - x0)  # the fill stage's automatic rain-in height
            if top and top > self.floor_y + self.wall_height:
                problems.append(
                    Problem(
                        "wall_height",
                        self.wall_height,
                        f"expected > the rain-in top of stages[{k}] ({top:.3g} m) (the fill is "
                        "higher than the walls); raise wall_height or lower the fill",
                    )
                )
        if self.floor_material is not None and scenario.particles is not None:
            pairs = {frozenset(c.pair) for c in scenario.contacts}
            pm = scenario.particles.material
            if frozenset((pm, self.floor_material)) not in pairs:
                problems.append(
                    Problem(
                        "floor_material",
                        self.floor_material,
                        f"expected a [[contacts]] entry for the pair ({pm}, {self.floor_material})",
                    )
                )
        return problems

    def build(self, ctx) -> None:
        v = cylinder_walls(self.width, self.wall_height, self.plate_width, self.rim_height, self.x_centre, self.floor_y)
        ctx.add_wall("left", v["left"], material=self.material)
        ctx.add_wall("right", v["right"], material=self.material)
        ctx.add_wall("floor", v["floor"], material=self.floor_material or self.material)
        ctx.state[CYLINDER_STATE] = {
            "width": self.width,
            "plate_width": self.plate_width,
            "x_centre": self.x_centre,
            "floor_y": self.floor_y,
            "wall_height": self.wall_height,
        }


def _cylinder_of(ctx) -> Cylinder:
    c = ctx.state.get(CYLINDER_STATE)
    if c is None:
        raise ValueError("the lift stage and the repose_angle analysis need a hollow_cylinder geometry")
    return Cylinder(
        left=ctx.wall("left"),
        right=ctx.wall("right"),
        floor=ctx.wall("floor"),
        width=c["width"],
        wall_height=c["wall_height"],
        plate_width=c["plate_width"],
        x_centre=c["x_centre"],
        floor_y=c["floor_y"],
    )


def _has_cylinder(scenario) -> bool:
    return any(getattr(g, "kind", "") == "hollow_cylinder" for g in scenario.geometry)


@register
class Lift(StageSpec):
    """Raise the cylinder walls at ``lift_speed``, then let the pile come to rest.

    The walls rise by ``height``, by default until their lower ends are ``clearance`` largest grains above
    the top of the fill, and stop; the stage then runs until the kinetic energy falls below ``ke_ratio`` x
    sum(m g d) (at least ``min_rest_seconds``, at most ``max_rest_seconds``). The number of bodies on the
    plate is counted before and after.
    """

    kind: Literal["lift"] = "lift"
    lift_speed: float = Field(0.03, gt=0, description="speed of the walls [m/s]")
    height: float | None = Field(None, gt=0, description="distance the walls rise [m]; default: clear the fill")
    clearance: float = Field(2.0, ge=0, description="default rise: the fill top plus this many largest grains")
    ke_ratio: float = Field(1e-6, gt=0, description="at rest when kinetic energy < ke_ratio x sum(m g d)")
    min_rest_seconds: float = Field(0.2, ge=0, description="run at least this long after the lift [s]")
    max_rest_seconds: float = Field(10.0, gt=0, description="simulated time allowed for the pile to rest [s]")
    rest_timeout: Literal["fail", "measure"] = Field(
        "fail",
        description="when the pile is not at rest by max_rest_seconds: fail the run, or go on to the "
        "analysis and record it (discs without rolling resistance roll on over the plate)",
    )

    def check(self, scenario) -> list[Problem]:
        if not _has_cylinder(scenario):
            return [
                Problem(
                    "kind", self.kind, "expected a [[geometry]] item of kind 'hollow_cylinder' (its walls are lifted)"
                )
            ]
        return []

    def run(self, ctx) -> dict[str, Any]:
        cyl = _cylinder_of(ctx)
        w = ctx.world
        el = w.elements
        top = float(np.max(el[:, 1] + el[:, 2])) if len(el) else cyl.floor_y
        dmax = float(np.max(ctx.state.get("fill_sizes_mm", [0.0]))) * 1e-3
        height = self.height if self.height is not None else top - cyl.floor_y + self.clearance * dmax
        before = bodies_on_plate(w, cyl)
        ctx.state["bodies_before_lift"] = before
        ctx.state["bodies_total"] = int(w.n_bodies)
        ctx.ensure_dt()
        lift_s = lift_walls(
            w, cyl, self.lift_speed, height, advance=lambda steps: ctx.advance(steps=steps, label="lift")
        )
        from pavedem.dem import SimulationError

        t0 = w.time
        try:
            rest_s = ctx.settle(self.ke_ratio, self.max_rest_seconds, self.min_rest_seconds, label="rest")
            at_rest = True
        except SimulationError:
            if self.rest_timeout == "fail":
                raise
            rest_s, at_rest = w.time - t0, False
        after = bodies_on_plate(w, cyl)
        ctx.state["bodies_after_lift"] = after
        return {
            "lift_speed_m_s": self.lift_speed,
            "lift_height_m": height,
            "fill_top_m": top - cyl.floor_y,
            "lift_s": lift_s,
            "rest_s": rest_s,
            "at_rest": at_rest,
            "kinetic_ratio_end": ctx.kinetic_ratio(),
            "bodies_before": before,
            "bodies_after": after,
            "lift_froude": self.lift_speed / math.sqrt(G * max(dmax, 1e-9)),
        }


@register
class ReposeAngle(AnalysisSpec):
    """The angle of repose of both flanks (:func:`measure_repose_angle`) and the pile figure (``pile.png``).

    ``crest_drop`` / ``toe_drop`` are the fractions of each flank left out (0.2 each is the published 20 % of
    the centre and 10 % at each end of a symmetric heap); bins are ``bin_sizes`` mean grain sizes wide and a
    bin lower than ``toe_sizes`` mean grain sizes above the floor is off the pile. ``lab_angle_deg`` is an
    optional laboratory value, drawn on the figure and reported as the difference.
    """

    kind: Literal["repose_angle"] = "repose_angle"
    crest_drop: float = Field(0.2, ge=0, lt=1, description="fraction of each flank left out at the crest")
    toe_drop: float = Field(0.2, ge=0, lt=1, description="fraction of each flank left out at the toe")
    bin_sizes: float = Field(1.0, gt=0, description="bin width in mean grain sizes")
    toe_sizes: float = Field(1.5, gt=0, description="toe height in mean grain sizes")
    min_points: int = Field(4, ge=2, description="fewest surface points per flank")
    lab_angle_deg: float | None = Field(None, gt=0, lt=90, description="laboratory angle of repose [deg]")
    figure: bool = Field(True, description="write figures/pile.png")

    def check(self, scenario) -> list[Problem]:
        problems = []
        if not _has_cylinder(scenario):
            problems.append(Problem("kind", self.kind, "expected a [[geometry]] item of kind 'hollow_cylinder'"))
        if self.crest_drop + self.toe_drop >= 1:
            problems.append(
                Problem(
                    "toe_drop",
                    self.toe_drop,
                    f"expected < 1 - crest_drop = {1 - self.crest_drop:g} "
                    "(something of each flank must be left to fit)",
                )
            )
        return problems

    def analyse(self, ctx) -> dict[str, Any]:
        cyl = _cylinder_of(ctx)
        w = ctx.world
        el = w.elements
        sizes = np.asarray(ctx.state.get("fill_sizes_mm", []), dtype=np.float64) * 1e-3
        d = float(np.mean(sizes)) if sizes.size else None
        m = measure_repose_angle(
            el,
            cyl.x_centre,
            floor=cyl.floor_y,
            particle_size=None,
            bin_width=None if d is None else self.bin_sizes * d,
            toe_height=None if d is None else self.toe_sizes * d,
            crest_drop=self.crest_drop,
            toe_drop=self.toe_drop,
            min_points=self.min_points,
        )
        figures = m.figures()
        if d is not None:
            figures["particle_size_m"] = d
        total = ctx.state.get("bodies_total", int(w.n_bodies))
        on_plate = bodies_on_plate(w, cyl)
        figures.update(
            {
                "particles": int(w.n_bodies),
                "elements": int(len(el)),
                "bodies_on_plate": on_plate,
                "bodies_lost": int(total - on_plate),
            }
        )
        if self.lab_angle_deg is not None:
            figures["lab_angle_deg"] = self.lab_angle_deg
            figures["angle_minus_lab_deg"] = m.angle_deg - self.lab_angle_deg
        if self.figure:
            sc = ctx.scenario
            mu_r = max((c.rolling_friction for c in sc.contacts), default=0.0)
            kind = sc.particles.kind if sc.particles else "particles"
            grad = sc.particles.gradation if sc.particles and isinstance(sc.particles.gradation, str) else ""
            draw_pile(
                el,
                m,
                ctx.figure_path("pile.png"),
                walls=[w.wall_vertices(ctx.wall(n)) for n in ("left", "right", "floor")],
                title=f"{sc.name}: {kind} {grad} mm, mu_r = {mu_r:g}, seed {sc.seed}",
                lab_angle_deg=self.lab_angle_deg,
            )
        return figures


# ---------------------------------------------------------------------------------------------------- calibration
#: Default search ranges of :func:`calibrate` per varied parameter.
CALIBRATION_RANGES = {"friction": (0.1, 1.2), "rolling_friction": (0.0, 1.0)}


@dataclass
class Calibration:
    """The result of :func:`calibrate`.

    Attributes
    ----------
    vary : str
        ``friction`` (aggregate-aggregate) or ``rolling_friction`` (every contact of the particle material).
    target_angle_deg : float
    value : float
        The value interpolated to the target between the final bracket's seed means.
    uncertainty : float
        One standard error of ``value`` from the seed-to-seed spread of the angle (the angle's standard error
        at the bracket divided by the local slope d angle / d value), combined with the bracket's resolution.
    bracket : (float, float)
        The last interval known to contain the target.
    points : list of dict
        Every evaluated value: its seeds' angles, their mean and standard deviation.
    resolved : bool
        False when the angle change across the bracket is within the seeds' standard error (the angle does not
        resolve the parameter there; ``value`` is then only the middle of the bracket).
    """

    vary: str
    target_angle_deg: float
    value: float
    uncertainty: float
    bracket: tuple[float, float]
    points: list[dict[str, Any]]
    resolved: bool
    wall_s: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _evaluate(path, vary: str, value: float, seeds, out: Path, workers, overrides, progress) -> dict[str, Any]:
    """One small sweep: the scenario at ``vary = value`` over the seeds; the angles and their statistics."""
    from pavedem.scenarios.sweeps import sweep

    rec = sweep(
        path,
        {vary: [value]},
        seeds,
        out / f"{vary}={value:.6g}",
        workers=workers,
        progress=progress,
        overrides=overrides,
    )
    bad = [p for p in rec.points if p["status"] == "failed"]
    if bad:
        raise RuntimeError(
            f"calibration run at {vary} = {value:g} failed: {bad[0]['error']} (record {out / f'{vary}={value:.6g}'})"
        )
    angles = np.array([p.get("angle_deg") for p in rec.points], dtype=np.float64)
    ok = angles[np.isfinite(angles)]
    if ok.size == 0:
        raise RuntimeError(f"calibration run at {vary} = {value:g}: no seed formed a pile; see {out}")
    return {
        "value": float(value),
        "angles_deg": angles.tolist(),
        "mean_deg": float(ok.mean()),
        "std_deg": float(ok.std(ddof=1)) if ok.size > 1 else 0.0,
        "seeds": int(ok.size),
    }


def calibrate(
    path,
    target_angle: float,
    vary: str = "friction",
    value_range: tuple[float, float] | None = None,
    seeds: int | Sequence[int] = 3,
    iterations: int = 4,
    out: Path = Path("calibrations"),
    workers: int | None = None,
    overrides: Sequence[str] = (),
    progress: bool = False,
) -> Calibration:
    """Find the ``vary`` value whose repose angle (seed mean) is ``target_angle`` by bisection over small sweeps.

    The ends of ``value_range`` are run first (each a sweep over the seeds) and must bracket the target;
    then the middle of the bracket is run ``iterations`` times, keeping the half that still brackets it.
    The value is interpolated linearly between the final bracket's means. Assumes the angle changes
    monotonically with the parameter (as with friction and rolling resistance).

    Writes every sweep under ``out``, ``out/calibration.json`` and ``out/calibration.png``.
    """
    import json
    import time

    if vary not in CALIBRATION_RANGES:
        raise ValueError(f"--vary {vary!r}: expected one of {', '.join(CALIBRATION_RANGES)}")
    lo, hi = value_range or CALIBRATION_RANGES[vary]
    if not 0 <= lo < hi:
        raise ValueError(f"--range {lo},{hi}: expected 0 <= low < high")
    if not 0 < target_angle < 90:
        raise ValueError(f"--target-angle {target_angle}: expected an angle in degrees between 0 and 90")
    if iterations < 0:
        raise ValueError(f"--iterations {iterations}: expected >= 0")
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    def ev(v: float) -> dict[str, Any]:
        return _evaluate(path, vary, v, seeds, out, workers, overrides, progress)

    a, b = ev(lo), ev(hi)
    points = [a, b]
    rising = b["mean_deg"] >= a["mean_deg"]
    if not (min(a["mean_deg"], b["mean_deg"]) <= target_angle <= max(a["mean_deg"], b["mean_deg"])):
        _write_calibration(out, vary, target_angle, points, None)
        raise RuntimeError(
            f"target angle {target_angle:g} deg is outside the angles at {vary} = {lo:g} "
            f"({a['mean_deg']:.1f} deg) and {hi:g} ({b['mean_deg']:.1f} deg); widen --range or "
            f"vary the other parameter"
        )
    for _ in range(iterations):
        m = ev(0.5 * (a["value"] + b["value"]))
        points.append(m)
        if (m["mean_deg"] < target_angle) == rising:
            a = m
        else:
            b = m
    da, db = a["mean_deg"], b["mean_deg"]
    slope = (db - da) / (b["value"] - a["value"])
    se = math.sqrt(0.5 * ((a["std_deg"] ** 2 / max(a["seeds"], 1)) + (b["std_deg"] ** 2 / max(b["seeds"], 1))))
    resolved = abs(db - da) > se and slope != 0
    if resolved:
        value = a["value"] + (target_angle - da) / slope
        seed_part = se / abs(slope)
    else:
        value = 0.5 * (a["value"] + b["value"])
        seed_part = 0.5 * (b["value"] - a["value"])
    resolution = (b["value"] - a["value"]) / math.sqrt(12)  # uniform over the bracket
    result = Calibration(
        vary,
        float(target_angle),
        float(value),
        float(math.hypot(seed_part, resolution)),
        (float(a["value"]), float(b["value"])),
        points,
        bool(resolved),
        time.perf_counter() - t0,
    )
    _write_calibration(out, vary, target_angle, points, result)
    (out / "calibration.json").write_text(json.dumps(result.as_dict(), indent=1))
    return result


def _write_calibration(out: Path, vary: str, target: float, points, result: Calibration | None) -> None:
    from pavedem.plotting import pyplot

    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6, 4), dpi=130)
    for p in points:
        ax.plot(np.full(len(p["angles_deg"]), p["value"]), p["angles_deg"], ".", color="0.6")
        ax.errorbar(p["value"], p["mean_deg"], yerr=p["std_deg"], fmt="o", color="k", capsize=3)
    ax.axhline(target, ls="--", color="tab:red", label=f"target {target:g}°")
    if result is not None:
        ax.errorbar(
            result.value,
            target,
            xerr=result.uncertainty,
            fmt="D",
            color="tab:red",
            capsize=4,
            label=f"{vary} = {result.value:.3f} ± {result.uncertainty:.3f}",
        )
    ax.set_xlabel(vary)
    ax.set_ylabel("angle of repose [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(Path(out) / "calibration.png", bbox_inches="tight")
    plt.close(fig)


def calibrate_command(
    file: Path = typer.Argument(
        ..., help="Repose scenario file (TOML), e.g. scenarios/repose-discs.toml.", show_default=False
    ),
    target_angle: float = typer.Option(..., "--target-angle", help="Laboratory angle of repose to match, in degrees."),
    vary: str = typer.Option(
        "friction",
        "--vary",
        help="friction (aggregate-aggregate) or rolling_friction (every contact of the particle material).",
    ),
    range_: str | None = typer.Option(
        None, "--range", help="Search range LOW,HIGH (default friction 0.1,1.2; rolling_friction 0,1)."
    ),
    seeds: int = typer.Option(3, "--seeds", min=1, help="Seeds per evaluated value."),
    iterations: int = typer.Option(4, "--iterations", min=0, help="Bisection steps after the two ends."),
    set_: list[str] = typer.Option([], "--set", help="Override a key of the scenario: --set particles.gradation=8/11."),
    workers: int | None = typer.Option(None, "--workers", min=1, help="Worker processes (default: the cores)."),
    out: Path | None = typer.Option(
        None, "--out", "-o", help="Folder of the sweeps and the result (default calibrations/<scenario>-<vary>)."
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars."),
) -> None:
    """Calibrate FILE's friction or rolling resistance to a laboratory angle of repose (bisection over sweeps).

    Prints the value with its uncertainty from the seeds; writes calibration.json and calibration.png.
    """
    from pavedem.errors import BadInputError, RuntimeFailure
    from pavedem.scenarios.schema import load_scenario
    from pavedem.staging import check_writable_dir

    rng = None
    if range_ is not None:
        try:
            lo, hi = (float(v) for v in range_.split(","))
            rng = (lo, hi)
        except ValueError:
            raise BadInputError(f"--range {range_!r}: expected LOW,HIGH, e.g. --range 0.2,0.9") from None
    folder = out or Path("calibrations") / f"{file.stem}-{vary}"
    # everything that can be checked before the first sweep: the scenario, its kind, the output folder
    scenario = load_scenario(file, overrides=set_)
    if not any(a.kind == "repose_angle" for a in scenario.analyses):
        raise BadInputError(
            f"has no repose_angle analysis (analyses: {', '.join(a.kind for a in scenario.analyses) or 'none'}), "
            "so its runs give no angle to calibrate",
            file,
            "give a repose scenario, e.g. scenarios/repose-discs.toml",
        )
    check_writable_dir(folder, option="--out")
    try:
        res = calibrate(file, target_angle, vary, rng, seeds, iterations, folder, workers, set_, progress=not quiet)
    except ValueError as exc:
        raise BadInputError(str(exc)) from None
    except RuntimeError as exc:
        raise RuntimeFailure(str(exc)) from None
    note = "" if res.resolved else " (not resolved: the angle changes less than its seed error across the bracket)"
    typer.echo(
        f"{vary} = {res.value:.4f} ± {res.uncertainty:.4f} for {target_angle:g} deg "
        f"(bracket {res.bracket[0]:.4g}..{res.bracket[1]:.4g}, {len(res.points)} values x {seeds} seeds, "
        f"{res.wall_s:.0f} s){note}; {folder / 'calibration.json'}"
    )


def demo_stage(out: Path, seed: int = 1, quick: bool = True, database: str | Path | None = None) -> dict[str, Any]:
    """The demo's repose stage: discs (mu_r 0.5) and clumps (mu_r 0), 5/8 mm, with their pile figures.

    ``quick`` runs small piles (8 cm fill for discs, 5 cm for clumps, E = 1 MPa, lift 0.1 m/s: flatter piles than
    the shipped 0.03 m/s) in well under a minute of CPU; otherwise the shipped scenarios as they are. The two run
    side by side (:func:`pavedem.scenarios.run_many`). The clumps come from ``database`` (default the built-in
    sample database). Run records go under ``out``; returns the figures per model.
    """
    from pavedem.scenarios import load_scenario, run_many, shipped

    out = Path(out)
    models = (("discs", 0.5, 0.08), ("clumps", 0.0, 0.05))
    scenarios = []
    for model, mu, height in models:
        over = model_overrides(model, "5/8", mu, seed, None if database is None else f"'{database}'")
        if quick:
            over += [
                f"stages[0].bed_height={height}",
                "contacts[0].emod=1e6",
                "contacts[1].emod=1e6",
                "stages[1].lift_speed=0.1",
                "outputs.frames=false",
            ]
        scenarios.append(load_scenario(shipped(f"repose-{model}"), overrides=over))
    figures: dict[str, Any] = {}
    for (model, _, _), rec in zip(models, run_many(scenarios, out), strict=True):
        f = rec.figures
        figures[model] = {
            "angle_deg": f["angle_deg"],
            "angle_left_deg": f["angle_left_deg"],
            "angle_right_deg": f["angle_right_deg"],
            "particles": f["particles"],
            "record": str(rec.path),
            "figure": str(rec.path / "figures" / "pile.png"),
            "seconds": rec.manifest.get("wall_s"),
        }
    return figures
