"""The route-following expert: the next action named by the `fire_waypoint` sensor, as a pure function.

`fire_waypoint` (firenav/sensors/route.py) names the next move on the shortest path that avoids the cells
burning now, relative to the heading: one-hot ahead / right / behind / left, `stairs`, `furniture_jump`,
`distance`, `cut_off`. `expert_actions` turns a batch of those vectors into the five actions:

| vector names                        | action          |
|-------------------------------------|-----------------|
| stairs                              | 4 jump          |
| ahead + furniture_jump              | 4 jump          |
| ahead                               | 0 forward       |
| behind                              | 1 back          |
| right (with or without furniture)   | 3 turn right    |
| left  (with or without furniture)   | 2 turn left     |
| behind + furniture_jump             | 2 turn left     (jumps go forward only; either turn works)
| nothing (on the target, unreachable)| `idle` = 2 turn left (stays in the cell, like the planners' no-op)

With cut_off = 1 (no fire-free path now) the vector follows the fire-ignoring path. By default the expert then
waits (`cut_off_action` = 2, turn left: it stays in its cell until a fire-free path reopens, like the replanning
planners' safe wait); `cut_off_action` = None follows the fire-ignoring path anyway. On the harness's episodes
(30 per coverage level) waiting matched `astar-replan` at every level (23 % overall) and following scored 22 %.

It is the demonstrator of DQfD training (`DQNConfig.demo_expert = 'fire_waypoint'`) and the benchmark agent
`fire-waypoint` (knowledge 'full': the sensor reads the whole current fire).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from firenav.agents.base import Agent, EpisodeContext, register_agent
from firenav.env.kernels import BACK, FORWARD, JUMP, TURN_LEFT, TURN_RIGHT
from firenav.sensors.route import WAYPOINT_FIELDS

IDLE = TURN_LEFT
"""Action when the vector names no move (on the target, or no route even ignoring fire)."""

_AHEAD, _RIGHT, _BEHIND, _LEFT, _STAIRS, _FURN = (
    WAYPOINT_FIELDS.index(k) for k in ("ahead", "right", "behind", "left", "stairs", "furniture_jump")
)
_CUT = len(WAYPOINT_FIELDS)  # fire_waypoint's last entry

EXPERTS = ("fire_waypoint", "seen_waypoint")
"""Sensor experts `DQNConfig.demo_expert` accepts (besides '' = no demonstrations): `fire_waypoint` routes around
the whole current fire (tier full, a privileged teacher), `seen_waypoint` around the fire the agent's own camera
has seen (tier observed: D* Lite's knowledge, a same-tier teacher). Both vectors have the same layout."""

AGENT_TEACHERS = ("forecast-replan", "belief-replan")
"""Registered agents `DQNConfig.demo_expert` also accepts as teachers (`belief-replan:K` too): the observed-tier
forecast planners (`firenav.agents.planners`), driven one per training env by `AgentDemonstrator`."""


def is_agent_teacher(name: str) -> bool:
    """Whether `name` is one of AGENT_TEACHERS (with an optional ':ARG')."""
    return name.split(":", 1)[0] in AGENT_TEACHERS


def env_context(env: Any, b: int) -> EpisodeContext:
    """The `EpisodeContext` of env b of a `FireVectorEnv`, right after its reset (while its heading is still its
    episode's; the fire does not depend on the heading): teachers that act per env (`AgentDemonstrator`, the
    trainer's oracle teacher) reset with it."""
    from firenav.fire.scenario import EpisodeSpec

    core = env.core
    spec = EpisodeSpec(
        tuple(int(x) for x in core.start[b]),
        tuple(int(x) for x in core.target[b]),
        int(core.heading[b]),
        int(core.episode_seed[b]),
        float(core.coverage[b]),
    )
    cfg = env.config
    return EpisodeContext(
        building=core.buildings[b],
        spec=spec,
        scenario=core.scenario.with_coverage(spec.coverage),
        max_steps=int(cfg.max_steps),
        core=core,
        env_index=b,
        camera_fov_deg=float(cfg.camera_fov_deg),
    )


class AgentDemonstrator:
    """One registered agent per env of a `FireVectorEnv` (SAME_STEP autoreset), acting as the demonstrator:
    each agent is reset with its env's `EpisodeContext` at the start and after every episode that ends."""

    def __init__(self, name: str, env: Any) -> None:
        from firenav.agents.base import make_agent

        self.name = name
        self.env = env
        self.agents = [make_agent(name) for _ in range(env.num_envs)]
        if self.agents and self.agents[0].knowledge == "future":
            raise ValueError(f"demo_expert {name!r} needs the future fire: no teacher for a learner")

    def _ctx(self, b: int) -> EpisodeContext:
        return env_context(self.env, b)

    @staticmethod
    def _row(d: dict[str, Any], b: int) -> dict[str, Any]:
        return {k: v[b] for k, v in d.items() if isinstance(v, np.ndarray) and v.ndim >= 1}

    def reset(self, obs: dict[str, Any], info: dict[str, Any], ids: Any = None) -> None:
        """Reset the agents of envs `ids` (default all) to their envs' current episodes (right after a reset,
        while each env's heading is still its episode's)."""
        for b in range(len(self.agents)) if ids is None else ids:
            self.agents[int(b)].reset(self._ctx(int(b)), self._row(obs, int(b)), self._row(info, int(b)))

    def actions(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        return np.array(
            [int(a.act(self._row(obs, b), self._row(info, b))) for b, a in enumerate(self.agents)], np.int64
        )


def expert_actions(fw: np.ndarray, cut_off_action: int | None = IDLE) -> np.ndarray:
    """int64 [B] actions from fire_waypoint vectors [B, 8] (or waypoint vectors [B, 7]; see the module table)."""
    w = np.asarray(fw) > 0.5
    if w.ndim == 1:
        return expert_actions(fw[None], cut_off_action)[0]
    a = np.full(w.shape[0], IDLE, np.int64)
    # later assignments win: lowest priority first
    a[w[:, _BEHIND] & w[:, _FURN]] = TURN_LEFT
    a[w[:, _BEHIND] & ~w[:, _FURN]] = BACK
    a[w[:, _LEFT]] = TURN_LEFT
    a[w[:, _RIGHT]] = TURN_RIGHT
    a[w[:, _AHEAD]] = FORWARD
    a[w[:, _AHEAD] & w[:, _FURN]] = JUMP
    a[w[:, _STAIRS]] = JUMP
    if cut_off_action is not None and w.shape[1] > _CUT:
        a[w[:, _CUT]] = int(cut_off_action)
    return a


class FireWaypointAgent(Agent):
    """Follows the `fire_waypoint` sensor (knowledge 'full': the route avoids the whole current fire);
    `cut_off_action` as in `expert_actions` (default: wait when cut off; `fire-waypoint-follow`: keep following
    the fire-ignoring route)."""

    knowledge = "full"

    def __init__(self, name: str = "fire-waypoint", cut_off_action: int | None = IDLE) -> None:
        self.name = name
        self.cut_off_action = cut_off_action

    def required_sensors(self) -> tuple[str, ...]:
        return ("fire_waypoint",)

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        return int(expert_actions(obs["fire_waypoint"], self.cut_off_action))


register_agent("fire-waypoint", lambda n: FireWaypointAgent(n))
register_agent("fire-waypoint-follow", lambda n: FireWaypointAgent(n, cut_off_action=None))
