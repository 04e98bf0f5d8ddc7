"""Wall kinematics: functions of time and the three motion modes (velocity, position, servo).

A function of time is a sum of terms, each with an exact value, derivative and integral in the engine:

>>> from pavedem.dem.motion import Velocity, constant, sine
>>> tamper = Velocity(vx=constant(-0.08), vy=sine(amplitude=0.004 * 2 * 3.1416 * 20, freq_hz=20.0))

advances at 0.08 m/s while oscillating vertically at 20 Hz (4 mm amplitude).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

Number = int | float


@dataclass(frozen=True)
class TimeFn:
    """A sum of terms of time t [s]; build it from :func:`constant`, :func:`sine` and :func:`piecewise_linear`."""

    terms: tuple = ()

    def __add__(self, other: TimeFn | Number) -> TimeFn:
        return TimeFn(self.terms + as_timefn(other).terms)

    __radd__ = __add__

    def spec(self) -> list:
        return [t for t in self.terms]


def constant(value: float) -> TimeFn:
    """Return the constant ``value`` as a function of time."""
    return TimeFn((("constant", [float(value)], []),))


def sine(amplitude: float, freq_hz: float, phase: float = 0.0) -> TimeFn:
    """Return ``amplitude * sin(2 pi freq_hz t + phase)`` (phase in radians) as a function of time."""
    return TimeFn((("sine", [float(amplitude), float(freq_hz), float(phase)], []),))


def piecewise_linear(times: Sequence[float], values: Sequence[float]) -> TimeFn:
    """Return the linear interpolation through ``(times[k], values[k])``, held constant outside the table."""
    return TimeFn((("piecewise", [float(t) for t in times], [float(v) for v in values]),))


def as_timefn(value: TimeFn | Number | None) -> TimeFn:
    if value is None:
        return TimeFn()
    if isinstance(value, TimeFn):
        return value
    if value == 0:
        return TimeFn()
    return constant(float(value))


@dataclass(frozen=True)
class Velocity:
    """Velocity of the wall's reference point [m/s] and angular velocity about it [rad/s], functions of time."""

    vx: TimeFn | Number = 0.0
    vy: TimeFn | Number = 0.0
    omega: TimeFn | Number = 0.0

    def spec(self):
        return "velocity", [as_timefn(self.vx).spec(), as_timefn(self.vy).spec(), as_timefn(self.omega).spec()], []


@dataclass(frozen=True)
class Position:
    """Displacement of the reference point [m] and rotation about it [rad] as functions of time (from t = 0)."""

    x: TimeFn | Number = 0.0
    y: TimeFn | Number = 0.0
    angle: TimeFn | Number = 0.0

    def spec(self):
        return "position", [as_timefn(self.x).spec(), as_timefn(self.y).spec(), as_timefn(self.angle).spec()], []


@dataclass(frozen=True)
class Servo:
    """Force control: move along the unit ``axis`` at ``gain * (target - F)`` (clipped to ``max_speed``).

    F is the force of the particles on the wall, taken against ``axis`` [N] (so a screed pushing down along
    (0, -1) feels the upward reaction as positive F). ``base_vx`` / ``base_vy`` add a prescribed velocity,
    e.g. the paving speed of a floating screed.
    """

    axis: tuple[float, float] = (0.0, -1.0)
    target: float = 0.0
    gain: float = 1e-4
    max_speed: float = 0.1
    base_vx: TimeFn | Number = 0.0
    base_vy: TimeFn | Number = 0.0

    def spec(self):
        return (
            "servo",
            [as_timefn(self.base_vx).spec(), as_timefn(self.base_vy).spec()],
            [float(self.axis[0]), float(self.axis[1]), float(self.target), float(self.gain), float(self.max_speed)],
        )


Motion = Velocity | Position | Servo
FIXED = Velocity()
