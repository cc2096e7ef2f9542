"""One interface for every agent the benchmark harness runs: planners, the oracle and learned policies.

An agent is reset once per episode with an `EpisodeContext` (what the world is and how to look at it) and then
maps (observation, info) to one of the five actions. Every agent declares its knowledge tier, what it may know
of the fire, and the harness records it with each episode so that comparisons are like with like:

- ``plan``:     the floor plan only; fire is known when it is touched (random walk, a plan-only route);
- ``initial``:  the fire at agent step 0 (the paper's one-shot planners);
- ``observed``: what the agent's own senses have shown so far (camera cone with line of sight, as D* Lite);
- ``full``:     the whole current fire at every step (an incident-command view);
- ``future``:   the episode's whole future fire, replayed from its seed (the oracle).

A learned agent takes the tier of the most knowing input it reads (`tier_of_sensors`): a network reading
`fire_waypoint` (a search over the whole current fire) or the see-through-walls `local_map` is `full`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from firenav.fire.scenario import EpisodeSpec, FireScenario, FireTimeline, fire_rollout
from firenav.world.building import Building

KNOWLEDGE_TIERS = ("plan", "initial", "observed", "full", "future")
"""From least to most knowing."""
KNOWLEDGE_MODES = KNOWLEDGE_TIERS  # the name of the first release

#: what each sensor tells of the fire (an observation's tier is that of its most knowing entry)
SENSOR_TIERS: dict[str, str] = {
    "pose": "plan",
    "pointgoal": "plan",  # where the target is: known from the dispatch, not from the fire
    "waypoint": "plan",  # next move on the fire-ignoring route over the floor plan
    "thermal": "observed",  # first-person cameras see only what is in view
    "rgb": "observed",
    "depth": "observed",
    "semantic": "observed",
    "detections": "observed",  # the thermal segmenter's labels of the thermal frame (firenav.perceive)
    "target_view": "observed",  # the paper's target observation (a view of the target, not the fire map)
    "seen_fire": "observed",  # fire and hot gas the agent's own camera has seen so far
    "seen_waypoint": "observed",  # next move around the fire seen so far (what D* Lite follows)
    "vitals": "observed",  # its own heat dose and the gas temperature where it stands (suit sensors)
    "local_map": "full",  # fire, temperature and smoke channels see through walls
    "fire_waypoint": "full",  # a search over the whole building's current fire
}


def tier_rank(tier: str) -> int:
    """Position of a tier in KNOWLEDGE_TIERS (ValueError naming it if unknown)."""
    try:
        return KNOWLEDGE_TIERS.index(tier)
    except ValueError:
        raise ValueError(f"unknown knowledge tier {tier!r}; tiers: {', '.join(KNOWLEDGE_TIERS)}") from None


def tier_of_sensors(sensors: tuple[str, ...] | list[str]) -> str:
    """The knowledge tier of an agent that reads these sensors (ValueError for a sensor without a tier)."""
    missing = [s for s in sensors if s not in SENSOR_TIERS]
    if missing:
        raise ValueError(
            f"sensor(s) {', '.join(missing)} declare no knowledge tier; add them to firenav.agents.base.SENSOR_TIERS"
        )
    return max((SENSOR_TIERS[s] for s in sensors), key=tier_rank, default="plan")


@dataclass
class EpisodeContext:
    """Handed to `Agent.reset`: the building, the episode spec and read-only views of the live state."""

    building: Building
    spec: EpisodeSpec
    scenario: FireScenario
    """The fire scenario with this episode's coverage (with `spec`, enough to replay the fire exactly)."""
    max_steps: int
    core: Any
    """The env's BatchCore; read, never write. `env_index` selects this episode's row."""
    env_index: int = 0
    camera_fov_deg: float = 90.0

    @classmethod
    def from_env(cls, env: Any) -> EpisodeContext:
        """The context of a single env's current episode (after its reset)."""
        core = env.core
        ep = env.spec_episode
        return cls(
            building=env.building,
            spec=ep,
            scenario=core.scenario.with_coverage(ep.coverage),
            max_steps=int(env.config.max_steps),
            core=core,
            env_index=0,
            camera_fov_deg=float(env.config.camera_fov_deg),
        )

    # --- live views -------------------------------------------------------------------------------------
    def burning(self) -> np.ndarray:
        """bool [F, H, W]: cells burning now (tier 'full'; 'initial' agents call it only in reset, 'observed' ones
        through what their camera sees)."""
        from firenav.fire.kernels import BURNING

        return self.core.burn[self.env_index] == BURNING

    def temperature(self) -> np.ndarray:
        """float32 [F, H, W] gas temperature now, deg C (a view: copy it to keep it)."""
        return self.core.temp[self.env_index]

    def smoke(self) -> np.ndarray:
        """float32 [F, H, W] extinction coefficient now, 1/m (a view)."""
        return self.core.smoke[self.env_index]

    def pose(self) -> tuple[int, int, int, int]:
        """(floor, row, col, heading) now."""
        c = self.core
        b = self.env_index
        return int(c.pos[b, 0]), int(c.pos[b, 1]), int(c.pos[b, 2]), int(c.heading[b])

    def future_fire(self, agent_steps: int | None = None) -> FireTimeline:
        """The episode's fire for agent steps 0..agent_steps (default max_steps), replayed from the seed
        (tier 'future' only)."""
        n = self.max_steps if agent_steps is None else int(agent_steps)
        return fire_rollout(self.building.kind, self.building.cell_m, self.spec, self.scenario, n)


