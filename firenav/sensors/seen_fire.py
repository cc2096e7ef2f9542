"""Fire memory from the agent's own camera: `seen_fire` (an egocentric crop) and `seen_waypoint` (a route on it).

What a firefighter knows of the fire is what they have seen of it: tier 'observed'
(../shared/reference/perceiving-agent.md: D*-Lite-style replanning on one's own observations is the bar for a
learned agent with a floor plan). Both sensors keep, per env, the fire as last seen in every cell, with exactly
the visibility rule of D* Lite's `firenav.planners.visibility.FireMemory` (camera cone of `camera_fov_deg` up to
20 cells with line of sight through no wall or window, plus every cell within 1), updated each time the
sensor observes (after every reset and every step; observing twice in one state changes nothing). The memory
restarts at each episode start.

- `seen_fire` float32 [6, S, S], S = 2 * SEEN_FIRE_RADIUS + 1, centred on the agent, row 0 ahead of it (the
  rotation of `local_map`). Channels: wall (walls, windows, outside = 1), door, stairs (+1 up, -1 down) — the
  pre-incident floor plan — then seen_burning (1 where the cell burned when last seen), seen_heat (gas
  temperature when last seen, (T - ambient) / (flame - ambient) clipped to [0, 1]) and seen (1 where the camera
  has ever seen the cell). Cells never seen read 0 in the fire channels, as in FireMemory.
- `seen_waypoint` float32 [8]: the `fire_waypoint` vector computed on the remembered fire instead of the true
  one: the next move on the shortest path avoiding the cells believed burning, plus `cut_off` (no such path; the
  other entries then follow the fire-ignoring path). An agent reading it must beat `dstar-lite` to claim
  anything, since that is what it reads.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from gymnasium import spaces

from firenav.fire.kernels import BURNING
from firenav.sensors.base import Sensor, register_sensor
from firenav.sensors.route import _UNREACHABLE, _WALK, WAYPOINT_FIELDS, _waypoint
from firenav.world.cells import CellKind
from firenav.world.geodesic import _bfs
from firenav.world.motion import DC, DR
from firenav.world.visibility import mark_visible  # the rule D* Lite's FireMemory applies

SEEN_FIRE_CHANNELS = ("wall", "door", "stairs", "seen_burning", "seen_heat", "seen")
SEEN_FIRE_RADIUS = 7
"""Crop radius in cells (15 x 15): the camera sees up to 20 cells, the crop keeps the part that matters next."""
VIEW_RANGE = 20
SENSE_RADIUS = 1
"""FireMemory's defaults, which D* Lite uses."""

_WALL = np.uint8(CellKind.WALL)
_WINDOW = np.uint8(CellKind.WINDOW)
_DOOR = np.uint8(CellKind.DOOR)
_UP = np.uint8(CellKind.STAIRS_UP)
_DOWN = np.uint8(CellKind.STAIRS_DOWN)


@nb.njit(cache=True, nogil=True)
def _update_memory(
    kind, burn, temp, pos, heading, cos_half, view_range, sense_radius, now, belief, heat, seen, amb, inv_span
):
    """For every env: mark the cells visible from its pose, copy their burn state and gas temperature in."""
    for b in range(kind.shape[0]):
        f, r, c = pos[b, 0], pos[b, 1], pos[b, 2]
        now[:] = False
        mark_visible(kind[b], f, r, c, heading[b], cos_half, view_range, sense_radius, now)
        R = max(view_range, sense_radius)
        nh, nw = kind.shape[2], kind.shape[3]
        for r1 in range(max(r - R, 0), min(r + R + 1, nh)):
            for c1 in range(max(c - R, 0), min(c + R + 1, nw)):
                if now[f, r1, c1]:
                    seen[b, f, r1, c1] = True
                    belief[b, f, r1, c1] = burn[b, f, r1, c1] == BURNING
                    heat[b, f, r1, c1] = min(max((temp[b, f, r1, c1] - amb) * inv_span, 0.0), 1.0)


@nb.njit(cache=True, nogil=True)
def _crop(kind, belief, heat, seen, pos, heading, radius, out):
    B = kind.shape[0]
    nh, nw = kind.shape[2], kind.shape[3]
    S = 2 * radius + 1
    for b in range(B):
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
                elif k == _DOOR:
                    o[1, i, j] = 1.0
                elif k == _UP:
                    o[2, i, j] = 1.0
                elif k == _DOWN:
                    o[2, i, j] = -1.0
                if belief[b, f, r, c]:
                    o[3, i, j] = 1.0
                o[4, i, j] = heat[b, f, r, c]
                if seen[b, f, r, c]:
                    o[5, i, j] = 1.0


@nb.njit(cache=True, nogil=True)
def _belief_distance(kind, belief, target, walk, out):
    for b in range(kind.shape[0]):
        _bfs(kind[b], belief[b], target[b : b + 1], walk, out[b])


@nb.njit(cache=True, nogil=True)
def _belief_distance_cached(kind, belief, target, walk, out, last_belief, last_target, valid):
    """`_belief_distance`, re-run only for envs whose believed fire or target changed since their last search
    (the field is a pure function of kind, belief and target, so this is exact). Profiling showed the search
    was half of a step of the observed-tier sensors (docs/PERFORMANCE.md); the belief changes on few steps."""
    nf, nh, nw = kind.shape[1], kind.shape[2], kind.shape[3]
    for b in range(kind.shape[0]):
        same = valid[b]
        if same:
            for i in range(3):
                if last_target[b, i] != target[b, i]:
                    same = False
        if same:
            for f in range(nf):
                for r in range(nh):
                    for c in range(nw):
                        if belief[b, f, r, c] != last_belief[b, f, r, c]:
                            same = False
                            break
                    if not same:
                        break
                if not same:
                    break
        if same:
            continue
        _bfs(kind[b], belief[b], target[b : b + 1], walk, out[b])
        last_belief[b] = belief[b]
        last_target[b] = target[b]
        valid[b] = True


