"""The sensor interface and the registry's table: each observation entry is a `Sensor` that reads the batched
core. `firenav.sensors.registry` looks sensors up by name."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

if TYPE_CHECKING:
    from firenav.env.config import EnvConfig
    from firenav.env.core import BatchCore
    from firenav.world.building import Building


class Sensor:
    """One entry of the observation Dict. Pure: `observe` reads the core's arrays and mutates nothing.

    Subclasses set `name`, build themselves from the env config and building, give the space of one env's
    observation, and return the batched observation [B, ...] for all envs of a core.
    """

    name: str = ""

    def __init__(self, config: EnvConfig, building: Building) -> None:
        self.config = config
        self.building = building

    def space(self) -> spaces.Space:
        raise NotImplementedError

    def observe(self, core: BatchCore) -> np.ndarray:
        raise NotImplementedError

    def on_reset(self, core: BatchCore, env_ids: np.ndarray) -> None:
        """Called after envs `env_ids` were reset (stateful sensors such as gain control reset here)."""

    def observe_rows(self, core: BatchCore, ids: np.ndarray, prev: np.ndarray) -> np.ndarray:
        """The observation after only envs `ids` changed (were reset) since `prev`, this sensor's observation of
        the state just before: the same array `observe` returns now. Every other env's state is unchanged, and
        observing is pure or idempotent on an unchanged state (stateful sensors decide twice on one state as
        once), so their rows are prev's. The default observes every env; costly sensors compute only `ids`."""
        return self.observe(core)

    def link(self, sensors: list[Sensor]) -> None:
        """Called once with all sensors of the env: a sensor may share work with another (the seen-fire
        memory of `seen_fire` and `seen_waypoint`)."""

    def begin_pass(self) -> None:
        """An observation pass starts: every sensor observes one state, which nothing changes until `end_pass`."""

    def end_pass(self) -> None:
        """The observation pass is over."""

    def state_dict(self) -> dict[str, np.ndarray]:
        """The sensor's memory between steps, as named arrays (copies); {} for sensors that remember nothing.
        Stateful sensors (the thermal camera's gain control, the seen-fire memory, the target view) override
        this and `load_state_dict`, so a saved vector env continues exactly."""
        return {}

    def load_state_dict(self, core: BatchCore, state: dict[str, np.ndarray]) -> None:
        """Restore `state_dict()` output for the envs of `core` (after `on_reset` has sized the memory)."""
        if state:
            raise ValueError(f"sensor {self.name!r} keeps no state, but the saved state has {sorted(state)}")

    def _load_arrays(self, state: dict[str, np.ndarray], arrays: dict[str, np.ndarray]) -> None:
        """Copy saved arrays into this sensor's own `arrays` in place, naming a missing or misshapen one."""
        for key, dst in arrays.items():
            if key not in state:
                raise ValueError(f"sensor {self.name!r}: the saved state has no {key!r}")
            src = np.asarray(state[key])
            if src.shape != dst.shape:
                raise ValueError(
                    f"sensor {self.name!r}: saved {key!r} has shape {src.shape}, this env's is {dst.shape}"
                )
            dst[...] = src


def link_sensors(sensors: list[Sensor]) -> list[Sensor]:
    """Let an env's sensors share work (`Sensor.link`); returns the list."""
    for s in sensors:
        s.link(sensors)
    return sensors


def observe_all(sensors: list[Sensor], core: BatchCore) -> dict[str, np.ndarray]:
    """Every sensor's observation of one state, in one pass (sensors that share work do it once)."""
    for s in sensors:
        s.begin_pass()
    try:
        return {s.name: s.observe(core) for s in sensors}
    finally:
        for s in sensors:
            s.end_pass()


def observe_rows(sensors: list[Sensor], core: BatchCore, ids: np.ndarray, prev: dict[str, np.ndarray]):
    """`observe_all` after only envs `ids` changed since the observations `prev` (`Sensor.observe_rows`)."""
    for s in sensors:
        s.begin_pass()
    try:
        return {s.name: s.observe_rows(core, ids, prev[s.name]) for s in sensors}
    finally:
        for s in sensors:
            s.end_pass()


_REGISTRY: dict[str, Callable[..., Sensor]] = {}


def register_sensor(name: str) -> Callable[[type[Sensor]], type[Sensor]]:
    def deco(cls: type[Sensor]) -> type[Sensor]:
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco
