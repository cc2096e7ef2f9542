"""Class ids of the `semantic` camera (exported as `firenav.SEMANTIC_CLASSES`).

Every pixel of a `semantic` frame holds the id of the first surface its ray hits, ignoring smoke:

| id | name      | what                                                                  |
|----|-----------|-----------------------------------------------------------------------|
| 0  | outside   | the ray left the building grid (through an exit or an open boundary)   |
| 1  | wall      | wall cells, and the sill and lintel of a window                       |
| 2  | floor     | the floor of open cells (floor, door, burnt-out cells)                |
| 3  | ceiling   | the ceiling of open cells                                             |
| 4  | door      | the lintel and soffit of a doorway                                    |
| 5  | window    | the glass of a window cell                                            |
| 6  | furniture | the front and top faces of a furniture block (0.8 m high)             |
| 7  | stairs    | a STAIRS_UP block (0.5 m) or the floor of a STAIRS_DOWN cell          |
| 8  | fire      | the flame volume of a burning cell                                    |
| 9  | target    | the person standing on the agent's target cell                        |
| 10 | exit      | the floor and lintel of an exit cell                                  |
"""

from __future__ import annotations

SEMANTIC_CLASSES: dict[str, int] = {
    "outside": 0,
    "wall": 1,
    "floor": 2,
    "ceiling": 3,
    "door": 4,
    "window": 5,
    "furniture": 6,
    "stairs": 7,
    "fire": 8,
    "target": 9,
    "exit": 10,
}

SEMANTIC_NAMES: tuple[str, ...] = tuple(sorted(SEMANTIC_CLASSES, key=SEMANTIC_CLASSES.__getitem__))
"""Names in id order: SEMANTIC_NAMES[i] is the class with id i."""

NUM_SEMANTIC_CLASSES = len(SEMANTIC_CLASSES)
