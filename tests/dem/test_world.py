"""The engine through its Python API: analytic cases, state round trips, output files and bad input."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from pavedem.dem import (
    ContactModel,
    FrameWriter,
    Servo,
    SimulationError,
    SnapshotError,
    Velocity,
    World,
    place_discs,
    sine,
)
from pavedem.dem.output import particles_vtu

RHO = 2650.0


def elastic(**kw) -> ContactModel:
    base = dict(kn=1e6, ks=5e5, damping_n=0.0, damping_s=0.0, friction=0.5)
    base.update(kw)
    return ContactModel(**base)


@pytest.mark.parametrize("zeta", [0.05, 0.2, 0.5])
def test_restitution_disc_on_wall(zeta):
    r, v0, kn = 0.005, 0.5, 1e6
    m = math.pi * r * r * RHO
    tc = math.pi / math.sqrt(kn / m)
    w = World(dt=tc / 1000, gravity=(0.0, 0.0))
    w.set_contact("aggregate", "wall", elastic(damping_n=zeta, friction=0.0))
    w.set_contact("aggregate", "aggregate", elastic())
    b = w.add_discs([0.0], [r + 1e-4], [r], RHO)
    w.set_velocities(b, 0.0, -v0, 0.0)
    w.add_wall([[-1, 0], [1, 0]])
    w.run(steps=4000)
    e = w.velocities[0, 1] / v0
    assert e == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=0.01)


def pile(threads=1, n=300, seed=3) -> World:
    w = World(dt=2e-6, threads=threads, track_energy=True, record_walls_every=50)
    w.set_contact("aggregate", "aggregate", elastic(damping_n=0.2, damping_s=0.1, rolling_friction=0.1))
    w.set_contact("aggregate", "wall", elastic(damping_n=0.2, friction=0.4))
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.0015, 0.0025, n)
    height = np.pi * np.sum(r**2) / (0.35 * 0.08)
    c = place_discs(np.sort(r)[::-1], (0.0, 0.08, 0.0, height), seed=seed)
    w.add_discs(c[:, 0], c[:, 1], np.sort(r)[::-1], RHO)
    w.add_wall([[0, 2 * height], [0, 0], [0.08, 0], [0.08, 2 * height]], motion=Velocity(vx=sine(0.02, 30.0)))
    return w


def test_snapshot_file_round_trip_is_bitwise(tmp_path):
    a = pile()
    a.run(steps=1500)
    path = a.save(tmp_path / "state.snap")
    a.run(steps=1500)
    b = World.load(path)
    b.run(steps=1500)
    for get in (lambda w: w.positions, lambda w: w.velocities, lambda w: w.angular_velocities, lambda w: w.forces):
        assert np.array_equal(get(a), get(b))
    assert a.energy() == b.energy()


def test_corrupt_or_missing_snapshot_gives_clear_error(tmp_path):
    a = pile(n=50)
    a.run(steps=10)
    data = bytearray(a.snapshot())
    data[len(data) // 2] ^= 0xFF
    bad = tmp_path / "bad.snap"
    bad.write_bytes(bytes(data))
    with pytest.raises(SnapshotError, match="checksum"):
        World.load(bad)
    (tmp_path / "empty.snap").write_bytes(b"")
    with pytest.raises(SnapshotError, match="not a dem2d snapshot"):
        World.load(tmp_path / "empty.snap")
    with pytest.raises(SnapshotError, match="cannot read"):
        World.load(tmp_path / "missing.snap")


def test_thread_count_invariance():
    states = []
    for threads in (1, 2):
        w = pile(threads=threads, n=2500)
        w.run(steps=400)
        assert w.threads == threads
        states.append((w.positions, w.velocities, w.forces))
    for a, b in zip(*states, strict=True):
        assert np.array_equal(a, b)


def test_energy_balance_and_wall_series():
    w = pile()
    w.prepare()
    e0 = w.energy()
    w.run(steps=30000)
    e1 = w.energy()
    lost = e0["mechanical"] - e1["mechanical"] + e1["wall_work"]
    assert e1["dissipated"] == pytest.approx(lost, rel=0.01)
    h = w.wall_history()
    assert h["t"].shape == (30000 // 50, 1)
    assert np.all(np.diff(h["t"][:, 0]) > 0)
    assert np.all(np.isfinite(h["fx"])) and np.abs(h["fy"]).max() > 0


def test_servo_wall_holds_the_target_force():
    w = World(dt=1e-5)
    w.set_contact("aggregate", "aggregate", elastic(damping_n=0.5, damping_s=0.3))
    w.set_contact("aggregate", "wall", elastic(damping_n=0.5, damping_s=0.3))
    x = np.arange(20) * 0.0041 + 0.002
    w.add_discs(x, np.full(20, 0.002), np.full(20, 0.002), RHO)
    w.add_wall([[-0.01, 0], [0.1, 0]])
    target = 50.0  # N, pushing down on the row of discs
    plate = w.add_wall(
        [[0.1, 0.0045], [-0.01, 0.0045]], motion=Servo(axis=(0.0, -1.0), target=target, gain=2e-4, max_speed=0.05)
    )
    w.run(steps=30000)
    # the particles push the plate up with the target force (plus nothing else)
    assert w.wall_state(plate)["fy"] == pytest.approx(target, rel=0.02)


def test_run_until_and_settle():
    w = pile(n=100)
    w.run(until=0.01)
    assert w.time == pytest.approx(0.01, abs=w.dt)
    w.set_wall_motion(0, Velocity())
    t = w.settle(ke_per_body=1e-7, max_time=2.0, check_every=2000)
    assert sum(w.kinetic_energy()) / w.n_bodies < 1e-7 and t > 0.01


def test_vtu_and_pvd_are_well_formed(tmp_path):
    w = pile(n=60)
    writer = FrameWriter(tmp_path / "frames")
    w.run(steps=300, chunk=100, callback=writer)
    pvd = ET.parse(tmp_path / "frames" / "particles.pvd").getroot()
    files = [d.get("file") for d in pvd.iter("DataSet")]
    assert len(files) == 6 and all((tmp_path / "frames" / f).exists() for f in files)
    raw = particles_vtu(w)
    head, _, data = raw.partition(b'<AppendedData encoding="raw">\n_')
    root = ET.fromstring(head.decode() + "</VTKFile>")
    arrays = {a.get("Name") or "points": int(a.get("offset")) for a in root.iter("DataArray")}
    # the radius block holds one float64 per element, behind its 8-byte length header
    off = arrays["radius"]
    n = int(np.frombuffer(data[off : off + 8], dtype=np.uint64)[0])
    radius = np.frombuffer(data[off + 8 : off + 8 + n], dtype=np.float64)
    assert np.array_equal(radius, w.elements[:, 2])


def test_bad_input_is_refused_with_a_clear_message():
    with pytest.raises(ValueError, match="give either kn"):
        ContactModel(friction=0.5)
    with pytest.raises(ValueError):
        ContactModel(kn=-1.0, ks=1.0)
    w = World(dt=1e-2)
    with pytest.raises(ValueError, match="disc 1 radius"):
        w.add_discs([0.0, 1.0], [0.0, 0.0], [0.001, -1.0], RHO)
    assert w.n_bodies == 0  # nothing half-added
    w.add_discs([0.0, 0.01], [0.0, 0.0], [0.001, 0.001], RHO)
    with pytest.raises(ValueError, match="body ids"):
        w.set_velocities([0, 5], 1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        w.set_poses([0, 1], [0.0, np.nan], 0.0, 0.0)
    assert np.array_equal(w.velocities, np.zeros((2, 2)))
    # fix and local damping also check every id before changing any body
    with pytest.raises(ValueError, match="body ids"):
        w.fix([0, 7], velocity=(1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="alpha"):
        w.set_local_damping([0, 1], 1.5)
    assert np.array_equal(w.velocities, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="no contact properties"):
        w.run(steps=1)
    w.set_contact("aggregate", "aggregate", elastic())
    with pytest.raises(ValueError, match="exceeds the critical estimate"):
        w.run(steps=1)
    with pytest.raises(ValueError, match="exactly one of"):
        w.run()
    with pytest.raises(ValueError, match="no room|placed only"):
        place_discs(np.full(500, 0.01), (0, 0.1, 0, 0.1))


def test_escaping_body_stops_the_run():
    w = World(dt=1e-5, domain=(-0.1, 0.1, -0.1, 0.1))
    w.set_contact("aggregate", "aggregate", elastic())
    w.add_discs([0.0], [0.0], [0.001], RHO)
    with pytest.raises(SimulationError, match="left the domain"):
        w.run(steps=100_000)


def test_clump_from_pebbles_gets_union_mass_properties():
    w = World(dt=1e-6, gravity=(0.0, 0.0))
    w.set_contact("aggregate", "aggregate", elastic())
    r, d = 0.001, 0.001  # two tangent pebbles: no overlap, closed-form union
    peb = np.array([[-d, 0.5, r], [d, 0.5, r]])  # off-centre input: the clump is re-centred
    b = w.add_clump(0.0, 0.0, 0.0, peb, density=RHO)
    m1 = math.pi * r * r * RHO
    assert w.masses[b] == pytest.approx(2 * m1, rel=0.005)
    assert w.inertias[b] == pytest.approx(2 * (0.5 * m1 * r * r + m1 * d * d), rel=0.01)
    assert np.allclose(w.elements[:, 1], 0.0, atol=1e-5)


def test_time_series_csv_and_hdf5(tmp_path):
    import h5py  # part of the test extra: missing, the test fails rather than skips
    from pavedem.dem import write_csv, write_hdf5

    cols = {"t": np.linspace(0, 1, 5), "f": np.arange(5.0)}
    text = write_csv(tmp_path / "s.csv", cols).read_text().splitlines()
    assert text[0] == "t,f" and len(text) == 6
    with h5py.File(write_hdf5(tmp_path / "s.h5", cols), "r") as f:
        assert np.array_equal(f["f"][:], cols["f"])
    with pytest.raises(ValueError, match="different lengths"):
        write_csv(tmp_path / "bad.csv", {"a": [1.0], "b": [1.0, 2.0]})
    assert not (tmp_path / "bad.csv").exists()


def test_clumps_from_arrays_fall_as_rigid_bodies():
    w = World(dt=2e-6)
    w.set_contact("aggregate", "aggregate", elastic(damping_n=0.3, damping_s=0.2))
    w.set_contact("aggregate", "wall", elastic(damping_n=0.3, damping_s=0.2))
    peb = np.array([[-0.002, 0.0, 0.0015], [0.002, 0.0, 0.0015], [0.0, 0.002, 0.001]])
    m, j = 0.01, 4e-8
    ids = w.add_clumps(
        x=[0.01, 0.02, 0.03],
        y=[0.01, 0.012, 0.014],
        theta=[0.0, 0.5, 1.0],
        templates=[(peb, m, j)],
        template_index=[0, 0, 0],
    )
    w.add_wall([[-1, 0], [1, 0]])
    assert list(ids) == [0, 1, 2] and len(w.elements) == 9
    w.run(steps=40000)
    assert np.all(w.positions[:, 1] < 0.01) and np.all(np.isfinite(w.positions))
    # pebbles keep their body-frame offsets (rigid)
    el = w.elements
    for b in ids:
        e = el[el[:, 3] == b]
        assert np.linalg.norm(e[0, :2] - e[1, :2]) == pytest.approx(0.004, rel=1e-9)
