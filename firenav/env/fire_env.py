"""The single-env Gymnasium shell over `BatchCore` (B = 1)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from firenav.env import kernels as AK
from firenav.env.config import EnvConfig
from firenav.env.core import BatchCore
from firenav.sensors import make_sensor
from firenav.sensors.base import link_sensors, observe_all

TERMINAL = (AK.SUCCESS, AK.BURNT, AK.INCAPACITATED)


def observation_space(sensors) -> spaces.Dict:
    return spaces.Dict({s.name: s.space() for s in sensors})


def check_action(action: Any, where: str = "action") -> int:
    """The action as an int in 0..4, or a ValueError naming it."""
    if isinstance(action, np.ndarray) and action.shape == ():
        action = action.item()
    if isinstance(action, (bool, np.bool_)) or not isinstance(action, (int, np.integer)):
        raise ValueError(f"{where} must be an int in 0..4 (forward, back, turn_left, turn_right, jump), got {action!r}")
    a = int(action)
    if not 0 <= a <= 4:
        raise ValueError(f"{where} must be in 0..4 (forward, back, turn_left, turn_right, jump), got {a}")
    return a


class FireEnv(gym.Env):
    """A firefighter navigates a burning multi-floor building to reach a target.

    ## Description
    The building is a grid of F floors x H x W cells (walls, doors, furniture, stairs, exits, windows). Each
    episode draws a start cell, a target cell (a person to reach) and a fire: random ignition points developed
    to part of the requested `fire_coverage`, growing during the episode, with sudden flare-ups (by default on
    the route that was shortest at the start). Heat and smoke spread from the fire. The fire is exogenous:
    it never depends on the agent, and is reproducible from the episode's seed.

    ## Actions
    `Discrete(5)`, as in the paper: 0 forward, 1 back (step backwards, keeping the heading), 2 turn left,
    3 turn right, 4 jump. Forward/back move one cell when it is walkable, else the agent bumps and stays.
    Jump: on stairs, move to the paired stairs cell on the other floor; facing a furniture cell with a walkable
    cell behind it, land there; otherwise stay.

    ## Observations
    A `Dict` with one entry per name in `sensors` (default pose, pointgoal, local_map): `pose` int32 [4]
    (floor, row, col, heading); `pointgoal` float32 [4] (distance m, sin and cos of the bearing relative to the
    heading, floor difference); `local_map` float32 [7, S, S] egocentric crop (see `sensors.local_map`); camera
    sensors (`thermal`, `rgb`, `depth`, `semantic`, `target_view`) where available.

    ## Rewards
    +10 on reaching the target, -10 on touching fire (standing on or jumping over a burning cell, or fire
    spreading onto the agent), `incapacitated_reward` (-10) when the heat dose reaches 1. Optional shaping,
    all 0 by default (the paper's sparse reward): `step_cost`, `bump_cost`, `progress_coef` (potential-based
    on the geodesic distance to the target), `near_fire_coef` within `near_fire_radius` cells of fire,
    `heat_dose_coef` per unit of heat dose (FED) gained. The reward is computed in `firenav.env.reward`.

    ## Episode End
    Order inside a step: the agent acts; contact check (burnt) or target check (success, the fire does not
    advance); the fire advances `fire_steps_per_agent_step` steps; contact check (burnt); heat dose (ISO 13571
    convective fractional effective dose, incapacitated at 1). Terminated on success / burnt / incapacitated;
    truncated ("timeout") after `max_steps` steps. `info["outcome"]` names it.

    ## Arguments
    Every field of `firenav.env.config.EnvConfig` is a keyword argument (plan, max_steps, sensors,
    local_map_radius, render_mode, ...), and so are its sections' fields under their flat names
    (`firenav.env.config.FIRE_KEYS`: fire_coverage, initial_fire_fraction, ignitions, flareups, flareup_on_route,
    flareup_window, fire_steps_per_agent_step, fire_params; `REWARD_KEYS`: target_reward, fire_reward,
    incapacitated_reward, step_cost, bump_cost, progress_coef, near_fire_coef, near_fire_radius, heat_dose_coef;
    `CAMERA_KEYS`: camera_resolution, camera_fov_deg, thermal_netd_k, thermal_gain), or whole sections (`fire=`,
    `reward=`, `camera=`, a dataclass or a dict). `reset(options=...)` may fix `start`,
    `target` ((floor, row, col)), `heading`, `fire_seed`, `coverage` and `building`.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 8}

    def __init__(self, **kwargs: Any) -> None:
        self.config = EnvConfig.from_kwargs(**kwargs)
        self.render_mode = self.config.render_mode
        self.core = BatchCore(self.config, 1)
        self.building = self.core.building
        self.sensors = link_sensors([make_sensor(name, self.config, self.building) for name in self.config.sensors])
        self.observation_space = observation_space(self.sensors)
        self.action_space = spaces.Discrete(5)
        self._done = True
        self._window = None
        self.spec_episode = None

    # --- API -----------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        spec = self.core.draw_spec(0, self.np_random, options)
        self.core.reset_env(0, spec)
        self.spec_episode = spec
        ids = np.zeros(1, np.int64)
        for s in self.sensors:
            s.on_reset(self.core, ids)
        self._done = False
        if self.render_mode == "human":
            self.render()
        return self._obs(), self._info()

    def step(self, action):
        if self._done:
            raise RuntimeError("FireEnv.step() called after the episode ended; call reset() first")
        a = check_action(action)
        self.core.step(np.array([a], np.int64))
        res = self.core.outcome[0]
        terminated = bool(res == AK.SUCCESS or res == AK.BURNT or res == AK.INCAPACITATED)
        truncated = bool(res == AK.TIMEOUT)
        self._done = terminated or truncated
        if self.render_mode == "human":
            self.render()
        return self._obs(), float(self.core.reward[0]), terminated, truncated, self._info()

    def render(self):
        from firenav.env.render import render_frame

        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array' or 'human'")
            return None
        frame = render_frame(self.core, 0, self.config, self.sensors)
        if self.render_mode == "human":
            from firenav.env.render import HumanWindow

            if self._window is None:
                self._window = HumanWindow()
            self._window.show(frame, self.metadata["render_fps"])
            return None
        return frame

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None

    # --- helpers -------------------------------------------------------------------------------------
    def _obs(self) -> dict[str, np.ndarray]:
        return {k: v[0] for k, v in observe_all(self.sensors, self.core).items()}

    def _info(self) -> dict[str, Any]:
        c = self.core
        d = int(c.dist[0, c.pos[0, 0], c.pos[0, 1], c.pos[0, 2]])
        return {
            "outcome": AK.OUTCOME_NAMES[int(c.outcome[0])],
            "fire_coverage": float(c.coverage_now[0]),
            "heat_dose": float(c.heat_dose[0]),
            "distance_to_target": d if d < 2**30 else -1,
            "position": (int(c.pos[0, 0]), int(c.pos[0, 1]), int(c.pos[0, 2])),
            "heading": int(c.heading[0]),
            "target": (int(c.target[0, 0]), int(c.target[0, 1]), int(c.target[0, 2])),
            "start": (int(c.start[0, 0]), int(c.start[0, 1]), int(c.start[0, 2])),
            "steps": int(c.t[0]),
            "moves": int(c.stats[0, AK.S_MOVES]),
            "bumps": int(c.stats[0, AK.S_BUMPS]),
            "fire_distance": float(c.fire_dist[0]) * c.cell_m,
            "episode_seed": int(c.episode_seed[0]),
            "requested_coverage": float(c.coverage[0]),
        }
