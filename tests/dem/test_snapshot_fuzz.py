"""The snapshot reader takes untrusted bytes: every truncation, every bit flip, absurd counts and random edits of
a small snapshot load cleanly or raise SnapshotError -- never a panic, a crash or another error -- and a snapshot
of format version 1 still loads.

The checksum catches accidental damage, so most mutants here get a recomputed checksum (what a buggy writer or
a deliberate edit produces) to reach the parser behind it. A mutant that loads must be a world the engine can
hold: its own snapshot loads again to the same bytes, it matches the mutant except where the reader normalises
a value (a flag byte other than 0/1, a NaN skin, an unused domain, a thread count beyond this machine), and it
runs a few steps or stops with SimulationError / ValueError.

``layout`` walks a snapshot field by field after the reader (``crates/dem2d/src/snapshot.rs``), for versions 1-3;
the v1 test builds a version 1 file from a version 3 one with it, following the v1 writer (git history of
snapshot.rs before the format went to version 2).
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pavedem.dem import ContactModel, Position, Servo, SimulationError, SnapshotError, Velocity, World
from pavedem.dem.motion import constant, piecewise_linear, sine

RHO = 2650.0
OFFSET, PRIME, MASK = 0xCBF29CE484222325, 0x100000001B3, 0xFFFFFFFFFFFFFFFF


# ---------------------------------------------------------------------------------------------- the format
def fnv1a(data: bytes) -> int:
    h = OFFSET
    for b in data:
        h = ((h ^ b) * PRIME) & MASK
    return h


def fnv1a_states(data: bytes) -> list[int]:
    """The hash after each prefix: ``states[k]`` is the checksum of ``data[:k]``."""
    out, h = [OFFSET], OFFSET
    for b in data:
        h = ((h ^ b) * PRIME) & MASK
        out.append(h)
    return out


def fnv1a_rows(rows: np.ndarray) -> np.ndarray:
    """The checksums of the rows of an (M, n) uint8 array, all at once."""
    h = np.full(len(rows), OFFSET, dtype=np.uint64)
    prime = np.uint64(PRIME)
    with np.errstate(over="ignore"):
        for col in rows.T:
            h = (h ^ col.astype(np.uint64)) * prime
    return h


def sealed(body: bytes) -> bytes:
    """``body`` with a valid checksum appended."""
    return body + struct.pack("<Q", fnv1a(body))


@dataclass(frozen=True)
class Field:
    name: str
    kind: str  # magic, version, f64, u8, bool, tag, count, u32, u64, skin, domain, threads, bytes, checksum
    start: int
    end: int


class _Walk:
    def __init__(self, data: bytes) -> None:
        self.d, self.p, self.fields, self.spans = data, 0, [], {}

    def take(self, name: str, n: int, kind: str) -> bytes:
        if self.p + n > len(self.d):
            raise ValueError(f"layout: {name} runs past the end")
        self.fields.append(Field(name, kind, self.p, self.p + n))
        self.p += n
        return self.d[self.p - n : self.p]

    def u8(self, name: str, kind: str = "u8") -> int:
        return self.take(name, 1, kind)[0]

    def u32(self, name: str) -> int:
        return struct.unpack("<I", self.take(name, 4, "u32"))[0]

    def u64(self, name: str, kind: str = "u64") -> int:
        return struct.unpack("<Q", self.take(name, 8, kind))[0]

    def f64(self, name: str, kind: str = "f64") -> float:
        return struct.unpack("<d", self.take(name, 8, kind))[0]

    def array(self, name: str, item: int, kind: str) -> int:
        n = self.u64(f"{name}.len", "count")
        if n * item > len(self.d):
            raise ValueError(f"layout: {name} runs past the end")
        start = self.p
        for k in range(n):
            self.take(f"{name}[{k}]", item, kind)
        self.spans[name] = (start, self.p)
        return n

    def timefn(self, name: str) -> None:
        for k in range(self.u64(f"{name}.terms", "count")):
            tag = self.u8(f"{name}[{k}].kind", "tag")
            if tag == 0:
                self.f64(f"{name}[{k}].value")
            elif tag == 1:
                self.array(f"{name}[{k}].t", 8, "f64")
                self.array(f"{name}[{k}].v", 8, "f64")
            else:
                for p in ("amplitude", "freq", "phase"):
                    self.f64(f"{name}[{k}].{p}")


def layout(data: bytes) -> tuple[int, list[Field], dict[str, tuple[int, int]]]:
    """The format version, every field of a snapshot in order (covering every byte), and the byte span of each
    array's items."""
    r = _Walk(data)
    r.take("magic", 8, "magic")
    v = struct.unpack("<I", r.take("version", 4, "version"))[0]
    for name in ("dt", "gravity.x", "gravity.y", "thickness"):
        r.f64(name)
    r.f64("skin", "skin")
    r.u8("has_domain", "bool")
    for k in range(4):
        r.f64(f"domain[{k}]", "domain")
    r.f64("max_overlap")
    r.u8("track_energy", "bool")
    r.u64("record_walls_every")
    r.u64("threads", "threads")
    if v >= 2:
        r.u64("sort_every")
    nm = r.u64("materials", "count")
    for k in range(nm):
        r.array(f"material[{k}].name", 1, "bytes")
    for k in range(nm * nm):
        if r.u8(f"model[{k}]", "tag"):
            r.u8(f"model[{k}].stiffness", "tag")
            r.f64(f"model[{k}].k1")
            r.f64(f"model[{k}].k2")
            r.u8(f"model[{k}].damping", "tag")
            for p in ("d1", "d2", "friction", "rolling"):
                r.f64(f"model[{k}].{p}")
            r.u8(f"model[{k}].no_tension", "bool")
            r.u8(f"model[{k}].slip_cut", "bool")
    for k in range(r.u64("bodies", "count")):
        for p in ("x", "y", "theta", "vx", "vy", "w", "fx", "fy", "torque", "dtfm", "dtfi"):
            r.f64(f"body[{k}].{p}")
        r.u8(f"body[{k}].fix")
        r.u8(f"body[{k}].disc", "bool")
    for name in ("mass", "inertia", "fix_vx", "fix_vy", "fix_w", "local_damping", "local_x", "local_y"):
        r.array(name, 8, "f64")
    r.array("body_material", 4, "u32")
    r.array("elem_start", 4, "u32")
    for k in range(r.u64("elements", "count")):
        for p in ("x", "y", "vx", "vy", "w", "r", "m"):
            r.f64(f"elem[{k}].{p}")
        r.u32(f"elem[{k}].body")
        r.u32(f"elem[{k}].material")
    if v >= 2:
        r.array("user_id", 4, "u32")
    for k in range(r.u64("walls", "count")):
        for j in range(r.u64(f"wall[{k}].vertices", "count")):
            r.f64(f"wall[{k}].v[{j}].x")
            r.f64(f"wall[{k}].v[{j}].y")
        r.u8(f"wall[{k}].closed", "bool")
        r.f64(f"wall[{k}].pivot.x")
        r.f64(f"wall[{k}].pivot.y")
        r.u32(f"wall[{k}].material")
        motion = r.u8(f"wall[{k}].motion", "tag")
        if motion in (0, 1):
            for a in ("a", "b", "c"):
                r.timefn(f"wall[{k}].{a}")
        else:
            for p in ("axis.x", "axis.y", "target", "gain", "max_speed"):
                r.f64(f"wall[{k}].{p}")
            r.timefn(f"wall[{k}].base_vx")
            r.timefn(f"wall[{k}].base_vy")
        for p in ("dx", "dy", "angle", "vx", "vy", "omega", "fx", "fy", "moment", "power", "work", "moved"):
            r.f64(f"wall[{k}].{p}")
    r.array("list_start", 4, "u32")
    for k in range(r.u64("contacts", "count")):
        for p in ("sx", "sy", "m", "m_eff"):
            r.f64(f"contact[{k}].{p}")
        r.u32(f"contact[{k}].j")
        r.u32(f"contact[{k}].touching")
    for k in range(r.u64("wall_contacts", "count")):
        r.u32(f"wall_contact[{k}].e")
        r.u32(f"wall_contact[{k}].seg")
        for p in ("sx", "sy", "m", "fx", "fy", "t", "qx", "qy"):
            r.f64(f"wall_contact[{k}].{p}")
        r.u8(f"wall_contact[{k}].touching", "bool")
    r.array("ref_x", 8, "f64")
    r.array("ref_y", 8, "f64")
    r.u64("builds")
    r.u64("step")
    for name in ("time", "e_dashpot", "e_friction", "e_rolling", "e_local_damping", "skin_now"):
        r.f64(name)
    r.u8("forces_valid", "bool")
    if v < 3:
        r.array("wall_history", 8, "f64")
    if v >= 2:
        r.u64("next_sort_step")
    if v >= 3:
        for k in range(r.u64("recorders", "count")):
            if r.u8(f"recorder[{k}]", "bool"):
                r.u8(f"recorder[{k}].kind", "tag")
                r.u64(f"recorder[{k}].every")
                r.u8(f"recorder[{k}].has_ids", "bool")
                r.array(f"recorder[{k}].ids", 4, "u32")
                r.array(f"recorder[{k}].data", 8, "f64")
        r.u64("legacy_walls_recorder")
    r.take("checksum", 8, "checksum")
    if r.p != len(data):
        raise ValueError(f"layout: {len(data) - r.p} bytes after the checksum")
    return v, r.fields, r.spans


