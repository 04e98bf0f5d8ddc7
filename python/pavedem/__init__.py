"""pavedem: aggregate images -> shape indices -> DEM templates -> database -> GAN -> 2D DEM scenarios.

Heavy optional imports (torch) load lazily so ``import pavedem`` stays fast.
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

try:
    __version__ = _version("pavedem")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.1.0"

__all__ = ["__version__"]
