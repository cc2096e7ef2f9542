"""`firenav/Wildfire-v0`: the building env's agent, actions, sensors, rewards and info on open terrain.

`WildfireCore` is a `BatchCore` (same batch-first arrays, so every sensor, the renderer, the planners and the
harness read it unchanged) whose fire is the wildland kernel: reset lays out a wildfire episode
(`scenario.init_wildfire`) and step runs `kernels.wf_step_batch`, which keeps FireEnv's order inside a step.
`WildfireEnv` is `FireEnv` over that core.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from firenav.env import kernels as AK
from firenav.env.config import EnvConfig
from firenav.env.core import BatchCore
from firenav.env.fire_env import FireEnv, observation_space
from firenav.env.vector import FireVectorEnv
from firenav.fire.params import FireParams
from firenav.fire.scenario import EpisodeSpec, FireInit
from firenav.sensors import make_sensor
from firenav.wildfire import kernels as WK
from firenav.wildfire.fuels import fuel_map_numbers
from firenav.wildfire.scenario import WildfireParams, WildfireScenario, init_wildfire
from firenav.wildfire.terrain import Terrain

WILDFIRE_PARAM_NAMES = tuple(f.name for f in fields(WildfireParams))


def resolve_terrain(plan: object, generator: dict | None = None) -> Terrain:
    """A Terrain from a plan argument: a Terrain, 'wildfire' / 'wildfire:SEED' (generated), a terrain file
    path, or None (generated with `generator`, the `generate_terrain` arguments)."""
    from firenav.wildfire.generator import generate_terrain

    if isinstance(plan, Terrain):
        return plan
    if plan is None:
        return generate_terrain(**(generator or {}))
    if isinstance(plan, str) and (plan == "wildfire" or plan.startswith("wildfire:")):
        arg = plan.split(":", 1)[1] if ":" in plan else ""
        if not arg:
            return generate_terrain(**(generator or {}))
        try:
            seed = int(arg)
        except ValueError:
            from firenav.wildfire.terrain import load_terrain

            return load_terrain(arg)
        if seed < 0:
            from firenav.world.plan_format import PlanError

            raise PlanError(plan, None, None, f"terrain seed must be >= 0, got {seed}")
        return generate_terrain(**{**(generator or {}), "seed": seed})
    if isinstance(plan, str) or hasattr(plan, "__fspath__"):
        from firenav.wildfire.terrain import load_terrain

        return load_terrain(plan)
    raise TypeError(
        f"plan must be a Terrain, 'wildfire[:SEED|:PATH]', a terrain file path or None, got {type(plan).__name__}"
    )


def with_fuel_map(terrain: Terrain, fuel_map: object) -> Terrain:
    """`terrain` with `fuel_map` (one model or an [H, W] array of numbers / codes) as the fuel of every cell that
    is not water, rock, a fire break or a safety zone (None: unchanged)."""
    if fuel_map is None:
        return terrain
    from firenav.wildfire.terrain import terrain_from_grids

    fuel = fuel_map_numbers(fuel_map, terrain.shape, "fuel_map")
    return terrain_from_grids(
        terrain.layout_grid(),
        terrain.elevation,
        fuel,
        cell_m=terrain.cell_m,
        name=terrain.name,
        header=dict(terrain.building.header),
        source="fuel_map",
    )


def split_kwargs(kwargs: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """(EnvConfig kwargs, WildfireParams kwargs, terrain kwargs) of WildfireEnv's keyword arguments."""
    env_kw, wf_kw, terrain_kw = {}, {}, {}
    for k, v in kwargs.items():
        if k in WILDFIRE_PARAM_NAMES:
            wf_kw[k] = v
        elif k in ("plan", "terrain_generator", "fuel_map"):
            terrain_kw[k] = v
        else:
            env_kw[k] = v
    bad = sorted(set(env_kw) & {"fire_params", "fire_steps_per_agent_step", "generator", "regenerate_each_episode"})
    if bad:
        raise TypeError(
            f"Wildfire-v0 does not take {', '.join(bad)} (the building fire's settings); use "
            f"{', '.join(WILDFIRE_PARAM_NAMES)}"
        )
    return env_kw, wf_kw, terrain_kw


def make_config(terrain: Terrain, params: WildfireParams, env_kw: dict[str, Any]) -> EnvConfig:
    """The EnvConfig the core, the sensors and the harness read (building fire fields set to match)."""
    fp = FireParams(dt_s=params.dt_s, ambient_c=params.ambient_c, flame_c=params.flame_c)
    env_kw = {"fire_coverage": 0.3, **env_kw}
    return EnvConfig.from_kwargs(
        plan=terrain.building, fire_params=fp, fire_steps_per_agent_step=params.fire_steps_per_agent_step, **env_kw
    )


