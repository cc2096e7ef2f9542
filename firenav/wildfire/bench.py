"""The wildfire terrain as a benchmark scenario (`TerrainScenario`, an implementation of
`firenav.bench.scenarios.Scenario`): `firenav bench --scenario wildfire[:SEED|:PATH]` (and `firenav certify`,
`firenav episode`) run on terrain with the harness unchanged.

The harness needs the scenario's Building (`load_building`), a fingerprint of the terrain (`terrain_fingerprint`:
elevation and fuel are not in the Building's plan text) and envs built for the scenario (`make_env`: a
`WildfireEnv` on the terrain where the building kind builds a `FireEnv`). Nothing else changes: the oracle label and the
certifier pass the env core's scenario (a `WildfireScenario`) to `fire_rollout`, which hands it to the
scenario's own rollout, and the certifier reads the scenario's `coverage_profile` when it has one.

This module imports nothing from `firenav.bench` (it implements the interface structurally; bench imports it).
"""

from __future__ import annotations

import functools
from typing import Any

from firenav.world.building import Building

#: the wildfire model's version in the plan fingerprint: 2 = Behave surface fire (all standard fuels, live fuel,
#: wind limit, ellipse) on 16 directions (issue 27); 1 = dead-fuel Rothermel on the Moore 8
FIRE_MODEL = 2


def is_wildfire(scenario: object) -> bool:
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
    """The protocol's plan fingerprint for a terrain: sha256 of the terrain file text (elevation and fuel
    included) and of the wildfire's default physics (`WildfireParams`, which the building fire's fingerprint
    does not see), so a changed terrain or wildfire default is another run and another certified list."""
    import hashlib
    import json
    from dataclasses import asdict

    from firenav.wildfire.scenario import WildfireParams

    blob = json.dumps(
        {"terrain": load_scenario(scenario).fingerprint(), "params": asdict(WildfireParams()), "fire": FIRE_MODEL},
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


class TerrainScenario:
    """The wildfire kind of world: 'wildfire', 'wildfire:SEED' or 'wildfire:PATH' (a terrain file)."""

    kind = "wildfire"

    def matches(self, name: str) -> bool:
        return is_wildfire(name)

    def load(self, name: str) -> Building:
        return load_building(name)

    def fingerprint(self, name: str, building: Building) -> str:
        return terrain_fingerprint(name)

    def make_env(self, name: str, **kwargs: Any) -> Any:
        from firenav.wildfire.env import WildfireEnv

        return WildfireEnv(**{**kwargs, "plan": load_scenario(name)})

    def make_vec_env(self, name: str, num_envs: int, **kwargs: Any) -> Any:
        from firenav.wildfire.env import WildfireVectorEnv

        return WildfireVectorEnv(num_envs, **{**kwargs, "plan": load_scenario(name)})
