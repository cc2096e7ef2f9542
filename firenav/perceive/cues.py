"""Cues that name what the helmet camera detects: "Door on your left, 2 metres."

`detected_objects` turns one frame's labels (the `detections` sensor's, or any [H, W] class map) and its `depth`
frame into objects: for each class worth naming, the runs of image columns its pixels fill, each with its bearing
(degrees, negative left) and its horizontal distance (metres) from the camera. `say_detected` phrases the nearest
one or two as a spoken cue. Both are pure functions of the frames (no env, no plan), so a caller that has the
frames can speak them: the assistant (`firenav.assist`, another layer's code) or a dashboard; this module sits
with the sensors in the import stack and imports nothing above them.

Geometry: the raycaster's pinhole (`firenav.sensors.raycast`): column x looks along fwd + u right with
u = (2 (x + 0.5) / W - 1) tan(fov / 2); the depth frame is z-depth, so the distance in the floor plane along
that column is z * sqrt(1 + u^2) and the bearing atan(u).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from firenav.sensors.semantic_classes import SEMANTIC_CLASSES, SEMANTIC_NAMES

CUE_CLASSES = ("fire", "target", "door", "stairs", "exit")
"""Classes a cue names, most urgent first (fire, then the person, then ways through)."""
SPOKEN = {"fire": "Fire", "target": "Person", "door": "Door", "stairs": "Stairs", "exit": "Exit"}
AHEAD_DEG = 15.0
"""Within this many degrees of straight ahead an object is 'ahead', else on the left or right."""


@dataclass(frozen=True)
class Detected:
    """One object of one class in a frame."""

    cls: str
    bearing_deg: float
    """Horizontal angle from straight ahead, negative to the left."""
    distance_m: float
    """Horizontal distance to the object's nearest quarter of pixels (their median)."""
    pixels: int

    @property
    def side(self) -> str:
        if self.bearing_deg < -AHEAD_DEG:
            return "on your left"
        if self.bearing_deg > AHEAD_DEG:
            return "on your right"
        return "ahead"


def _column_runs(cols: np.ndarray) -> list[tuple[int, int]]:
    """[a, b) runs of consecutive True in a boolean row."""
    d = np.diff(np.concatenate(([0], cols.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def detected_objects(
    labels: np.ndarray,
    depth: np.ndarray,
    fov_deg: float = 90.0,
    classes: Sequence[str] = CUE_CLASSES,
    min_pixels: int = 12,
    max_depth_m: float | None = None,
) -> list[Detected]:
    """Objects of `classes` in one frame, nearest first: labels uint8 [H, W] (class ids of
    `firenav.SEMANTIC_CLASSES`), depth float32 [H, W] z-depth in metres. Objects under `min_pixels` pixels are
    dropped (a few stray pixels are not a door); pixels at or beyond `max_depth_m` (the camera's 'nothing hit')
    are ignored."""
    lab = np.asarray(labels)
    dep = np.asarray(depth, np.float64)
    if lab.ndim != 2 or dep.shape != lab.shape:
        raise ValueError(f"labels and depth must be [H, W] of one shape, got {lab.shape} and {dep.shape}")
    if not 1.0 <= float(fov_deg) <= 170.0:
        raise ValueError(f"fov_deg must be in [1, 170], got {fov_deg!r}")
    unknown = [c for c in classes if c not in SEMANTIC_CLASSES]
    if unknown:
        raise ValueError(f"unknown classes {unknown}; known: {', '.join(SEMANTIC_NAMES)}")
    w = lab.shape[1]
    u = (2.0 * (np.arange(w) + 0.5) / w - 1.0) * math.tan(math.radians(float(fov_deg)) / 2.0)
    rng = dep * np.sqrt(1.0 + u * u)[None, :]
    bearing = np.degrees(np.arctan(u))
    ok = np.isfinite(dep) & (dep > 0)
    if max_depth_m is not None:
        ok &= dep < float(max_depth_m)
    out: list[Detected] = []
    for cls in classes:
        mask = (lab == SEMANTIC_CLASSES[cls]) & ok
        if mask.sum() < min_pixels:
            continue
        # objects are runs of adjacent image columns holding the class (two doors side by side are two runs;
        # one behind the other at the same bearing is one object, the nearer one's distance)
        for a, b in _column_runs(mask.any(0)):
            ys, xs = np.nonzero(mask[:, a:b])
            xs = xs + a
            if ys.size < min_pixels:
                continue
            r = rng[ys, xs]
            near = r <= np.quantile(r, 0.25)
            out.append(Detected(cls, float(np.median(bearing[xs])), float(np.median(r[near])), int(ys.size)))
    out.sort(key=lambda d: (CUE_CLASSES.index(d.cls) if d.cls in CUE_CLASSES else 99, d.distance_m))
    return out


def _metres(d: float) -> str:
    n = max(1, int(round(d)))
    return "1 metre" if n == 1 else f"{n} metres"


def say_detected(objects: Sequence[Detected], limit: int = 2, max_distance_m: float = 15.0) -> str | None:
    """The cue for up to `limit` objects (one per class, the nearest; in CUE_CLASSES order), within
    `max_distance_m`: "Door on your left, 2 metres. Stairs ahead, 6 metres." None when nothing is worth saying."""
    said: list[str] = []
    seen: set[str] = set()
    for d in objects:
        if d.cls in seen or d.distance_m > max_distance_m:
            continue
        seen.add(d.cls)
        said.append(f"{SPOKEN.get(d.cls, d.cls.capitalize())} {d.side}, {_metres(d.distance_m)}.")
        if len(said) >= limit:
            break
    return " ".join(said) if said else None


class DetectionCues:
    """Sparse detection cues for one firefighter: `update(labels, depth)` returns a cue only when what it would
    say changes (another class, side or whole metre of distance for the nearest objects), None otherwise, the
    assistant's rule that guidance is sparse (../shared/reference/firefighter-guidance.md). This is the hook an
    assistant calls with each frame's `detections` and `depth` (firenav.assist is another layer's code and does
    not call it yet)."""

    def __init__(self, fov_deg: float = 90.0, limit: int = 2, max_distance_m: float = 15.0) -> None:
        self.fov_deg = float(fov_deg)
        self.limit = int(limit)
        self.max_distance_m = float(max_distance_m)
        self._last: str | None = None

    def update(self, labels: np.ndarray, depth: np.ndarray) -> str | None:
        text = say_detected(detected_objects(labels, depth, self.fov_deg), self.limit, self.max_distance_m)
        if text == self._last:
            return None
        self._last = text
        return text

    def reset(self) -> None:
        self._last = None
