"""The native batched vector env: all envs advance in one numba call over batch-first arrays."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from firenav.env import kernels as AK
from firenav.env.config import EnvConfig
from firenav.env.core import BatchCore
from firenav.env.fire_env import observation_space
from firenav.fire.scenario import EpisodeSpec, FireInit
from firenav.sensors import make_sensor
from firenav.sensors.base import link_sensors, observe_all, observe_rows
from firenav.world.building import Building

_OUTCOME_NAMES = np.array(AK.OUTCOME_NAMES, dtype=object)
FIRE_CACHE_SIZE = 4096
"""Developed fires of pool episodes kept per vector env (about 40 kB each on the paper building; a pool across
buildings holds a few thousand episodes)."""


@dataclass
class _NextEpisode:
    """An env's next episode, drawn ahead of its reset."""

    rng_state: dict
    """The env's generator state before the draw."""
    spec: EpisodeSpec
    building: Building
    dist: np.ndarray
    fire: FireInit


class FireVectorEnv(VectorEnv):
    """`num_envs` FireEnvs stepped together (same kwargs as FireEnv, plus autoreset_mode).

    Env i seeded with `seed + i` behaves exactly like `FireEnv().reset(seed=seed + i)` followed by the same
    actions. Autoreset follows Gymnasium: NEXT_STEP (default: the step after an episode ends resets that env,
    ignoring its action, with reward 0) or SAME_STEP (the env resets inside the step that ended it; the final
    observation and info are under info["final_obs"] / info["final_info"], masked by info["_final_obs"]).
    Info values are arrays over envs.
    """

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self, num_envs: int, autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs: Any
    ) -> None:
        self.config = EnvConfig.from_kwargs(**kwargs)
        if self.config.render_mode == "human":
            raise ValueError("render_mode='human' is not supported by the vector env; use 'rgb_array'")
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        if self.autoreset_mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode DISABLED is not supported; use NEXT_STEP or SAME_STEP")
        self.metadata = dict(self.metadata, autoreset_mode=self.autoreset_mode)
        self.render_mode = self.config.render_mode
        self.num_envs = int(num_envs)
        self.core = BatchCore(self.config, self.num_envs)
        self.building = self.core.building
        self.sensors = link_sensors([make_sensor(name, self.config, self.building) for name in self.config.sensors])
        self.single_observation_space = observation_space(self.sensors)
        self.single_action_space = spaces.Discrete(5)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._needs_reset = np.zeros(self.num_envs, np.bool_)
        self._was_reset = False
        # autoreset prefetch: env b's next episode, drawn and its fire developed ahead of time (see _autoreset)
        self._next: list[_NextEpisode | None] = [None] * self.num_envs
        #: developed fires of pool episodes (see _prefetch); derived data, not state
        self._fire_cache: dict[tuple[int, EpisodeSpec], FireInit] = {}

    def reset(self, *, seed: int | list[int] | None = None, options: dict | list[dict] | None = None):
        self._drop_prefetch()
        if seed is not None:
            seeds = (
                list(seed)
                if isinstance(seed, (list, tuple, np.ndarray))
                else [int(seed) + i for i in range(self.num_envs)]
            )
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset(seed=...) needs {self.num_envs} seeds, got {len(seeds)}")
            self._rngs = [seeding.np_random(None if s is None else int(s))[0] for s in seeds]
        opts = options if isinstance(options, (list, tuple)) else [options] * self.num_envs
        if len(opts) != self.num_envs:
            raise ValueError(f"reset(options=[...]) needs {self.num_envs} dicts, got {len(opts)}")
        ids = np.arange(self.num_envs)
        for b in ids:
            self._reset_one(int(b), opts[b])
        for s in self.sensors:
            s.on_reset(self.core, ids)
        self._needs_reset[:] = False
        self._was_reset = True
        return self._obs(), self._info()

    def _reset_one(self, b: int, options: dict | None = None) -> None:
        spec = self.core.draw_spec(b, self._rngs[b], options)
        self.core.reset_env(b, spec)

    def _autoreset(self, ids: np.ndarray) -> None:
        """Reset envs `ids` to their next episodes. Each env's next episode is drawn from its own generator, so
        it can be drawn, and its fire developed, before the env gets there: when an env that resets has none
        ready, every env without one gets its next episode now, their warm-up fires developed together in one
        threaded kernel (`init_fires`) rather than one by one on the calling thread. Episodes are the same as
        drawing each at its reset (the fire depends on the episode alone; generators are used for nothing
        else), so env i still matches `FireEnv().reset(seed=seed + i)`."""
        if any(self._next[int(b)] is None for b in ids):
            self._prefetch()
        core = self.core
        for b in ids:
            nxt = self._next[int(b)]
            self._next[int(b)] = None
            core.reset_env(int(b), nxt.spec, building=nxt.building, dist=nxt.dist, fire=nxt.fire)

    def _prefetch(self) -> None:
        from firenav.fire.scenario import init_fires

        core = self.core
        empty = [b for b in range(self.num_envs) if self._next[b] is None]
        drawn = []
        for b in empty:
            rng = self._rngs[b]
            before = rng.bit_generator.state
            spec, bld, dist = core.draw_episode(b, rng)
            drawn.append((b, before, spec, bld, dist))
        # With an episode pool (a fixed building, a finite set of episodes) each episode's developed fire is
        # kept: the warm-up is a pure function of building and spec, and it was most of a training step's time
        # once episodes got short (docs/PERFORMANCE.md). reset_env copies it in, so sharing it is safe.
        # keyed by (building, spec): a pool across buildings may hold one spec in two buildings; the pool (or
        # the core) holds each building alive while its entries are cached, so its id stays its own
        cache = self._fire_cache if core.episode_pool else None
        keys = [(id(d[3]), d[2]) for d in drawn]
        todo = [i for i in range(len(drawn)) if cache is None or keys[i] not in cache]
        made = init_fires([core.fire_job(drawn[i][2], drawn[i][3]) for i in todo]) if todo else []
        fires: list[FireInit | None] = [None] * len(drawn)
        for i, fire in zip(todo, made, strict=True):
            fires[i] = fire
            if cache is not None:
                cache[keys[i]] = fire
        for i, (b, before, spec, bld, dist) in enumerate(drawn):
            fire = fires[i] if fires[i] is not None else cache[keys[i]]
            self._next[b] = _NextEpisode(before, spec, bld, dist, fire)
        if cache is not None:
            while len(cache) > FIRE_CACHE_SIZE:
                cache.pop(next(iter(cache)))

    def _drop_prefetch(self) -> None:
        """Forget prefetched episodes, rewinding each generator to before its draw (so an explicit reset, its
        options included, draws exactly what it would have drawn without the prefetch)."""
        for b, nxt in enumerate(self._next):
            if nxt is not None:
                self._rngs[b].bit_generator.state = nxt.rng_state
                self._next[b] = None

    def set_episode_pool(self, items: list | tuple) -> None:
        """Make resets without options (autoresets included) draw their episode uniformly from `items` with each
        env's generator; an empty list draws freely again. Drops prefetched episodes. The pool is part of
        `state_dict()`.

        Items are either all `EpisodeSpec`s of this env's building (e.g. oracle-certified ones:
        `firenav.bench.certify.training_pool`), or all `(Building, EpisodeSpec)` pairs: a pool across buildings
        (`firenav.bench.certify.generated_training_pool`), where a reset lays out the item's building with its
        episode. Pair buildings must have this env's shape and cell size; they may be used with buildings
        regenerated per episode (the pool then decides every reset's building)."""
        from firenav.fire.scenario import EpisodeSpec

        items = tuple(items)
        pairs = [isinstance(x, (tuple, list)) for x in items]
        if any(pairs) and not all(pairs):
            i = pairs.index(False) if pairs[0] else pairs.index(True)
            raise ValueError(
                f"set_episode_pool: item {i} mixes forms: give all EpisodeSpecs or all (Building, EpisodeSpec) pairs"
            )
        across = bool(items) and all(pairs)
        if self.config.regenerate_each_episode and items and not across:
            raise ValueError(
                "an episode pool of EpisodeSpecs needs one fixed building, not buildings regenerated per episode "
                "(give (Building, EpisodeSpec) pairs for a pool across buildings)"
            )
        specs: list[EpisodeSpec] = []
        blds: list[Building] = []
        core = self.core
        for i, x in enumerate(items):
            if across:
                if len(x) != 2:
                    raise ValueError(f"set_episode_pool: item {i} has {len(x)} entries, not (Building, EpisodeSpec)")
                bld, s = x
                if not isinstance(bld, Building):
                    raise ValueError(f"set_episode_pool: item {i}'s building is {type(bld).__name__}, not a Building")
                if bld.shape != core.shape:
                    raise ValueError(
                        f"set_episode_pool: item {i}'s building {bld.name!r} has shape {bld.shape}, this env's "
                        f"is {core.shape}"
                    )
                if float(bld.cell_m) != core.cell_m:
                    raise ValueError(
                        f"set_episode_pool: item {i}'s building {bld.name!r} has cell size {bld.cell_m} m, this "
                        f"env's is {core.cell_m} m"
                    )
            else:
                bld, s = None, x
            if not isinstance(s, EpisodeSpec):
                what = f"item {i}'s episode" if across else f"item {i}"
                raise ValueError(f"set_episode_pool: {what} is {type(s).__name__}, not an EpisodeSpec")
            for what, cell in (("start", s.start), ("target", s.target)):
                if len(cell) != 3 or not all(0 <= int(v) < n for v, n in zip(cell, core.shape, strict=True)):
                    raise ValueError(f"set_episode_pool: item {i}'s {what} {tuple(cell)} is outside the building")
                if bld is not None and not bld.is_walkable(*(int(v) for v in cell)):
                    raise ValueError(
                        f"set_episode_pool: item {i}'s {what} {tuple(cell)} is not a walkable cell of {bld.name!r}"
                    )
            specs.append(s)
            if bld is not None:
                blds.append(bld)
        self._drop_prefetch()
        core.episode_pool = tuple(specs)
        core.episode_pool_buildings = tuple(blds)
        self._fire_cache.clear()

    def episode_pool(self) -> list:
        """The pool as given to `set_episode_pool` (specs, or (Building, spec) pairs for a pool across buildings)."""
        core = self.core
        if core.episode_pool_buildings:
            return list(zip(core.episode_pool_buildings, core.episode_pool, strict=True))
        return list(core.episode_pool)

    def _pool_array(self) -> np.ndarray:
        """The episode pool as int64 [P, 9]: start (3), target (3), heading, fire seed, coverage (float64 bits)."""
        rows = [
            (*s.start, *s.target, s.heading, s.seed, int(np.float64(s.coverage).view(np.int64)))
            for s in self.core.episode_pool
        ]
        return np.array(rows, np.int64).reshape(-1, 9)

    def _pool_buildings(self) -> tuple[list[str], np.ndarray]:
        """A pool across buildings' buildings: the distinct plans (text) and each item's index into them."""
        texts: list[str] = []
        index: dict[int, int] = {}
        rows = np.empty(len(self.core.episode_pool_buildings), np.int64)
        for i, bld in enumerate(self.core.episode_pool_buildings):
            j = index.get(id(bld))
            if j is None:
                j = index[id(bld)] = len(texts)
                texts.append(bld.to_text())
            rows[i] = j
        return texts, rows

    def _load_buildings(self, texts: list[str]) -> None:
        """Install saved per-env buildings (plan text) into the core: its buildings and layout arrays."""
        from firenav.world.plan_format import parse_plan

        core = self.core
        if len(texts) != self.num_envs:
            raise ValueError(f"load_state_dict: {len(texts)} saved buildings for {self.num_envs} envs")
        for b, text in enumerate(texts):
            bld = parse_plan(text, source=f"<saved building of env {b}>")
            if bld.shape != core.kind.shape[1:]:
                raise ValueError(
                    f"load_state_dict: saved building {b} has shape {bld.shape}, not {core.kind.shape[1:]}"
                )
            core.buildings[b] = bld
            core.set_kind(b, bld.kind)

    def rng_states(self) -> list[dict]:
        """Each env's generator state as if nothing had been prefetched (for exact checkpoints)."""
        return [
            nxt.rng_state if nxt is not None else r.bit_generator.state
            for r, nxt in zip(self._rngs, self._next, strict=True)
        ]

    def set_rng_states(self, states: list[dict]) -> None:
        """Restore generator states saved by `rng_states` (drops prefetched episodes)."""
        if len(states) != self.num_envs:
            raise ValueError(f"set_rng_states needs {self.num_envs} states, got {len(states)}")
        self._next = [None] * self.num_envs
        for r, st in zip(self._rngs, states, strict=True):
            r.bit_generator.state = st

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly from here: the core's per-env state arrays
        (`BatchCore.state_arrays`), each env's building when buildings are regenerated per episode or drawn
        from a pool across buildings (as plan text; the pool's own buildings too), every stateful sensor's
        memory (thermal gain control, seen fire, target view), each env's generator state (as if nothing had
        been prefetched, see `rng_states`) and which envs reset on their next step. Kernel scratch is
        not state, so a state saved under one numba thread count loads under another.

        Arrays are copies; the dict holds only arrays, strings, lists, dicts and bools (JSON for the generator
        states, `np.savez` for the arrays), so a checkpoint never needs pickle."""
        core = self.core
        state: dict[str, Any] = {
            "kind": core.kind.copy(),
            "core": {name: getattr(core, name).copy() for name in core.state_arrays()},
            "sensors": {sensor.name: sensor.state_dict() for sensor in self.sensors},
            "rng_states": self.rng_states(),
            "needs_reset": self._needs_reset.copy(),
            "was_reset": bool(self._was_reset),
        }
        if self.config.regenerate_each_episode or core.episode_pool_buildings:
            state["buildings"] = [b.to_text() for b in core.buildings]
        if core.episode_pool:
            state["episode_pool"] = self._pool_array()
        if core.episode_pool_buildings:
            texts, rows = self._pool_buildings()
            state["episode_pool_buildings"] = texts
            state["episode_pool_building"] = rows
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a `state_dict()` of a vector env with the same settings (arrays are copied in place, so the
        step kernel's records keep pointing at them). Prefetched episodes are dropped. ValueError naming what
        does not fit (buildings, a missing or misshapen array)."""
        core = self.core
        if state.get("buildings") is not None:
            self._load_buildings(list(state["buildings"]))
        arrays = state["core"]
        kind = np.asarray(state.get("kind", core.kind))
        if kind.shape != core.kind.shape or not np.array_equal(kind, core.kind):
            raise ValueError(
                "load_state_dict: the saved envs stand in other buildings than this env's (a state of "
                "buildings regenerated per episode needs its 'buildings')"
            )
        names = core.state_arrays()
        missing = [n for n in names if n not in arrays]
        if missing:
            raise ValueError(f"load_state_dict: the state has no core array(s) {', '.join(missing)}")
        for name in names:
            dst = getattr(core, name)
            src = np.asarray(arrays[name])
            if src.shape != dst.shape:
                raise ValueError(
                    f"load_state_dict: core array {name!r} has shape {src.shape}, this env's is {dst.shape}"
                )
            dst[...] = src
        if state.get("episode_pool") is not None:
            from firenav.fire.scenario import EpisodeSpec

            rows = np.asarray(state["episode_pool"], np.int64).reshape(-1, 9)
            pool = [
                EpisodeSpec(
                    start=tuple(map(int, r[:3])),
                    target=tuple(map(int, r[3:6])),
                    heading=int(r[6]),
                    seed=int(r[7]),
                    coverage=float(r[8:9].view(np.float64)[0]),
                )
                for r in rows
            ]
            if state.get("episode_pool_buildings") is not None:
                from firenav.world.plan_format import parse_plan

                plans = [
                    parse_plan(t, source=f"<saved pool building {j}>")
                    for j, t in enumerate(state["episode_pool_buildings"])
                ]
                which = np.asarray(state["episode_pool_building"], np.int64).reshape(-1)
                if which.shape != (len(pool),) or (which.size and not 0 <= which.min() <= which.max() < len(plans)):
                    raise ValueError(
                        f"load_state_dict: episode_pool_building must index {len(plans)} saved pool buildings "
                        f"for {len(pool)} pool episodes"
                    )
                pool = [(plans[int(j)], sp) for j, sp in zip(which, pool, strict=True)]
            self.set_episode_pool(pool)
        self.set_rng_states(state["rng_states"])
        self._needs_reset[:] = np.asarray(state["needs_reset"], dtype=np.bool_)
        self._was_reset = bool(state["was_reset"])
        saved = state.get("sensors", {})
        for sensor in self.sensors:  # size every sensor's memory, then put the saved memory back
            sensor.on_reset(core, np.arange(self.num_envs))
            sensor.load_state_dict(core, saved.get(sensor.name, {}))

    def step(self, actions):
        if not self._was_reset:
            raise RuntimeError("FireVectorEnv.step() called before reset()")
        acts = np.asarray(actions)
        if acts.shape != (self.num_envs,) or not np.issubdtype(acts.dtype, np.integer):
            raise ValueError(f"actions must be an int array of shape ({self.num_envs},), got {acts.dtype} {acts.shape}")
        if acts.min() < 0 or acts.max() > 4:
            bad = int(np.flatnonzero((acts < 0) | (acts > 4))[0])
            raise ValueError(
                f"actions[{bad}] = {int(acts[bad])} is outside 0..4 (forward, back, turn_left, turn_right, jump)"
            )
        acts = acts.astype(np.int64, copy=False)
        core = self.core
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            reset_ids = np.flatnonzero(self._needs_reset)
            if reset_ids.size:
                self._autoreset(reset_ids)
                for s in self.sensors:
                    s.on_reset(core, reset_ids)
            active = ~self._needs_reset
            core.step(acts, active)
            res = core.outcome
            terminated = ((res == AK.SUCCESS) | (res == AK.BURNT) | (res == AK.INCAPACITATED)) & active
            truncated = (res == AK.TIMEOUT) & active
            reward = np.where(active, core.reward, 0.0)
            self._needs_reset = terminated | truncated
            return self._obs(), reward, terminated, truncated, self._info()
        # SAME_STEP
        core.step(acts)
        res = core.outcome
        terminated = (res == AK.SUCCESS) | (res == AK.BURNT) | (res == AK.INCAPACITATED)
        truncated = res == AK.TIMEOUT
        reward = core.reward.copy()
        done = np.flatnonzero(terminated | truncated)
        if done.size == 0:
            return self._obs(), reward, terminated, truncated, self._info()
        final_obs = self._obs()
        final_info = self._info()
        self._autoreset(done)
        for s in self.sensors:
            s.on_reset(core, done)
        # only the reset envs changed: the others' observations are final_obs's (`Sensor.observe_rows`)
        obs = observe_rows(self.sensors, core, done, final_obs)
        info = self._info()
        mask = np.zeros(self.num_envs, np.bool_)
        mask[done] = True
        info["final_obs"] = final_obs
        info["final_info"] = final_info
        info["_final_obs"] = mask
        info["_final_info"] = mask
        return obs, reward, terminated, truncated, info

    def render(self):
        from firenav.env.render import render_frame

        if self.render_mode != "rgb_array":
            return None
        return render_frame(self.core, 0, self.config, self.sensors)

    def _obs(self) -> dict[str, np.ndarray]:
        return observe_all(self.sensors, self.core)

    def _info(self) -> dict[str, np.ndarray]:
        c = self.core
        return {
            "outcome": _OUTCOME_NAMES[c.outcome],
            "outcome_code": c.outcome.copy(),
            "fire_coverage": c.coverage_now.copy(),
            "heat_dose": c.heat_dose.copy(),
            "distance_to_target": c.distance_to_target(),
            "position": c.pos.copy(),
            "heading": c.heading.copy(),
            "target": c.target.copy(),
            "start": c.start.copy(),
            "steps": c.t.copy(),
            "moves": c.stats[:, AK.S_MOVES].copy(),
            "bumps": c.stats[:, AK.S_BUMPS].copy(),
            "fire_distance": c.fire_dist * c.cell_m,
            "episode_seed": c.episode_seed.copy(),
            "requested_coverage": c.coverage.copy(),
        }
