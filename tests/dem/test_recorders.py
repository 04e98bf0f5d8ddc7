"""Engine recorders through the Python API: independent of chunking, correct for walls added after a pour,
part of the snapshot, an energy series that balances, and old snapshots that still load."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pavedem.dem import ContactModel, Velocity, World, sine

RHO = 2650.0
DATA = Path(__file__).parent / "data"
LAW = ContactModel(kn=1e5, ks=5e4, damping_n=0.3, damping_s=0.2, friction=0.5, rolling_friction=0.2)


def pour(n: int = 48, track: bool = True, **kw) -> World:
    """Discs falling into a box whose floor shakes sideways (resorted often, so storage order != ids)."""
    w = World(dt=2e-6, threads=1, track_energy=track, sort_every=97, **kw)
    w.set_contact("aggregate", "aggregate", LAW)
    w.set_contact("aggregate", "wall", LAW)
    k = np.arange(n)
    rng = np.random.default_rng(7)
    ids = w.add_discs(0.004 + (k % 8) * 0.0065, 0.004 + (k // 8) * 0.0062, rng.uniform(0.0015, 0.0025, n), RHO)
    w.set_velocities(ids, rng.uniform(-0.15, 0.15, n), rng.uniform(-0.2, 0.0, n), rng.uniform(-10, 10, n))
    w.add_wall([[0, 0.2], [0, 0], [0.055, 0], [0.055, 0.2]], motion=Velocity(vx=sine(0.03, 40.0)))
    return w


def add_tamper(w: World, y: float, speed: float) -> int:
    return w.add_wall([[0.05, y], [0.005, y]], motion=Velocity(vy=-speed), pivot=(0.0275, y))


def add_all(w: World, every: int) -> list[int]:
    return [
        w.add_recorder("walls", every),
        w.add_recorder("energy", every),
        w.add_recorder("contacts", every),
        w.add_recorder("bodies", every),
        w.add_recorder("bodies", 3 * every, ids=[5, 2, 17]),
    ]


def test_series_are_the_same_for_any_chunking():
    series = []
    for chunk in (1, 7, 1000):
        w = pour()
        rids = add_all(w, 50)
        w.run(steps=1400, chunk=chunk)
        series.append(([w.recorder(r) for r in rids], w.positions.copy()))
    (ref, pos) = series[0]
    for recs, p in series[1:]:
        assert np.array_equal(p, pos)
        for a, b in zip(ref, recs, strict=True):
            assert a.keys() == b.keys()
            for name in a:
                assert np.array_equal(a[name], b[name], equal_nan=True), name
    walls, energy, contacts, bodies, some = ref
    assert list(energy["step"]) == list(range(50, 1401, 50))
    assert energy["step"].dtype == np.int64 and bodies["body"].dtype == np.int64
    assert set(walls) == {
        "t",
        "step",
        "wall",
        "fx",
        "fy",
        "moment",
        "power",
        "work",
        "x",
        "y",
        "dx",
        "dy",
        "angle",
        "vx",
        "vy",
        "omega",
    }
    assert len(bodies["step"]) == 28 * 48 and list(some["body"][-3:]) == [5, 2, 17]
    assert contacts["particle_contacts"].dtype == np.int64  # values: test_energy_series_balance_closes
    # the rows of the last record are the current state, by body id
    last = bodies["step"] == 1400
    w = pour()
    w.run(steps=1400)
    assert np.array_equal(np.c_[bodies["x"][last], bodies["y"][last]], w.positions)
    assert np.array_equal(bodies["body"][last], np.arange(48))


def test_wall_added_after_a_pour_has_a_correct_history():
    w = pour(record_walls_every=10)
    rid = w.add_recorder("walls", every=1)
    w.run(steps=3000, chunk=700)
    added = w.step
    top = float(np.max(w.elements[:, 1] + w.elements[:, 2]))
    y0, speed = top + 5e-4, 0.3
    tool = add_tamper(w, y0, speed)
    w.run(steps=6000, chunk=1300)
    s = w.wall_series(rid, tool)
    assert s["step"][0] == added + 1 and len(s["step"]) == 6000
    assert np.all(np.diff(s["step"]) == 1) and np.all(s["wall"] == tool)
    assert s["fy"].max() > 0, "the tamper never touched the bed"
    # work is the integral of power (constant speed, trapezoid from rest and out of contact)
    integral = np.sum(0.5 * (np.r_[0.0, s["power"][:-1]] + s["power"])) * w.dt
    assert s["work"][-1] > 0 and integral == pytest.approx(s["work"][-1], rel=1e-6)
    assert np.allclose(s["y"], y0 - speed * (s["step"] - added) * w.dt, atol=1e-12, rtol=0)
    assert s["work"][-1] == w.wall_state(tool)["work"]
    floor = w.wall_series(rid, 0)
    assert len(floor["step"]) == 9000 and floor["work"][-1] == w.wall_state(0)["work"]
    # wall_history: (R, W) with NaN before the tamper existed, its rows equal to the recorder's
    h = w.wall_history()
    assert h["t"].shape == (900, 2) and np.all(np.diff(h["t"][:, 0]) > 0)
    before = h["t"][:, 1] <= added * w.dt + 1e-12
    assert np.all(np.isnan(h["work"][before, 1])) and np.all(np.isfinite(h["work"][~before, 1]))
    every10 = s["step"] % 10 == 0
    assert np.array_equal(h["work"][~before, 1], s["work"][every10])
    assert np.array_equal(h["fx"][:, 0], floor["fx"][floor["step"] % 10 == 0])
    assert len(w.recorders()) == 2 and sorted(k for _, k, _ in w.recorders()) == ["walls", "walls"]
    w.clear_wall_history()
    assert w.wall_history()["t"].shape == (0, 2)
    # removing the record_walls_every recorder turns that setting off for good
    legacy = [r for r, _, _ in w.recorders() if r != rid][0]
    w.remove_recorder(legacy)
    w.configure(dt=w.dt)
    assert w.recorders() == [(rid, "walls", 1)] and w.wall_history()["t"].shape == (0, 2)


def test_snapshot_round_trip_continues_bitwise_with_recorders(tmp_path):
    a = pour()
    rids = add_all(a, 40)
    a.run(steps=1200)
    path = a.save(tmp_path / "s.snap")
    a.run(steps=800)
    add_tamper(a, 0.045, 0.3)
    a.run(steps=400)
    b = World.load(path)
    assert b.recorders() == [(r, k, e) for r, k, e in a.recorders()]
    b.run(steps=800, chunk=333)
    add_tamper(b, 0.045, 0.3)
    b.run(steps=400)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
    for r in rids:
        ra, rb = a.recorder(r), b.recorder(r)
        assert all(np.array_equal(ra[k], rb[k], equal_nan=True) for k in ra), r


def test_energy_series_balance_closes():
    w = pour()
    w.set_local_damping([3, 9], 0.2)
    rid = w.add_recorder("energy", every=500)
    cid = w.add_recorder("contacts", every=500)
    w.prepare()
    e0 = w.energy()["mechanical"]
    w.run(steps=20000)
    add_tamper(w, 0.04, 0.1)
    w.run(steps=30000)
    e = w.recorder(rid)
    mech = e["kinetic_translational"] + e["kinetic_rotational"] + e["potential"] + e["elastic"]
    diss = e["dissipated_dashpot"] + e["dissipated_friction"] + e["dissipated_rolling"] + e["dissipated_local_damping"]
    assert e["wall_work"][-1] > 0 and diss[-1] > 0 and e["dissipated_local_damping"][-1] > 0
    assert np.max(np.abs(e["wall_work"] - (mech - e0) - diss)) < 0.01 * diss[-1]
    c = w.recorder(cid)
    assert c["particle_contacts"][-1] > 40 and c["wall_contacts"][-1] > 8
    assert (c["particle_contacts"][-1], c["wall_contacts"][-1]) == w.contact_counts()
    assert c["coordination"][-1] == w.coordination_number()


def test_recorder_bad_arguments_are_refused():
    w = pour(n=16, track=False)
    with pytest.raises(ValueError, match="kind"):
        w.add_recorder("wall", 10)
    for every in (0, -5, 2.5, True, "10"):
        with pytest.raises(ValueError, match="every"):
            w.add_recorder("energy", every)
    with pytest.raises(ValueError, match="body id"):
        w.add_recorder("bodies", 10, ids=[3, 16])
    with pytest.raises(ValueError, match="body id"):
        w.add_recorder("bodies", 10, ids=[-1])
    with pytest.raises(ValueError, match="bodies recorder"):
        w.add_recorder("walls", 10, ids=[1])
    with pytest.raises(ValueError, match="recorder"):
        w.recorder(7)
    rid = w.add_recorder("energy", 5)
    with pytest.raises(ValueError, match="walls recorder"):
        w.wall_series(rid, 0)
    w.run(steps=20)
    assert np.all(np.isnan(w.recorder(rid)["dissipated_dashpot"]))  # track_energy off: unknown, not zero
    w.clear_recorder(rid)
    assert len(w.recorder(rid)["t"]) == 0
    w.run(steps=5)
    assert list(w.recorder(rid)["step"]) == [25]
    w.remove_recorder(rid)
    assert w.recorders() == []


def test_version_2_snapshot_loads_and_continues():
    """A snapshot written before recorders existed (format version 2, record_walls_every = 50 after 1200 steps)
    loads, continues as the old engine did, and keeps its wall history."""
    w = World.load(DATA / "snapshot_v2.snap")
    assert w.step == 1200 and w.wall_history()["t"].shape == (24, 1)
    w.run(steps=800)
    expected = np.load(DATA / "snapshot_v2_after800.npy")
    assert np.array_equal(np.c_[w.positions, w.angles, w.velocities, w.angular_velocities], expected)
    h = w.wall_history()
    assert h["t"].shape == (40, 1) and np.all(np.diff(h["t"][:, 0]) > 0)
