"""Egocentric top-down map crop around the agent, rotated so the agent faces up."""

from __future__ import annotations

import numba as nb
import numpy as np
from gymnasium import spaces

from firenav._jit import batch_kernel
from firenav.fire.kernels import BURNING
from firenav.sensors.base import Sensor, register_sensor
from firenav.world.cells import CellKind
from firenav.world.motion import DC, DR

LOCAL_MAP_CHANNELS = ("wall", "furniture", "stairs", "fire", "temperature", "smoke", "target")

_WALL = np.uint8(CellKind.WALL)
_WINDOW = np.uint8(CellKind.WINDOW)
_FURN = np.uint8(CellKind.FURNITURE)
_UP = np.uint8(CellKind.STAIRS_UP)
_DOWN = np.uint8(CellKind.STAIRS_DOWN)
_OUTSIDE = np.uint8(255)  # beyond the grid (no cell kind): drawn as wall


@nb.njit(cache=True, nogil=True, inline="always")
def ego_axes(h):
    """Grid steps of an egocentric crop's axes for heading h: (ahead row, ahead col, right row, right col)."""
    return DR[h], DC[h], DR[(h + 1) % 4], DC[(h + 1) % 4]


@nb.njit(cache=True, nogil=True, inline="always")
def ego_cell(r0, c0, fr, fc, rr, rc, radius, i, j):
    """The cell under crop pixel (i, j) (row 0 ahead, the agent at the centre)."""
    ahead = radius - i
    right = j - radius
    return r0 + ahead * fr + right * rr, c0 + ahead * fc + right * rc


@nb.njit(cache=True, nogil=True, inline="always")
def plan_channels(o, i, j, k, second):
    """The floor plan channels of a crop pixel on cell kind k: 0 walls and windows (and outside: k = 255), 1
    cells of kind `second` (furniture for `local_map`, doors for `seen_fire`), 2 stairs (+1 up, -1 down)."""
    if k == _WALL or k == _WINDOW or k == _OUTSIDE:
        o[0, i, j] = 1.0
    elif k == second:
        o[1, i, j] = 1.0
    elif k == _UP:
        o[2, i, j] = 1.0
    elif k == _DOWN:
        o[2, i, j] = -1.0


@nb.njit(cache=True, nogil=True, inline="always")
def crop_start(out, b, pos, heading):
    """Env b's crop, cleared, and where it stands: (o, floor, row, col, ahead row, ahead col, right row, right
    col)."""
    o = out[b]
    o[:] = 0.0
    fr, fc, rr, rc = ego_axes(heading[b])
    return o, pos[b, 0], pos[b, 1], pos[b, 2], fr, fc, rr, rc


@nb.njit(cache=True, nogil=True, inline="always")
def crop_plan(o, i, j, kind, b, f, r0, c0, fr, fc, rr, rc, radius, second):
    """Crop pixel (i, j)'s plan channels (`plan_channels`); returns its cell (r, c), r = -1 beyond the grid."""
    nh, nw = kind.shape[2], kind.shape[3]
    r, c = ego_cell(r0, c0, fr, fc, rr, rc, radius, i, j)
    if r < 0 or r >= nh or c < 0 or c >= nw:
        plan_channels(o, i, j, _OUTSIDE, second)
        return -1, -1
    plan_channels(o, i, j, kind[b, f, r, c], second)
    return r, c


def _local_map_py(kind, burn, temp, smoke, pos, heading, target, radius, amb, span, smoke_scale, out):
    S = 2 * radius + 1
    inv_span = 1.0 / span
    for b in nb.prange(kind.shape[0]):
        o, f, r0, c0, fr, fc, rr, rc = crop_start(out, b, pos, heading)
        for i in range(S):
            for j in range(S):
                r, c = crop_plan(o, i, j, kind, b, f, r0, c0, fr, fc, rr, rc, radius, _FURN)
                if r < 0:
                    continue
                if burn[b, f, r, c] == BURNING:
                    o[3, i, j] = 1.0
                o[4, i, j] = min(max((temp[b, f, r, c] - amb) * inv_span, 0.0), 1.0)
                x = smoke[b, f, r, c] * smoke_scale
                o[5, i, j] = x / (1.0 + x)
        if f == target[b, 0]:
            # the target cell, if it falls inside the crop
            dr_ = target[b, 1] - r0
            dc_ = target[b, 2] - c0
            ahead = dr_ * fr + dc_ * fc
            right = dr_ * rr + dc_ * rc
            if -radius <= ahead <= radius and -radius <= right <= radius:
                o[6, radius - ahead, right + radius] = 1.0


_local_map = batch_kernel(_local_map_py)  # ~1 us per env; BatchKernel times both builds and keeps the faster


@register_sensor("local_map")
class LocalMapSensor(Sensor):
    """float32 [7, S, S], S = 2 * local_map_radius + 1, centred on the agent, row 0 ahead of it.

    Channels: wall (walls, windows, outside = 1), furniture, stairs (+1 up, -1 down), fire (burning = 1),
    temperature ((T - ambient) / (flame - ambient), clipped to [0, 1]), smoke (x / (1 + x) with x = K * cell_m,
    the optical depth of one cell squashed to [0, 1)), target (1 on the target cell when it is on this floor).
    """

    def space(self) -> spaces.Space:
        s = 2 * int(self.config.local_map_radius) + 1
        return spaces.Box(low=-1.0, high=1.0, shape=(len(LOCAL_MAP_CHANNELS), s, s), dtype=np.float32)

    def observe(self, core) -> np.ndarray:
        r = int(self.config.local_map_radius)
        out = np.empty((core.num_envs, len(LOCAL_MAP_CHANNELS), 2 * r + 1, 2 * r + 1), np.float32)
        fp = core.fire_params
        _local_map(
            core.num_envs,
            core.kind,
            core.burn,
            core.temp,
            core.smoke,
            core.pos,
            core.heading,
            core.target,
            r,
            fp.ambient_c,
            fp.flame_c - fp.ambient_c,
            core.cell_m,
            out,
        )
        return out
