"""The movement rules of the agent, defined once: action codes, headings and one `transition()`.

The env's step kernel (`firenav.env.kernels`) applies `transition()` to move the agent, and the planners'
state graph (`firenav.planners.graph`) builds its edges from it, so a plan's actions are the env's actions by
construction. Everything else that walks the grid (BFS fields, sensors, cameras, the fire's neighbours)
takes its heading vectors `DR` / `DC` from here.

Headings: 0 N, 1 E, 2 S, 3 W (row index grows southwards). Actions, as in the paper (five discrete actions):

- forward / back: the 4-neighbour cell ahead / behind (heading kept), if it is walkable;
- turn left / right: same cell, heading -1 / +1 (mod 4);
- jump: on linked stairs (STAIRS_UP at (k, r, c) with STAIRS_DOWN at (k + 1, r, c), or the reverse), move to
  the other floor (heading kept) - stairs take precedence over furniture; otherwise, facing a furniture cell
  with a walkable cell behind it, land there (the furniture cell is jumped over).

Anything else is a bump: the pose stays as it was.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from firenav.world.cells import WALKABLE, CellKind

FORWARD, BACK, TURN_LEFT, TURN_RIGHT, JUMP = 0, 1, 2, 3, 4
NUM_ACTIONS = 5
ACTION_NAMES = ("forward", "back", "turn_left", "turn_right", "jump")

NORTH, EAST, SOUTH, WEST = 0, 1, 2, 3
HEADING_NAMES = ("N", "E", "S", "W")
#: row / column step of each heading (N, E, S, W)
DR = np.array([-1, 0, 1, 0], dtype=np.int64)
DC = np.array([0, 1, 0, -1], dtype=np.int64)
DR.setflags(write=False)
DC.setflags(write=False)

_WALK = WALKABLE.copy()
_UP = np.uint8(CellKind.STAIRS_UP)
_DOWN = np.uint8(CellKind.STAIRS_DOWN)
_FURN = np.uint8(CellKind.FURNITURE)


@nb.njit(cache=True, nogil=True)
def stairs_partner(kind: np.ndarray, f: int, r: int, c: int) -> int:
    """The floor a jump on (f, r, c) leads to when it is one end of a linked stairwell, else -1."""
    k = kind[f, r, c]
    if k == _UP and f + 1 < kind.shape[0] and kind[f + 1, r, c] == _DOWN:
        return f + 1
    if k == _DOWN and f >= 1 and kind[f - 1, r, c] == _UP:
        return f - 1
    return -1


@nb.njit(cache=True, nogil=True)
def transition(kind: np.ndarray, f: int, r: int, c: int, h: int, a: int) -> tuple[int, int, int, int, int, int, bool]:
    """The pose after action `a` from pose (f, r, c, h) on the layout `kind` [F, H, W].

    Returns (f2, r2, c2, h2, jr, jc, moved): (jr, jc) is the furniture cell jumped over on floor f (-1, -1
    when there is none; it must not be burning either), and moved is False for a bump (the pose unchanged).
    """
    nf, nh, nw = kind.shape
    if a == FORWARD or a == BACK:
        s = 1 if a == FORWARD else -1
        r1 = r + s * DR[h]
        c1 = c + s * DC[h]
        if 0 <= r1 < nh and 0 <= c1 < nw and _WALK[kind[f, r1, c1]]:
            return f, r1, c1, h, -1, -1, True
        return f, r, c, h, -1, -1, False
    if a == TURN_LEFT:
        return f, r, c, (h + 3) % 4, -1, -1, True
    if a == TURN_RIGHT:
        return f, r, c, (h + 1) % 4, -1, -1, True
    f2 = stairs_partner(kind, f, r, c)
    if f2 >= 0:
        return f2, r, c, h, -1, -1, True
    r1 = r + DR[h]
    c1 = c + DC[h]
    r2 = r1 + DR[h]
    c2 = c1 + DC[h]
    if 0 <= r2 < nh and 0 <= c2 < nw and kind[f, r1, c1] == _FURN and _WALK[kind[f, r2, c2]]:
        return f, r2, c2, h, r1, c1, True
    return f, r, c, h, -1, -1, False
