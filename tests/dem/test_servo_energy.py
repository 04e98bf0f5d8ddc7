"""Energy bookkeeping of a force-controlled (servo) wall: a plate pressing a row of discs onto a floor does work
equal to what the discs and their contacts take (kinetic + potential + elastic + dissipated), at every record,
as tightly as a plate at a prescribed velocity, also when a stiff servo's velocity alternates every step."""

from __future__ import annotations

import numpy as np
import pytest
from pavedem.dem import ContactModel, Servo, Velocity, World

R = 0.004
TARGET = 300.0  # N per metre of width


def press(motion, steps: int = 20000, n: int = 4) -> dict:
    """Discs of radius R settled on a fixed floor (1 mm apart), then a plate across them touching their tops."""
    w = World(dt=1.0, threads=1, track_energy=True)
    model = ContactModel(kn=1.1e7, ks=5.5e6, damping_n=0.2, damping_s=0.2, friction=0.5)
    w.set_contact("aggregate", "aggregate", model)
    w.set_contact("aggregate", "wall", model)
    pitch = 2 * R + 0.001
    w.add_discs(R + pitch * np.arange(n), np.full(n, R), np.full(n, R), 2650.0)
    length = pitch * n
    w.add_wall([[-0.01, 0.0], [length + 0.01, 0.0]])
    w.configure(dt=0.2 * w.critical_dt())
    w.settle(ke_per_body=1e-12, max_time=1.0, check_every=200)
    top = float(np.max(w.elements[:, 1] + w.elements[:, 2]))
    plate = w.add_wall([[-0.01, top], [length + 0.01, top]], motion=motion)
    w.prepare()
    e0 = w.energy()
    walls = w.add_recorder("walls", every=1)
    energy = w.add_recorder("energy", every=10)
    w.run(steps=steps)
    e = w.recorder(energy)
    terms = (
        "kinetic_translational",
        "kinetic_rotational",
        "potential",
        "elastic",
        "dissipated_dashpot",
        "dissipated_friction",
        "dissipated_rolling",
        "dissipated_local_damping",
    )
    s = w.wall_series(walls, plate)
    half = s["vy"][steps // 2 :]
    return {
        "work": e["wall_work"] - e0["wall_work"],
        "taken": sum(e[k] - e0[k] for k in terms),
        "sign_changes": float(np.mean(half[1:] * half[:-1] < 0)),
        "mean_fy": float(np.mean(s["fy"][steps // 2 :])),
    }


def servo(gain: float) -> Servo:
    return Servo(axis=(0.0, -1.0), target=TARGET, gain=gain, max_speed=0.02)


@pytest.mark.parametrize(
    "name, motion, steps",
    [
        ("velocity", Velocity(vy=-0.001), 10000),
        ("servo, smooth", servo(1e-4), 20000),
        ("servo, alternating", servo(1e-3), 20000),
    ],
)
def test_plate_work_equals_the_energy_the_discs_take_at_every_record(name, motion, steps):
    r = press(motion, steps)
    work, taken = r["work"], r["taken"]
    assert work[-1] > 0
    # at every record (every 10 steps) the books close to 5e-4 of the work done so far
    late = work > 0.05 * work[-1]
    err = np.abs(work[late] - taken[late]) / work[late]
    assert err.max() < 5e-4, f"{name}: worst balance error {err.max():.2e} (final {err[-1]:.2e})"
    if name == "servo, smooth":
        assert r["mean_fy"] == pytest.approx(TARGET, rel=0.01)
    if name == "servo, alternating":
        # a stiff servo: its velocity changes sign nearly every step while the discs carry the target on average
        assert r["sign_changes"] > 0.9 and r["mean_fy"] == pytest.approx(TARGET, rel=0.2)
