"""One interface for every agent the benchmark harness runs: planners, the oracle and learned policies.

An agent is reset once per episode with an `EpisodeContext` (what the world is and how to look at it) and then
maps (observation, info) to one of the five actions. What an agent is *allowed* to read from the context is its
knowledge mode, stated in its name and docstring:

- ``none``:     nothing but the floor plan and its own pose (random walk);
- ``initial``:  the fire at agent step 0 only (the paper's one-shot planners);
- ``observed``: fire it could have seen so far (camera view cone or sensing radius), floor plan known;
- ``full``:     the whole current fire, every step;
- ``future``:   the episode's whole future fire, replayed from its seed (the oracle);
- ``learned``:  only the observation Dict (learned policies).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from firenav.fire.scenario import EpisodeSpec, FireScenario, FireTimeline, fire_rollout
from firenav.world.building import Building

KNOWLEDGE_MODES = ("none", "initial", "observed", "full", "future", "learned")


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

    # --- live views -------------------------------------------------------------------------------------
    def burning(self) -> np.ndarray:
        """bool [F, H, W]: cells burning now (knowledge 'full'; 'initial' agents call it only in reset)."""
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
        (knowledge 'future' only)."""
        n = self.max_steps if agent_steps is None else int(agent_steps)
        return fire_rollout(self.building.kind, self.building.cell_m, self.spec, self.scenario, n)


class Agent(ABC):
    """Base class of everything `firenav bench` can run."""

    name: str = "agent"
    knowledge: str = "none"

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


# --- registry: agent names of `firenav bench --agents` -------------------------------------------------
AgentFactory = Callable[[str], Agent]
_FACTORIES: dict[str, AgentFactory] = {}
_PREFIXES: dict[str, AgentFactory] = {}


def register_agent(name: str, factory: AgentFactory, prefix: bool = False) -> None:
    """Register an agent name; with prefix=True, `name` and `name:ARG` both go to factory(full_name)."""
    (_PREFIXES if prefix else _FACTORIES)[name] = factory


def _load_builtin() -> None:
    import importlib

    for mod in ("firenav.planners.agents", "firenav.agents.dqn.policy", "firenav.agents.expert"):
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
    raise ValueError(f"unknown agent {name!r}; known: {', '.join(agent_names())}")
