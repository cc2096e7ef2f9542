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

from firenav._jit import borrowed
from firenav.fire.kernels import BURNING
from firenav.sensors.base import Sensor, register_sensor
from firenav.sensors.local_map import crop_plan, crop_start
from firenav.sensors.route import _WALK, WAYPOINT_FIELDS, cut_off_waypoint
from firenav.world.cells import CellKind
from firenav.world.geodesic import _bfs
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
def _visible_sweep(kind, cos_half, view_range, sense_radius, start, rows, cols, fill):
    """One sweep of `_visibility_table` over every pose: count each pose's visible cells into start[p + 1], or
    (fill) write them at rows / cols[start[p]:start[p + 1]]."""
    nf, nh, nw = kind.shape
    now = np.zeros((nf, nh, nw), np.bool_)
    R = max(view_range, sense_radius)
    for f in range(nf):
        for r in range(nh):
            for c in range(nw):
                for h in range(4):
                    p = ((f * nh + r) * nw + c) * 4 + h
                    mark_visible(kind, f, r, c, h, cos_half, view_range, sense_radius, now)
                    n = 0
                    for r1 in range(max(r - R, 0), min(r + R + 1, nh)):
                        for c1 in range(max(c - R, 0), min(c + R + 1, nw)):
                            if now[f, r1, c1]:
                                now[f, r1, c1] = False
                                if fill:
                                    rows[start[p] + n] = r1
                                    cols[start[p] + n] = c1
                                n += 1
                    if not fill:
                        start[p + 1] = n


def visibility_table(kind: np.ndarray, cos_half: float, view_range: int, sense_radius: int) -> tuple:
    """Every pose's visible cells by `mark_visible` itself: (start int64 [P + 1], rows int16, cols int16), pose
    p = ((f * H + r) * W + c) * 4 + h seeing the cells start[p]:start[p + 1] of its floor (row-major order).
    What a pose sees depends on the floor plan alone, so one table serves a building's whole run (about 0.1 s
    to make on the paper building, about 2 MB)."""
    kind = np.ascontiguousarray(kind, np.uint8)
    nf, nh, nw = kind.shape
    start = np.zeros(nf * nh * nw * 4 + 1, np.int64)
    none = np.zeros(0, np.int16)
    _visible_sweep(kind, cos_half, view_range, sense_radius, start, none, none, False)
    start = np.cumsum(start)
    rows = np.empty(int(start[-1]), np.int16)
    cols = np.empty(int(start[-1]), np.int16)
    _visible_sweep(kind, cos_half, view_range, sense_radius, start, rows, cols, True)
    return start, rows, cols


@nb.njit(cache=True, nogil=True, inline="always")
def _remember(b, f, r, c, burn, temp, amb, inv_span, belief, heat, seen, changed):
    """Env b sees cell (f, r, c) now: it is seen, believed burning as it burns now, remembered at its heat."""
    seen[b, f, r, c] = True
    fire = burn[b, f, r, c] == BURNING
    if belief[b, f, r, c] != fire:
        belief[b, f, r, c] = fire
        changed[b] = True
    heat[b, f, r, c] = min(max((temp[b, f, r, c] - amb) * inv_span, 0.0), 1.0)


@nb.njit(cache=True, nogil=True)
def _update_memory(
    kind, burn, temp, pos, heading, ids, cos_half, view_range, sense_radius, now, belief, heat, seen, amb, inv_span,
    use_table, tab_start, tab_rows, tab_cols, changed,
):  # fmt: skip
    """For every env b in `ids`: mark the cells visible from its pose, copy their burn state and gas temperature
    in. Envs with use_table[b] (their plan is the table's) read the visible cells from the `_visibility_table`
    arrays; the others run `mark_visible` (the same cells: the table is made by it). changed[b] is set when a
    believed cell of env b changes (what `seen_waypoint`'s route cache keys on)."""
    nh, nw = kind.shape[2], kind.shape[3]
    R = max(view_range, sense_radius)
    # borrowed (`_jit.borrowed`: arguments, no reference counts): `_remember` runs per visible cell
    burn, temp, belief, heat = borrowed(burn), borrowed(temp), borrowed(belief), borrowed(heat)
    seen, changed, now, kind = borrowed(seen), borrowed(changed), borrowed(now), borrowed(kind)
    for i in range(ids.shape[0]):
        b = ids[i]
        f, r, c = pos[b, 0], pos[b, 1], pos[b, 2]
        if use_table[b]:
            p = ((f * nh + r) * nw + c) * 4 + heading[b]
            for j in range(tab_start[p], tab_start[p + 1]):
                _remember(
                    b,
                    f,
                    np.int64(tab_rows[j]),
                    np.int64(tab_cols[j]),
                    burn,
                    temp,
                    amb,
                    inv_span,
                    belief,
                    heat,
                    seen,
                    changed,
                )
            continue
        now[:] = False
        mark_visible(kind[b], f, r, c, heading[b], cos_half, view_range, sense_radius, now)
        for r1 in range(max(r - R, 0), min(r + R + 1, nh)):
            for c1 in range(max(c - R, 0), min(c + R + 1, nw)):
                if now[f, r1, c1]:
                    _remember(b, f, r1, c1, burn, temp, amb, inv_span, belief, heat, seen, changed)


