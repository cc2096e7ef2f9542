"""The static building: F floors of H x W cells plus target and start candidates."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from firenav.world.cells import (
    FLOOR_AREA,
    KIND_TO_SYMBOL,
    START_SYMBOL,
    TARGET_SYMBOL,
    WALKABLE,
    CellKind,
)


@dataclass(frozen=True, eq=False)
class Building:
    """A multi-floor building grid.

    Attributes:
        kind: uint8 array [F, H, W] of `CellKind` values.
        targets: int32 array [N, 3] of (floor, row, col) target candidates, all walkable, sorted.
        starts: int32 array [M, 3] of (floor, row, col) start candidates, all walkable, sorted.
        cell_m: edge length of one cell in metres.
        name: human-readable name.
        header: every `key: value` header line of the plan, in order (name and cell_m included).

    Stairs: a STAIRS_UP at (k, r, c) pairs with a STAIRS_DOWN at (k + 1, r, c). Validity (pairing, walkable
    markers, reachability) is checked by `firenav.world.validate.validate_building`.
    """

    kind: np.ndarray
    targets: np.ndarray
    starts: np.ndarray
    cell_m: float = 1.0
    name: str = "building"
    header: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        kind = np.array(self.kind, dtype=np.uint8, copy=True, order="C")  # own copy: we freeze it
        if kind.ndim != 3:
            raise ValueError(f"Building.kind must be [floors, height, width], got shape {kind.shape}")
        kind.setflags(write=False)
        object.__setattr__(self, "kind", kind)
        for attr in ("targets", "starts"):
            arr = np.array(getattr(self, attr), dtype=np.int32, copy=True).reshape(-1, 3)
            arr = arr[np.lexsort((arr[:, 2], arr[:, 1], arr[:, 0]))] if len(arr) else arr
            arr = np.ascontiguousarray(arr)
            arr.setflags(write=False)
            object.__setattr__(self, attr, arr)
        hdr = dict(self.header)
        hdr.setdefault("name", self.name)
        hdr.setdefault("cell_m", _fmt_float(self.cell_m))
        object.__setattr__(self, "header", hdr)

    # --- shape --------------------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(s) for s in self.kind.shape)  # type: ignore[return-value]

    @property
    def num_floors(self) -> int:
        return int(self.kind.shape[0])

    @property
    def height(self) -> int:
        return int(self.kind.shape[1])

    @property
    def width(self) -> int:
        return int(self.kind.shape[2])

    # --- derived masks --------------------------------------------------------------------------------
    @property
    def walkable(self) -> np.ndarray:
        """bool [F, H, W]: cells the agent may stand on."""
        return WALKABLE[self.kind]

    @property
    def floor_area(self) -> np.ndarray:
        """bool [F, H, W]: every cell that is not wall or window (the denominator of fire coverage)."""
        return FLOOR_AREA[self.kind]

    def is_walkable(self, floor: int, row: int, col: int) -> bool:
        f, h, w = self.shape
        return 0 <= floor < f and 0 <= row < h and 0 <= col < w and bool(WALKABLE[self.kind[floor, row, col]])

    def count(self, kind: CellKind) -> int:
        return int(np.count_nonzero(self.kind == kind))

    # --- text ---------------------------------------------------------------------------------------
    def to_text(self) -> str:
        """The plan in `firenav-plan 1` format; `load_plan` / `parse_plan` read it back unchanged."""
        lut = np.array([KIND_TO_SYMBOL[CellKind(k)] for k in range(len(CellKind))])
        grid = lut[self.kind].astype("<U1")
        for f, r, c in self.targets:
            grid[f, r, c] = TARGET_SYMBOL
        for f, r, c in self.starts:
            grid[f, r, c] = START_SYMBOL
        lines = ["firenav-plan 1"]
        hdr = dict(self.header)
        hdr["name"] = self.name
        hdr["cell_m"] = _fmt_float(self.cell_m)
        lines += [f"{k}: {v}" for k, v in hdr.items()]
        for f in range(self.num_floors):
            lines.append(f"floor {f}")
            lines += ["".join(row) for row in grid[f]]
        return "\n".join(lines) + "\n"

    def summary(self) -> dict[str, object]:
        """Counts that `firenav plan check` prints."""
        return {
            "name": self.name,
            "floors": self.num_floors,
            "height": self.height,
            "width": self.width,
            "cell_m": self.cell_m,
            "walkable_cells": int(self.walkable.sum()),
            "furniture": self.count(CellKind.FURNITURE),
            "doors": self.count(CellKind.DOOR),
            "stairs_pairs": self.count(CellKind.STAIRS_UP),
            "exits": self.count(CellKind.EXIT),
            "windows": self.count(CellKind.WINDOW),
            "targets": int(len(self.targets)),
            "starts": int(len(self.starts)),
            "targets_per_floor": [int((self.targets[:, 0] == f).sum()) for f in range(self.num_floors)],
        }


def _fmt_float(x: float) -> str:
    return repr(float(x)) if float(x) != int(x) else f"{float(x):.1f}"
