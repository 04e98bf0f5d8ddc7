"""Wall motions as scenario data: TOML tables that become :mod:`pavedem.dem.motion` objects.

A function of time is a number (a constant), a table with one of ``constant``, ``sine`` (``amplitude``,
``freq_hz``, ``phase``) or ``piecewise`` (``times``, ``values``), or a list of such terms, which are summed::

    motion = { kind = "velocity", vx = -0.083, vy = { sine = { amplitude = 0.25, freq_hz = 20 } } }
    motion = { kind = "servo", axis = [0, -1], target = 500.0, gain = 1e-4, max_speed = 0.1, base_vx = -0.083 }
"""

from __future__ import annotations

import itertools
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from pavedem.dem.motion import Position, Servo, TimeFn, Velocity, constant, piecewise_linear, sine


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SineTerm(_Strict):
    amplitude: float = Field(description="amplitude (unit of the quantity)")
    freq_hz: float = Field(gt=0, description="frequency [Hz]")
    phase: float = Field(0.0, description="phase [rad]")


class PiecewiseTerm(_Strict):
    times: list[float] = Field(min_length=1, description="times [s], increasing")
    values: list[float] = Field(min_length=1)

    @model_validator(mode="after")
    def _same_length(self) -> PiecewiseTerm:
        if len(self.times) != len(self.values):
            raise ValueError(
                f"times has {len(self.times)} entries and values {len(self.values)}: give one value per time"
            )
        if any(b <= a for a, b in itertools.pairwise(self.times)):
            raise ValueError("times must increase strictly")
        return self


class Term(_Strict):
    """One term: exactly one of ``constant``, ``sine``, ``piecewise``."""

    constant: float | None = None
    sine: SineTerm | None = None
    piecewise: PiecewiseTerm | None = None

    @model_validator(mode="after")
    def _exactly_one(self) -> Term:
        given = [k for k in ("constant", "sine", "piecewise") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of constant, sine, piecewise")
        return self

    def timefn(self) -> TimeFn:
        if self.constant is not None:
            return constant(self.constant)
        if self.sine is not None:
            return sine(self.sine.amplitude, self.sine.freq_hz, self.sine.phase)
        assert self.piecewise is not None
        return piecewise_linear(self.piecewise.times, self.piecewise.values)


FnSpec = float | Term | list[Term]


def to_timefn(spec: FnSpec) -> TimeFn | float:
    if isinstance(spec, (int, float)):
        return float(spec)
    if isinstance(spec, Term):
        return spec.timefn()
    total = TimeFn()
    for term in spec:
        total = total + term.timefn()
    return total


class VelocitySpec(_Strict):
    """Prescribed velocity of the wall's reference point [m/s] and angular velocity [rad/s]."""

    kind: Literal["velocity"] = "velocity"
    vx: FnSpec = 0.0
    vy: FnSpec = 0.0
    omega: FnSpec = 0.0

    def motion(self) -> Velocity:
        return Velocity(to_timefn(self.vx), to_timefn(self.vy), to_timefn(self.omega))


class PositionSpec(_Strict):
    """Prescribed displacement [m] and rotation [rad] from t = 0."""

    kind: Literal["position"] = "position"
    x: FnSpec = 0.0
    y: FnSpec = 0.0
    angle: FnSpec = 0.0

    def motion(self) -> Position:
        return Position(to_timefn(self.x), to_timefn(self.y), to_timefn(self.angle))


class ServoSpec(_Strict):
    """Force control along ``axis``: speed = gain x (target - F), clipped; ``base_vx``/``base_vy`` superposed."""

    kind: Literal["servo"] = "servo"
    axis: tuple[float, float] = (0.0, -1.0)
    target: float = Field(0.0, description="target force [N]")
    gain: float = Field(1e-4, gt=0, description="speed per unit force error [m/(N s)]")
    max_speed: float = Field(0.1, gt=0, description="speed limit [m/s]")
    base_vx: FnSpec = 0.0
    base_vy: FnSpec = 0.0

    def motion(self) -> Servo:
        return Servo(
            self.axis, self.target, self.gain, self.max_speed, to_timefn(self.base_vx), to_timefn(self.base_vy)
        )


MotionSpec = Annotated[VelocitySpec | PositionSpec | ServoSpec, Field(discriminator="kind")]