class WildfireCore(BatchCore):
    """`BatchCore` with the wildland fire: extra per-env arrays for arrival times, travel times and sources."""

    def __init__(self, config: EnvConfig, num_envs: int, terrain: Terrain, params: WildfireParams) -> None:
        super().__init__(config, num_envs, terrain.building)
        self.terrain = terrain
        self.ground = terrain.ground()  # the cameras draw this core over the terrain (sensors.terrain_camera)
        self.wf_params = params
        self.scenario = WildfireScenario(
            terrain,
            coverage=config.coverage_range[0],
            params=params,
            initial_fraction=config.initial_fire_fraction,
            ignitions=config.ignitions,
            flareups=config.flareups,
            flareup_on_route=config.flareup_on_route,
            flareup_window=tuple(config.flareup_window),
        )
        self._q = params.kernel_array(terrain.cell_m)
        B = self.num_envs
        h, w = terrain.shape
        chunks = self._sb.shape[0]
        self._wst = np.zeros((chunks, h + 2, w + 2), np.float32)
        self._wss = np.zeros((chunks, h + 2, w + 2), np.float32)
        self._newbuf = np.zeros((chunks, h * w), np.int64)
        self.t_ign = np.full((B, h, w), np.inf)
        self.arr = np.full((B, h, w), np.inf)
        self.arr_tt = np.zeros((B, h, w), np.float32)
        self.t_out = np.full((B, h, w), np.inf)
        self.tt = np.full((B, WK.N_DIR, h, w), np.inf, np.float32)
        self.resid = np.zeros((B, h, w), np.float32)
        self.soot = np.zeros((B, h, w), np.float32)
        self.allow = np.zeros((B, h, w), np.bool_)
        self.n_reached = np.zeros(B, np.int64)
        self.n_burnable = np.ones(B, np.int64)

    def draw_episode(self, b: int, rng: np.random.Generator, options: dict | None = None):
        if options and "building" in options:
            raise ValueError("reset option 'building' is not available on terrain (the terrain fixes the layout)")
        return super().draw_episode(b, rng, options)

    def fire_job(self, spec: EpisodeSpec, bld) -> tuple:
        raise NotImplementedError("the wildfire core develops its fires in reset_env (no batched warm-up yet)")

    def reset_env(self, b: int, spec: EpisodeSpec, *, building=None, dist=None, fire=None) -> None:
        if fire is not None:
            raise ValueError("WildfireCore.reset_env develops its own fire (fire= is for the building core)")
        init = init_wildfire(self.terrain, spec, self.scenario.with_coverage(spec.coverage))
        h, w = self.terrain.shape
        # the agent's part of the reset is the building core's, handed this fire state
        shell = FireInit(
            np.zeros((1, h, w), np.float32),
            init.burn[None],
            init.temp[None],
            init.smoke[None],
            np.uint64(0),
            init.t0,
            init.spots,
            init.n_spots,
        )
        super().reset_env(b, spec, building=building, dist=dist, fire=shell)
        self.t_ign[b], self.arr[b], self.arr_tt[b], self.t_out[b] = init.t_ign, init.arr, init.arr_tt, init.t_out
        self.tt[b], self.resid[b], self.soot[b], self.allow[b] = init.tt, init.resid, init.soot, init.allow
        self.n_reached[b] = init.n_reached
        self.n_burnable[b] = max(init.n_burnable, 1)
        self.coverage_now[b] = init.n_reached / max(init.n_burnable, 1)

    def _wf_kernel_records(self) -> tuple:
        """The step kernel's records over this core's arrays, as plain tuples (built once: every state change
        goes in place, so they keep pointing at the live arrays)."""
        if getattr(self, "_wf_records", None) is None:
            self._wf_records = tuple(
                tuple(r)
                for r in (
                    AK.Layout(self.kind, self.nbr, self.dist),
                    WK.WildfireArrays(
                        self.burn,
                        self.temp,
                        self.smoke,
                        self.t_ign,
                        self.arr,
                        self.arr_tt,
                        self.t_out,
                        self.tt,
                        self.resid,
                        self.soot,
                        self.allow,
                        self.n_reached,
                        self.n_burnable,
                        self.fire_t,
                        self.coverage,
                        self.flareups,
                        self.n_flareups,
                        self.coverage_now,
                    ),
                    WK.WildfireScratch(self._wst, self._wss, self._newbuf),
                    self._agent,
                    WK.WildfireStepParams(self.k_fire, int(self.config.max_steps), self._dose_min_per_step, self._q),
                    self._reward_params,
                )
            )
        return self._wf_records

    def step(self, actions: np.ndarray, active: np.ndarray | None = None) -> None:
        WK.wf_step_batch(self.num_envs, actions, self._all if active is None else active, *self._wf_kernel_records())


