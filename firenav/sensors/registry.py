"""Looking sensors up by name: the built-in sensor modules register themselves when first asked for.

Kept apart from `base` so that the built-in sensors import `base` and only this module imports them: no cycle.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from firenav.sensors.base import _REGISTRY, Sensor

if TYPE_CHECKING:
    from firenav.env.config import EnvConfig
    from firenav.world.building import Building

#: modules whose import registers built-in sensors (the camera ones are optional: they need their kernels);
#: firenav.perceive.detections is the thermal segmenter's labels (perceive's network, sensor and mapper sit in
#: the sensors' layer of tests/test_import_stack.py)
BUILTIN_MODULES = ("firenav.sensors.goal", "firenav.sensors.local_map")
OPTIONAL_MODULES = (
    "firenav.sensors.cameras",
    "firenav.sensors.route",
    "firenav.sensors.seen_fire",
    "firenav.perceive.detections",
)


def available_sensors() -> list[str]:
    _load_builtin()
    return sorted(_REGISTRY)


def make_sensor(name: str, config: EnvConfig, building: Building) -> Sensor:
    _load_builtin()
    if name not in _REGISTRY:
        raise ValueError(f"unknown sensor {name!r}; available: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name](config, building)


def _load_builtin() -> None:
    for mod in BUILTIN_MODULES:
        importlib.import_module(mod)
    for mod in OPTIONAL_MODULES:
        try:
            importlib.import_module(mod)
        except ImportError as exc:  # optional sensor modules
            if exc.name != mod:
                raise
