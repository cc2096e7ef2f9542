"""Static world: cell kinds, buildings, the plan format, the generator and built-in plans."""

from firenav.world.building import Building
from firenav.world.cells import CellKind

__all__ = ["Building", "CellKind"]
