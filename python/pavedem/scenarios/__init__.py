"""pavedem.scenarios: experiments stored as data.

A scenario file (TOML) names the materials and contact laws, the particles (discs, or clumps drawn from the
aggregate database for a gradation), the geometry, a list of stages, the recorders, the outputs and a seed.
:func:`load_scenario` validates all of it before anything runs; :func:`run` executes it and writes a run
record (manifest, series, ParaView frames, snapshots, figures); :func:`sweep` runs a grid of them on Dask and
:func:`run_many` a few side by side.

>>> from pavedem.scenarios import load_scenario, run
>>> scenario = load_scenario("scenarios/pour-discs.toml", overrides=["stages[0].count=40"])
>>> record = run(scenario, out="runs", progress=False)  # runs/pour-discs-<time>-<hash>/
>>> record.figures["bodies"], 0.5 < record.figures["solid_fraction"] < 0.9
(40, True)

New geometry, stages and analyses are plug-ins: see :mod:`pavedem.scenarios.registry`.
"""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path
from typing import TYPE_CHECKING

from pavedem._lazy import attach

#: Modules whose import registers scenario kinds (the general ones first).
PLUGINS = ("pavedem.scenarios.builtin", "pavedem.scenarios.repose", "pavedem.scenarios.paving")

if TYPE_CHECKING:  # the lazy names for type checkers (``X as X`` marks a re-export)
    from pavedem.scenarios.context import RunContext as RunContext
    from pavedem.scenarios.gradation import Gradation as Gradation
    from pavedem.scenarios.parallel import run_many as run_many
    from pavedem.scenarios.registry import register as register
    from pavedem.scenarios.runner import RunRecord as RunRecord
    from pavedem.scenarios.runner import resume_scenario as resume_scenario
    from pavedem.scenarios.runner import run_scenario as run_scenario
    from pavedem.scenarios.schema import Scenario as Scenario
    from pavedem.scenarios.schema import ScenarioError as ScenarioError
    from pavedem.scenarios.schema import load_scenario as load_scenario
    from pavedem.scenarios.schema import scenario_from_dict as scenario_from_dict
    from pavedem.scenarios.sweeps import SweepRecord as SweepRecord
    from pavedem.scenarios.sweeps import sweep as sweep

#: Public name -> the submodule that defines it (imported on first use).
_API = {
    "Scenario": "schema",
    "ScenarioError": "schema",
    "load_scenario": "schema",
    "scenario_from_dict": "schema",
    "RunRecord": "runner",
    "run_scenario": "runner",
    "resume_scenario": "runner",
    "RunContext": "context",
    "register": "registry",
    "run_many": "parallel",
    "sweep": "sweeps",
    "SweepRecord": "sweeps",
    "Gradation": "gradation",
}

__all__ = sorted([*_API, "run", "load_plugins", "shipped", "LIBRARY"])

#: The scenario files shipped with pavedem (``scenarios/`` in the repository links here).
LIBRARY = Path(__file__).resolve().parent / "library"


def shipped(name: str) -> Path:
    """Path of a shipped scenario file by name (``"pour-discs"`` or ``"pour-discs.toml"``)."""
    path = LIBRARY / (name if name.endswith(".toml") else f"{name}.toml")
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in LIBRARY.glob("*.toml")))
        raise FileNotFoundError(f"no shipped scenario {name!r}; shipped: {known}")
    return path


_loaded = False


def load_plugins() -> None:
    """Import the modules that register scenario kinds (once)."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for name in PLUGINS:
        if importlib.util.find_spec(name) is not None:
            importlib.import_module(name)


def run(scenario, out="runs", **kwargs):
    """Run a scenario and write its run record; see :func:`pavedem.scenarios.runner.run_scenario`."""
    from pavedem.scenarios.runner import run_scenario

    return run_scenario(scenario, out, **kwargs)


__getattr__, __dir__ = attach(__name__, _API, __all__)
