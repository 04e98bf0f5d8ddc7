"""Particle generation for scenarios: sizes from a gradation, clump templates from the database, placement.

The steps follow the paper's section 3.3 (steps 1-3):

1. :func:`draw_sizes` draws particle sizes from a :class:`~pavedem.scenarios.gradation.Gradation` **by
   mass**. The passing curve gives the mass fraction of each sieve interval above a lower cut-off (the
   fines and mortar below it are left out and their mass fraction reported). Inside an interval the
   curve is log-linear (the semi-logarithmic grading chart), i.e. the *mass* is spread uniformly in
   ``log d``; in 2D a particle's mass grows as ``d^2``, so the *number* density of sizes is
   ``p(d) ~ d^-3`` on ``[d_lo, d_hi]``, drawn by inverting its distribution function. (Drawing the
   number log-uniformly instead would put the interval's mass towards its upper sieve and bend the
   drawn curve away from the gradation between sieves.) Each interval gets particles until its nominal
   solid area ``sum(area_factor * pi d^2 / 4)`` reaches its share of the target -- so its share of the
   mass, ``rho * t * area`` -- or, for a target count, a number of particles in proportion to its mass
   share divided by the mean particle area there (rounded by largest remainder to the exact count).
   The sizes depend only on the gradation, the seed, the target, the cut-off and ``area_factor``:
   discs and clumps of one scenario get the same sizes.
2. :func:`make_particles` turns sizes into discs (radius = size / 2) or into clumps: for each size a
   template is chosen at random (seeded) among the database particles that match the filters and whose
   size class (a label ``"lo-hi"`` in mm) contains the size, and is scaled so that the circumscribed
   diameter of its outline (the diameter of the smallest enclosing circle, the paper's "diameter of the
   external sphere") equals the drawn size. Mass and polar inertia come from the outline (area and polar
   moment) times density and thickness.
3. :func:`place_particles` places the circumscribed circles without overlap in a region (largest first,
   :func:`pavedem.dem.place_discs`), gives each clump a uniformly random orientation and positions its
   centre of mass so its circumscribed circle sits where the circle was placed; :func:`add_particles`
   adds them to a :class:`pavedem.dem.World`.

:func:`sample_database` builds (once, then cached) the built-in database ``"sample"``: the generated,
labelled sample set of :mod:`pavedem.imaging.synthetic` analysed and imported with bubble-pack templates.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from pavedem.scenarios.gradation import Gradation, GradationError, resolve_gradation

__all__ = [
    "GenerationError",
    "ParticleSet",
    "SAMPLE_PARTICLES",
    "SAMPLE_SEED",
    "add_particles",
    "check_database",
    "draw_sizes",
    "make_particles",
    "parse_size_class",
    "place_particles",
    "sample_build_fingerprint",
    "sample_database",
]

#: Seed and particle count of the built-in sample database (:func:`sample_database`).
SAMPLE_SEED = 20240601
SAMPLE_PARTICLES = 192
#: Largest number of particles :func:`draw_sizes` will return (a guard against a cut-off far too low).
MAX_PARTICLES = 2_000_000


class GenerationError(ValueError):
    """Particles cannot be generated as asked (one-line message: what, the bad value, what to do)."""


# --------------------------------------------------------------------------------------------------
# 1. sizes
# --------------------------------------------------------------------------------------------------
def _mean_d2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mean of d^2 under the number density p(d) ~ d^-3 on [a, b] (mm^2)."""
    return 2.0 * np.log(b / a) / (a**-2 - b**-2)


def _draw_interval(rng: np.random.Generator, a: float, b: float, n: int) -> np.ndarray:
    """``n`` sizes with number density ~ d^-3 on [a, b] (uniform mass in log d), by inversion."""
    u = rng.random(n)
    return (a**-2 - u * (a**-2 - b**-2)) ** -0.5