@nb.njit(cache=True, nogil=True)
def _crop(kind, belief, heat, seen, pos, heading, radius, out):
    S = 2 * radius + 1
    # borrowed (`_jit.borrowed`: arguments, no reference counts): the crop's helpers run per pixel
    kind, belief, heat, seen, out = borrowed(kind), borrowed(belief), borrowed(heat), borrowed(seen), borrowed(out)
    for b in range(kind.shape[0]):
        o, f, r0, c0, fr, fc, rr, rc = crop_start(out, b, pos, heading)
        for i in range(S):
            for j in range(S):
                r, c = crop_plan(o, i, j, kind, b, f, r0, c0, fr, fc, rr, rc, radius, _DOOR)
                if r < 0:
                    continue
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
def _belief_distance_cached(kind, belief, target, walk, out, changed, last_target, valid, ids):
    """`_belief_distance` for envs `ids`, re-run only for those whose believed fire changed (changed[b], set by
    every write that changes a believed cell, by resets and by loads) or whose target changed since their last
    search: the field is a pure function of kind, belief and target, so this is exact. Profiling showed the
    search was half of a step of the observed-tier sensors and the comparison of whole beliefs that replaced
    it still a third of the sensor (docs/PERFORMANCE.md); the belief changes on few steps."""
    for j in range(ids.shape[0]):
        b = ids[j]
        same = valid[b] and not changed[b]
        if same:
            for i in range(3):
                if last_target[b, i] != target[b, i]:
                    same = False
        if same:
            continue
        _bfs(kind[b], belief[b], target[b : b + 1], walk, out[b])
        changed[b] = False
        last_target[b] = target[b]
        valid[b] = True


class _SeenStore:
    """The memory of what an env's camera has seen: one per env, shared by its `seen_fire` and `seen_waypoint`
    sensors (both keep exactly the same memory, so the second one's update was the same work done again)."""

    def __init__(self) -> None:
        self.belief: np.ndarray | None = None
        self.heat: np.ndarray | None = None
        self.seen: np.ndarray | None = None
        self.now: np.ndarray | None = None
        self.in_pass = False
        """Inside an observation pass (`Sensor.begin_pass`): the state cannot change, so one update serves all."""
        self.looked = False
        """The memory is up to date with the state of the current pass."""
        self.table: tuple | None = None
        """`visibility_table` of `table_kind` (None: not made, or buildings are regenerated per episode)."""
        self.table_kind: np.ndarray | None = None
        self.use_table: np.ndarray | None = None
        """bool [B]: env b's plan is the table's."""
        self.kind_version: np.ndarray | None = None
        """int64 [B]: `BatchCore.kind_version` when use_table[b] was decided."""
        self.changed: np.ndarray | None = None
        """bool [B]: env b's belief may have changed since `seen_waypoint` last searched on it."""


