"""Line of sight on the grid: which cells a camera at a pose sees (the 'observed' tier's rule).

One definition for every user: D* Lite's `FireMemory` (planners), the `seen_fire` sensor, the assistant and
the dashboard. It reads only the floor plan, so it lives in the world layer.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from firenav.world.cells import CellKind
from firenav.world.motion import DC as _DC
from firenav.world.motion import DR as _DR

_OPAQUE = np.zeros(len(CellKind), np.bool_)
_OPAQUE[[CellKind.WALL, CellKind.WINDOW]] = True


@nb.njit(cache=True, nogil=True)
def _clear(kind: np.ndarray, f: int, r0: int, c0: int, r1: int, c1: int) -> bool:
    """Bresenham from (r0, c0) to (r1, c1): no opaque cell strictly between them."""
    dr = abs(r1 - r0)
    dc = abs(c1 - c0)
    sr = 1 if r1 > r0 else -1
    sc = 1 if c1 > c0 else -1
    err = dc - dr
    r, c = r0, c0
    while True:
        e2 = 2 * err
        if e2 > -dr:
            err -= dr
            c += sc
        if e2 < dc:
            err += dc
            r += sr
        if r == r1 and c == c1:
            return True
        if _OPAQUE[kind[f, r, c]]:
            return False


@nb.njit(cache=True, nogil=True)
def mark_visible(
    kind: np.ndarray,
    f: int,
    r: int,
    c: int,
    h: int,
    cos_half: float,
    view_range: int,
    sense_radius: int,
    out: np.ndarray,
) -> int:
    """Set out[f, r1, c1] = True for every cell seen from pose (f, r, c, h); returns how many were set."""
    nh, nw = kind.shape[1], kind.shape[2]
    n = 0
    R = max(view_range, sense_radius)
    hr = _DR[h]
    hc = _DC[h]
    for r1 in range(max(r - R, 0), min(r + R + 1, nh)):
        for c1 in range(max(c - R, 0), min(c + R + 1, nw)):
            dr = r1 - r
            dc = c1 - c
            ok = max(abs(dr), abs(dc)) <= sense_radius
            if not ok:
                d2 = dr * dr + dc * dc
                if d2 <= view_range * view_range and (dr * hr + dc * hc) >= cos_half * math.sqrt(d2):
                    ok = _clear(kind, f, r, c, r1, c1)
            if ok:
                out[f, r1, c1] = True
                n += 1
    return n
