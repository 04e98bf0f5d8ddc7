"""pavedem.dem: the 2D DEM engine (Rust core ``pavedem._core``) driven from Python.

>>> from pavedem.dem import World, ContactModel
>>> w = World(dt=1e-5)
>>> w.set_contact("aggregate", "aggregate", ContactModel(kn=1e6, ks=5e5, damping_n=0.2, friction=0.5))
"""

from pavedem.dem.contact import ContactModel
from pavedem.dem.motion import Position, Servo, TimeFn, Velocity, constant, piecewise_linear, sine
from pavedem.dem.output import FrameWriter, write_csv, write_hdf5
from pavedem.dem.world import SimulationError, SnapshotError, World, place_discs

__all__ = [
    "World",
    "ContactModel",
    "SimulationError",
    "SnapshotError",
    "place_discs",
    "Velocity",
    "Position",
    "Servo",
    "TimeFn",
    "constant",
    "sine",
    "piecewise_linear",
    "FrameWriter",
    "write_csv",
    "write_hdf5",
]
