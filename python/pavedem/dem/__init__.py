"""pavedem.dem: the 2D DEM engine (Rust core ``pavedem._core``) driven from Python.

>>> from pavedem.dem import World, ContactModel
>>> w = World(dt=1e-5)
>>> w.set_contact("aggregate", "aggregate", ContactModel(kn=1e6, ks=5e5, damping_n=0.2, friction=0.5))
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pavedem._lazy import attach

if TYPE_CHECKING:  # the lazy names for type checkers (``X as X`` marks a re-export)
    from pavedem.dem.contact import ContactModel as ContactModel
    from pavedem.dem.motion import Position as Position
    from pavedem.dem.motion import Servo as Servo
    from pavedem.dem.motion import TimeFn as TimeFn
    from pavedem.dem.motion import Velocity as Velocity
    from pavedem.dem.motion import constant as constant
    from pavedem.dem.motion import piecewise_linear as piecewise_linear
    from pavedem.dem.motion import sine as sine
    from pavedem.dem.output import FrameWriter as FrameWriter
    from pavedem.dem.output import write_csv as write_csv
    from pavedem.dem.output import write_hdf5 as write_hdf5
    from pavedem.dem.world import SimulationError as SimulationError
    from pavedem.dem.world import SnapshotError as SnapshotError
    from pavedem.dem.world import World as World
    from pavedem.dem.world import place_discs as place_discs

#: Public name -> the submodule that defines it (imported on first use).
_API = {
    "ContactModel": "contact",
    "Position": "motion",
    "Servo": "motion",
    "TimeFn": "motion",
    "Velocity": "motion",
    "constant": "motion",
    "piecewise_linear": "motion",
    "sine": "motion",
    "FrameWriter": "output",
    "write_csv": "output",
    "write_hdf5": "output",
    "SimulationError": "world",
    "SnapshotError": "world",
    "World": "world",
    "place_discs": "world",
}

__all__ = sorted(_API)


__getattr__, __dir__ = attach(__name__, _API, __all__)