def draw_sizes(
    gradation: Gradation | str | Mapping[str, Any],
    seed: int,
    *,
    count: int | None = None,
    solid_area_m2: float | None = None,
    cutoff_mm: float = 0.0,
    area_factor: float = 1.0,
    return_info: bool = False,
) -> np.ndarray | tuple[np.ndarray, dict[str, Any]]:
    """Particle sizes drawn from a gradation by mass, sorted largest first.

    Parameters
    ----------
    gradation : Gradation, str or mapping
        The curve (or anything :func:`~pavedem.scenarios.gradation.resolve_gradation` accepts).
    seed : int
        Seed (>= 0); the same arguments give the same sizes.
    count : int, optional
        Number of particles. The intervals get counts in proportion to ``mass fraction / mean particle
        area`` (largest-remainder rounding), so their nominal masses follow the gradation.
    solid_area_m2 : float, optional
        Target solid area per unit thickness (m^2): the sum of ``area_factor * pi d^2 / 4``; mass =
        ``rho * thickness * solid area``. Each interval is filled until its nominal area reaches its
        share (the last particle is kept when that brings the sum closer to the share). Give exactly one
        of ``count`` and ``solid_area_m2``.
    cutoff_mm : float
        Lower cut-off (mm): the gradation's mass below it is left out (see ``return_info``).
    area_factor : float
        Solid area of a particle over the area of its circumscribed circle (1 for discs; a clump's
        outline fills about 0.5-0.7 of it). Only the ``solid_area_m2`` target uses it; keep it the same
        for the disc and clump runs of one scenario so they get the same sizes.
    return_info : bool
        Also return a dict: ``edges_mm`` (K, 2), ``mass_fraction`` (K,), ``dropped_fraction`` (mass
        share of the gradation left out), ``counts`` (K,), ``solid_area_m2`` (nominal, drawn),
        ``cutoff_mm``, ``gradation`` (name), ``rule``.

    Returns
    -------
    ndarray, shape (N,)
        Sizes (mm), descending (and the info dict with ``return_info``).
    """
    grad = _gradation(gradation)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise GenerationError(f"seed = {seed!r}: expected an integer >= 0")
    if (count is None) == (solid_area_m2 is None):
        raise GenerationError(
            f"count = {count!r}, solid_area_m2 = {solid_area_m2!r}: "
            "give exactly one target (a number of particles or a solid area)"
        )
    if not (isinstance(area_factor, (int, float)) and math.isfinite(area_factor) and 0 < area_factor <= 1):
        raise GenerationError(f"area_factor = {area_factor!r}: expected a number in (0, 1]")
    try:
        edges, frac, dropped = grad.fractions(cutoff_mm)
    except GradationError as exc:
        raise GenerationError(str(exc)) from None
    a, b = edges[:, 0], edges[:, 1]
    d2 = _mean_d2(a, b)
    per_particle = area_factor * np.pi / 4.0 * d2  # mean nominal area per particle (mm^2)
    rngs = [np.random.default_rng([int(seed), k]) for k in range(len(frac))]
    if count is not None:
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
            raise GenerationError(f"count = {count!r}: expected an integer >= 1")
        if count > MAX_PARTICLES:
            raise GenerationError(f"count = {count}: expected at most {MAX_PARTICLES}")
        w = frac / per_particle
        exact = count * w / w.sum()
        counts = np.floor(exact).astype(np.int64)
        rest = int(count - counts.sum())
        order = np.lexsort((np.arange(len(exact)), -(exact - counts)))  # largest remainder, ties to the finer
        counts[order[:rest]] += 1
        parts = [_draw_interval(rng, a[k], b[k], int(counts[k])) for k, rng in enumerate(rngs)]
    else:
        if not (isinstance(solid_area_m2, (int, float)) and math.isfinite(solid_area_m2) and solid_area_m2 > 0):
            raise GenerationError(f"solid_area_m2 = {solid_area_m2!r}: expected a solid area > 0 m^2")
        target = float(solid_area_m2) * 1e6 * frac  # mm^2 per interval
        expected = target / per_particle
        if expected.sum() > MAX_PARTICLES:
            raise GenerationError(
                f"solid_area_m2 = {solid_area_m2:g} with cutoff_mm = {cutoff_mm:g} needs about {expected.sum():.3g} "
                f"particles (more than {MAX_PARTICLES}); raise the cut-off or lower the target"
            )
        parts = []
        for k, rng in enumerate(rngs):
            sizes = np.empty(0)
            while True:
                batch = int(1.2 * expected[k] + 16)
                sizes = np.concatenate([sizes, _draw_interval(rng, a[k], b[k], batch)])
                cum = np.cumsum(area_factor * np.pi / 4.0 * sizes**2)
                if cum[-1] >= target[k]:
                    break
            j = int(np.searchsorted(cum, target[k]))  # first index where cum >= target
            before = cum[j - 1] if j > 0 else 0.0
            n = j + 1 if (cum[j] - target[k]) <= (target[k] - before) else j
            parts.append(sizes[:n])
        counts = np.array([len(p) for p in parts], dtype=np.int64)
    sizes = np.sort(np.concatenate(parts))[::-1].copy()
    if len(sizes) == 0:
        raise GenerationError(
            f"solid_area_m2 = {solid_area_m2!r}: smaller than one particle of {grad.name!r}; raise the target"
        )
    if not return_info:
        return sizes
    info = {
        "gradation": grad.name,
        "cutoff_mm": float(cutoff_mm),
        "edges_mm": edges,
        "mass_fraction": frac,
        "dropped_fraction": float(dropped),
        "counts": counts,
        "solid_area_m2": float(area_factor * np.pi / 4.0 * np.sum(sizes**2) * 1e-6),
        "rule": "mass uniform in log(d) within each sieve interval (number density ~ d^-3)",
    }
    return sizes, info