def field_at(fields: list[Field], pos: int) -> Field:
    return next(f for f in fields if f.start <= pos < f.end)


#: Fields whose value the reader normalises, so a world loaded from a mutant of them can snapshot differently:
#: flags and variant tags (any non-zero byte is "true" / the last variant), the skin (every NaN is "none"), the
#: domain values (unused without the flag), the thread count (beyond this machine: all cores), and the version
#: (an older layout is written back as the current one).
NORMALISED = {"bool", "tag", "skin", "domain", "threads", "version"}


# ---------------------------------------------------------------------------------------------- the worlds
def small_world(**kw) -> World:
    """Every part of the format in a few hundred bytes of state: two materials with both stiffness and both
    damping kinds, discs and a clump (one fixed, one damped), walls with every motion and time-function kind, and
    recorders of every kind (one removed, so a slot is empty), after a few steps in contact."""
    w = World(dt=1e-5, threads=1, track_energy=True, domain=(-0.05, 0.05, -0.05, 0.05), sort_every=7, **kw)
    w.set_contact("aggregate", "aggregate", ContactModel(kn=1e5, ks=5e4, damping_n=0.3, friction=0.5))
    w.set_contact("aggregate", "wall", ContactModel(emod=1e6, kratio=2.0, gamma_n=50.0, friction=0.4))
    ids = w.add_discs([0.0, 0.0039, -0.0039], [0.002, 0.002, 0.002], [0.002, 0.002, 0.002], RHO)
    w.add_clump(0.0, 0.0058, 0.3, [[-0.001, 0.0, 0.0015], [0.001, 0.0, 0.0015]], density=RHO)
    w.fix([ids[2]], y=False)
    w.set_local_damping([ids[1]], 0.1)
    w.add_wall([[-0.02, 0.0], [0.02, 0.0]])
    w.add_wall([[-0.02, 0.02], [-0.02, 0.03]], motion=Velocity(vx=sine(0.01, 20.0) + constant(0.001)))
    w.add_wall([[0.02, 0.02], [0.02, 0.03]], motion=Position(x=piecewise_linear([0.0, 1.0], [0.0, -0.01])))
    w.add_wall([[-0.01, 0.03], [0.01, 0.03]], motion=Servo(target=1.0, base_vx=constant(0.002)))
    for kind in ("walls", "energy", "contacts"):
        w.add_recorder(kind, 30)
    w.remove_recorder(w.add_recorder("energy", 5))
    w.add_recorder("bodies", 30, ids=[3, 1])
    w.run(steps=30)
    return w


