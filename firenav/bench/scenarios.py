"""One scenario interface for the harness and certification: a kind of world (a building from a plan, a wildfire
terrain) is loaded, fingerprinted and turned into envs through the same small protocol, so neither the harness
nor the certifier branches on which kind it is.

The bottom of the bench package's chain `scenarios` < `protocol` < `certify` < `ray_backend` < `runner` <
`records` < `harness`.
A new kind of world implements `Scenario` (in its own package, without importing bench) and is added to
`SCENARIO_KINDS`; the first kind whose `matches` accepts a scenario name serves it.
"""

from __future__ import annotations

import hashlib
from typing import Any, Protocol, runtime_checkable

from firenav.world.building import Building


@runtime_checkable
class Scenario(Protocol):
    """What the benchmark needs of a kind of world."""

    kind: str
    """A short name of the kind ('building', 'wildfire'), for messages."""

    def matches(self, name: str) -> bool:
        """Whether this kind serves the scenario name `name` (as given to `firenav bench --scenario`)."""
        ...

    def load(self, name: str) -> Building:
        """The scenario's Building (raises PlanError or OSError for an unusable one)."""
        ...

    def fingerprint(self, name: str, building: Building) -> str:
        """sha256 of everything of the scenario that shapes its episodes besides the env settings."""
        ...

    def make_env(self, name: str, **kwargs: Any) -> Any:
        """A Gymnasium env of the scenario; kwargs are FireEnv's (`plan` is the scenario's Building)."""
        ...

    def make_vec_env(self, name: str, num_envs: int, **kwargs: Any) -> Any:
        """`num_envs` envs of the scenario stepped together (NEXT_STEP autoreset); env i reset with a spec's options
        runs that episode exactly as `make_env` does (the batched evaluation of learned agents relies on it)."""
        ...


class BuildingScenario:
    """A building: 'paper', 'tiny', a generator name or a plan path (`firenav.world.builtin.resolve_scenario`)."""

    kind = "building"

    def matches(self, name: str) -> bool:
        return isinstance(name, str)

    def load(self, name: str) -> Building:
        from firenav.world.builtin import resolve_scenario

        return resolve_scenario(name)

    def fingerprint(self, name: str, building: Building) -> str:
        return hashlib.sha256(building.to_text().encode("utf-8")).hexdigest()

    def make_env(self, name: str, **kwargs: Any) -> Any:
        from firenav.env.fire_env import FireEnv

        return FireEnv(**kwargs)

    def make_vec_env(self, name: str, num_envs: int, **kwargs: Any) -> Any:
        from firenav.env.vector import FireVectorEnv

        return FireVectorEnv(num_envs, **kwargs)


def _kinds() -> tuple[Scenario, ...]:
    from firenav.wildfire.bench import TerrainScenario

    return (TerrainScenario(), BuildingScenario())


def scenario_for(name: str) -> Scenario:
    """The kind of world that serves the scenario name `name` (the building kind takes every name left)."""
    for kind in _kinds():
        if kind.matches(name):
            return kind
    raise ValueError(f"scenario {name!r}: no kind of world serves it")
