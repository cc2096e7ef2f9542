"""firenav: a deep Q-learning navigation system for firefighters, on a fast burning-building simulator."""

from firenav.world.building import Building
from firenav.world.cells import CellKind

__version__ = "0.1.0"
__all__ = ["Building", "CellKind", "__version__"]
