"""The `waypoint` sensor: what a navigation assistant holding the floor plan (but not the fire) would say next.

It reads the env's fire-ignoring geodesic distance field to the target (`core.dist`, computed at reset) and
names the next move along a shortest path, relative to the agent's heading.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from gymnasium import spaces

from firenav._jit import batch_kernel
from firenav.sensors.base import Sensor, register_sensor
from firenav.world.cells import WALKABLE, CellKind
from firenav.world.geodesic import _bfs_until
from firenav.world.motion import DC, DR

WAYPOINT_FIELDS = ("ahead", "right", "behind", "left", "stairs", "furniture_jump", "distance")
"""Entries of the waypoint vector, in order."""

#: distance normalisation: d / (d + _D_SCALE) maps moves to [0, 1)
_D_SCALE = 20.0
_UNREACHABLE = 2**30
_WALK = WALKABLE.copy()
_UP = np.uint8(CellKind.STAIRS_UP)
_DOWN = np.uint8(CellKind.STAIRS_DOWN)
_FURN = np.uint8(CellKind.FURNITURE)


@nb.njit(cache=True, nogil=True)
def _waypoint(kind, dist, pos, heading, out):
    B = pos.shape[0]
    nf, nh, nw = kind.shape[1], kind.shape[2], kind.shape[3]
    for b in range(B):
        for i in range(7):
            out[b, i] = 0.0
        f, r, c = pos[b, 0], pos[b, 1], pos[b, 2]
        d = dist[b, f, r, c]
        if d >= _UNREACHABLE:
            out[b, 6] = 1.0
            continue
        out[b, 6] = d / (d + _D_SCALE)
        if d == 0:
            continue
        k = kind[b, f, r, c]
        # 1) stairs: one jump, no turn
        if k == _UP and f + 1 < nf and kind[b, f + 1, r, c] == _DOWN and dist[b, f + 1, r, c] == d - 1:
            out[b, 4] = 1.0
            continue
        if k == _DOWN and f >= 1 and kind[b, f - 1, r, c] == _UP and dist[b, f - 1, r, c] == d - 1:
            out[b, 4] = 1.0
            continue
        # 2) relative directions in order of the actions they need: ahead (1), behind (1, stepping back),
        #    right / left (turn + move); a walkable step before a furniture jump in the same direction
        h = heading[b]
        found = False
        for rel in (0, 2, 1, 3):
            hh = (h + rel) % 4
            r1 = r + DR[hh]
            c1 = c + DC[hh]
            if r1 < 0 or r1 >= nh or c1 < 0 or c1 >= nw:
                continue
            k1 = kind[b, f, r1, c1]
            if _WALK[k1] and dist[b, f, r1, c1] == d - 1:
                out[b, rel] = 1.0
                found = True
                break
        if found:
            continue
        for rel in (0, 1, 3, 2):  # furniture jumps go forward only: ahead first, behind needs two turns
            hh = (h + rel) % 4
            r1 = r + DR[hh]
            c1 = c + DC[hh]
            r2 = r1 + DR[hh]
            c2 = c1 + DC[hh]
            if r2 < 0 or r2 >= nh or c2 < 0 or c2 >= nw:
                continue
            if kind[b, f, r1, c1] == _FURN and _WALK[kind[b, f, r2, c2]] and dist[b, f, r2, c2] == d - 1:
                out[b, rel] = 1.0
                out[b, 5] = 1.0
                break


@register_sensor("waypoint")
class WaypointSensor(Sensor):
    """float32 [7]: the next move on a fire-ignoring shortest path to the target.

    Entries (`WAYPOINT_FIELDS`): one-hot direction of the next cell relative to the heading (ahead, right,
    behind, left; all 0 on the target, when the next move is a stairs jump, or when unreachable), `stairs`
    (1: jump here to change floor towards the target), `furniture_jump` (1: the next cell is reached by
    jumping over furniture in the indicated direction), `distance` (geodesic moves d as d / (d + 20); 1 when
    unreachable). Ties prefer the direction needing the fewest actions (stairs, ahead, behind, right, left).
    """

    def space(self) -> spaces.Space:
        return spaces.Box(low=0.0, high=1.0, shape=(len(WAYPOINT_FIELDS),), dtype=np.float32)

    def observe(self, core) -> np.ndarray:
        out = np.empty((core.num_envs, len(WAYPOINT_FIELDS)), np.float32)
        _waypoint(core.kind, core.dist, core.pos, core.heading, out)
        return out


def cut_off_waypoint(core, field: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """float32 [len(ids), 8]: the `fire_waypoint` vector of envs `ids` from their distance field `field`
    ([B, F, H, W], over all envs): the waypoint along it, and `cut_off` (1 where it does not reach the agent;
    the other entries then follow the fire-ignoring `core.dist`). Shared by `fire_waypoint` and `seen_waypoint`."""
    n = ids.size
    if n == core.num_envs:  # every env, in order (the arrays themselves, no copies)
        kind, fld, pos, heading, dist = core.kind, field, core.pos, core.heading, core.dist
    else:
        kind, fld, pos, heading, dist = core.kind[ids], field[ids], core.pos[ids], core.heading[ids], core.dist[ids]
    out = np.empty((n, len(WAYPOINT_FIELDS) + 1), np.float32)
    _waypoint(kind, fld, pos, heading, out[:, :-1])
    reach = fld[np.arange(n), pos[:, 0], pos[:, 1], pos[:, 2]] < _UNREACHABLE
    out[:, -1] = ~reach
    if not reach.all():  # cut off now: point along the fire-ignoring path
        idx = np.flatnonzero(~reach)
        tmp = np.empty((idx.size, len(WAYPOINT_FIELDS)), np.float32)
        _waypoint(kind[idx], dist[idx], pos[idx], heading[idx], tmp)
        out[idx, :-1] = tmp
    return out


@register_sensor("fire_waypoint")
class FireWaypointSensor(Sensor):
    """float32 [8]: like `waypoint`, but the shortest path avoids the cells burning now (what an assistant fed
    with a live fire map would say), plus `cut_off` (1: no fire-free path exists now; the other entries then
    follow the fire-ignoring path). An agent reading it has knowledge 'full' of the current fire.
    """

    def space(self) -> spaces.Space:
        return spaces.Box(low=0.0, high=1.0, shape=(len(WAYPOINT_FIELDS) + 1,), dtype=np.float32)

    def _rows(self, core, ids: np.ndarray) -> np.ndarray:
        if getattr(self, "_field", None) is None or self._field.shape != core.dist.shape:
            self._field = np.empty_like(core.dist)
        _fire_distance(ids.size, core.kind, core.burn, core.target, core.pos, _WALK, self._field, ids)  # every step
        return cut_off_waypoint(core, self._field, ids)

    def observe(self, core) -> np.ndarray:
        return self._rows(core, np.arange(core.num_envs))

    def observe_rows(self, core, ids: np.ndarray, prev: np.ndarray) -> np.ndarray:
        out = prev.copy()
        out[ids] = self._rows(core, ids)
        return out


def _fire_distance_py(kind, burn, target, pos, walk, out, ids):
    """The distance field to the target around the cells burning now, for envs `ids` (one search each, every
    step: the burning cells change on about 3 of 4 env steps, so a cache would rarely hit). Each search stops
    at the agent's layer (`_bfs_until`): the waypoint reads only the agent's cell and its neighbours."""
    nf, nh, nw = kind.shape[1], kind.shape[2], kind.shape[3]
    for i in nb.prange(ids.shape[0]):
        b = ids[i]
        blocked = np.empty((nf, nh, nw), np.bool_)
        for f in range(nf):
            for r in range(nh):
                for c in range(nw):
                    blocked[f, r, c] = burn[b, f, r, c] == 1
        _bfs_until(kind[b], blocked, target[b : b + 1], walk, out[b], pos[b, 0], pos[b, 1], pos[b, 2])


#: call as _fire_distance(len(ids), kind, burn, target, pos, walk, out, ids): a search per env is tens of
#: microseconds, so threads can pay from a few envs (BatchKernel keeps whichever build is faster)
_fire_distance = batch_kernel(_fire_distance_py)
