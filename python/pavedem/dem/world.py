"""The Python face of the Rust engine: a :class:`World` built from NumPy arrays.

Units are SI throughout (m, kg, s, N). Bodies have the out-of-plane thickness ``thickness`` (default 1 m, as
PFC2D): a disc of radius r weighs ``density * pi * r**2 * thickness`` and has inertia ``m r**2 / 2``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import cast

import numpy as np

from pavedem import _core
from pavedem.atomic import atomic_write_bytes
from pavedem.dem.contact import ContactModel
from pavedem.dem.motion import FIXED, Motion

SimulationError = _core.SimulationError
SnapshotError = _core.SnapshotError

#: Largest step count of a world (and recorder period): step numbers and times stay exact in a float64.
MAX_STEPS = 2**53

#: Columns of :meth:`World.wall_history` per record.
WALL_HISTORY_COLUMNS = ("t", "fx", "fy", "moment", "power", "work", "dx", "dy", "angle")

#: Recorder kinds of :meth:`World.add_recorder`.
RECORDER_KINDS = ("walls", "energy", "contacts", "bodies")

#: Recorder columns holding integers (returned as int64 arrays).
_INTEGER_COLUMNS = ("step", "wall", "body", "particle_contacts", "wall_contacts")


class World:
    """A 2D DEM world: discs, clumps, walls and their contacts.

    Parameters
    ----------
    dt : float
        Time step [s]. Checked against the critical estimate (:meth:`critical_dt`) before running.
    gravity : (float, float)
        Gravity [m/s^2].
    thickness : float
        Out-of-plane thickness of every body [m].
    skin : float, optional
        Verlet skin [m]; default 0.25 x the largest radius.
    domain : (xmin, xmax, ymin, ymax), optional
        A body leaving it stops the run with :class:`SimulationError`.
    max_overlap : float
        Overlap that stops the run as a runaway: between particles a fraction of the smaller body's largest
        element radius (a disc's radius, a clump's largest pebble), against a wall of the element's radius.
    track_energy : bool
        Accumulate the energy dissipated by dashpots, friction, rolling and local damping.
    record_walls_every : int
        Record the wall time series of :meth:`wall_history` every this many steps (0 = off); a ``"walls"``
        recorder (:meth:`add_recorder`) kept by the engine.
    threads : int, optional
        Worker threads (default: all cores). Results are bitwise identical for any count.
    sort_every : int
        Store the bodies in a spatial (Morton) order every this many steps, as LAMMPS sorts its atoms, so that
        neighbours sit close in memory (0 = never). Only the order of force sums changes; body ids do not.

    Examples
    --------
    Two discs meet head-on and bounce apart, slower by the dashpot's loss:

    >>> from pavedem.dem import ContactModel
    >>> w = World(dt=1e-5, gravity=(0.0, 0.0))
    >>> w.set_contact("aggregate", "aggregate", ContactModel(kn=1e6, ks=5e5, damping_n=0.2, friction=0.5))
    >>> ids = w.add_discs([-0.003, 0.003], [0.0, 0.0], [0.002, 0.002], density=2650.0)  # radius 2 mm
    >>> w.set_velocities(ids, [0.1, -0.1], 0.0, 0.0)  # towards each other at 0.1 m/s
    >>> w.run(steps=2000)
    >>> w.velocities[:, 0].round(3)
    array([-0.051,  0.051])
    """

    def __init__(
        self,
        dt: float,
        gravity: tuple[float, float] = (0.0, -9.81),
        thickness: float = 1.0,
        skin: float | None = None,
        domain: tuple[float, float, float, float] | None = None,
        max_overlap: float = 0.5,
        track_energy: bool = False,
        record_walls_every: int = 0,
        threads: int | None = None,
        sort_every: int = 1000,
        _core_world: _core.World | None = None,
    ) -> None:
        if _core_world is not None:
            self._w = _core_world
            return
        self._w = _core.World(
            float(dt),
            cast("tuple[float, float]", tuple(map(float, gravity))),  # the engine checks the length
            float(thickness),
            skin,
            domain,
            float(max_overlap),
            bool(track_energy),
            _count("record_walls_every", record_walls_every),
            _count("threads", threads or 0, hi=2**31),
            _count("sort_every", sort_every),
        )

    # ------------------------------------------------------------------ configuration
    def configure(self, **settings) -> None:
        """Change settings (dt, gravity, skin, domain, max_overlap, track_energy, record_walls_every, threads,
        sort_every)."""
        for key, value in settings.items():
            if key in ("record_walls_every", "sort_every"):
                value = _count(key, value)
            elif key == "threads":
                value = _count(key, value or 0, hi=2**31)
            self._w.configure(key, value)

    def material(self, name: str) -> int:
        """Index of a material, created if new."""
        return self._w.material(name)

    def set_contact(self, a: str, b: str, model: ContactModel) -> None:
        """Contact law between materials ``a`` and ``b`` (symmetric)."""
        self._w.set_contact(a, b, *model.core_args())

    # ------------------------------------------------------------------ bodies
    def add_discs(self, x, y, r, density: float, material: str = "aggregate") -> np.ndarray:
        """Add discs from arrays of centres [m] and radii [m]; returns their body ids."""
        x, y, r = (np.ascontiguousarray(a, dtype=np.float64).ravel() for a in (x, y, r))
        mat = self.material(material)
        first = self._w.add_discs(x, y, r, float(density), mat)
        return np.arange(first, first + len(x))

    def add_clump(
        self,
        x: float,
        y: float,
        theta: float,
        pebbles,
        *,
        mass: float | None = None,
        inertia: float | None = None,
        density: float | None = None,
        material: str = "aggregate",
    ) -> int:
        """Add a rigid clump.

        Parameters
        ----------
        pebbles : (P, 3) array
            Pebble centres and radii (x, y, r) in the body frame, about the centre of mass [m].
        mass, inertia : float, optional
            Mass [kg] and polar inertia about the centre of mass [kg m^2], e.g. from the outline polygon
            (``pavedem.shape.clump``). If omitted, computed from the union of the pebbles with ``density``
            (:func:`pavedem.shape.geometry.pebble_mass_properties`).
        """
        p = np.ascontiguousarray(pebbles, dtype=np.float64).reshape(-1, 3)
        if mass is None or inertia is None:
            if density is None:
                raise ValueError("give mass and inertia, or a density to compute them from the pebbles")
            from pavedem.shape.geometry import pebble_mass_properties

            m, cx, cy, j = pebble_mass_properties(p, density * self.thickness)
            p = p - [cx, cy, 0.0]
            mass, inertia = m, j
        return self._w.add_clump(
            float(x), float(y), float(theta), p, float(mass), float(inertia), self.material(material)
        )

    def add_clumps(
        self, x, y, theta, templates: Sequence[tuple], template_index, material: str = "aggregate"
    ) -> np.ndarray:
        """Add many clumps at once from arrays of poses [m, rad].

        Parameters
        ----------
        templates : sequence of (pebbles (P, 3) [m], mass [kg], inertia [kg m^2])
            Clump templates about their centre of mass (e.g. ``pavedem.database.draw_templates`` scaled and
            multiplied by density and thickness).
        template_index : array of int
            Which template each clump uses.
        """
        x, y, theta = (np.asarray(a, dtype=np.float64).ravel() for a in (x, y, theta))
        idx = np.asarray(template_index, dtype=np.int64).ravel()
        if not (len(x) == len(y) == len(theta) == len(idx)):
            raise ValueError(
                f"x, y, theta, template_index differ in length: {len(x)}, {len(y)}, {len(theta)}, {len(idx)}"
            )
        if len(idx) and (idx.min() < 0 or idx.max() >= len(templates)):
            raise ValueError(f"template_index must be in 0..{len(templates) - 1}")
        mat = self.material(material)
        prepared = [
            (np.ascontiguousarray(p, dtype=np.float64).reshape(-1, 3), float(m), float(j)) for p, m, j in templates
        ]
        ids = [
            self._w.add_clump(float(x[k]), float(y[k]), float(theta[k]), *prepared[int(idx[k])], mat)
            for k in range(len(x))
        ]
        return np.asarray(ids, dtype=np.int64)

    def add_wall(
        self,
        vertices,
        material: str = "wall",
        *,
        closed: bool = False,
        motion: Motion = FIXED,
        pivot: tuple[float, float] | None = None,
    ) -> int:
        """Add a polyline wall [m] with its kinematics (default fixed); ``pivot`` is its rotation centre."""
        v = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 2)
        kind, fns, params = motion.spec()
        return self._w.add_wall(v, bool(closed), self.material(material), kind, fns, params, pivot)

    def set_wall_motion(self, wall: int, motion: Motion) -> None:
        kind, fns, params = motion.spec()
        self._w.set_wall_motion(int(wall), kind, fns, params)

    def fix(
        self,
        ids,
        x: bool = True,
        y: bool = True,
        rotation: bool = True,
        velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Fix degrees of freedom of bodies at a prescribed velocity (vx, vy [m/s], omega [rad/s])."""
        flags = (_core.FIX_X if x else 0) | (_core.FIX_Y if y else 0) | (_core.FIX_ROT if rotation else 0)
        ids, *v = self._per_body("fix", ids, *velocity)
        self._w.set_fixity(ids, flags, *(float(c[0]) if c.size else 0.0 for c in v))

    def _per_body(self, what: str, ids, *columns) -> tuple:
        """Body ids and columns broadcast to them, all checked before anything is changed."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        if ids.size and (ids.min() < 0 or ids.max() >= self.n_bodies):
            raise ValueError(f"{what}: body ids must be in 0..{self.n_bodies - 1}")
        cols = [np.ascontiguousarray(np.broadcast_to(np.asarray(c, dtype=np.float64), ids.shape)) for c in columns]
        if not all(np.isfinite(c).all() for c in cols):
            raise ValueError(f"{what}: values must be finite")
        return (ids, *cols)

    def set_velocities(self, ids, vx, vy, omega) -> None:
        """Set velocities [m/s] and angular velocities [rad/s] of bodies (scalars broadcast)."""
        self._w.set_velocities(*self._per_body("set_velocities", ids, vx, vy, omega))

    def set_poses(self, ids, x, y, theta) -> None:
        """Move bodies to positions [m] and angles [rad] (scalars broadcast)."""
        self._w.set_poses(*self._per_body("set_poses", ids, x, y, theta))

    def set_local_damping(self, ids, alpha: float) -> None:
        """Cundall local damping coefficient (0 <= alpha < 1, default 0) for bodies."""
        if not 0.0 <= float(alpha) < 1.0:
            raise ValueError(f"set_local_damping: alpha = {alpha}, expected 0 <= alpha < 1")
        self._w.set_local_damping(self._per_body("set_local_damping", ids)[0], float(alpha))

    # ------------------------------------------------------------------ running
    def critical_dt(self) -> float:
        """Critical time-step estimate [s] (refused above it); use about 0.2 of it."""
        return self._w.critical_dt()[0]

    def prepare(self) -> None:
        """Validate, build the lists and evaluate the initial forces (done automatically by :meth:`run`)."""
        self._w.prepare()

    def run(
        self,
        steps: int | None = None,
        until: float | None = None,
        progress: bool = False,
        chunk: int | None = None,
        callback=None,
    ) -> None:
        """Advance ``steps`` steps, or until simulation time ``until`` [s].

        Parameters
        ----------
        progress : bool
            Show a progress bar (tqdm).
        chunk : int, optional
            Steps per engine call; ``callback(world)`` is called after each (for recorders and output).
        """
        if (steps is None) == (until is None):
            raise ValueError("give exactly one of steps= or until=")
        room = MAX_STEPS - self.step
        if until is not None:
            until = float(until)
            if not math.isfinite(until) or (until - self.time) / self.dt > room:
                raise ValueError(
                    f"run: until = {until} s: expected a finite time within {room} steps of "
                    f"dt = {self.dt:g} s from now ({self.time:g} s)"
                )
            steps = max(0, math.ceil(round((until - self.time) / self.dt, 9)))
        steps = _count("run: steps", steps, hi=room)
        chunk = max(1, min(steps, 2000)) if chunk is None else _count("run: chunk", chunk, lo=1)
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=steps, unit="step", desc="dem", leave=False)
        done = 0
        try:
            while done < steps:
                k = min(chunk, steps - done)
                self._w.run(k)
                done += k
                if bar is not None:
                    bar.update(k)
                if callback is not None:
                    callback(self)
        finally:
            if bar is not None:
                bar.close()

    def settle(
        self, ke_per_body: float = 1e-8, max_time: float = 10.0, check_every: int = 1000, progress: bool = False
    ) -> float:
        """Deposit under gravity until the mean kinetic energy per body falls below ``ke_per_body`` [J].

        Returns the simulation time reached; raises :class:`SimulationError` if ``max_time`` [s] passes first.
        """
        check_every = _count("settle: check_every", check_every, lo=1)
        if not (math.isfinite(float(max_time)) and float(max_time) > 0):
            raise ValueError(f"settle: max_time = {max_time}: expected a finite time > 0 s")
        t_end = self.time + max_time
        while True:
            self.run(steps=check_every, progress=False)
            ke = sum(self.kinetic_energy()) / max(1, self.n_bodies)
            if ke < ke_per_body and self.step > check_every:
                return self.time
            if self.time >= t_end:
                raise SimulationError(
                    f"not settled after {max_time} s: kinetic energy per body {ke:.3e} J > {ke_per_body:.3e} J; "
                    "raise max_time, add damping or lower the threshold"
                )

    # ------------------------------------------------------------------ state (copies)
    @property
    def step(self) -> int:
        return self._w.step

    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return self._w.time

    @property
    def dt(self) -> float:
        return self._w.dt

    @property
    def threads(self) -> int:
        return self._w.threads

    @property
    def n_bodies(self) -> int:
        return self._w.n_bodies

    @property
    def n_walls(self) -> int:
        return self._w.n_walls

    @property
    def thickness(self) -> float:
        """Out-of-plane thickness [m]."""
        return self._w.thickness

    @property
    def positions(self) -> np.ndarray:
        """(N, 2) centres of mass [m]."""
        return self._w.poses()[:, :2]

    @property
    def angles(self) -> np.ndarray:
        """(N,) rotation [rad]."""
        return self._w.poses()[:, 2]

    @property
    def velocities(self) -> np.ndarray:
        """(N, 2) velocities [m/s]."""
        return self._w.velocities()[:, :2]

    @property
    def angular_velocities(self) -> np.ndarray:
        """(N,) angular velocities [rad/s]."""
        return self._w.velocities()[:, 2]

    @property
    def forces(self) -> np.ndarray:
        """(N, 3) force [N] and moment [N m] of the last evaluation (including gravity)."""
        return self._w.forces()

    @property
    def masses(self) -> np.ndarray:
        """(N,) masses [kg]."""
        return self._w.mass_properties()[:, 0]

    @property
    def inertias(self) -> np.ndarray:
        """(N,) polar moments of inertia [kg m^2]."""
        return self._w.mass_properties()[:, 1]

    @property
    def elements(self) -> np.ndarray:
        """(E, 4) contact elements (disc or pebble): x, y, r [m], body id."""
        return self._w.elements()

    def wall_vertices(self, wall: int) -> np.ndarray:
        """(K, 2) current vertices of a wall [m] (closed walls repeat the first)."""
        return self._w.wall_vertices(int(wall))

    def wall_state(self, wall: int) -> dict:
        """Force [N], moment [N m], power [W], work [J] done on the particles, displacement [m] and angle [rad]."""
        s = self._w.wall_state()[int(wall)]
        keys = ("fx", "fy", "moment", "power", "work", "dx", "dy", "angle", "vx", "vy", "omega")
        return dict(zip(keys, map(float, s), strict=True))

    def wall_history(self) -> dict[str, np.ndarray]:
        """The wall time series of ``record_walls_every``: each column of :data:`WALL_HISTORY_COLUMNS` as an
        (R, W) array, one row per record and one column per wall.

        ``t`` is the time of the record for every wall; the other columns are NaN at records taken before the
        wall was added, so each wall's history starts at the first record after its addition (its work counts
        from zero there). Built on the walls recorder of :meth:`add_recorder`; empty (R = 0) if
        ``record_walls_every`` was never set.
        """
        rid = self._w.wall_history_recorder()
        nw = self.n_walls
        if rid is None:
            return {name: np.zeros((0, nw)) for name in WALL_HISTORY_COLUMNS}
        rec = self.recorder(rid)
        steps, row = np.unique(rec["step"], return_inverse=True)
        out = {}
        for name in WALL_HISTORY_COLUMNS:
            a = np.full((len(steps), nw), np.nan)
            a[row, rec["wall"]] = rec[name]
            out[name] = a
        t = np.zeros(len(steps))
        t[row] = rec["t"]
        out["t"] = np.repeat(t[:, None], nw, axis=1)
        return out

    def clear_wall_history(self) -> None:
        """Forget the wall history recorded so far (recording goes on)."""
        rid = self._w.wall_history_recorder()
        if rid is not None:
            self._w.clear_recorder(rid)

    # ------------------------------------------------------------------ recorders
    def add_recorder(self, kind: str, every: int, ids=None) -> int:
        """Record a time series inside the engine; returns the recorder id.

        The engine takes a record at the end of every step ``n`` with ``n % every == 0`` (full-step
        velocities), so the series is the same however :meth:`run` is chunked; recorders and their data are
        part of snapshots. Read them with :meth:`recorder`.

        Parameters
        ----------
        kind : {"walls", "energy", "contacts", "bodies"}
            ``walls``: one row per wall existing at the record: t, step, wall, fx, fy [N], moment [N m] (of the
            particles on the wall, about its reference point), power [W] and work [J] done by the wall on the
            particles, x, y (reference point) [m], dx, dy (its displacement) [m], angle [rad], vx, vy [m/s],
            omega [rad/s]. ``energy``: t, step, kinetic_translational, kinetic_rotational, potential,
            elastic, dissipated_dashpot, dissipated_friction, dissipated_rolling, dissipated_local_damping
            (NaN while ``track_energy`` is off), wall_work [J]. ``contacts``: t, step, particle_contacts,
            wall_contacts (touching), coordination (2 C / N). ``bodies``: one row per body: t, step, body (id),
            x, y [m], theta [rad], vx, vy [m/s], omega [rad/s].
        every : int
            Period in steps (>= 1).
        ids : array of int, optional
            ``bodies`` only: the body ids to record (default: every body existing at the record).
        """
        if kind not in RECORDER_KINDS:
            raise ValueError(f"add_recorder: kind = {kind!r}: expected one of {', '.join(RECORDER_KINDS)}")
        every = _count("add_recorder: every", every, lo=1)
        if ids is not None:
            ids = np.atleast_1d(np.asarray(ids))
            if ids.size and not np.issubdtype(ids.dtype, np.integer):
                raise ValueError(f"add_recorder: ids must be integer body ids, got dtype {ids.dtype}")
            ids = np.ascontiguousarray(ids, dtype=np.int64).ravel()
        return self._w.add_recorder(kind, every, ids)

    def recorder(self, rid: int) -> dict[str, np.ndarray]:
        """The columns recorded so far by recorder ``rid`` (see :meth:`add_recorder`), one array per column
        (``step``, ``wall``, ``body`` and the contact counts as int64)."""
        names, data = self._w.recorder_table(int(rid))
        return {
            n: (data[:, k].astype(np.int64) if n in _INTEGER_COLUMNS else data[:, k].copy())
            for k, n in enumerate(names)
        }

    def wall_series(self, rid: int, wall: int) -> dict[str, np.ndarray]:
        """The rows of one wall in walls recorder ``rid``: from the first record after the wall was added."""
        kinds = {r: k for r, k, _ in self.recorders()}
        if kinds.get(int(rid)) != "walls":
            raise ValueError(
                f"wall_series: recorder {rid} is {kinds.get(int(rid), 'not an existing recorder')!s}, "
                "expected a walls recorder (add_recorder('walls', every))"
            )
        if not 0 <= int(wall) < self.n_walls:
            raise ValueError(f"wall_series: wall = {wall}: expected a wall id in 0..{self.n_walls - 1}")
        rec = self.recorder(rid)
        keep = rec["wall"] == int(wall)
        return {n: v[keep] for n, v in rec.items()}

    def recorders(self) -> list[tuple[int, str, int]]:
        """(id, kind, every) of every recorder (including the one of ``record_walls_every``; every = 0 while
        that setting is 0)."""
        return [(int(i), str(k), int(e)) for i, k, e in self._w.recorders()]

    def clear_recorder(self, rid: int) -> None:
        """Forget the rows recorder ``rid`` took so far; it goes on recording."""
        self._w.clear_recorder(int(rid))

    def remove_recorder(self, rid: int) -> None:
        """Stop and delete recorder ``rid`` (ids are not reused; removing the one of ``record_walls_every`` sets
        that setting to 0)."""
        self._w.remove_recorder(int(rid))

    # ------------------------------------------------------------------ observers (never mutate)
    def kinetic_energy(self) -> tuple[float, float]:
        """Translational and rotational kinetic energy [J]."""
        return self._w.kinetic_energy()

    def energy(self) -> dict[str, float]:
        """Energy bookkeeping [J]: kinetic, potential (gravity), elastic, dissipated (needs ``track_energy``),
        work done by walls on the particles, and their balance."""
        kt, kr = self._w.kinetic_energy()
        dash, fric, roll, local = self._w.dissipated()
        e = {
            "kinetic_translational": kt,
            "kinetic_rotational": kr,
            "potential": self._w.potential_energy(),
            "elastic": self._w.elastic_energy(),
            "dissipated_dashpot": dash,
            "dissipated_friction": fric,
            "dissipated_rolling": roll,
            "dissipated_local_damping": local,
            "wall_work": self._w.wall_work(),
        }
        e["mechanical"] = kt + kr + e["potential"] + e["elastic"]
        e["dissipated"] = dash + fric + roll + local
        return e

    def coordination_number(self) -> float:
        """2 x particle-particle contacts / bodies (walls excluded)."""
        return self._w.coordination_number()

    def contact_counts(self) -> tuple[int, int]:
        """Touching particle-particle and particle-wall contacts."""
        return self._w.contact_counts()

    def contacts(self) -> np.ndarray:
        """(C, 6) touching particle contacts: body i, body j, point x, y [m], force on i fx, fy [N]."""
        return self._w.contact_list()

    def timers(self) -> dict[str, float]:
        """Wall-clock seconds per stage of the step so far."""
        return dict(self._w.timers())

    # ------------------------------------------------------------------ snapshots
    def snapshot(self) -> bytes:
        """The whole state (including contact history) as bytes; :meth:`from_snapshot` continues bitwise."""
        return bytes(self._w.snapshot())

    @classmethod
    def from_snapshot(cls, data: bytes) -> World:
        return cls(0.0, _core_world=_core.World.from_snapshot(bytes(data)))

    def save(self, path) -> Path:
        """Write a snapshot file atomically."""
        path = Path(path)
        atomic_write_bytes(path, self.snapshot())
        return path

    @classmethod
    def load(cls, path) -> World:
        """Read a snapshot file (clear :class:`SnapshotError` if it is damaged)."""
        path = Path(path)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise SnapshotError(f"cannot read snapshot {path}: {exc.strerror}") from None
        try:
            return cls.from_snapshot(data)
        except SnapshotError as exc:
            raise SnapshotError(f"{path}: {exc}") from None


def place_discs(radii, region, obstacles=None, seed: int = 0, max_attempts: int = 10000) -> np.ndarray:
    """Random non-overlapping centres for ``radii`` [m] inside ``region`` (xmin, xmax, ymin, ymax).

    Radii are placed in the order given (largest first packs densest). Raises ValueError when there is no
    room, naming how many were placed.
    """
    r = np.ascontiguousarray(radii, dtype=np.float64).ravel()
    obs = None if obstacles is None else np.ascontiguousarray(obstacles, dtype=np.float64).reshape(-1, 3)
    box = cast("tuple[float, float, float, float]", tuple(map(float, region)))  # the engine checks the length
    return _core.place_discs(r, box, obs, int(seed), int(max_attempts))


def _count(what: str, value, lo: int = 0, hi: int = MAX_STEPS) -> int:
    """An integer argument in lo..=hi (bools and non-integral values refused) with a one-line error."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer, float, np.floating)):
        raise ValueError(f"{what} = {value!r}: expected an integer in {lo}..{hi}")
    if isinstance(value, (float, np.floating)) and not (math.isfinite(value) and float(value).is_integer()):
        raise ValueError(f"{what} = {value!r}: expected an integer in {lo}..{hi}")
    v = int(value)
    if not lo <= v <= hi:
        raise ValueError(f"{what} = {v}: expected an integer in {lo}..{hi}")
    return v