class WildfireEnv(FireEnv):
    """A fire crew on open terrain must reach a safety zone or a person to rescue ahead of a wildfire.

    ## Description
    The world is a terrain grid (`firenav.wildfire.terrain`: elevation, standard fuel models, roads, water, rock,
    dense vegetation, fire breaks, safety zones, crew starts), seen by the agents as a one-floor building.
    Each episode draws a crew start, a target (safety zone or person) and a wildfire: a few ignitions upwind,
    developed until half the requested coverage (reached fraction of burnable area) has burned, then spreading
    with the wind and slope (`firenav.wildfire.kernels`) until the coverage is reached, with spot fires on the
    route that was shortest at the start. Heat and smoke drift downwind. The fire never depends on the agent
    and is reproducible from the episode's seed (`wildfire_rollout` replays it).

    ## Actions
    `Discrete(5)` as in FireEnv: 0 forward, 1 back, 2 turn left, 3 turn right, 4 jump (push through dense
    vegetation or cross a fire break, ditch or fence: lands on the walkable cell behind it).

    ## Observations
    The same sensors as FireEnv (`pose`, `pointgoal`, `local_map`, `waypoint`, `fire_waypoint`, `thermal`, `rgb`,
    `depth`, `semantic`, `target_view`). The cameras stand 1.7 m above the ground over the terrain's height field
    under a sky (`firenav.sensors.terrain_camera`): hills hide what lies behind them, rock outcrops (2 m),
    thickets (1.2 m) and fences (0.8 m) stand on the ground, water is a flat surface, smoke limits RGB.

    ## Rewards and Episode End
    As FireEnv: +10 target, -10 fire contact, -10 incapacitation (ISO 13571 convective dose of the exposure
    temperature at the agent's cell), optional shaping; truncated after `max_steps`. An agent step is
    `agent_step_s` seconds (default 4: a 5 m cell at 1.25 m/s), i.e. that many 1 s fire steps.

    ## Arguments
    `plan`: a Terrain, 'wildfire' / 'wildfire:SEED' (generated), a terrain file path, or None (generated with
    `terrain_generator`, the `generate_terrain` arguments). `fuel_map`: the fuel of every vegetated cell, one
    standard model (number 1-13 / 101-204 or code 'GR2', 'SH5', ...) or an [H, W] array of them, replacing the
    terrain's (water, rock, fire breaks and safety zones stay non-burnable; dense vegetation needs a burnable
    model). `moisture`: a mapping d1, d10, d100, lh, lw (fractions) or one number for every dead class (live
    herbaceous 60 %, live woody 90 %). Every `WildfireParams` field (wind_m_s,
    wind_from_deg, moisture, spread_model, heterogeneity, agent_step_s, ...). Every `EnvConfig` field except the
    building fire's (fire_params, fire_steps_per_agent_step, generator, regenerate_each_episode).
    """

    def __init__(self, **kwargs: Any) -> None:
        env_kw, wf_kw, terrain_kw = split_kwargs(kwargs)
        self.terrain = with_fuel_map(
            resolve_terrain(terrain_kw.get("plan", "wildfire"), terrain_kw.get("terrain_generator")),
            terrain_kw.get("fuel_map"),
        )
        self.wf_params = WildfireParams(**wf_kw)
        self.config = make_config(self.terrain, self.wf_params, env_kw)
        self.render_mode = self.config.render_mode
        self.core = WildfireCore(self.config, 1, self.terrain, self.wf_params)
        self.building = self.core.building
        self.sensors = [make_sensor(name, self.config, self.building) for name in self.config.sensors]
        self.observation_space = observation_space(self.sensors)
        self.action_space = spaces.Discrete(5)
        self._done = True
        self._window = None
        self.spec_episode = None


class WildfireVectorEnv(FireVectorEnv):
    """`FireVectorEnv` over a `WildfireCore`: `num_envs` terrains stepped by one kernel call, Gymnasium
    autoreset (NEXT_STEP or SAME_STEP). Env i seeded `seed + i` equals `WildfireEnv` seeded `seed + i`.

    Unlike the building's, its autoresets develop each next fire on the calling thread when the env gets there
    (no prefetched, batched warm-ups yet). Arguments as for `WildfireEnv`."""

    def __init__(
        self, num_envs: int, autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs: Any
    ) -> None:
        env_kw, wf_kw, terrain_kw = split_kwargs(kwargs)
        terrain = with_fuel_map(
            resolve_terrain(terrain_kw.get("plan", "wildfire"), terrain_kw.get("terrain_generator")),
            terrain_kw.get("fuel_map"),
        )
        params = WildfireParams(**wf_kw)
        config = make_config(terrain, params, env_kw)
        kw = {f.name: getattr(config, f.name) for f in fields(EnvConfig)}
        super().__init__(num_envs, autoreset_mode, **kw)
        self.terrain = terrain
        self.wf_params = params
        self.core = WildfireCore(self.config, self.num_envs, terrain, params)
        self.building = self.core.building
        self.sensors = [make_sensor(name, self.config, self.building) for name in self.config.sensors]

    def _autoreset(self, ids: np.ndarray) -> None:
        for b in ids:
            self._reset_one(int(b))
