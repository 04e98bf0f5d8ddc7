"""Bodies fixed in translation touching walls, each other and free bodies, through the Python API.

A body fixed in x and y is a contact partner of infinite mass: against a free body the dashpots take the free
body's mass (as against a wall); against a wall or another fixed body there is no free mass on the spring, so the
contact carries its springs and no dashpot. Every value stays finite, and the wall work closes the energy books.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pavedem.dem import ContactModel, Velocity, World

RHO = 2650.0
KN = 1e6


def model(zeta: float = 0.3, gamma: float | None = None) -> ContactModel:
    if gamma is not None:
        return ContactModel(kn=KN, ks=0.5 * KN, gamma_n=gamma, gamma_t=gamma, friction=0.5)
    return ContactModel(kn=KN, ks=0.5 * KN, damping_n=zeta, damping_s=zeta, friction=0.5)


def world(m: ContactModel, dt: float = 1e-6, gravity=(0.0, -9.81)) -> World:
    w = World(dt=dt, gravity=gravity, track_energy=True)
    w.set_contact("aggregate", "aggregate", m)
    w.set_contact("aggregate", "wall", m)
    return w


def assert_finite(w: World) -> None:
    e = w.energy()
    assert all(math.isfinite(v) for v in e.values()), e
    assert np.isfinite(w.positions).all() and np.isfinite(w.velocities).all() and np.isfinite(w.forces).all()
    for k in range(w.n_walls):
        s = w.wall_state(k)
        assert all(math.isfinite(v) for v in s.values()), s


def restitution(zeta: float) -> float:
    return math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))


@pytest.mark.parametrize(
    ("rotation", "gamma"),
    [(True, None), (False, None), (True, 500.0), (False, 500.0)],
    ids=["xyr", "xy", "xyr-lammps", "xy-lammps"],
)
def test_fixed_disc_pressed_by_a_moving_wall(rotation, gamma):
    """F = k d with d = d0 + v t (no dashpot without a free mass), wall work = 0.5 k (d^2 - d0^2), no NaN."""
    r, d0, v = 0.01, 1e-4, 0.01
    w = world(model(0.3, gamma))
    ids = w.add_discs([0.0], [r - d0], [r], RHO)
    w.fix(ids, rotation=rotation)
    w.add_wall([[-0.1, 0.0], [0.1, 0.0]], motion=Velocity(0.0, v))
    w.prepare()
    e0 = w.energy()["elastic"]
    w.run(steps=2000)
    assert_finite(w)
    d = d0 + v * w.time
    s = w.wall_state(0)
    assert r - (w.positions[0, 1] - s["dy"]) == pytest.approx(d, rel=1e-9)
    assert -s["fy"] == pytest.approx(KN * d, rel=1e-9)
    assert s["fx"] == pytest.approx(0.0, abs=1e-9)
    e = w.energy()
    spring = 0.5 * KN * (d * d - d0 * d0)
    assert e["elastic"] - e0 == pytest.approx(spring, rel=1e-6)
    assert e["wall_work"] == pytest.approx(spring, rel=1e-6)
    assert e["dissipated_dashpot"] == 0.0
    # the disc itself does not move
    np.testing.assert_array_equal(w.positions[0], [0.0, r - d0])
    np.testing.assert_array_equal(w.velocities[0], [0.0, 0.0])
    assert w.angular_velocities[0] == 0.0


def test_fixed_clump_on_a_wall():
    w = world(model(0.2))
    r = 0.005
    c = w.add_clump(0.0, r - 1e-4, 0.0, [[-0.004, 0.0, r], [0.004, 0.0, r]], mass=0.3, inertia=1e-5)
    w.fix([c])
    w.add_wall([[-0.1, 0.0], [0.1, 0.0]])
    w.run(steps=500)
    assert_finite(w)
    assert -w.wall_state(0)["fy"] == pytest.approx(2 * KN * 1e-4, rel=1e-9)
    assert w.forces[0, 1] == pytest.approx(2 * KN * 1e-4 - 0.3 * 9.81, rel=1e-9)
    # free to spin, fixed in translation: still finite
    w.fix([c], rotation=False)
    w.run(steps=500)
    assert_finite(w)


@pytest.mark.parametrize("gamma", [None, 300.0], ids=["critical", "lammps"])
def test_two_fixed_discs_carry_the_spring_force(gamma):
    r, d = 0.01, 2e-4
    w = world(model(0.4, gamma), gravity=(0.0, 0.0))
    ids = w.add_discs([0.0, 2 * r - d], [0.0, 0.0], [r, r], RHO)
    w.fix([ids[0]])
    w.fix([ids[1]], rotation=False)
    w.run(steps=300)
    assert_finite(w)
    f = w.forces
    assert f[1, 0] == pytest.approx(KN * d, rel=1e-9)
    assert f[0, 0] == -f[1, 0]
    e = w.energy()
    assert e["elastic"] == pytest.approx(0.5 * KN * d * d, rel=1e-9)
    assert e["dissipated_dashpot"] == 0.0


@pytest.mark.parametrize("zeta", [0.05, 0.2, 0.5])
def test_free_disc_bounces_off_a_fixed_disc(zeta):
    """The fixed disc is a partner of infinite mass: e = exp(-pi zeta / sqrt(1 - zeta^2)) with the free mass."""
    r, v0 = 0.005, 0.5
    m = math.pi * r * r * RHO
    tc = math.pi / math.sqrt(KN / m)
    w = world(model(zeta), dt=tc / 1000, gravity=(0.0, 0.0))
    ids = w.add_discs([0.0, 0.0], [0.0, 2 * r + 1e-4], [r, r], RHO)
    w.fix([ids[0]])
    w.set_velocities([ids[1]], 0.0, -v0, 0.0)
    w.run(steps=4000)
    assert_finite(w)
    e = w.velocities[1, 1] / v0
    assert e == pytest.approx(restitution(zeta), rel=0.01)
    assert w.energy()["dissipated_dashpot"] == pytest.approx(0.5 * m * v0**2 * (1 - e**2), rel=5e-3)
    np.testing.assert_array_equal(w.positions[0], [0.0, 0.0])


def test_disc_fixed_in_x_only_bounces_with_its_own_mass():
    zeta, r, v0 = 0.2, 0.005, 0.5
    m = math.pi * r * r * RHO
    tc = math.pi / math.sqrt(KN / m)
    w = world(model(zeta), dt=tc / 1000, gravity=(0.0, 0.0))
    ids = w.add_discs([0.0], [r + 1e-4], [r], RHO)
    w.fix(ids, y=False, rotation=False)
    w.set_velocities(ids, 0.0, -v0, 0.0)
    w.add_wall([[-1.0, 0.0], [1.0, 0.0]])
    w.run(steps=4000)
    assert_finite(w)
    assert w.velocities[0, 1] / v0 == pytest.approx(restitution(zeta), rel=0.01)
    assert w.positions[0, 0] == 0.0


def test_fixed_disc_at_a_prescribed_velocity_pushes_a_free_one():
    r = 0.005
    w = world(model(0.3), gravity=(0.0, 0.0))
    ids = w.add_discs([0.0, 2 * r + 1e-5], [0.0, 0.0], [r, r], RHO)
    w.fix([ids[0]], velocity=(0.2, 0.0, 0.0))
    w.run(steps=20_000)
    assert_finite(w)
    assert w.velocities[0, 0] == 0.2
    assert w.velocities[1, 0] > 0.2


def test_fixed_bodies_survive_a_snapshot_round_trip():
    r, d0, v = 0.01, 1e-4, 0.01
    w = world(model(0.3))
    ids = w.add_discs([0.0, 2 * r - 1e-4], [r - d0, r - d0], [r, r], RHO)
    w.fix(ids)
    w.add_wall([[-0.1, 0.0], [0.1, 0.0]], motion=Velocity(0.0, v))
    w.run(steps=500)
    copy = World.from_snapshot(w.snapshot())
    for x in (w, copy):
        x.run(steps=500)
        assert_finite(x)
    np.testing.assert_array_equal(copy.forces, w.forces)
    assert copy.energy() == w.energy()
