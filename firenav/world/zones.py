"""Rooms and circulation: where a building's fire load sits.

Fire load is concentrated in furnished rooms; corridors, halls and stairs carry little (EN 1991-1-2 Annex E:
dwellings 780 MJ/m^2 against 100 MJ/m^2 for transport/public circulation space, and fire codes keep escape
routes free of combustibles). We split the walkable floor into zones separated by walls, windows and doors
(a door is the boundary between zones) and call a zone *circulation* when no furniture borders it.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from firenav.world.cells import CellKind
from firenav.world.motion import DC as _DC
from firenav.world.motion import DR as _DR

_FLOORLIKE = np.zeros(len(CellKind), np.bool_)
_FLOORLIKE[[CellKind.FLOOR, CellKind.STAIRS_UP, CellKind.STAIRS_DOWN, CellKind.EXIT]] = True
_FURN = np.uint8(CellKind.FURNITURE)


@nb.njit(cache=True, nogil=True)
def _zones(kind: np.ndarray, floorlike: np.ndarray, labels: np.ndarray) -> int:
    nf, nh, nw = kind.shape
    labels[:] = -1
    queue = np.empty(nh * nw, np.int64)
    n = 0
    for f in range(nf):
        for r0 in range(nh):
            for c0 in range(nw):
                if labels[f, r0, c0] >= 0 or not floorlike[kind[f, r0, c0]]:
                    continue
                labels[f, r0, c0] = n
                queue[0] = r0 * nw + c0
                head, tail = 0, 1
                while head < tail:
                    r = queue[head] // nw
                    c = queue[head] % nw
                    head += 1
                    for h in range(4):
                        r1 = r + _DR[h]
                        c1 = c + _DC[h]
                        if 0 <= r1 < nh and 0 <= c1 < nw and labels[f, r1, c1] < 0 and floorlike[kind[f, r1, c1]]:
                            labels[f, r1, c1] = n
                            queue[tail] = r1 * nw + c1
                            tail += 1
                n += 1
    return n


@nb.njit(cache=True, nogil=True)
def _furnished(kind: np.ndarray, labels: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros(n, np.bool_)
    nf, nh, nw = kind.shape
    for f in range(nf):
        for r in range(nh):
            for c in range(nw):
                z = labels[f, r, c]
                if z < 0:
                    continue
                for h in range(4):
                    r1 = r + _DR[h]
                    c1 = c + _DC[h]
                    if 0 <= r1 < nh and 0 <= c1 < nw and kind[f, r1, c1] == _FURN:
                        out[z] = True
    return out


def zone_labels(kind: np.ndarray) -> tuple[np.ndarray, int]:
    """int32 [F, H, W] zone id of every floor, stairs and exit cell (-1 elsewhere), and the zone count."""
    kind = np.ascontiguousarray(kind, dtype=np.uint8)
    key = (kind.shape, kind.tobytes())
    hit = _ZONE_CACHE.get(key)
    if hit is None:
        labels = np.empty(kind.shape, np.int32)
        n = _zones(kind, _FLOORLIKE, labels)
        hit = (labels, int(n))
        _ZONE_CACHE[key] = hit
        while len(_ZONE_CACHE) > 64:  # bounded: generated scenarios bring a new building per episode
            _ZONE_CACHE.pop(next(iter(_ZONE_CACHE)))
    return hit[0].copy(), hit[1]  # a copy keeps the memo safe from callers that change their array


_ZONE_CACHE: dict = {}


def circulation_mask(kind: np.ndarray) -> np.ndarray:
    """bool [F, H, W]: floor, stairs and exit cells of zones that no furniture borders (corridors, halls,
    stairwells, empty rooms)."""
    labels, n = zone_labels(kind)
    furnished = _furnished(np.ascontiguousarray(kind, dtype=np.uint8), labels, n)
    return (labels >= 0) & ~furnished[np.maximum(labels, 0)]
