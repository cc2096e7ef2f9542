"""The dashboard's "detected" layer: what each firefighter's helmet camera has seen, cell by cell.

Each firefighter wears the simulator's cameras: every step their thermal frame (the `auto` camera the shipped
segmenter reads, `firenav.sensors.thermal`) is labelled by the thermal segmenter (`firenav.perceive`, never
the true labels) and, with their `depth` frame and pose, voted into their own `firenav.perceive.mapping
.SemanticMap`. The layer is the map's classes, one byte per cell (`firenav.SEMANTIC_CLASSES` ids, 255 unseen),
base64 in (floor, row, col) order like the fire layers. The pose is the person's cell and heading (the
assistant's positioning gets the cell right in the live incident; drift is `firenav perceive map-evaluate`'s
subject). Costs about 5-10 ms per firefighter per step on one core (two renders, one segmenter pass, the map).
"""

from __future__ import annotations

import base64
from dataclasses import replace

import numpy as np

from firenav.perceive.cues import DetectionCues
from firenav.perceive.mapping import UNSEEN, CameraModel, SemanticMap
from firenav.sensors import raycast as RC
from firenav.sensors.caster import Camera
from firenav.sensors.thermal import GAIN_HIGH, ThermalModel, apparent_surface_temp, auto_gain_batch, noise_key
from firenav.world.building import Building


class HelmetCameras:
    """Thermal + depth cameras, the segmenter and one map per firefighter, for one building."""

    def __init__(self, building: Building, fire_params, resolution: int = 64, fov_deg: float = 90.0,
                 segmenter=None) -> None:  # fmt: skip
        from firenav.perceive.detections import shared_segmenter

        self.building = building
        self.segmenter = segmenter if segmenter is not None else shared_segmenter()
        self.model = replace(ThermalModel(), gain=self.segmenter.thermal_gain)
        self.camera = Camera(resolution, fov_deg, building.shape, float(building.cell_m), fire_params, self.model)
        h, w = self.camera.shape
        self.cam_model = CameraModel(w, h, float(fov_deg), float(self.camera.max_depth))
        self.maps: dict[str, SemanticMap] = {}
        self.cues: dict[str, DetectionCues] = {}
        self.last_cue: dict[str, str] = {}
        """Each person's latest detection cue (`firenav.perceive.cues`: "Door on your left, 2 metres.")."""
        self._gain: dict[str, np.ndarray] = {}
        self._keys: dict[str, np.uint64] = {}
        self._kind = np.ascontiguousarray(building.kind[None], np.uint8)

    def reset(self) -> None:
        self.maps.clear()
        self.cues.clear()
        self.last_cue.clear()
        self._gain.clear()
        self._keys.clear()

    def see(self, pid: str, pose: tuple[int, int, int, int], person_cell: tuple[int, int, int] | None,
            burn: np.ndarray, temp: np.ndarray, smoke: np.ndarray, step: int, seed: int = 0) -> np.ndarray:  # fmt: skip
        """Render firefighter `pid`'s frames at pose (floor, row, col, heading) over the fire arrays [F, H, W],
        label them, add them to the person's map; returns the labels uint8 [H, W]."""
        f, r, c, h = (int(x) for x in pose)
        h_px, w_px = self.camera.shape
        args = (
            self._kind,
            np.ascontiguousarray(burn[None]),
            np.ascontiguousarray(temp[None]),
            np.ascontiguousarray(smoke[None]),
            np.array([[f, r, c]], np.int64),
            np.array([h], np.int64),
            np.array([person_cell if person_cell is not None else (-1, -1, -1)], np.int64),
            np.ones(1, np.bool_),
        )
        depth = np.zeros((1, h_px, w_px), np.float32)
        self.camera.render(RC.MODE_DEPTH, *args, out_f32=depth)
        gain = self._gain.setdefault(pid, np.full(1, GAIN_HIGH, np.int8))
        if pid not in self._keys:
            self._keys[pid] = noise_key(seed, 3 + len(self._keys))  # each person's own camera noise
        keys = np.array([self._keys[pid]], np.uint64)
        tick = np.array([step], np.int64)
        sig = np.zeros((1, w_px, h_px), np.float32)
        grey = np.zeros((1, h_px, w_px), np.uint8)
        targs = list(args)
        if self.model.gain == "auto":
            targs[2] = apparent_surface_temp(targs[2], self._kind)
        self.camera.render(RC.MODE_THERMAL, *targs, sig=sig, out_u8=grey, gain=gain, hot_frac=np.zeros(1),
                           keys=keys, tick=tick)  # fmt: skip
        if self.model.gain == "auto":
            auto_gain_batch(self.model, sig, grey, gain, keys, tick)
        labels = self.segmenter.predict(grey)
        m = self.maps.get(pid)
        if m is None:
            m = self.maps[pid] = SemanticMap(self.building.shape, float(self.building.cell_m), self.cam_model)
        cm = float(self.building.cell_m)
        m.integrate(depth, labels, np.array([[f, (r + 0.5) * cm, (c + 0.5) * cm, h]], np.float64))
        cues = self.cues.setdefault(pid, DetectionCues(self.cam_model.fov_deg))
        said = cues.update(labels[0], depth[0])
        if said is not None:
            self.last_cue[pid] = said
        elif cues._last is None:
            self.last_cue.pop(pid, None)  # nothing worth naming in view any more
        return labels[0]

    def layer(self, pid: str) -> str | None:
        """Base64 of the person's map classes (uint8 per cell, UNSEEN = 255), None before their first frame."""
        m = self.maps.get(pid)
        if m is None:
            return None
        return base64.b64encode(np.ascontiguousarray(m.classes(), np.uint8).tobytes()).decode("ascii")


def decode_detected(text: str, shape: tuple[int, int, int]) -> np.ndarray:
    """The layer back as uint8 [F, H, W] (UNSEEN = 255 where the person's camera saw nothing)."""
    a = np.frombuffer(base64.b64decode(text), np.uint8)
    if a.size != int(np.prod(shape)):
        raise ValueError(f"detected layer holds {a.size} cells, the building {int(np.prod(shape))}")
    return a.reshape(shape)


__all__ = ["UNSEEN", "HelmetCameras", "decode_detected"]
