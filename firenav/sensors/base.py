"""The sensor interface and registry: each observation entry is a `Sensor` that reads the batched core."""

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


_REGISTRY: dict[str, Callable[..., Sensor]] = {}


def register_sensor(name: str) -> Callable[[type[Sensor]], type[Sensor]]:
    def deco(cls: type[Sensor]) -> type[Sensor]:
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def available_sensors() -> list[str]:
    _load_builtin()
    return sorted(_REGISTRY)


def make_sensor(name: str, config: EnvConfig, building: Building) -> Sensor:
    _load_builtin()
    if name not in _REGISTRY:
        raise ValueError(f"unknown sensor {name!r}; available: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name](config, building)


def _load_builtin() -> None:
    # import for registration side effects; camera sensors live in their own modules
    import importlib

    import firenav.sensors.goal  # noqa: F401
    import firenav.sensors.local_map  # noqa: F401

    # firenav.perceive.detections: the thermal segmenter's labels (perceive's network, sensor and mapper sit in
    # the sensors' layer of tests/test_import_stack.py)
    optional = ("firenav.sensors.cameras", "firenav.sensors.route", "firenav.sensors.seen_fire")
    for mod in optional + ("firenav.perceive.detections",):
        try:
            importlib.import_module(mod)
        except ImportError as exc:  # optional sensor modules
            if exc.name != mod:
                raise