def _gradation(value: Any) -> Gradation:
    if isinstance(value, Gradation):
        return value
    try:
        return resolve_gradation(value)
    except GradationError as exc:
        raise GenerationError(str(exc)) from None


# --------------------------------------------------------------------------------------------------
# 2. particles
# --------------------------------------------------------------------------------------------------
@dataclass
class ParticleSet:
    """Particles ready to place: discs or clumps, SI units.

    Attributes
    ----------
    kind : {"discs", "clumps"}
    sizes_m : ndarray, shape (N,)
        Drawn sizes (m): disc diameters, clump circumscribed diameters.
    radius_m : ndarray, shape (N,)
        Radius of the circle placed for each particle (m): ``size / 2`` for discs; for clumps the radius
        about the outline's circumscribed centre that holds every pebble (``size / 2``, or a hair more
        where a pebble pokes out of the outline).
    mass_kg, inertia_kg_m2 : ndarray, shape (N,)
        Mass and polar moment of inertia about the centre of mass.
    templates : list of (ndarray (P, 3), float, float)
        Clumps: per particle its pebbles ``x, y, r`` (m) about the centroid (principal axes along x, y),
        mass (kg) and inertia (kg m^2), the form :meth:`pavedem.dem.World.add_clumps` takes. Discs: empty.
    template_index : ndarray of int, shape (N,)
        Template of each particle (clumps: ``arange(N)``, every clump is scaled to its own size).
    centre_offset : ndarray, shape (N, 2)
        Centroid minus circumscribed-circle centre in the body frame (m); zero for discs.
    uuids : list of str or None
        Database particle of each clump (None for discs).
    labels : list of dict
        ``source, mineral, size_class, abrasion`` of each clump's template (empty for discs).
    dropped_mass_fraction : float
        Mass share of the gradation left out below the cut-off (as given to :func:`make_particles`).
    cutoff_mm : float
    density : float
        kg/m^3.
    thickness : float
        Out-of-plane thickness (m); must equal the world's.
    database : str or None
        Database file the templates came from.
    method : str
        Template method.
    where : dict
        Label filters used.
    """

    kind: str
    sizes_m: np.ndarray
    radius_m: np.ndarray
    mass_kg: np.ndarray
    inertia_kg_m2: np.ndarray
    templates: list[tuple[np.ndarray, float, float]]
    template_index: np.ndarray
    centre_offset: np.ndarray
    uuids: list[str | None]
    labels: list[dict[str, Any]]
    dropped_mass_fraction: float = 0.0
    cutoff_mm: float = 0.0
    density: float = 2650.0
    thickness: float = 1.0
    database: str | None = None
    method: str = "bubblepack"
    where: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.sizes_m)

    def sha256(self, *poses: np.ndarray) -> str:
        """SHA-256 (hex) of the particles as the engine receives them: kind, sizes, masses, inertias, each
        clump's pebbles, and ``poses`` (e.g. the placed ``x, y, theta``). Two runs with the same digest start from
        the same particles, bit for bit."""
        h = hashlib.sha256(self.kind.encode())
        arrays = [self.sizes_m, self.radius_m, self.mass_kg, self.inertia_kg_m2, *poses]
        for peb, m, i in self.templates:
            arrays += [peb, np.array([m, i])]
        for a in arrays:
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        return h.hexdigest()

    @property
    def solid_area_m2(self) -> float:
        """Total solid area (m^2): mass / (density * thickness)."""
        return float(self.mass_kg.sum() / (self.density * self.thickness))

    def circle_centres(self, x: np.ndarray, y: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Centres (N, 2) of the circumscribed circles of bodies at centre of mass ``(x, y)``, angle ``theta``."""
        c, s = np.cos(theta), np.sin(theta)
        ox, oy = self.centre_offset[:, 0], self.centre_offset[:, 1]
        return np.column_stack([np.asarray(x) - (c * ox - s * oy), np.asarray(y) - (s * ox + c * oy)])

    def summary(self) -> dict[str, Any]:
        """JSON-ready figures for a manifest."""
        d = self.sizes_m * 1e3
        return {
            "kind": self.kind,
            "n": len(self),
            "size_min_mm": float(d.min()),
            "size_max_mm": float(d.max()),
            "mass_kg": float(self.mass_kg.sum()),
            "solid_area_m2": self.solid_area_m2,
            "cutoff_mm": self.cutoff_mm,
            "dropped_mass_fraction": self.dropped_mass_fraction,
            "database": self.database,
            "method": self.method,
            "where": dict(self.where),
            "templates_distinct": len({u for u in self.uuids if u is not None}),
        }


def parse_size_class(label: Any) -> tuple[float, float] | None:
    """``"8-11.2"`` -> ``(8.0, 11.2)`` (mm); None for a missing or unparsable label."""
    if not isinstance(label, str):
        return None
    parts = label.replace("mm", "").strip().split("-")
    if len(parts) != 2:
        return None
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        return None
    return (lo, hi) if 0 <= lo < hi and math.isfinite(hi) else None


def _resolve_database(database: Any) -> Path:
    if database is None:
        raise GenerationError("database = None: clumps need a database file (or 'sample' for the built-in one)")
    if isinstance(database, str) and database == "sample":
        try:
            return sample_database()
        except Exception as exc:  # noqa: BLE001  any failure of the build is reported as one line
            text = " ".join(str(exc).split()) or type(exc).__name__
            raise GenerationError(
                f"database = 'sample': the built-in sample database could not be built ({text})"
            ) from exc
    return Path(database)


def _where_text(where: Mapping[str, Any] | None) -> str:
    return f" matching where = {dict(where)!r}" if where else ""


@dataclass
class _Candidates:
    """Template rows of a database that match the filters."""

    path: Path
    rows: list[Any]
    classes: list[tuple[float, float] | None]
    labels_present: dict[str, list[str]]

    def __post_init__(self) -> None:
        self.lo = np.array([c[0] if c else np.inf for c in self.classes])
        self.hi = np.array([c[1] if c else -np.inf for c in self.classes])

    def class_names(self) -> list[str]:
        names = sorted(
            {r["size_class"] for r in self.rows if r["size_class"]},
            key=lambda s: (parse_size_class(s) or (math.inf,))[0],
        )
        return names


def _load_candidates(database: Any, where: Mapping[str, Any] | None, method: str) -> _Candidates:
    """The filtered template rows of a database; GenerationError for every way it cannot serve clumps."""
    from pavedem.database.read import query
    from pavedem.database.schema import DatabaseError, connect

    path = _resolve_database(database)
    if not path.exists():
        raise GenerationError(
            f"database = {str(path)!r}: no such file; give a database built with `pavedem db import` or 'sample'"
        )
    try:
        con = connect(path, migrate=False)
    except DatabaseError as exc:
        raise GenerationError(f"database = {str(path)!r}: {exc}") from None
    try:
        try:
            n = int(con.execute("SELECT count(*) FROM particles").fetchone()[0])
            rows = con.execute(
                "SELECT p.uuid, p.source, p.mineral, p.size_class, p.abrasion, t.id AS template_id, t.pebbles, "
                "t.area_mm2, t.polar_inertia_mm4, t.d_circumscribed_mm, t.centroid_x_mm, t.centroid_y_mm, t.angle_rad "
                "FROM particles p JOIN templates t ON t.id = "
                "(SELECT max(id) FROM templates WHERE particle = p.id AND method = ?) "
                "WHERE t.d_circumscribed_mm > 0 ORDER BY p.id",
                (method,),
            ).fetchall()
            present = {
                lab: [
                    str(r[0])
                    for r in con.execute(f"SELECT DISTINCT {lab} FROM particles WHERE {lab} IS NOT NULL ORDER BY 1")
                ]
                for lab in ("source", "mineral", "size_class", "abrasion")
            }
        except Exception as exc:  # sqlite3.Error: a damaged or foreign file
            raise GenerationError(
                f"database = {str(path)!r}: cannot be read ({exc}); run `pavedem db check {path}`"
            ) from None
    finally:
        con.close()
    if n == 0:
        raise GenerationError(
            f"database = {str(path)!r}: holds no particles; import an analysis with `pavedem db import`"
        )
    if not rows:
        raise GenerationError(
            f"database = {str(path)!r}: its {n} particles have no {method} templates; re-import them with "
            f"templates={method!r} (`pavedem db import --templates {method}`)"
        )
    if where:
        try:
            keep = {r["uuid"] for r in query(path, where=where)}
        except DatabaseError as exc:
            raise GenerationError(f"where = {dict(where)!r}: {exc}") from None
        rows = [r for r in rows if r["uuid"] in keep]
        if not rows:
            shown = ", ".join(f"{k} {v}" for k, v in present.items() if k in where)
            raise GenerationError(
                f"where = {dict(where)!r}: matches no particle with a {method} template in {path}"
                f" (present: {shown or present}); relax the filter"
            )
    return _Candidates(path, rows, [parse_size_class(r["size_class"]) for r in rows], present)


def _serving(cands: _Candidates, size: float) -> np.ndarray:
    """Indices of the candidate rows whose size class contains ``size`` (bounds inclusive)."""
    return np.flatnonzero((cands.lo <= size) & (size <= cands.hi))


def _unserved_message(cands: _Candidates, size: float, where: Mapping[str, Any] | None, method: str) -> str:
    names = cands.class_names()
    return (
        f"size {size:.4g} mm: no {method} template of a size class containing it in {cands.path}{_where_text(where)} "
        f"(size classes present: {names or 'none'}); raise the cut-off, use a database with that size class, "
        "or set class_match = false to draw from all matching particles"
    )


def _circumscribed_centre(contour_blob: bytes, cx: float, cy: float, angle: float) -> np.ndarray:
    """Centre of the outline's smallest enclosing circle in the template frame (mm)."""
    import shapely

    from pavedem.database.store import unblob

    pts = unblob(contour_blob, 2) - [cx, cy]
    ca, sa = math.cos(angle), math.sin(angle)
    local = np.column_stack([ca * pts[:, 0] + sa * pts[:, 1], -sa * pts[:, 0] + ca * pts[:, 1]])
    circle = shapely.minimum_bounding_circle(shapely.MultiPoint(local))
    return np.asarray(circle.centroid.coords[0], dtype=np.float64)


def make_particles(
    kind: str,
    sizes_mm: Sequence[float] | np.ndarray,
    *,
    seed: int,
    density: float,
    thickness: float = 1.0,
    database: str | Path | None = None,
    where: Mapping[str, Any] | None = None,
    method: str = "bubblepack",
    class_match: bool = True,
    cutoff_mm: float = 0.0,
    dropped_mass_fraction: float = 0.0,
) -> ParticleSet:
    """Discs or database clumps of the given sizes.

    Parameters
    ----------
    kind : {"discs", "clumps"}
    sizes_mm : array_like, shape (N,)
        Sizes (mm), e.g. from :func:`draw_sizes`: disc diameters or clump circumscribed diameters.
    seed : int
        Seed of the template choice (clumps); same seed and database, same templates.
    density : float
        kg/m^3.
    thickness : float
        Out-of-plane thickness (m), that of the world the particles go into.
    database : str or Path, optional
        Database file for clumps, or ``"sample"`` (:func:`sample_database`).
    where : mapping, optional
        Label filters as in :func:`pavedem.database.query`, e.g. ``{"source": "gan"}``,
        ``{"mineral": "basalt", "abrasion": "after"}``.
    method : str
        Template method (``"bubblepack"`` or ``"edt"``).
    class_match : bool
        Draw each size's template among the particles whose size class contains the size (default).
        With False, a size that no size class contains is drawn from all matching particles instead of
        being an error.
    cutoff_mm, dropped_mass_fraction : float
        Recorded in the set (from the size draw) for the run's manifest.

    Returns
    -------
    ParticleSet
    """
    if kind not in ("discs", "clumps"):
        raise GenerationError(f"kind = {kind!r}: expected 'discs' or 'clumps'")
    sizes = np.asarray(sizes_mm, dtype=np.float64).ravel()
    if len(sizes) == 0 or not np.all(np.isfinite(sizes)) or np.any(sizes <= 0):
        raise GenerationError("sizes_mm: expected a non-empty list of finite sizes > 0 mm")
    for name, value in (("density", density), ("thickness", thickness)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise GenerationError(f"{name} = {value!r}: expected a number > 0")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise GenerationError(f"seed = {seed!r}: expected an integer >= 0")
    n = len(sizes)
    size_m = sizes * 1e-3
    common: dict[str, Any] = dict(
        dropped_mass_fraction=float(dropped_mass_fraction),
        cutoff_mm=float(cutoff_mm),
        density=float(density),
        thickness=float(thickness),
        method=method,
        where=dict(where or {}),
    )
    if kind == "discs":
        r = size_m / 2.0
        mass = density * thickness * np.pi * r**2
        return ParticleSet(
            kind="discs",
            sizes_m=size_m,
            radius_m=r,
            mass_kg=mass,
            inertia_kg_m2=0.5 * mass * r**2,
            templates=[],
            template_index=np.zeros(0, dtype=np.int64),
            centre_offset=np.zeros((n, 2)),
            uuids=[None] * n,
            labels=[{} for _ in range(n)],
            database=None,
            **common,
        )

    from pavedem.database.schema import connect
    from pavedem.database.store import unblob

    cands = _load_candidates(database, where, method)
    everything = np.arange(len(cands.rows))
    rng = np.random.default_rng([int(seed), 0x7E3])
    picks = np.empty(n, dtype=np.int64)
    for k, d in enumerate(sizes):
        pool = _serving(cands, float(d))
        if len(pool) == 0:
            if class_match:
                raise GenerationError(_unserved_message(cands, float(d), where, method))
            pool = everything
        picks[k] = pool[int(rng.integers(len(pool)))]

    # the outline's circumscribed centre of each chosen template (its contour is needed only here)
    chosen = sorted(set(picks.tolist()))
    con = connect(cands.path, migrate=False)
    try:
        blobs = {
            r["uuid"]: r["contour"]
            for r in con.execute(
                "SELECT uuid, contour FROM particles WHERE uuid IN (SELECT value FROM json_each(?))",
                (json.dumps([cands.rows[i]["uuid"] for i in chosen]),),
            )
        }
    finally:
        con.close()
    centre_mm, pebbles_mm = {}, {}
    for i in chosen:
        row = cands.rows[i]
        centre_mm[i] = _circumscribed_centre(
            blobs[row["uuid"]], row["centroid_x_mm"], row["centroid_y_mm"], row["angle_rad"]
        )
        pebbles_mm[i] = unblob(row["pebbles"], 3)

    templates, radius, mass, inertia, offset = [], np.empty(n), np.empty(n), np.empty(n), np.empty((n, 2))
    uuids: list[str | None] = []
    labels: list[dict[str, Any]] = []
    for k, (d, pick) in enumerate(zip(sizes, picks, strict=True)):
        i = int(pick)
        row = cands.rows[i]
        m = 1e-3 * float(d) / float(row["d_circumscribed_mm"])  # mm of the template -> m at the drawn size
        peb = pebbles_mm[i] * m
        c0 = centre_mm[i] * m
        reach = float(np.max(np.hypot(peb[:, 0] - c0[0], peb[:, 1] - c0[1]) + peb[:, 2]))
        radius[k] = max(0.5 * size_m[k], reach)
        mass[k] = density * thickness * float(row["area_mm2"]) * m * m
        inertia[k] = density * thickness * float(row["polar_inertia_mm4"]) * m**4
        offset[k] = -c0
        templates.append((peb, float(mass[k]), float(inertia[k])))
        uuids.append(str(row["uuid"]))
        labels.append({lab: row[lab] for lab in ("source", "mineral", "size_class", "abrasion")})
    return ParticleSet(
        kind="clumps",
        sizes_m=size_m,
        radius_m=radius,
        mass_kg=mass,
        inertia_kg_m2=inertia,
        templates=templates,
        template_index=np.arange(n, dtype=np.int64),
        centre_offset=offset,
        uuids=uuids,
        labels=labels,
        database=str(cands.path),
        **common,
    )


def check_database(
    database: str | Path | None,
    sizes_mm: Sequence[float] | np.ndarray | None = None,
    *,
    gradation: Gradation | str | Mapping[str, Any] | None = None,
    cutoff_mm: float = 0.0,
    where: Mapping[str, Any] | None = None,
    method: str = "bubblepack",
    class_match: bool = True,
) -> list[str]:
    """Problems that would stop :func:`make_particles` from drawing clumps, as one-line strings.

    Never raises for a bad database: a missing file, a file that is not a pavedem database, an empty
    database, no templates of ``method``, a filter matching nothing, and sizes (``sizes_mm``, or the
    size range of ``gradation`` above ``cutoff_mm``) that no size class of the filtered particles serves
    (only with ``class_match``) each give a message. An empty list means the database can serve them.
    """
    try:
        cands = _load_candidates(database, where, method)
    except GenerationError as exc:
        return [str(exc)]
    if not class_match:
        return []
    problems = []
    if sizes_mm is not None:
        sizes = np.unique(np.asarray(sizes_mm, dtype=np.float64).ravel())
        bad = [float(d) for d in sizes if len(_serving(cands, float(d))) == 0]
        if bad:
            msg = _unserved_message(cands, bad[0], where, method)
            if len(bad) > 1:
                msg = f"{len(bad)} drawn sizes ({bad[0]:.4g}-{bad[-1]:.4g} mm) are not served; " + msg
            problems.append(msg)
    if gradation is not None:
        try:
            grad = _gradation(gradation)
            edges, _, _ = grad.fractions(cutoff_mm)
        except (GenerationError, GradationError) as exc:
            return problems + [str(exc)]
        for lo, hi in _uncovered(float(edges[0, 0]), float(edges[-1, 1]), [c for c in cands.classes if c]):
            problems.append(
                f"gradation {grad.name!r} above cutoff_mm = {cutoff_mm:g} needs sizes {lo:.4g}-{hi:.4g} mm, which no "
                f"size class serves in {cands.path}{_where_text(where)} "
                f"(size classes present: {cands.class_names() or 'none'}); "
                "raise the cut-off, use a database with those size classes, or set class_match = false"
            )
    return problems


def _uncovered(lo: float, hi: float, intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Parts of [lo, hi] outside the union of closed intervals."""
    gaps, x = [], lo
    for a, b in sorted(intervals):
        if b < x:
            continue
        if a > x:
            gaps.append((x, min(a, hi)))
        x = max(x, b)
        if x >= hi:
            break
    if x < hi:
        gaps.append((x, hi))
    return [(a, b) for a, b in gaps if b > a]


# --------------------------------------------------------------------------------------------------
# 3. placement
# --------------------------------------------------------------------------------------------------
def place_particles(
    pset: ParticleSet,
    region: tuple[float, float, float, float],
    seed: int,
    obstacles: np.ndarray | None = None,
    max_attempts: int = 10000,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Random non-overlapping poses in a region, largest particle first.

    The circles of radius ``pset.radius_m`` are placed with :func:`pavedem.dem.place_discs`; each clump
    gets a uniform random angle and its centre of mass is put so its circumscribed circle sits on its
    placed circle (``pset.circle_centres`` maps back). Discs get angle 0.

    Parameters
    ----------
    pset : ParticleSet
    region : (xmin, xmax, ymin, ymax)
        Where the circles must lie entirely (m).
    seed : int
        Seed of positions and angles.
    obstacles : array_like, shape (M, 3), optional
        Circles ``x, y, r`` (m) to keep clear of (e.g. particles already there).
    max_attempts : int
        Random trials per particle before the region counts as full.

    Returns
    -------
    x, y, theta : ndarray, shape (N,)
        Centre of mass (m) and angle (rad) of each particle, in the order of ``pset``.
    """
    from pavedem.dem import place_discs

    try:
        xmin, xmax, ymin, ymax = (float(v) for v in region)
    except (TypeError, ValueError):
        raise GenerationError(f"region = {region!r}: expected (xmin, xmax, ymin, ymax) in m") from None
    if not (xmax > xmin and ymax > ymin and all(map(math.isfinite, (xmin, xmax, ymin, ymax)))):
        raise GenerationError(f"region = {region!r}: expected xmin < xmax and ymin < ymax (m)")
    r = np.asarray(pset.radius_m, dtype=np.float64)
    width, height = xmax - xmin, ymax - ymin
    if 2 * r.max() > min(width, height):
        raise GenerationError(
            f"region = {region!r}: {width:.4g} x {height:.4g} m cannot hold the largest particle "
            f"(circumscribed diameter {2 * r.max():.4g} m); enlarge the region"
        )
    order = np.argsort(-r, kind="stable")
    try:
        centres = np.asarray(
            place_discs(r[order], (xmin, xmax, ymin, ymax), obstacles, seed=int(seed), max_attempts=int(max_attempts))
        )
    except ValueError as exc:
        fill = float(np.sum(np.pi * r**2) / (width * height))
        raise GenerationError(
            f"region = {region!r} cannot hold {len(r)} particles without overlap (their circumscribed circles "
            f"cover {fill:.0%} of it; random placement fills at most about 50 %): {str(exc).splitlines()[0]}; "
            "enlarge the region (e.g. make it taller) or generate fewer particles"
        ) from None
    cx, cy = np.empty(len(r)), np.empty(len(r))
    cx[order], cy[order] = centres[:, 0], centres[:, 1]
    if pset.kind == "discs":
        theta = np.zeros(len(r))
    else:
        theta = np.random.default_rng([int(seed), 0xA96]).uniform(0.0, 2.0 * np.pi, len(r))
    c, s = np.cos(theta), np.sin(theta)
    ox, oy = pset.centre_offset[:, 0], pset.centre_offset[:, 1]
    return cx + c * ox - s * oy, cy + s * ox + c * oy, theta


def add_particles(world: Any, pset: ParticleSet, x: Any, y: Any, theta: Any, material: str = "aggregate") -> np.ndarray:
    """Add placed particles to a :class:`pavedem.dem.World`; returns their body ids.

    Discs go in with one :meth:`~pavedem.dem.World.add_discs` call (``theta`` is ignored), clumps with
    :meth:`~pavedem.dem.World.add_clumps` (centre of mass ``x, y``, angle ``theta``).
    """
    if abs(world.thickness - pset.thickness) > 1e-12 * max(1.0, pset.thickness):
        raise GenerationError(
            f"thickness = {pset.thickness:g} m of the particles differs from the world's {world.thickness:g} m; "
            "make the particles with the world's thickness"
        )
    x, y, theta = (np.asarray(a, dtype=np.float64).ravel() for a in (x, y, theta))
    if not (len(x) == len(y) == len(theta) == len(pset)):
        raise GenerationError(f"x, y, theta have {len(x)}, {len(y)}, {len(theta)} values for {len(pset)} particles")
    if pset.kind == "discs":
        return world.add_discs(x, y, pset.radius_m, pset.density, material)
    return world.add_clumps(x, y, theta, pset.templates, pset.template_index, material)


# --------------------------------------------------------------------------------------------------
# the built-in sample database
# --------------------------------------------------------------------------------------------------
def cache_root(cache_dir: str | Path | None = None) -> Path:
    """``cache_dir``, else ``$PAVEDEM_CACHE``, else ``~/.cache/pavedem``."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("PAVEDEM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "pavedem"


@functools.cache
def sample_build_fingerprint() -> str:
    """12 hex digits of SHA-256 over what decides the sample database's content: the sources of
    :mod:`pavedem.imaging`, :mod:`pavedem.shape` and :mod:`pavedem.database`, the compiled core (the imaging
    kernels) and the versions of NumPy, SciPy, scikit-image and shapely."""
    import pavedem
    from pavedem.manifest import library_versions

    pkg = Path(pavedem.__file__).parent
    h = hashlib.sha256()
    files = [f for sub in ("imaging", "shape", "database") for f in sorted((pkg / sub).glob("*.py"))]
    files += sorted(pkg.glob("_core*.so")) + sorted(pkg.glob("_core*.pyd"))
    for f in files:
        h.update(f.relative_to(pkg).as_posix().encode() + b"\0" + f.read_bytes())
    for dist, ver in library_versions(("numpy", "scipy", "scikit-image", "shapely")).items():
        h.update(f"{dist}={ver}\0".encode())
    return h.hexdigest()[:12]


def sample_database(
    cache_dir: str | Path | None = None,
    *,
    seed: int = SAMPLE_SEED,
    n_particles: int = SAMPLE_PARTICLES,
    progress: bool = False,
) -> Path:
    """The built-in database ``"sample"``: built once, then read from the cache.

    The generated, labelled sample set of :func:`pavedem.imaging.synthetic.generate_samples` (``n_particles``
    particles, default 192 instead of the full set's 660 to build in well under a minute: 2 minerals x 4
    size classes 2-5.6, 5.6-8, 8-11.2, 11.2-16 mm x before/after abrasion, 12 of each) is analysed
    (:func:`pavedem.imaging.analyze.run_analysis`) and imported with bubble-pack templates. Every
    particle has ``source = "generated"``.

    The file is ``<cache>/sample-<package version>-seed<seed>-n<n>-<build>.sqlite`` (cache: ``cache_dir``,
    ``$PAVEDEM_CACHE`` or ``~/.cache/pavedem``), where ``<build>`` fingerprints the code and libraries that
    build it (:func:`sample_build_fingerprint`), so a cache built by other code is never read. It is built in
    a temporary folder and renamed into place, under a lock file, so concurrent callers build it once and never
    see a half-written file.

    Returns
    -------
    Path
    """
    import warnings

    from pavedem import __version__

    root = cache_root(cache_dir)
    target = root / f"sample-{__version__}-seed{int(seed)}-n{int(n_particles)}-{sample_build_fingerprint()}.sqlite"
    if target.is_file():
        return target
    root.mkdir(parents=True, exist_ok=True)
    with _lock(root / f".{target.name}.lock"):
        if target.is_file():  # built by another process while we waited
            return target
        from pavedem.database.store import import_analysis
        from pavedem.imaging.analyze import run_analysis
        from pavedem.imaging.synthetic import generate_samples

        with tempfile.TemporaryDirectory(dir=root, prefix=".sample-build-") as tmp:
            t0 = time.perf_counter()
            work = Path(tmp)
            generate_samples(work / "samples", n_particles=int(n_particles), seed=int(seed), progress=progress)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                run_analysis(
                    work / "samples",
                    work / "analysis",
                    overlays=False,
                    progress=progress,
                    command="pavedem.scenarios.sample_database",
                )
            db = work / "sample.sqlite"
            import_analysis(
                db,
                work / "analysis",
                templates="bubblepack",
                progress=progress,
                command=f"pavedem.scenarios.sample_database (seed {seed}, {n_particles} particles, "
                f"{time.perf_counter() - t0:.1f} s to analyse)",
            )
            import sqlite3

            con = sqlite3.connect(db)  # fold the write-ahead log into the file before it moves
            try:
                con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            finally:
                con.close()
            os.replace(db, target)
    return target


class _lock:
    """An exclusive advisory lock on a file (POSIX ``flock``; a no-op where unavailable)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.fh: IO[str] | None = None

    def __enter__(self) -> _lock:
        self.fh = open(self.path, "a+")
        try:
            import fcntl

            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX)
        except ImportError:  # not POSIX: concurrent builds are still atomic, only not deduplicated
            pass
        return self

    def __exit__(self, *exc: Any) -> None:
        assert self.fh is not None
        self.fh.close()
