"""The engine never panics across the boundary: faults become SimulationError naming step, body and cause, bad
arguments ValueError, and absurd ones are refused before they can hang."""

from __future__ import annotations

import numpy as np
import pytest
from pavedem.dem import ContactModel, SimulationError, SnapshotError, Velocity, World

RHO = 2650.0
LAW = ContactModel(kn=1e6, ks=5e5, damping_n=0.2, damping_s=0.1, friction=0.5)


def floor_and_discs(**kw) -> World:
    w = World(dt=1e-5, threads=1, **kw)
    w.set_contact("aggregate", "aggregate", LAW)
    w.set_contact("aggregate", "wall", LAW)
    w.add_wall([[-1, 0], [1, 0]])
    w.add_discs([0.0, 0.01], [0.0021, 0.01], [0.002, 0.001], RHO)
    return w


def test_simulation_error_is_an_ordinary_exception():
    assert issubclass(SimulationError, Exception) and issubclass(SnapshotError, ValueError)


@pytest.mark.parametrize("far", [1e6, 1e300, -1e300])
def test_a_body_far_outside_the_grid_runs_or_is_stopped_by_the_domain(far):
    w = floor_and_discs()
    w.set_poses([1], far, far, 0.0)
    w.run(steps=20)
    assert w.positions[1, 0] == far and 0 < w.positions[0, 1] < 0.003
    w = floor_and_discs(domain=(-1, 1, -1, 1))
    w.set_poses([1], far, 0.5, 0.0)
    with pytest.raises(SimulationError, match=r"step 1: body 1 left the domain"):
        w.run(steps=20)


def test_runaway_velocity_and_tunnelling_are_caught_without_a_domain():
    # 1.5 mm per step against a 1 mm radius towards the floor: it would pass through unnoticed
    w = floor_and_discs()
    w.set_velocities([1], 0.0, -150.0, 0.0)
    with pytest.raises(SimulationError, match=r"step 1: body 1 moved 1\.500e-3 m in one step.*tunnelling.*reduce dt"):
        w.run(steps=100)
    assert w.step == 0 or w.step == 1
    for v in (1e12, 1e200):
        w = floor_and_discs()
        w.set_velocities([1], v, 0.0, 0.0)
        with pytest.raises(SimulationError, match="body 1 moved"):
            w.run(steps=10)
    # a wall driven through the bed within one step
    w = floor_and_discs()
    w.add_wall([[-1, 0.5], [1, 0.5]], motion=Velocity(vy=-500.0))
    with pytest.raises(SimulationError, match="wall 1 moved"):
        w.run(steps=10)
    # a hard but ordinary impact runs on
    w = floor_and_discs()
    w.set_velocities([1], 0.0, -2.0, 0.0)
    w.run(steps=200)


def test_absurd_arguments_are_refused_not_hung():
    for threads in (10**6, 2**40, -1, 2.5):
        with pytest.raises(ValueError, match="threads"):
            World(dt=1e-5, threads=threads)
    w = floor_and_discs()
    with pytest.raises(ValueError, match="threads"):
        w.configure(threads=10**6)
    for steps in (2**64, 2**53 + 1, -1, 2.5, float("nan"), "10"):
        with pytest.raises(ValueError, match="steps"):
            w.run(steps=steps)
    for until in (float("inf"), float("nan"), 1e300):
        with pytest.raises(ValueError, match="until"):
            w.run(until=until)
    with pytest.raises(ValueError, match="chunk"):
        w.run(steps=10, chunk=0)
    for every in (2**60, -3):
        with pytest.raises(ValueError, match="every"):
            w.add_recorder("walls", every)
        with pytest.raises(ValueError, match="record_walls_every"):
            w.configure(record_walls_every=every)
    with pytest.raises(ValueError, match="check_every"):
        w.settle(check_every=0)
    assert w.step == 0
    w.run(steps=10)
    assert w.step == 10


def fnv1a(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def test_snapshots_with_valid_checksums_but_damaged_content_never_panic():
    """Random byte changes with the checksum recomputed (what a buggy writer could produce): loading refuses
    them with SnapshotError or loads a world whose run ends normally or in SimulationError/ValueError."""
    w = floor_and_discs(track_energy=True)
    w.add_recorder("bodies", 3)
    w.run(steps=30)
    good = w.snapshot()
    rng = np.random.default_rng(1)
    outcomes = {"refused": 0, "ran": 0, "stopped": 0}
    for _ in range(120):
        bad = bytearray(good)
        for k in rng.integers(12, len(good) - 8, size=rng.integers(1, 4)):
            bad[k] = int(rng.integers(0, 256))
        bad[-8:] = fnv1a(bytes(bad[:-8])).to_bytes(8, "little")
        try:
            x = World.from_snapshot(bytes(bad))
        except SnapshotError:
            outcomes["refused"] += 1
            continue
        try:
            x.run(steps=5)
            x.recorder(0) if x.recorders() else None
            outcomes["ran"] += 1
        except (SimulationError, ValueError) as exc:  # the binding turns a panic into "internal engine error"
            assert "internal engine error" not in str(exc), str(exc)
            outcomes["stopped"] += 1
    assert outcomes["refused"] > 0 and sum(outcomes.values()) == 120