@pytest.fixture(scope="module")
def good() -> bytes:
    return small_world().snapshot()


@pytest.fixture(scope="module")
def fields(good) -> list[Field]:
    version, fields, _ = layout(good)
    assert version == 3
    return fields


def check_loaded(world: World, data: bytes, fields: list[Field], changed: set[str]) -> None:
    """A world loaded from ``data`` (a mutant of the fixture in the fields of kinds ``changed``) is one the
    engine can hold; see the module docstring."""
    again = world.snapshot()
    assert World.from_snapshot(again).snapshot() == again, "a loaded world's snapshot does not load back the same"
    if again != data:
        assert changed & NORMALISED, f"the loaded world differs from the bytes read ({sorted(changed)} changed)"
    try:
        world.run(steps=3)
    except (SimulationError, ValueError) as exc:
        assert "internal engine error" not in str(exc), str(exc)  # a panic, caught at the binding


def load_or_refuse(data: bytes) -> World | None:
    """The loaded world, or None when the reader refused the bytes with a one-line SnapshotError."""
    try:
        return World.from_snapshot(data)
    except SnapshotError as exc:
        assert str(exc) and "\n" not in str(exc), repr(str(exc))
        return None


# ---------------------------------------------------------------------------------------------- the tests
def test_the_layout_covers_every_byte_and_the_fixture_every_variant(good, fields):
    assert sum(f.end - f.start for f in fields) == len(good) and fields[-1].end == len(good)
    tags = [(re.sub(r"\[\d+\]", "[]", f.name), good[f.start]) for f in fields if f.kind == "tag"]
    for name, values in (
        ("model[].stiffness", {0, 1}),  # spring constants given directly and by the deformability method
        ("model[].damping", {0, 1}),  # critical damping ratios and mass-proportional rates
        ("wall[].motion", {0, 1, 2}),  # velocity, position, servo
        ("wall[].a[].kind", {0, 1, 2}),  # constant, piecewise linear, sine terms
        ("recorder[].kind", {0, 1, 2, 3}),  # walls, energy, contacts, bodies
    ):
        assert {v for n, v in tags if n == name} == values, name
    assert good[next(f for f in fields if f.name == "recorder[3]").start] == 0  # the removed recorder's slot
    n = {f.name: struct.unpack("<Q", good[f.start : f.end])[0] for f in fields if f.kind == "count"}
    assert n["contacts"] > 0 and n["wall_contacts"] > 0 and n["elements"] == 5 and n["walls"] == 4
    assert len(good) < 6000