class _SeenMemory(Sensor):
    """Shared per-env memory of what the camera has seen (restarted by `on_reset`)."""

    def __init__(self, config, building) -> None:
        super().__init__(config, building)
        fov = float(config.camera_fov_deg)
        if not 0.0 < fov <= 360.0:
            raise ValueError(f"camera_fov_deg must be in (0, 360], got {fov!r}")
        self.cos_half = math.cos(math.radians(min(fov, 359.999) / 2.0))  # as FireMemory
        self._store = _SeenStore()

    def link(self, sensors: list[Sensor]) -> None:
        """Share the memory of the first other seen-memory sensor of the same env (same camera cone)."""
        for other in sensors:
            if other is self:
                return
            if isinstance(other, _SeenMemory) and other.cos_half == self.cos_half:
                self._store = other._store
                return

    def begin_pass(self) -> None:
        self._store.in_pass = True
        self._store.looked = False

    def end_pass(self) -> None:
        self._store.in_pass = False
        self._store.looked = False

    @property
    def belief(self) -> np.ndarray | None:
        return self._store.belief

    @property
    def heat(self) -> np.ndarray | None:
        return self._store.heat

    @property
    def seen(self) -> np.ndarray | None:
        return self._store.seen

    def _ensure(self, core) -> None:
        st = self._store
        shp = core.kind.shape
        if st.belief is None or st.belief.shape != shp:
            st.belief = np.zeros(shp, np.bool_)
            st.heat = np.zeros(shp, np.float32)
            st.seen = np.zeros(shp, np.bool_)
            st.now = np.zeros(shp[1:], np.bool_)
            st.use_table = np.zeros(shp[0], np.bool_)
            st.kind_version = np.full(shp[0], -1, np.int64)
            st.changed = np.ones(shp[0], np.bool_)

    def on_reset(self, core, env_ids: np.ndarray) -> None:
        self._ensure(core)
        st = self._store
        ids = np.asarray(env_ids, np.int64)
        st.belief[ids] = False
        st.heat[ids] = 0.0
        st.seen[ids] = False
        st.changed[ids] = True
        st.looked = False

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
        self._store.looked = False
        self._store.changed[:] = True

    def _tables(self, core) -> None:
        """Decide, for envs whose plan changed (`BatchCore.kind_version`), whether they read the visibility
        table; the table is made from the first plan seen, unless buildings are regenerated per episode (a table
        per building would cost more than the updates of its episode)."""
        st = self._store
        ver = getattr(core, "kind_version", None)
        if ver is None:  # a core without plan versions: never the table
            return
        stale = np.flatnonzero(ver != st.kind_version)
        if stale.size == 0:
            return
        if st.table is None and not self.config.regenerate_each_episode:
            kb = core.kind[int(stale[0])]
            st.table = visibility_table(kb, self.cos_half, VIEW_RANGE, SENSE_RADIUS)
            st.table_kind = kb.copy()
        for b in stale:
            st.use_table[b] = st.table is not None and np.array_equal(core.kind[b], st.table_kind)
            st.kind_version[b] = ver[b]

    def _look(self, core, ids: np.ndarray | None = None) -> None:
        """Update the memory from the current pose of envs `ids` (all by default; idempotent within one state).
        Inside an observation pass the first sensor's update of all envs serves the others."""
        self._ensure(core)
        st = self._store
        if ids is None:
            if st.in_pass and st.looked:
                return
            ids = np.arange(core.num_envs)
            st.looked = st.in_pass
        self._tables(core)
        tab = st.table if st.table is not None else _NO_TABLE
        fp = core.fire_params
        _update_memory(
            core.kind,
            core.burn,
            core.temp,
            core.pos,
            core.heading,
            ids,
            self.cos_half,
            VIEW_RANGE,
            SENSE_RADIUS,
            st.now,
            st.belief,
            st.heat,
            st.seen,
            float(fp.ambient_c),
            1.0 / float(fp.flame_c - fp.ambient_c),
            st.use_table,
            *tab,
            st.changed,
        )


_NO_TABLE = (np.zeros(1, np.int64), np.zeros(0, np.int16), np.zeros(0, np.int16))


def _crop_rows(core, memory: _SeenMemory, ids: np.ndarray, out: np.ndarray) -> None:
    """The `seen_fire` crop of envs `ids` into out[ids]."""
    tmp = np.empty((ids.size,) + out.shape[1:], np.float32)
    _crop(
        core.kind[ids],
        memory.belief[ids],
        memory.heat[ids],
        memory.seen[ids],
        core.pos[ids],
        core.heading[ids],
        SEEN_FIRE_RADIUS,
        tmp,
    )
    out[ids] = tmp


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

    def observe_rows(self, core, ids: np.ndarray, prev: np.ndarray) -> np.ndarray:
        self._look(core, ids)
        out = prev.copy()
        _crop_rows(core, self, ids, out)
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

    def _route(self, core, ids: np.ndarray) -> np.ndarray:
        """The waypoint vectors of envs `ids` (rows in the order of ids), after the memory was updated."""
        B = core.num_envs
        if getattr(self, "_field", None) is None or self._field.shape != core.dist.shape:
            self._field = np.empty_like(core.dist)
            self._last_target = np.zeros((B, 3), core.target.dtype)
            self._valid = np.zeros(B, np.bool_)
        _belief_distance_cached(
            core.kind,
            self.belief,
            core.target,
            _WALK,
            self._field,
            self._store.changed,
            self._last_target,
            self._valid,
            ids,
        )
        return cut_off_waypoint(core, self._field, ids)

    def observe(self, core) -> np.ndarray:
        self._look(core)
        return self._route(core, np.arange(core.num_envs))

    def observe_rows(self, core, ids: np.ndarray, prev: np.ndarray) -> np.ndarray:
        self._look(core, ids)
        out = prev.copy()
        out[ids] = self._route(core, ids)
        return out