class _SeenMemory(Sensor):
    """Shared per-env memory of what the camera has seen (restarted by `on_reset`)."""

    def __init__(self, config, building) -> None:
        super().__init__(config, building)
        fov = float(config.camera_fov_deg)
        if not 0.0 < fov <= 360.0:
            raise ValueError(f"camera_fov_deg must be in (0, 360], got {fov!r}")
        self.cos_half = math.cos(math.radians(min(fov, 359.999) / 2.0))  # as FireMemory
        self.belief: np.ndarray | None = None

    def _ensure(self, core) -> None:
        shp = core.kind.shape
        if self.belief is None or self.belief.shape != shp:
            self.belief = np.zeros(shp, np.bool_)
            self.heat = np.zeros(shp, np.float32)
            self.seen = np.zeros(shp, np.bool_)
            self._now = np.zeros(shp[1:], np.bool_)

    def on_reset(self, core, env_ids: np.ndarray) -> None:
        self._ensure(core)
        ids = np.asarray(env_ids, np.int64)
        self.belief[ids] = False
        self.heat[ids] = 0.0
        self.seen[ids] = False

    def state_dict(self) -> dict[str, np.ndarray]:
        """What each env's camera has seen so far: believed fire, remembered heat, cells seen."""
        if self.belief is None:
            return {}
        return {"belief": self.belief.copy(), "heat": self.heat.copy(), "seen": self.seen.copy()}

    def load_state_dict(self, core, state: dict[str, np.ndarray]) -> None:
        if not state:
            return
        self._ensure(core)
        self._load_arrays(state, {"belief": self.belief, "heat": self.heat, "seen": self.seen})

    def _look(self, core) -> None:
        """Update the memory from every env's current pose (idempotent within one state)."""
        self._ensure(core)
        fp = core.fire_params
        _update_memory(
            core.kind,
            core.burn,
            core.temp,
            core.pos,
            core.heading,
            self.cos_half,
            VIEW_RANGE,
            SENSE_RADIUS,
            self._now,
            self.belief,
            self.heat,
            self.seen,
            float(fp.ambient_c),
            1.0 / float(fp.flame_c - fp.ambient_c),
        )


@register_sensor("seen_fire")
class SeenFireSensor(_SeenMemory):
    """float32 [6, 15, 15]: egocentric crop of the floor plan and of the fire and hot gas seen so far (module
    docstring). Stateful: it remembers, per env, what the camera has seen since the episode started."""

    def space(self) -> spaces.Space:
        s = 2 * SEEN_FIRE_RADIUS + 1
        return spaces.Box(low=-1.0, high=1.0, shape=(len(SEEN_FIRE_CHANNELS), s, s), dtype=np.float32)

    def observe(self, core) -> np.ndarray:
        self._look(core)
        s = 2 * SEEN_FIRE_RADIUS + 1
        out = np.empty((core.num_envs, len(SEEN_FIRE_CHANNELS), s, s), np.float32)
        _crop(core.kind, self.belief, self.heat, self.seen, core.pos, core.heading, SEEN_FIRE_RADIUS, out)
        return out


@register_sensor("seen_waypoint")
class SeenWaypointSensor(_SeenMemory):
    """float32 [8]: `fire_waypoint` on the fire seen so far (tier 'observed'; module docstring)."""

    def space(self) -> spaces.Space:
        return spaces.Box(low=0.0, high=1.0, shape=(len(WAYPOINT_FIELDS) + 1,), dtype=np.float32)

    def on_reset(self, core, env_ids: np.ndarray) -> None:
        super().on_reset(core, env_ids)
        if getattr(self, "_valid", None) is not None and self._valid.shape[0] == core.num_envs:
            self._valid[np.asarray(env_ids, np.int64)] = False  # a new episode may stand in a new building

    def load_state_dict(self, core, state: dict[str, np.ndarray]) -> None:
        super().load_state_dict(core, state)
        self._field = None  # the route cache is derived, not state: rebuilt on the next observe

    def observe(self, core) -> np.ndarray:
        self._look(core)
        B = core.num_envs
        if getattr(self, "_field", None) is None or self._field.shape != core.dist.shape:
            self._field = np.empty_like(core.dist)
            self._last_belief = np.zeros(core.kind.shape, np.bool_)
            self._last_target = np.zeros((B, 3), core.target.dtype)
            self._valid = np.zeros(B, np.bool_)
        _belief_distance_cached(
            core.kind, self.belief, core.target, _WALK, self._field, self._last_belief, self._last_target, self._valid
        )
        out = np.empty((B, len(WAYPOINT_FIELDS) + 1), np.float32)
        _waypoint(core.kind, self._field, core.pos, core.heading, out[:, :-1])
        bidx = np.arange(B)
        reach = self._field[bidx, core.pos[:, 0], core.pos[:, 1], core.pos[:, 2]] < _UNREACHABLE
        out[:, -1] = ~reach
        if not reach.all():
            idx = np.flatnonzero(~reach)
            tmp = np.empty((idx.size, len(WAYPOINT_FIELDS)), np.float32)
            _waypoint(core.kind[idx], core.dist[idx], core.pos[idx], core.heading[idx], tmp)
            out[idx, :-1] = tmp
        return out
