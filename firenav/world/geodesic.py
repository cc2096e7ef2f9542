"""Geodesic distance fields over the walkable graph (numba BFS).

The position graph ignores heading: nodes are walkable cells; edges are 4-neighbour steps, stairs links
(STAIRS_UP at (k, r, c) <-> STAIRS_DOWN at (k + 1, r, c)) and furniture jumps (a walkable cell, one furniture
cell, a walkable cell in a straight line). Every edge is symmetric and costs one move, so one BFS from the
targets gives every cell's distance to them. Unreachable cells get `UNREACHABLE`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from firenav.world.cells import WALKABLE, CellKind
from firenav.world.motion import DC as _DC
from firenav.world.motion import DR as _DR
from firenav.world.motion import stairs_partner

UNREACHABLE = np.int32(2**30)


_WALK = WALKABLE.astype(np.bool_)
_UP = np.uint8(CellKind.STAIRS_UP)
_DOWN = np.uint8(CellKind.STAIRS_DOWN)
_FURN = np.uint8(CellKind.FURNITURE)


@nb.njit(cache=True, nogil=True)
def _bfs(kind: np.ndarray, blocked: np.ndarray, sources: np.ndarray, walk: np.ndarray, out: np.ndarray) -> None:
    _bfs_until(kind, blocked, sources, walk, out, -1, -1, -1)


@nb.njit(cache=True, nogil=True)
def _bfs_until(
    kind: np.ndarray,
    blocked: np.ndarray,
    sources: np.ndarray,
    walk: np.ndarray,
    out: np.ndarray,
    sf: int,
    sr: int,
    sc: int,
) -> None:
    """`_bfs`, stopping once cell (sf, sr, sc) is taken from the queue at distance d: every cell at distance <= d
    then holds its distance and every other cell either its distance or UNREACHABLE (it is farther than d).
    Enough for a waypoint at that cell, which compares its neighbours with d - 1 (`sensors.route`); sf = -1:
    the whole field."""
    nf, nh, nw = kind.shape
    for f in range(nf):  # explicit loops: 3-D slice assignment takes numba's slow generic path
        for r in range(nh):
            for c in range(nw):
                out[f, r, c] = UNREACHABLE
    n = nf * nh * nw
    # the queue holds (floor, row, col) rather than a flat index: no integer divisions per visit
    qf = np.empty(n, dtype=np.int32)
    qr = np.empty(n, dtype=np.int32)
    qc = np.empty(n, dtype=np.int32)
    head = 0
    tail = 0
    for i in range(sources.shape[0]):
        f, r, c = sources[i, 0], sources[i, 1], sources[i, 2]
        if walk[kind[f, r, c]] and not blocked[f, r, c] and out[f, r, c] == UNREACHABLE:
            out[f, r, c] = 0
            qf[tail], qr[tail], qc[tail] = f, r, c
            tail += 1
    while head < tail:
        f, r, c = np.int64(qf[head]), np.int64(qr[head]), np.int64(qc[head])
        head += 1
        if f == sf and r == sr and c == sc:  # FIFO: every cell of its layer and the ones before is labelled
            break
        d = out[f, r, c] + 1
        for h in range(4):
            r1 = r + _DR[h]
            c1 = c + _DC[h]
            if r1 < 0 or r1 >= nh or c1 < 0 or c1 >= nw:
                continue
            k1 = kind[f, r1, c1]
            if walk[k1]:
                if not blocked[f, r1, c1] and out[f, r1, c1] == UNREACHABLE:
                    out[f, r1, c1] = d
                    qf[tail], qr[tail], qc[tail] = f, r1, c1
                    tail += 1
            elif k1 == _FURN and not blocked[f, r1, c1]:
                r2 = r1 + _DR[h]
                c2 = c1 + _DC[h]
                if 0 <= r2 < nh and 0 <= c2 < nw and walk[kind[f, r2, c2]]:
                    if not blocked[f, r2, c2] and out[f, r2, c2] == UNREACHABLE:
                        out[f, r2, c2] = d
                        qf[tail], qr[tail], qc[tail] = f, r2, c2
                        tail += 1
        f2 = stairs_partner(kind, f, r, c)
        if f2 >= 0 and not blocked[f2, r, c] and out[f2, r, c] == UNREACHABLE:
            out[f2, r, c] = d
            qf[tail], qr[tail], qc[tail] = f2, r, c
            tail += 1


def distance_field(kind: np.ndarray, sources: np.ndarray, blocked: np.ndarray | None = None) -> np.ndarray:
    """int32 [F, H, W]: moves from each cell to the nearest of `sources` ([N, 3] floor, row, col).

    `blocked` (bool [F, H, W], optional) removes cells from the graph, e.g. burning ones.
    """
    kind = np.ascontiguousarray(kind, dtype=np.uint8)
    src = np.ascontiguousarray(np.asarray(sources, dtype=np.int64).reshape(-1, 3))
    if blocked is None:
        blocked = np.zeros(kind.shape, dtype=np.bool_)
    out = np.empty(kind.shape, dtype=np.int32)
    _bfs(kind, np.ascontiguousarray(blocked, dtype=np.bool_), src, _WALK, out)
    return out


@nb.njit(cache=True, nogil=True)
def _descend(kind: np.ndarray, dist: np.ndarray, start: np.ndarray, walk: np.ndarray) -> np.ndarray:
    nf, nh, nw = kind.shape
    f, r, c = start[0], start[1], start[2]
    d = dist[f, r, c]
    out = np.empty((d + 1, 3), dtype=np.int64)
    out[0, 0], out[0, 1], out[0, 2] = f, r, c
    for i in range(1, d + 1):
        found = False
        for h in range(4):  # deterministic order: N, E, S, W; step, then jump
            r1 = r + _DR[h]
            c1 = c + _DC[h]
            if r1 < 0 or r1 >= nh or c1 < 0 or c1 >= nw:
                continue
            if walk[kind[f, r1, c1]] and dist[f, r1, c1] == d - 1:
                r, c = r1, c1
                found = True
                break
            if kind[f, r1, c1] == _FURN:
                r2 = r1 + _DR[h]
                c2 = c1 + _DC[h]
                if 0 <= r2 < nh and 0 <= c2 < nw and walk[kind[f, r2, c2]] and dist[f, r2, c2] == d - 1:
                    r, c = r2, c2
                    found = True
                    break
        if not found:
            k = kind[f, r, c]
            if k == _UP and f + 1 < nf and dist[f + 1, r, c] == d - 1:
                f = f + 1
            elif k == _DOWN and f >= 1 and dist[f - 1, r, c] == d - 1:
                f = f - 1
        d -= 1
        out[i, 0], out[i, 1], out[i, 2] = f, r, c
    return out


def shortest_cell_path(
    kind: np.ndarray, start: np.ndarray, target: np.ndarray, blocked: np.ndarray | None = None
) -> np.ndarray | None:
    """int64 [L, 3] cells from start to target along a shortest move sequence, or None if unreachable."""
    dist = distance_field(kind, np.asarray(target).reshape(1, 3), blocked)
    s = np.asarray(start, dtype=np.int64).reshape(3)
    if dist[s[0], s[1], s[2]] >= UNREACHABLE:
        return None
    return _descend(np.ascontiguousarray(kind, dtype=np.uint8), dist, s, _WALK)
