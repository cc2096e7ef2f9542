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


def _local_map_py(kind, burn, temp, smoke, pos, heading, target, radius, amb, span, smoke_scale, out):
    B = kind.shape[0]
    nh, nw = kind.shape[2], kind.shape[3]
    S = 2 * radius + 1
    inv_span = 1.0 / span
    for b in nb.prange(B):
        f, r0, c0 = pos[b, 0], pos[b, 1], pos[b, 2]
        h = heading[b]
        fr, fc = DR[h], DC[h]
        rr, rc = DR[(h + 1) % 4], DC[(h + 1) % 4]
        o = out[b]
        o[:] = 0.0
        for i in range(S):
            ahead = radius - i
            for j in range(S):
                right = j - radius
                r = r0 + ahead * fr + right * rr
                c = c0 + ahead * fc + right * rc
                if r < 0 or r >= nh or c < 0 or c >= nw:
                    o[0, i, j] = 1.0
                    continue
                k = kind[b, f, r, c]
                if k == _WALL or k == _WINDOW:
                    o[0, i, j] = 1.0
                elif k == _FURN:
                    o[1, i, j] = 1.0
                elif k == _UP:
                    o[2, i, j] = 1.0
                elif k == _DOWN:
                    o[2, i, j] = -1.0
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
