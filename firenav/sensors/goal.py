"""Low-dimensional sensors: the agent's pose and the GPS+compass-style goal vector."""

from __future__ import annotations

import numba as nb
import numpy as np
from gymnasium import spaces

from firenav.sensors.base import Sensor, register_sensor
from firenav.world.motion import DC, DR


@register_sensor("pose")
class PoseSensor(Sensor):
    """int32 [4]: floor, row, col, heading (0 N, 1 E, 2 S, 3 W)."""

    def space(self) -> spaces.Space:
        f, h, w = self.building.shape
        return spaces.Box(low=0, high=np.array([f - 1, h - 1, w - 1, 3]), shape=(4,), dtype=np.int32)

    def observe(self, core) -> np.ndarray:
        out = np.empty((core.num_envs, 4), np.int32)
        out[:, :3] = core.pos
        out[:, 3] = core.heading
        return out


@register_sensor("pointgoal")
class PointGoalSensor(Sensor):
    """float32 [4]: distance to the target in metres (in plane), sin and cos of its bearing relative to the
    heading (positive to the right), and the floor difference (target floor - agent floor).

    Like Habitat's PointGoal-with-GPS+compass sensor, with the bearing as (sin, cos) so it has no wrap-around.
    """

    def space(self) -> spaces.Space:
        f, h, w = self.building.shape
        dmax = float(np.hypot(h, w) * self.building.cell_m)
        return spaces.Box(
            low=np.array([0.0, -1.0, -1.0, -(f - 1)], np.float32),
            high=np.array([dmax, 1.0, 1.0, f - 1], np.float32),
            dtype=np.float32,
        )

    def observe(self, core) -> np.ndarray:
        out = np.empty((core.num_envs, 4), np.float32)
        _pointgoal(core.pos, core.heading, core.target, core.cell_m, out)
        return out


@nb.njit(cache=True, nogil=True)
def _pointgoal(pos, heading, target, cell_m, out):
    for b in range(pos.shape[0]):
        vr = float(target[b, 1] - pos[b, 1])
        vc = float(target[b, 2] - pos[b, 2])
        h = heading[b]
        fwd = vr * DR[h] + vc * DC[h]
        right = vr * DR[(h + 1) % 4] + vc * DC[(h + 1) % 4]
        d = np.sqrt(vr * vr + vc * vc)
        out[b, 0] = d * cell_m
        out[b, 1] = right / d if d > 0 else 0.0
        out[b, 2] = fwd / d if d > 0 else 1.0
        out[b, 3] = target[b, 0] - pos[b, 0]


@register_sensor("vitals")
class VitalsSensor(Sensor):
    """float32 [2]: the firefighter's heat dose so far (ISO 13571 FED, 1 = incapacitated, clipped to [0, 1])
    and the gas temperature at its cell as (T - ambient) / (flame - ambient) in [0, 1] (what its suit
    sensors read)."""

    def space(self) -> spaces.Space:
        return spaces.Box(low=0.0, high=1.0, shape=(2,), dtype=np.float32)

    def observe(self, core) -> np.ndarray:
        out = np.empty((core.num_envs, 2), np.float32)
        b = np.arange(core.num_envs)
        fp = core.fire_params
        out[:, 0] = np.clip(core.heat_dose, 0.0, 1.0)
        t = core.temp[b, core.pos[:, 0], core.pos[:, 1], core.pos[:, 2]]
        out[:, 1] = np.clip((t - fp.ambient_c) / (fp.flame_c - fp.ambient_c), 0.0, 1.0)
        return out
