"""Plug-in registry of scenario building blocks: geometry, stages and analyses.

A scenario file lists geometry items, stages and analyses by ``kind``. Each kind is a pydantic model (its
fields are the TOML keys, validated before anything runs) with one method that does the work:

* :class:`GeometrySpec` ``.build(ctx)`` adds walls through the run context;
* :class:`StageSpec` ``.run(ctx)`` advances the world and returns the stage's figures;
* :class:`AnalysisSpec` ``.analyse(ctx)`` turns the final state and the recorded series into figures.

All three may override ``check(scenario)`` to return :class:`Problem` items found by looking at the whole
scenario (for example walls closer than the largest particle), so that every error is reported before the
simulation starts. New kinds are added with the :func:`register` decorator::

    @register
    class Lift(StageSpec):
        kind: Literal["lift"] = "lift"
        lift_speed: float = Field(0.05, gt=0, description="wall speed [m/s]")

        def run(self, ctx) -> dict: ...
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from pydantic import BaseModel, ConfigDict

if TYPE_CHECKING:  # pragma: no cover
    from pavedem.scenarios.context import RunContext
    from pavedem.scenarios.schema import Scenario

__all__ = ["AnalysisSpec", "GeometrySpec", "Problem", "StageSpec", "register", "registry"]


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a scenario: the key (relative to the item that found it), its value, what was expected."""

    key: str
    value: Any
    expected: str


class Spec(BaseModel):
    """Base of every registered kind: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid")
    family: ClassVar[str] = ""
    kind: str

    def check(self, scenario: Scenario) -> list[Problem]:
        """Problems visible only in the context of the whole scenario (none by default)."""
        return []


class GeometrySpec(Spec):
    """A piece of geometry: walls (fixed or moving) added before the first stage."""

    family: ClassVar[str] = "geometry"

    def build(self, ctx: RunContext) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


class StageSpec(Spec):
    """One stage of the run (fill, settle, move a wall, ...); ``name`` labels its figures and snapshot."""

    family: ClassVar[str] = "stages"
    name: str | None = None

    def label(self, index: int) -> str:
        return self.name or f"{index}-{self.kind}"

    def run(self, ctx: RunContext) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError


class AnalysisSpec(Spec):
    """An evaluation of the finished run (figures and PNGs)."""

    family: ClassVar[str] = "analyses"

    def analyse(self, ctx: RunContext) -> dict[str, Any]:  # pragma: no cover - abstract
        raise NotImplementedError


_REGISTRY: dict[str, dict[str, type[Spec]]] = {"geometry": {}, "stages": {}, "analyses": {}}


def register(cls: type[Spec]) -> type[Spec]:
    """Class decorator: make ``cls`` available under its ``kind`` in scenario files."""
    kind = cls.model_fields["kind"].default
    if not isinstance(kind, str) or not kind:
        raise TypeError(f"{cls.__name__}: give the kind a string default, e.g. kind: Literal['x'] = 'x'")
    family = cls.family
    if family not in _REGISTRY:
        raise TypeError(f"{cls.__name__}: derive from GeometrySpec, StageSpec or AnalysisSpec")
    known = _REGISTRY[family].get(kind)
    if known is not None and known.__qualname__ != cls.__qualname__:
        raise TypeError(f"{family} kind {kind!r} is registered twice ({known.__name__}, {cls.__name__})")
    _REGISTRY[family][kind] = cls
    return cls


def registry(family: str) -> dict[str, type[Spec]]:
    """The registered kinds of one family (``geometry``, ``stages``, ``analyses``), loading the plug-ins first."""
    from pavedem.scenarios import load_plugins

    load_plugins()
    return dict(_REGISTRY[family])