def test_every_truncation_is_refused(good):
    body = good[:-8]
    states = fnv1a_states(body)
    for k in range(len(good)):
        assert load_or_refuse(good[:k]) is None, k  # cut, checksum lost
    for k in range(len(body)):
        assert load_or_refuse(body[:k] + struct.pack("<Q", states[k])) is None, k  # cut, checksum recomputed
    for extra in (b"\0", b"\0" * 7, b"\xff" * 8, bytes(range(40))):  # bytes after the last record
        with pytest.raises(SnapshotError, match="trailing bytes"):
            World.from_snapshot(sealed(body + extra))


FLOATS = {"f64", "skin", "domain"}


def flips(fields: list[Field]) -> list[tuple[int, int]]:
    """(byte, bit) of the flips tried: every bit of the fields that steer the parser (magic, version, tags,
    flags, indices, names) and of the low two bytes of counts (plus the top bit of each higher byte: huge
    counts); of a float, the sign and the high exponent bits (zero, subnormal, huge, infinite, NaN) and one
    mantissa bit (seeded)."""
    rng = np.random.default_rng(21)
    out = []
    for f in fields:
        if f.kind == "checksum":
            continue
        if f.kind in FLOATS:
            out += [(f.end - 1, b) for b in range(8)]
            out.append((f.start + int(rng.integers(0, 7)), int(rng.integers(0, 8))))
        elif f.end - f.start == 8:
            out += [(p, b) for p in range(f.start, f.start + 2) for b in range(8)]
            out += [(p, 7) for p in range(f.start + 2, f.end)]
        else:
            out += [(p, b) for p in range(f.start, f.end) for b in range(8)]
    return out


def test_bit_flips_are_refused_or_load_a_consistent_world(good, fields):
    body = np.frombuffer(good[:-8], dtype=np.uint8)
    todo = flips(fields)
    outcomes = {"refused": 0, "loaded": 0}
    for lo in range(0, len(todo), 1024):
        pos, bit = np.array(todo[lo : lo + 1024]).T
        rows = np.repeat(body[None, :], len(pos), axis=0)
        rows[np.arange(len(pos)), pos] ^= (np.uint8(1) << bit.astype(np.uint8)).astype(np.uint8)
        sums = fnv1a_rows(rows)
        for k in range(len(pos)):
            raw = rows[k].tobytes()
            assert load_or_refuse(raw + good[-8:]) is None, f"a flip at byte {pos[k]} passed the checksum"
            data = raw + struct.pack("<Q", int(sums[k]))
            world = load_or_refuse(data)
            if world is None:
                outcomes["refused"] += 1
                continue
            outcomes["loaded"] += 1
            check_loaded(world, data, fields, {field_at(fields, int(pos[k])).kind})
    assert outcomes["refused"] > 1000 and outcomes["loaded"] > 1000, outcomes


