"""Cell kinds of a building grid and their static properties.

Everything the simulator needs to know about a cell kind lives in the lookup tables here, indexed by the
`CellKind` value, so kernels can read them as plain arrays (no per-cell Python).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class CellKind(IntEnum):
    """What occupies one cell of a floor."""

    WALL = 0
    FLOOR = 1
    DOOR = 2  # open doorway
    FURNITURE = 3  # blocks walking, can be jumped over, heavy fuel load
    STAIRS_UP = 4  # pairs with STAIRS_DOWN at the same (row, col) on the floor above
    STAIRS_DOWN = 5
    EXIT = 6
    WINDOW = 7  # blocks walking, vents smoke


NUM_KINDS = len(CellKind)

# Plan-text symbols. 'T' and 'A' are FLOOR cells that are also target / start candidates.
SYMBOL_TO_KIND: dict[str, CellKind] = {
    "#": CellKind.WALL,
    ".": CellKind.FLOOR,
    "D": CellKind.DOOR,
    "F": CellKind.FURNITURE,
    "^": CellKind.STAIRS_UP,
    "v": CellKind.STAIRS_DOWN,
    "E": CellKind.EXIT,
    "W": CellKind.WINDOW,
    "T": CellKind.FLOOR,
    "A": CellKind.FLOOR,
}
KIND_TO_SYMBOL: dict[CellKind, str] = {
    CellKind.WALL: "#",
    CellKind.FLOOR: ".",
    CellKind.DOOR: "D",
    CellKind.FURNITURE: "F",
    CellKind.STAIRS_UP: "^",
    CellKind.STAIRS_DOWN: "v",
    CellKind.EXIT: "E",
    CellKind.WINDOW: "W",
}
TARGET_SYMBOL = "T"
START_SYMBOL = "A"

# --- static property tables, indexed by CellKind -------------------------------------------------------

#: The agent may stand on these.
WALKABLE = np.zeros(NUM_KINDS, dtype=np.bool_)
WALKABLE[[CellKind.FLOOR, CellKind.DOOR, CellKind.STAIRS_UP, CellKind.STAIRS_DOWN, CellKind.EXIT]] = True

#: Gas (heat and smoke) moves through these; walls and windows stop it (a window vents smoke instead).
OPEN_TO_GAS = WALKABLE.copy()
OPEN_TO_GAS[CellKind.FURNITURE] = True

#: Floor area: every cell that is not wall or window. Fire coverage is measured over it.
FLOOR_AREA = OPEN_TO_GAS.copy()

#: Fuel energy per cell of 1 m^2, MJ. Dwelling fire load averages 780 MJ/m^2 of floor (EN 1991-1-2 Annex E),
#: concentrated in furnishings; floor cells carry linings, carpet and small contents (burning about 12 min at
#: 250 kW/m^2), furniture cells the heavy items.
FUEL_MJ_PER_M2 = np.zeros(NUM_KINDS, dtype=np.float32)
FUEL_MJ_PER_M2[CellKind.FLOOR] = 180.0
FUEL_MJ_PER_M2[CellKind.DOOR] = 90.0  # wooden door leaf and frame
FUEL_MJ_PER_M2[CellKind.FURNITURE] = 900.0  # upholstered seating / beds (Bwalya et al. 2015: MW-scale items)
FUEL_MJ_PER_M2[CellKind.STAIRS_UP] = 120.0
FUEL_MJ_PER_M2[CellKind.STAIRS_DOWN] = 120.0
FUEL_MJ_PER_M2[CellKind.EXIT] = 20.0

#: Fuel of floor, stairs and exit cells in circulation zones (corridors, halls, stairwells, empty rooms:
#: see `world.zones`), MJ per m^2: linings only. EN 1991-1-2 Annex E gives 100 MJ/m^2 for circulation space
#: against 780 for dwellings; escape routes are kept free of combustibles.
CIRCULATION_FUEL_MJ_PER_M2 = 40.0
#: Relative ease of ignition of circulation cells (bare floor carries flame poorly without contents).
CIRCULATION_IGNITABILITY = 0.3

#: Smoke leaves through these (extinction coefficient relaxes to 0 quickly).
SMOKE_VENT = np.zeros(NUM_KINDS, dtype=np.bool_)
SMOKE_VENT[[CellKind.EXIT, CellKind.WINDOW]] = True

#: Thermal-IR emissivity at 8-14 um: building materials 0.9-0.95 (fire-and-safety reference).
EMISSIVITY = np.full(NUM_KINDS, 0.93, dtype=np.float32)
EMISSIVITY[CellKind.WINDOW] = 0.84  # glass: opaque at 8-14 um, partly reflective
