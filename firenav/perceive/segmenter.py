"""The thermal segmenter as shipped: weights (safetensors) + metadata (json), loading, checks and inference.

A segmenter is two files with one stem: `STEM.safetensors` (the network's state dict, float32) and `STEM.json`
(architecture config, the frame kind it reads, class names, the fingerprints of the buildings it was trained
on, training facts). Both are validated on load; anything missing, malformed or inconsistent raises
`SegmenterFileError` naming the file and what is wrong. Weights are never unpickled (safetensors only).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from firenav.sensors.semantic_classes import SEMANTIC_NAMES

if TYPE_CHECKING:
    import torch

    from firenav.world.building import Building

FORMAT = "firenav-segmenter"
FORMAT_VERSION = 1
INPUTS = {"thermal": 1, "rgb": 3}
"""Frame kinds a segmenter can read -> input channels."""


def shipped_stem() -> Path:
    """Stem of the shipped thermal segmenter: firenav/agents/models/thermal_segmenter.{safetensors,json}."""
    return Path(__file__).resolve().parents[1] / "agents" / "models" / "thermal_segmenter"


class SegmenterFileError(ValueError):
    """A segmenter file that cannot be used (missing, corrupt, inconsistent)."""


def building_fingerprint(building: Building) -> str:
    """sha256 of a building's cell grid (shape and kinds), so a plan re-saved under another name or header is
    still recognised as the same building."""
    kind = np.ascontiguousarray(building.kind, np.uint8)
    h = hashlib.sha256(repr(tuple(kind.shape)).encode())
    h.update(kind.tobytes())
    return h.hexdigest()


def _stem(path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    return p.with_suffix("") if p.suffix in (".json", ".safetensors") else p


def frames_to_tensor(frames: np.ndarray, input_kind: str) -> torch.Tensor:
    """uint8 frames [N, H, W] (thermal) or [N, H, W, 3] (rgb) -> float32 [N, C, H, W] in [0, 1]."""
    import torch

    a = np.asarray(frames)
    if a.dtype != np.uint8:
        raise ValueError(f"segmenter input must be uint8 frames, got {a.dtype}")
    if input_kind == "thermal":
        if a.ndim != 3:
            raise ValueError(f"thermal frames must be [N, H, W], got shape {a.shape}")
        t = torch.from_numpy(a)[:, None]
    elif input_kind == "rgb":
        if a.ndim != 4 or a.shape[-1] != 3:
            raise ValueError(f"rgb frames must be [N, H, W, 3], got shape {a.shape}")
        t = torch.from_numpy(a).permute(0, 3, 1, 2)
    else:
        raise ValueError(f"unknown input kind {input_kind!r}; known: {', '.join(INPUTS)}")
    if t.shape[-1] % 16 or t.shape[-2] % 16:
        raise ValueError(f"frames must be a multiple of 16 pixels on each side, got {tuple(t.shape[-2:])}")
    return t.float().mul_(1.0 / 255.0)


class Segmenter:
    """A loaded segmenter, ready for inference on one thread's worth of CPU."""

    def __init__(self, net: Any, meta: dict[str, Any]) -> None:
        import torch

        from firenav.perceive.net import fuse_for_inference

        self.meta = meta
        self.input = str(meta["input"])
        self.thermal_gain = str(meta.get("thermal_gain", "fixed"))
        """The thermal camera (env option `thermal_gain`) whose frames the segmenter was trained on (a file
        without the record predates the option: 'fixed')."""
        self.classes: tuple[str, ...] = tuple(meta["classes"])
        self.trained_on: frozenset[str] = frozenset(meta.get("trained_on", ()))
        self.net = net.eval()
        self._fast = fuse_for_inference(net).to(memory_format=torch.channels_last)

    def check_not_trained_on(self, building: Building, what: str = "building") -> None:
        """Refuse (ValueError) a building the segmenter was trained on."""
        if building_fingerprint(building) in self.trained_on:
            raise ValueError(
                f"{what} {building.name!r} is one the segmenter was trained on (same cell grid): evaluating on it "
                "would measure memory, not generalisation"
            )

    def logits(self, frames: np.ndarray) -> torch.Tensor:
        import torch

        x = frames_to_tensor(frames, self.input).contiguous(memory_format=torch.channels_last)
        with torch.inference_mode():
            return self._fast(x)

    def predict(self, frames: np.ndarray, batch: int = 256) -> np.ndarray:
        """uint8 class ids [N, H, W] of uint8 frames (see `frames_to_tensor`)."""
        import torch

        from firenav.perceive.net import predict_labels

        a = np.asarray(frames)
        out = np.empty(a.shape[:3], np.uint8)
        with torch.inference_mode():
            for i in range(0, a.shape[0], batch):
                x = frames_to_tensor(a[i : i + batch], self.input).contiguous(memory_format=torch.channels_last)
                out[i : i + batch] = predict_labels(self._fast, x).numpy()
        return out