def resized(body: bytes, fields: list[Field], spans: dict, name: str, d: int) -> bytes | None:
    """``body`` with the array ``name`` one item shorter (d = -1: its last item dropped) or longer (d = +1: its
    last item repeated), its count adjusted: a self-consistent file with one wrong length."""
    count = next(f for f in fields if f.name == f"{name}.len")
    lo, hi = spans[name]
    n = struct.unpack("<Q", body[count.start : count.end])[0]
    if n == 0:
        return None
    item = (hi - lo) // n
    items = body[lo : hi - item] if d < 0 else body[lo:hi] + body[hi - item : hi]
    return body[: count.start] + struct.pack("<Q", n + d) + items + body[hi:]


def test_arrays_one_item_too_short_or_too_long_are_refused_or_consistent(good, fields):
    """Each array of the file (body properties, element ranges, ids, lists, recorder tables...) one item short
    or long, alone and with every body fixed in every direction (so that every per-body array is read)."""
    _, _, spans = layout(good)
    by = {f.name: f for f in fields}
    tried = 0
    for fixed in (False, True):
        body = bytearray(good[:-8])
        if fixed:
            for k in range(4):
                body[by[f"body[{k}].fix"].start] = 7
        for name in spans:
            for d in (-1, 1):
                mutant = resized(bytes(body), fields, spans, name, d)
                if mutant is None:
                    continue
                tried += 1
                world = load_or_refuse(sealed(mutant))
                if world is not None:
                    check_loaded(world, sealed(mutant), fields, {"count"})
    assert tried >= 80, tried


def test_a_world_without_bodies_round_trips():
    w = World(dt=1e-5, threads=1)
    assert World.from_snapshot(w.snapshot()).snapshot() == w.snapshot()
    w.add_wall([[0.0, 0.0], [1.0, 0.0]], motion=Velocity(vx=0.1))
    back = World.from_snapshot(w.snapshot())
    assert back.n_walls == 1 and back.n_bodies == 0 and back.snapshot() == w.snapshot()
    # and it is a world like any other: bodies can be added and run
    law = ContactModel(kn=1e5, ks=5e4, damping_n=0.3, friction=0.5)
    back.set_contact("aggregate", "wall", law)
    back.set_contact("aggregate", "aggregate", law)
    back.add_discs([0.5], [0.0021], [0.002], RHO)
    back.run(steps=100)
    assert back.n_bodies == 1 and 0 < back.positions[0, 1] < 0.0021


ABSURD = (0, 1, 2, 3, 255, 2**31, 2**32 - 1, 2**32, 2**53, 2**63, 2**64 - 1)


def test_absurd_counts_and_indices_are_refused_or_consistent(good, fields):
    """Every length, count and index field set to values a hostile file could hold (and one more or less than
    the truth), with a valid checksum: no huge allocation, no out-of-bounds index, no panic."""
    body = bytearray(good[:-8])
    tried = 0
    for f in fields:
        if f.kind not in ("count", "u32", "u64", "threads"):
            continue
        size = f.end - f.start
        true = int.from_bytes(body[f.start : f.end], "little")
        for value in {*ABSURD, true + 1, max(true - 1, 0)}:
            value &= (1 << (8 * size)) - 1
            if value == true:
                continue
            bad = bytearray(body)
            bad[f.start : f.end] = value.to_bytes(size, "little")
            data = sealed(bytes(bad))
            world = load_or_refuse(data)
            tried += 1
            if world is not None:
                check_loaded(world, data, fields, {f.kind})
    assert tried > 500


