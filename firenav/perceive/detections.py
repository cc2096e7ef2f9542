"""The `detections` sensor: the thermal segmenter's labels of the thermal camera's own frame.

uint8 [H, W] of `firenav.SEMANTIC_CLASSES` ids, egocentric (the helmet camera's view), predicted by the shipped
segmenter (`firenav/agents/models/thermal_segmenter.*`) from the `thermal` frame as the camera sees it through
smoke, never from the true `semantic` frame: knowledge tier `observed`, like the camera it reads. The sensor
keeps its own thermal camera (gain state, noise keys), so an env with both `thermal` and `detections` renders
the thermal frame twice; both are the same frame (same gain chain, same noise keys) when the env's `thermal_gain`
is the segmenter's. The sensor's camera always uses the segmenter's own `thermal_gain` (the shipped one reads the
'auto' camera), whatever the env's `thermal` shows.

This module sits with the sensors in the import stack (tests/test_import_stack.py); the sensor registry loads
it like its own camera modules.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from firenav.sensors.base import Sensor, register_sensor
from firenav.sensors.cameras import ThermalSensor
from firenav.sensors.semantic_classes import NUM_SEMANTIC_CLASSES

if TYPE_CHECKING:
    from firenav.env.config import EnvConfig
    from firenav.env.core import BatchCore
    from firenav.perceive.segmenter import Segmenter
    from firenav.world.building import Building

_SEGMENTERS: dict[str, Segmenter] = {}


def shared_segmenter(path: str | None = None) -> Segmenter:
    """The segmenter at `path` (default: the shipped one), loaded once per process."""
    from firenav.perceive.segmenter import load_segmenter, shipped_stem

    key = str(shipped_stem() if path is None else path)
    if key not in _SEGMENTERS:
        seg = load_segmenter(path)
        if seg.input != "thermal":
            raise ValueError(f"{key}: the detections sensor reads thermal frames; this segmenter reads {seg.input!r}")
        _SEGMENTERS[key] = seg
    return _SEGMENTERS[key]


@register_sensor("detections")
class DetectionsSensor(Sensor):
    """uint8 [H, W]: the segmenter's class id of every pixel of the thermal frame."""

    model_path: str | None = None
    """Segmenter stem; None: the shipped thermal segmenter."""

    def __init__(self, config: EnvConfig, building: Building) -> None:
        super().__init__(config, building)
        self.thermal = ThermalSensor(config, building)
        h, w = self.thermal.height, self.thermal.width
        if h % 16 or w % 16:
            raise ValueError(f"the detections sensor needs a camera resolution divisible by 16, got {(h, w)}")
        self.segmenter = shared_segmenter(self.model_path)
        if self.thermal.model.gain != self.segmenter.thermal_gain:
            # the network reads frames of the camera it was trained on, whatever the env's own `thermal` shows
            self.thermal.configure(replace(self.thermal.model, gain=self.segmenter.thermal_gain))

    def space(self) -> spaces.Space:
        return spaces.Box(0, NUM_SEMANTIC_CLASSES - 1, (self.thermal.height, self.thermal.width), np.uint8)

    def on_reset(self, core: BatchCore, env_ids: np.ndarray) -> None:
        self.thermal.on_reset(core, env_ids)

    def observe(self, core: BatchCore) -> np.ndarray:
        return self.segmenter.predict(self.thermal.observe(core))

    def state_dict(self) -> dict[str, np.ndarray]:
        return self.thermal.state_dict()

    def load_state_dict(self, core: BatchCore, state: dict[str, np.ndarray]) -> None:
        self.thermal.load_state_dict(core, state)