def save_segmenter(stem: str | os.PathLike[str], net: Any, meta: dict[str, Any]) -> tuple[Path, Path]:
    """Write STEM.safetensors and STEM.json atomically; returns both paths."""
    from safetensors.torch import save_file

    from firenav.io import atomic_path, atomic_write_json

    stem = _stem(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().float().contiguous() for k, v in net.state_dict().items() if v.dtype.is_floating_point}
    weights = stem.with_suffix(".safetensors")
    with atomic_path(weights) as tmp:
        save_file(state, str(tmp))
    full = {"format": FORMAT, "version": FORMAT_VERSION, **meta, "net": net.config()}
    meta_path = stem.with_suffix(".json")
    atomic_write_json(meta_path, full, indent=1)
    return weights, meta_path


def _check_meta(meta: Any, src: Path) -> dict[str, Any]:
    def bad(msg: str) -> SegmenterFileError:
        return SegmenterFileError(f"{src}: {msg}")

    if not isinstance(meta, dict):
        raise bad("metadata must be a JSON object")
    if meta.get("format") != FORMAT:
        raise bad(f"not a segmenter metadata file (format {meta.get('format')!r}, expected {FORMAT!r})")
    if meta.get("version") != FORMAT_VERSION:
        raise bad(f"unsupported version {meta.get('version')!r} (this firenav reads {FORMAT_VERSION})")
    if meta.get("input") not in INPUTS:
        raise bad(f"'input' must be one of {', '.join(INPUTS)}, got {meta.get('input')!r}")
    if meta.get("thermal_gain", "fixed") not in ("fixed", "auto"):
        raise bad(f"'thermal_gain' must be 'fixed' or 'auto', got {meta.get('thermal_gain')!r}")
    classes = meta.get("classes")
    if not isinstance(classes, list) or tuple(classes) != SEMANTIC_NAMES:
        raise bad(f"'classes' must be the semantic classes {list(SEMANTIC_NAMES)}, got {classes!r}")
    trained = meta.get("trained_on", [])
    if not isinstance(trained, list) or not all(isinstance(x, str) and len(x) == 64 for x in trained):
        raise bad("'trained_on' must be a list of sha256 building fingerprints")
    net = meta.get("net")
    if not isinstance(net, dict):
        raise bad("'net' (the architecture config) is missing")
    if net.get("in_channels") != INPUTS[meta["input"]] or net.get("classes") != len(SEMANTIC_NAMES):
        raise bad(f"'net' does not match the input {meta['input']!r} and {len(SEMANTIC_NAMES)} classes: {net!r}")
    return meta


def load_segmenter(path: str | os.PathLike[str] | None = None) -> Segmenter:
    """Load STEM.{json,safetensors} (default: the shipped thermal segmenter); SegmenterFileError if unusable."""
    import torch
    from safetensors import SafetensorError
    from safetensors.torch import load_file

    from firenav.perceive.net import build

    stem = shipped_stem() if path is None else _stem(path)
    meta_path, weights = stem.with_suffix(".json"), stem.with_suffix(".safetensors")
    for p in (meta_path, weights):
        if not p.is_file():
            raise SegmenterFileError(f"{p}: no such segmenter file (a segmenter is STEM.json + STEM.safetensors)")
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SegmenterFileError(f"{meta_path}: unreadable segmenter metadata ({exc})") from None
    meta = _check_meta(meta, meta_path)
    try:
        net = build(meta["net"])
    except ValueError as exc:
        raise SegmenterFileError(f"{meta_path}: {exc}") from None
    try:
        state = load_file(str(weights))
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        raise SegmenterFileError(f"{weights}: corrupt or unreadable weights ({exc})") from None
    want = {k: v for k, v in net.state_dict().items() if v.dtype.is_floating_point}
    missing, extra = sorted(set(want) - set(state)), sorted(set(state) - set(want))
    if missing or extra:
        raise SegmenterFileError(f"{weights}: tensors do not match the architecture (missing {missing}, extra {extra})")
    for k, v in want.items():
        if tuple(state[k].shape) != tuple(v.shape):
            raise SegmenterFileError(
                f"{weights}: tensor {k!r} has shape {tuple(state[k].shape)}, expected {tuple(v.shape)}"
            )
        if not torch.isfinite(state[k]).all():
            raise SegmenterFileError(f"{weights}: tensor {k!r} holds non-finite values")
    net.load_state_dict(state, strict=False)
    return Segmenter(net, meta)