@st.composite
def edited(draw, good: bytes) -> tuple[bytes, set[int]]:
    """The fixture's body with a few bytes replaced, inserted or deleted; the positions touched."""
    body = bytearray(good[:-8])
    touched = set()
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(12, len(body) - 1))
        kind = draw(st.sampled_from(["set", "insert", "delete", "f64"]))
        if kind == "set":
            body[at] = draw(st.integers(0, 255))
        elif kind == "insert":
            body[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif kind == "delete":
            del body[at : at + draw(st.integers(1, 16))]
        else:  # a special float anywhere (aligned or not)
            value = draw(st.sampled_from([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e308, 5e-324, -1.0, 1e30]))
            body[at : at + 8] = struct.pack("<d", value)
        touched.add(at)
    return bytes(body), touched


@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_random_edits_with_a_valid_checksum_load_cleanly_or_are_refused(good, fields, data):
    body, touched = data.draw(edited(good))
    blob = sealed(body)
    world = load_or_refuse(blob)
    if world is not None:
        same_length = len(body) == len(good) - 8
        kinds = {field_at(fields, p).kind for p in touched} if same_length else {"version"}
        check_loaded(world, blob, fields, kinds)


# ---------------------------------------------------------------------------------------------- version 1
def to_version_1(snapshot: bytes) -> bytes:
    """A version 3 snapshot of a world without sorting state or recorders other than ``record_walls_every``
    written as the version 1 writer wrote it: no ``sort_every``, no user ids, no next sort step, and the wall
    history (t, fx, fy, moment, power, work, dx, dy, angle per record and wall) where the recorders are now."""
    version, fields, spans = layout(snapshot)
    assert version == 3
    by = {f.name: f for f in fields}

    def u64(name: str) -> int:
        return struct.unpack("<Q", snapshot[by[name].start : by[name].end])[0]

    assert u64("recorders") == 1, "a version 1 file holds no recorders but the wall history"
    lo, hi = spans[f"recorder[{u64('legacy_walls_recorder')}].data"]
    table = np.frombuffer(snapshot[lo:hi], "<f8").reshape(-1, 16)  # the walls recorder's WALL_COLUMNS
    history = table[:, [0, 3, 4, 5, 6, 7, 10, 11, 12]].astype("<f8").tobytes()
    out = bytearray(snapshot[:8]) + struct.pack("<I", 1)
    for f in fields[2:]:
        if f.name == "next_sort_step":  # the recorders follow: not in version 1
            break
        if f.name == "sort_every" or f.name.startswith("user_id"):
            continue
        out += snapshot[f.start : f.end]
        if f.name == "forces_valid":
            out += struct.pack("<Q", len(history) // 8) + history
    return sealed(bytes(out))


def state(w: World) -> list[np.ndarray]:
    return [w.positions, w.angles, w.velocities, w.angular_velocities, w.forces, w.masses, w.inertias, w.elements]


def v1_world() -> World:
    """A settling pile of discs and a clump against a moving wall, wall history on, bodies never re-sorted (the
    version 1 engine did not sort them)."""
    w = World(dt=1e-5, threads=1, track_energy=True, record_walls_every=20, sort_every=0)
    w.set_contact("aggregate", "aggregate", ContactModel(kn=1e5, ks=5e4, damping_n=0.3, friction=0.5))
    w.set_contact("aggregate", "wall", ContactModel(kn=1e5, ks=5e4, damping_n=0.3, friction=0.4))
    k = np.arange(12)
    w.add_discs(0.003 + (k % 4) * 0.0042, 0.0021 + (k // 4) * 0.0042, np.full(12, 0.002), RHO)
    w.add_clump(0.009, 0.016, 0.2, [[-0.0012, 0.0, 0.0015], [0.0012, 0.0, 0.0015]], density=RHO)
    w.add_wall([[0.0, 0.05], [0.0, 0.0], [0.018, 0.0], [0.018, 0.05]], motion=Velocity(vx=sine(0.01, 15.0)))
    w.run(steps=400)
    return w


def test_version_1_snapshot_loads_and_continues():
    a = v1_world()
    old = to_version_1(a.snapshot())
    assert layout(old)[0] == 1 and len(old) < len(a.snapshot())
    b = World.from_snapshot(old)
    assert (b.step, b.time, b.dt, b.n_bodies, b.n_walls) == (a.step, a.time, a.dt, a.n_bodies, a.n_walls)
    for x, y in zip(state(a), state(b), strict=True):
        assert np.array_equal(x, y)
    assert b.energy() == a.energy() and b.wall_state(0) == a.wall_state(0)
    ha, hb = a.wall_history(), b.wall_history()
    assert ha["t"].shape == hb["t"].shape == (20, 1)
    for name in ha:
        assert np.array_equal(ha[name], hb[name]), name
    assert b.recorders() == [(0, "walls", 20)]
    # it runs on as the world it was saved from (it sorts its bodies now, which only reorders force sums)
    a.run(steps=600)
    b.run(steps=600)
    np.testing.assert_allclose(b.positions, a.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.velocities, a.velocities, rtol=0, atol=1e-9)
    assert b.wall_history()["t"].shape == (50, 1)
    np.testing.assert_allclose(b.wall_history()["work"], a.wall_history()["work"], rtol=1e-9)
    # and the version 1 reader is as strict as the others
    body = old[:-8]
    states = fnv1a_states(body)
    assert all(load_or_refuse(body[:k] + struct.pack("<Q", states[k])) is None for k in range(len(body)))
