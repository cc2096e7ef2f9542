"""Structural checks of an in-memory `Building` (the semantic half of plan parsing).

`parse_plan` calls `validate_building` with the line numbers of the text it read, so errors point at the
offending cell; for a building made in memory (e.g. by the generator) positions are those of `to_text()`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from firenav.world.building import Building
from firenav.world.cells import NUM_KINDS, WALKABLE, CellKind
from firenav.world.plan_errors import _FLOOR_RE, PlanError


class _Locator:
    """Maps (floor, row, col) to 1-based (line, column) of the plan text."""

    def __init__(
        self,
        b: Building,
        row_lines: Sequence[Sequence[int]] | None,
        floor_lines: Sequence[int] | None,
    ) -> None:
        nf, nh, _ = b.shape
        if floor_lines is None:
            # layout of Building.to_text(): magic, header lines, then per floor a `floor N` line + nh rows
            hdr = dict(b.header)
            hdr["name"] = b.name
            hdr["cell_m"] = ""
            first = 2 + len(hdr)
            floor_lines = [first + f * (nh + 1) for f in range(nf)]
        if row_lines is None:
            row_lines = [[floor_lines[f] + 1 + r for r in range(nh)] for f in range(nf)]
        self.floor_lines = list(floor_lines)
        self.row_lines = [list(r) for r in row_lines]

    def cell(self, f: int, r: int, c: int) -> tuple[int | None, int | None]:
        try:
            return self.row_lines[f][r], c + 1
        except IndexError:
            return None, None

    def floor(self, f: int) -> int | None:
        return self.floor_lines[f] if 0 <= f < len(self.floor_lines) else None


def validate_building(
    b: Building,
    source: str = "<building>",
    *,
    row_lines: Sequence[Sequence[int]] | None = None,
    floor_lines: Sequence[int] | None = None,
) -> None:
    """Raise `PlanError` unless `b` is a usable building.

    Checks: known cell kinds; at least one walkable cell; stairs pairing (`^` at (k, r, c) with `v` at
    (k + 1, r, c) and vice versa); at least one target and one start, each in bounds, on a plain floor cell,
    no duplicates and no cell that is both; some target reachable from some start (`distance_field`).
    `row_lines[f][r]` / `floor_lines[f]` give 1-based text lines for error positions (default: `to_text()`).
    """
    src = str(source)
    kind = b.kind
    nf, nh, nw = kind.shape
    if nf == 0 or nh == 0 or nw == 0:
        raise PlanError(src, None, None, f"empty building of shape {kind.shape}")
    loc = _Locator(b, row_lines, floor_lines)

    def cell_error(f: int, r: int, c: int, reason: str) -> PlanError:
        line, col = loc.cell(f, r, c)
        return PlanError(src, line, col, reason)

    # --- header ----------------------------------------------------------------------------------
    if not (np.isfinite(b.cell_m) and b.cell_m > 0):
        raise PlanError(src, None, None, f"bad cell_m {b.cell_m!r}: expected a positive number")
    for key, value in b.header.items():
        if not key or ":" in key or "\n" in key or key != key.strip() or _FLOOR_RE.match(f"{key}: {value}"):
            raise PlanError(src, None, None, f"bad header key {key!r}")
        if "\n" in str(value) or "\r" in str(value):
            raise PlanError(src, None, None, f"header value of {key!r} contains a line break")

    # --- cell kinds ------------------------------------------------------------------------------
    bad = np.argwhere(kind >= NUM_KINDS)
    if len(bad):
        f, r, c = (int(x) for x in bad[0])
        raise cell_error(f, r, c, f"unknown cell kind {int(kind[f, r, c])} on floor {f}")

    walk = WALKABLE[kind]
    if not walk.any():
        raise PlanError(src, loc.floor(0), None, "no walkable cell in the building (all walls/furniture/windows)")

    # --- stairs ----------------------------------------------------------------------------------
    up = kind == CellKind.STAIRS_UP
    down = kind == CellKind.STAIRS_DOWN
    if up[-1].any():
        r, c = (int(x) for x in np.argwhere(up[-1])[0])
        raise cell_error(nf - 1, r, c, f"stairs up '^' on the top floor {nf - 1} (no floor above to lead to)")
    if down[0].any():
        r, c = (int(x) for x in np.argwhere(down[0])[0])
        raise cell_error(0, r, c, "stairs down 'v' on floor 0 (no floor below to lead to)")
    if nf > 1:
        lone_up = up[:-1] & ~down[1:]
        if lone_up.any():
            f, r, c = (int(x) for x in np.argwhere(lone_up)[0])
            raise cell_error(
                f, r, c, f"unpaired stairs: '^' on floor {f} has no 'v' directly above it on floor {f + 1}"
            )
        lone_down = down[1:] & ~up[:-1]
        if lone_down.any():
            f, r, c = (int(x) for x in np.argwhere(lone_down)[0])
            raise cell_error(
                f + 1, r, c, f"unpaired stairs: 'v' on floor {f + 1} has no '^' directly below it on floor {f}"
            )

    # --- markers ---------------------------------------------------------------------------------
    for what, sym, arr in (("target", "T", b.targets), ("start", "A", b.starts)):
        if len(arr) == 0:
            raise PlanError(src, loc.floor(0), None, f"no {what} candidates (mark some floor cells {sym!r})")
        inb = (arr >= 0).all(axis=1) & (arr[:, 0] < nf) & (arr[:, 1] < nh) & (arr[:, 2] < nw)
        if not inb.all():
            f, r, c = (int(x) for x in arr[~inb][0])
            raise PlanError(src, None, None, f"{what} candidate ({f}, {r}, {c}) is outside the {nf}x{nh}x{nw} grid")
        k = kind[arr[:, 0], arr[:, 1], arr[:, 2]]
        off = k != CellKind.FLOOR
        if off.any():
            f, r, c = (int(x) for x in arr[off][0])
            raise cell_error(
                f,
                r,
                c,
                f"{what} candidate on floor {f} is on a {CellKind(int(kind[f, r, c])).name} cell, "
                "not a walkable floor cell",
            )
        flat = (arr[:, 0].astype(np.int64) * nh + arr[:, 1]) * nw + arr[:, 2]
        uniq, counts = np.unique(flat, return_counts=True)
        if (counts > 1).any():
            f, r, c = np.unravel_index(int(uniq[counts > 1][0]), kind.shape)
            raise cell_error(int(f), int(r), int(c), f"duplicate {what} candidate on floor {int(f)}")
    tflat = (b.targets[:, 0].astype(np.int64) * nh + b.targets[:, 1]) * nw + b.targets[:, 2]
    sflat = (b.starts[:, 0].astype(np.int64) * nh + b.starts[:, 1]) * nw + b.starts[:, 2]
    both = np.intersect1d(tflat, sflat)
    if len(both):
        f, r, c = np.unravel_index(int(both[0]), kind.shape)
        raise cell_error(int(f), int(r), int(c), "cell is both a target and a start candidate")

    # --- reachability ----------------------------------------------------------------------------
    from firenav.world.geodesic import UNREACHABLE, distance_field

    dist = distance_field(kind, b.starts)
    reach = dist[b.targets[:, 0], b.targets[:, 1], b.targets[:, 2]] < UNREACHABLE
    if not reach.any():
        f, r, c = (int(x) for x in b.targets[0])
        raise cell_error(f, r, c, "no target reachable from any start (walls or furniture cut them off)")
