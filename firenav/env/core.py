"""Batched simulator state and its step: the functional core under the Gymnasium shells.

`BatchCore` owns batch-first arrays for B envs (static building arrays, fire state, agent state) and advances
all of them with one numba call (`env.kernels.step_batch`). A single env is the B = 1 case.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firenav.env import kernels as AK
from firenav.env.config import EnvConfig
from firenav.fire.kernels import neighbour_masks
from firenav.fire.scenario import MAX_FLAREUPS, EpisodeSpec, FireInit, init_fire
from firenav.world.building import Building
from firenav.world.geodesic import UNREACHABLE, distance_field


def resolve_building(plan: object, generator: dict | None = None) -> Building:
    """A Building from a plan argument: a Building, 'paper' / 'tiny', a path, or None (procedural)."""
    if isinstance(plan, Building):
        return plan
    if plan is None:
        from firenav.world.generator import generate_building

        return generate_building(**(generator or {}))
    if isinstance(plan, (str, bytes)) or hasattr(plan, "__fspath__"):
        from firenav.world.builtin import resolve_scenario

        return resolve_scenario(str(plan))
    raise TypeError(f"plan must be a Building, a built-in name, a path or None, got {type(plan).__name__}")


@dataclass
class Episode:
    """What was drawn at reset for one env."""

    spec: EpisodeSpec
    building: Building


class BatchCore:
    """State arrays of `num_envs` envs and their reset / step."""

    def __init__(self, config: EnvConfig, num_envs: int, building: Building | None = None) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.config = config
        self.num_envs = B = int(num_envs)
        self.building = building if building is not None else resolve_building(config.plan, config.generator)
        if len(self.building.targets) == 0:
            raise ValueError(f"plan {self.building.name!r} has no target cells ('T'): the env needs at least one")
        if len(self.building.starts) == 0:
            raise ValueError(f"plan {self.building.name!r} has no start cells ('A'): the env needs at least one")
        self.buildings: list[Building] = [self.building] * B
        F, H, W = self.building.shape
        self.shape = (F, H, W)
        self.cell_m = float(self.building.cell_m)
        self.fire_params = config.fire.params
        self._fire_p = self.fire_params.as_array()
        self.k_fire = int(config.fire.fire_steps_per_agent_step)
        self.step_seconds = self.k_fire * self.fire_params.dt_s
        shp = (B, F, H, W)
        self.kind = np.empty(shp, np.uint8)
        self.kind[:] = self.building.kind
        # read-only like Building.kind, so every kernel sees one array type for the plan: numba compiles a function
        # once per signature, and a writable copy here beside the read-only plan elsewhere compiled the fire
        # kernels twice (about a third of the first run's compile time); `set_kind` writes it
        self.kind.setflags(write=False)
        self._kind_version = np.zeros(B, np.int64)  # bumped by set_kind: sensors that cache per plan look here
        self.nbr = np.empty(shp, np.uint16)
        self.nbr[:] = neighbour_masks(self.building.kind)
        self.dist = np.zeros(shp, np.int32)
        self.fuel = np.zeros(shp, np.float32)
        self.burn = np.zeros(shp, np.uint8)
        self.temp = np.full(shp, self.fire_params.ambient_c, np.float32)
        self.smoke = np.zeros(shp, np.float32)
        # fire-step scratch, one per chunk of envs a kernel thread steps (not per env): it stays hot in cache
        import numba

        scratch = (max(1, min(int(numba.config.NUMBA_NUM_THREADS), B)), F, H, W)
        self._sb = np.zeros(scratch, np.uint8)
        self._st = np.zeros(scratch, np.float32)
        self._ss = np.zeros(scratch, np.float32)
        self.trail = np.zeros(shp, np.bool_)
        self.keys = np.zeros(B, np.uint64)
        self.fire_t = np.zeros(B, np.int64)
        self.coverage = np.zeros(B, np.float64)
        self.flareups = np.full((B, MAX_FLAREUPS, 5), -1, np.int64)
        self.n_flareups = np.zeros(B, np.int64)
        self.pos = np.zeros((B, 3), np.int64)
        self.start = np.zeros((B, 3), np.int64)
        self.heading = np.zeros(B, np.int64)
        self.target = np.zeros((B, 3), np.int64)
        self.t = np.zeros(B, np.int64)
        self.heat_dose = np.zeros(B, np.float64)
        self.outcome = np.zeros(B, np.int8)
        self.reward = np.zeros(B, np.float64)
        self.stats = np.zeros((B, 3), np.int64)
        self.fire_dist = np.zeros(B, np.float64)
        self.coverage_now = np.zeros(B, np.float64)
        self.episode_seed = np.zeros(B, np.int64)
        self.scenario = config.fire.scenario()
        self._dose_min_per_step = self.step_seconds / 60.0
        self._all = np.ones(B, np.bool_)
        self._dist_memo: dict = {}
        #: episodes that resets without options draw from (uniformly, with the env's generator) instead of
        #: drawing start, target, heading and fire freely: e.g. oracle-certified training episodes
        #: (`FireVectorEnv.set_episode_pool`); empty = draw freely
        self.episode_pool: tuple[EpisodeSpec, ...] = ()
        #: the building of each pool episode (parallel to episode_pool) for a pool across buildings; empty: the
        #: pool's episodes are of each env's current building
        self.episode_pool_buildings: tuple[Building, ...] = ()
        self._records()

    def state_arrays(self) -> tuple[str, ...]:
        """Names of the arrays that hold the envs' dynamic state: every public per-env array except the layout
        (`kind`, `nbr`, fixed by the buildings), so a subclass's own arrays (the wildfire core's) count too.
        Private arrays (leading underscore) are kernel scratch, one per thread chunk, and never state: a state
        saved under 2 numba threads must load under 1."""
        return tuple(
            sorted(
                k
                for k, v in vars(self).items()
                if isinstance(v, np.ndarray)
                and not k.startswith("_")
                and k not in ("kind", "nbr")
                and v.ndim >= 1
                and v.shape[0] == self.num_envs
            )
        )

    # --- reset ---------------------------------------------------------------------------------------
    def draw_spec(self, b: int, rng: np.random.Generator, options: dict | None = None) -> EpisodeSpec:
        """Pick start, target, heading, fire seed and coverage for env b (options override each); env b's
        building becomes the episode's (see `draw_episode`) and `reset_env` then uses it."""
        spec, bld, dist = self.draw_episode(b, rng, options)
        self.buildings[b] = bld
        self._last_dist = dist
        return spec

    def target_distance(self, bld: Building, target: tuple[int, int, int]) -> np.ndarray:
        """Geodesic distance field to `target` (ignoring fire), memoised per layout and target: read-only."""
        key = (bld.kind.shape, bld.kind.tobytes(), tuple(target))
        hit = self._dist_memo.get(key)
        if hit is None:
            hit = distance_field(bld.kind, np.array([target]))
            hit.flags.writeable = False
            self._dist_memo[key] = hit
            while len(self._dist_memo) > 256:
                self._dist_memo.pop(next(iter(self._dist_memo)))
        return hit

    def draw_episode(
        self, b: int, rng: np.random.Generator, options: dict | None = None
    ) -> tuple[EpisodeSpec, Building, np.ndarray]:
        """`draw_spec` without side effects: (spec, the episode's building, distance field to its target).
        Draws from `rng` exactly as draw_spec does."""
        if not options and self.episode_pool:
            k = int(rng.integers(len(self.episode_pool)))
            s = self.episode_pool[k]
            options = {
                "start": s.start,
                "target": s.target,
                "heading": s.heading,
                "fire_seed": s.seed,
                "coverage": s.coverage,
            }
            if self.episode_pool_buildings:  # a pool across buildings: the episode brings its own
                options["building"] = self.episode_pool_buildings[k]
        options = dict(options or {})
        unknown = set(options) - {"start", "target", "heading", "fire_seed", "coverage", "building"}
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown)}; "
                "known: start, target, heading, fire_seed, coverage, building"
            )
        if "building" in options:
            bld = options["building"]
            if not isinstance(bld, Building) or bld.shape != self.shape:
                raise ValueError(f"reset option 'building' must be a Building of shape {self.shape}")
        elif self.config.regenerate_each_episode:
            from firenav.world.generator import generate_building

            gen = dict(self.config.generator)
            gen["seed"] = int(rng.integers(2**31))
            bld = generate_building(**gen)
        else:
            bld = self.buildings[b]
        lo, hi = self.config.coverage_range
        coverage = float(options.get("coverage", lo if lo == hi else rng.uniform(lo, hi)))
        if not 0.0 <= coverage <= 1.0:
            raise ValueError(f"reset option coverage must be in [0, 1], got {coverage!r}")
        target = options.get("target")
        start = options.get("start")
        if target is not None:
            target = _cell(bld, target, "target")
        if start is not None:
            start = _cell(bld, start, "start")
        dist = None
        for _ in range(64):
            tg = target if target is not None else tuple(int(x) for x in bld.targets[rng.integers(len(bld.targets))])
            dist = self.target_distance(bld, tg)
            if start is not None:
                st = start
            else:
                ok = dist[bld.starts[:, 0], bld.starts[:, 1], bld.starts[:, 2]] < UNREACHABLE
                ok &= ~np.all(bld.starts == np.array(tg), axis=1)
                if not ok.any():
                    if target is not None:
                        raise ValueError(f"target {tg} is not reachable from any start cell of {bld.name!r}")
                    continue
                cand = bld.starts[ok]
                st = tuple(int(x) for x in cand[rng.integers(len(cand))])
            if dist[st] < UNREACHABLE:
                break
            if start is not None and target is not None:
                raise ValueError(f"target {tg} is not reachable from start {st} in {bld.name!r}")
        else:
            raise ValueError(f"could not find a reachable start/target pair in {bld.name!r}")
        heading = int(options.get("heading", rng.integers(4)))
        if heading not in (0, 1, 2, 3):
            raise ValueError(f"reset option heading must be 0 (N), 1 (E), 2 (S) or 3 (W), got {heading!r}")
        seed = int(options.get("fire_seed", rng.integers(2**62)))
        return EpisodeSpec(start=tuple(st), target=tuple(tg), heading=heading, seed=seed, coverage=coverage), bld, dist

    def fire_job(self, spec: EpisodeSpec, bld: Building) -> tuple:
        """The `init_fire` arguments of an episode (for `fire.scenario.init_fires`)."""
        return bld.kind, bld.cell_m, spec, self.scenario.with_coverage(spec.coverage)

    def set_kind(self, b: int, kind: np.ndarray) -> None:
        """Lay env b's plan into the read-only `kind` (and its neighbour masks)."""
        self.kind.setflags(write=True)
        try:
            self.kind[b] = kind
        finally:
            self.kind.setflags(write=False)
        self.nbr[b] = neighbour_masks(kind)
        self._kind_version[b] += 1

    @property
    def kind_version(self) -> np.ndarray:
        """int64 [B]: how many times env b's plan was laid anew (`set_kind`); derived data kept per plan
        (e.g. the seen-fire visibility table) is valid while it stays the same. Read-only view."""
        v = self._kind_version.view()
        v.flags.writeable = False
        return v

    def reset_env(
        self,
        b: int,
        spec: EpisodeSpec,
        *,
        building: Building | None = None,
        dist: np.ndarray | None = None,
        fire: FireInit | None = None,
    ) -> None:
        """Lay out env b for the episode `spec` (fire developed to its starting state). A prefetched episode
        brings its own `building`, target distance field `dist` and `fire` (made by
        `init_fire(*fire_job(spec, building))`); otherwise they come from the last `draw_spec`."""
        if building is not None:
            self.buildings[b] = building
        bld = self.buildings[b]
        if not np.array_equal(self.kind[b], bld.kind):
            self.set_kind(b, bld.kind)
        if dist is None:
            dist = (
                self._last_dist
                if getattr(self, "_last_dist", None) is not None
                else self.target_distance(bld, spec.target)
            )
        self._last_dist = None
        self.dist[b] = dist
        init = fire if fire is not None else init_fire(*self.fire_job(spec, bld))
        self.fuel[b], self.burn[b], self.temp[b], self.smoke[b] = init.fuel, init.burn, init.temp, init.smoke
        self.keys[b] = init.key
        self.fire_t[b] = init.t0
        self.flareups[b] = init.flareups
        self.n_flareups[b] = init.n_flareups
        self.coverage[b] = spec.coverage
        self.pos[b] = spec.start
        self.start[b] = spec.start
        self.target[b] = spec.target
        self.heading[b] = spec.heading
        self.t[b] = 0
        self.heat_dose[b] = 0.0
        self.outcome[b] = AK.RUNNING
        self.reward[b] = 0.0
        self.stats[b] = 0
        self.trail[b] = False
        self.trail[b, spec.start[0], spec.start[1], spec.start[2]] = True
        self.episode_seed[b] = spec.seed
        self.fire_dist[b] = AK.nearest_fire_cells(
            self.burn[b], spec.start[0], spec.start[1], spec.start[2], AK.FIRE_DISTANCE_CAP_CELLS
        )
        from firenav.fire.kernels import burning_fraction

        self.coverage_now[b] = burning_fraction(self.kind[b], self.burn[b])
        if self.burn[b, spec.start[0], spec.start[1], spec.start[2]] == 1:
            self.outcome[b] = AK.BURNT  # cannot happen with the ignition margin, kept as a guard

    # --- step ---------------------------------------------------------------------------------------
    def _records(self) -> None:
        """The kernel's named records over this core's arrays. They hold the arrays themselves, so every state
        change goes in place (`arr[...] = ...`, as `reset_env` and `load_state_dict` do), never by rebinding."""
        self._layout = AK.Layout(self.kind, self.nbr, self.dist)
        self._fire = AK.FireArrays(
            self.fuel,
            self.burn,
            self.temp,
            self.smoke,
            self.keys,
            self.fire_t,
            self.coverage,
            self.flareups,
            self.n_flareups,
            self.coverage_now,
        )
        self._scratch = AK.FireScratch(self._sb, self._st, self._ss)
        self._agent = AK.AgentArrays(
            self.pos,
            self.heading,
            self.target,
            self.t,
            self.heat_dose,
            self.outcome,
            self.reward,
            self.stats,
            self.fire_dist,
            self.trail,
        )
        self._params = AK.StepParams(
            self.k_fire, int(self.config.max_steps), self.cell_m**2, self._dose_min_per_step, self._fire_p
        )
        self._reward_params = self.config.reward.params()
        # what the kernel receives: the same records as plain tuples (see `env.kernels._step_batch_py`)
        self._kernel_records = tuple(
            tuple(r) for r in (self._layout, self._fire, self._scratch, self._agent, self._params, self._reward_params)
        )

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> None:
        """One agent step for every env with active[b] (all by default); results land in the state arrays."""
        AK.step_batch(self.num_envs, actions, self._all if active is None else active, *self._kernel_records)

    # --- views ----------------------------------------------------------------------------------------
    def distance_to_target(self) -> np.ndarray:
        """int64 [B]: geodesic moves from each agent to its target, ignoring fire (-1 if unreachable)."""
        b = np.arange(self.num_envs)
        d = self.dist[b, self.pos[:, 0], self.pos[:, 1], self.pos[:, 2]].astype(np.int64)
        d[d >= UNREACHABLE] = -1
        return d


def _cell(bld: Building, value: object, what: str) -> tuple[int, int, int]:
    try:
        f, r, c = (int(x) for x in value)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise ValueError(f"reset option {what} must be (floor, row, col), got {value!r}") from None
    if not bld.is_walkable(f, r, c):
        raise ValueError(f"reset option {what}={(f, r, c)} is not a walkable cell of {bld.name!r}")
    return f, r, c