BatchActor = Callable[[dict[str, np.ndarray], np.ndarray], np.ndarray]
"""(observations [N, ...] by entry, live [N] bool: the episodes still running) -> actions [N]; the first call
gets the episodes' first observations."""


class Agent(ABC):
    """Base class of everything `firenav bench` can run."""

    name: str = "agent"
    knowledge: str = "plan"
    """The agent's knowledge tier (one of KNOWLEDGE_TIERS)."""
    learned: bool = False
    """True for a learned policy: its action is a function of its observation entries (`required_sensors`) alone,
    never of the live simulator state, so `firenav ablate` can zero or replace an entry and measure what it adds.
    A learned agent with evaluation exploration keeps it in an `epsilon` attribute (ablation sets it to 0)."""

    @abstractmethod
    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        """Start an episode."""

    @abstractmethod
    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        """The next action (0 forward, 1 back, 2 turn left, 3 turn right, 4 jump)."""

    def required_sensors(self) -> tuple[str, ...]:
        """Observation entries the agent reads (the harness adds them to the env's sensors)."""
        return ()

    def env_kwargs(self) -> dict[str, Any]:
        """Extra env keyword arguments the agent needs (e.g. camera resolution of a learned policy)."""
        return {}

    def batch_actor(self, specs: list[Any]) -> BatchActor | None:
        """An actor for the episodes `specs` (`EpisodeSpec`s) run side by side in one vector env, or None when the
        agent can only run one episode at a time (the default). `firenav bench --batch N` runs a learned agent
        that returns one on N episodes at once; its actions must be those that `reset` and `act` would give in
        each episode alone, so the records are the per-episode run's."""
        return None


# --- registry: agent names of `firenav bench --agents` -------------------------------------------------
AgentFactory = Callable[[str], Agent]
_FACTORIES: dict[str, AgentFactory] = {}
_PREFIXES: dict[str, AgentFactory] = {}


def register_agent(name: str, factory: AgentFactory, prefix: bool = False) -> None:
    """Register an agent name; with prefix=True, `name` and `name:ARG` both go to factory(full_name)."""
    (_PREFIXES if prefix else _FACTORIES)[name] = factory


def _load_builtin() -> None:
    import importlib

    for mod in ("firenav.agents.planners", "firenav.agents.dqn.policy", "firenav.agents.expert", "firenav.agents.ppo"):
        try:
            importlib.import_module(mod)
        except ImportError as exc:
            if exc.name is None or not exc.name.startswith(mod.rsplit(".", 1)[0]):
                raise


def agent_names() -> list[str]:
    _load_builtin()
    return sorted(_FACTORIES) + sorted(f"{p}[:ARG]" for p in _PREFIXES)


def make_agent(name: str) -> Agent:
    """An agent from its benchmark name ('astar', 'dqn', 'dqn:PATH', ...); ValueError naming it if unknown."""
    _load_builtin()
    if name in _FACTORIES:
        return _FACTORIES[name](name)
    head = name.split(":", 1)[0]
    if head in _PREFIXES:
        return _PREFIXES[head](name)
    import difflib

    known = agent_names()
    close = difflib.get_close_matches(head, [k.replace("[:ARG]", "") for k in known], n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ValueError(f"unknown agent {name!r}{hint}; known: {', '.join(known)}")
