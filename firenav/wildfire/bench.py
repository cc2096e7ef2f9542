"""Hooks that let `firenav bench --scenario wildfire[:SEED|:PATH]` run on terrain with the harness unchanged
otherwise.

The harness needs two things: the scenario's Building (`load_building`) and an episode runner whose envs and
oracle labels use the wildfire (`make_runner`). The label needs nothing else: `EpisodeRunner.label` passes
the env core's scenario, here a `WildfireScenario`, to `solve_episode`, whose `fire_rollout` hands it to the
scenario's own rollout.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from firenav.bench.harness import EpisodeRunner, Protocol, agent_env_kwargs
from firenav.world.building import Building


def is_wildfire(scenario: str) -> bool:
    """Whether a benchmark scenario name names a terrain: 'wildfire', 'wildfire:SEED' or 'wildfire:PATH'."""
    return isinstance(scenario, str) and (scenario == "wildfire" or scenario.startswith("wildfire:"))


@functools.lru_cache(maxsize=8)
def load_scenario(scenario: str):
    """The Terrain of a wildfire scenario name (generated terrains are deterministic in their seed)."""
    from firenav.wildfire.env import resolve_terrain

    return resolve_terrain(scenario)


def load_building(scenario: str) -> Building:
    """The one-floor Building of a wildfire scenario (what the harness's `load_building` returns)."""
    return load_scenario(scenario).building


def terrain_fingerprint(scenario: str) -> str:
    """sha256 of the terrain file text (elevation and fuel included): for the protocol's plan fingerprint."""
    return load_scenario(scenario).fingerprint()


class WildfireEpisodeRunner(EpisodeRunner):
    """The harness's EpisodeRunner with `WildfireEnv`s on the protocol's terrain."""

    def __init__(self, protocol: Protocol, building: Building) -> None:
        from firenav.wildfire.env import WildfireEnv

        terrain = load_scenario(protocol.scenario)
        if not np.array_equal(terrain.building.kind, building.kind):
            raise ValueError(f"building is not the terrain of scenario {protocol.scenario!r}")
        self.terrain = terrain
        self.protocol = protocol
        self.building = terrain.building
        self._envs: dict[str, Any] = {}
        self._agents: dict[str, Any] = {}
        self._label_env = WildfireEnv(plan=terrain, sensors=("pose",), **protocol.env_kwargs())

    def env_for(self, agent: Any) -> Any:
        import json

        from firenav.wildfire.env import WildfireEnv

        kw = agent_env_kwargs(agent, self.protocol, self.building)
        kw["plan"] = self.terrain
        key = json.dumps({k: v for k, v in kw.items() if k != "plan"}, sort_keys=True, default=repr)
        if key not in self._envs:
            self._envs[key] = WildfireEnv(**kw)
        return self._envs[key]


def make_env(protocol: Protocol, **kwargs: Any) -> Any:
    """A FireEnv for a building scenario, a WildfireEnv on the protocol's terrain for a wildfire one (kwargs as
    `agent_env_kwargs` gives them: plan is the Building)."""
    if is_wildfire(protocol.scenario):
        from firenav.wildfire.env import WildfireEnv

        return WildfireEnv(**{**kwargs, "plan": load_scenario(protocol.scenario)})
    from firenav.env.fire_env import FireEnv

    return FireEnv(**kwargs)


def make_runner(protocol: Protocol, building: Building) -> EpisodeRunner:
    """The episode runner for a protocol: wildfire scenarios get `WildfireEpisodeRunner`, others the harness's."""
    if is_wildfire(protocol.scenario):
        return WildfireEpisodeRunner(protocol, building)
    return EpisodeRunner(protocol, building)
