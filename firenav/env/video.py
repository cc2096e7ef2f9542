"""Write an episode's frames to a GIF or MP4 (imageio; MP4 through imageio-ffmpeg / libx264).

frames = record_episode(FireEnv(render_mode="rgb_array", sensors=("thermal", "pointgoal")), policy, seed=0)
save_video(frames, "episode.mp4", fps=8)
save_video(frames, "episode.gif", fps=8)
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from firenav.io import atomic_path

VIDEO_SUFFIXES = (".gif", ".mp4")


def _as_frames(frames: Iterable[np.ndarray]) -> list[np.ndarray]:
    out = []
    for i, f in enumerate(frames):
        a = np.asarray(f)
        if a.ndim == 2:
            a = np.repeat(a[..., None], 3, axis=2)
        if a.ndim != 3 or a.shape[2] not in (3, 4):
            raise ValueError(f"save_video: frame {i} must be [H, W], [H, W, 3] or [H, W, 4], got shape {a.shape}")
        if a.dtype != np.uint8:
            raise ValueError(f"save_video: frame {i} must be uint8, got {a.dtype}")
        out.append(a[..., :3])
    if not out:
        raise ValueError("save_video: frames is empty")
    return out


def _pad_to(frames: list[np.ndarray], multiple: int) -> np.ndarray:
    """Stack frames, padding each (white, bottom/right) to the largest size rounded up to `multiple`."""
    h = max(f.shape[0] for f in frames)
    w = max(f.shape[1] for f in frames)
    h = -(-h // multiple) * multiple
    w = -(-w // multiple) * multiple
    out = np.full((len(frames), h, w, 3), 255, np.uint8)
    for i, f in enumerate(frames):
        out[i, : f.shape[0], : f.shape[1]] = f
    return out


def save_video(frames: Iterable[np.ndarray], path: str | os.PathLike[str], fps: float = 8.0) -> Path:
    """Write frames (uint8 [H, W, 3] or [H, W]) to `path` (.gif or .mp4) atomically; returns the path.

    Frames of different sizes are padded to a common size (MP4: to even sides, as H.264 needs).
    """
    import imageio.v3 as iio

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"save_video: path must end in .gif or .mp4, got {str(path)!r}")
    if not fps > 0:
        raise ValueError(f"save_video: fps must be > 0, got {fps!r}")
    arr = _pad_to(_as_frames(frames), 2 if suffix == ".mp4" else 1)
    with atomic_path(p) as tmp:  # the encoders write by file name; the suffix is kept
        if suffix == ".gif":
            iio.imwrite(tmp, arr, extension=".gif", duration=1000.0 / fps, loop=0)
        else:
            iio.imwrite(
                tmp,
                arr,
                extension=".mp4",
                plugin="FFMPEG",
                fps=fps,
                codec="libx264",
                macro_block_size=2,
                pixelformat="yuv420p",
            )
    return p


def record_episode(
    env,
    policy: Callable[[dict, dict], int] | None = None,
    *,
    seed: int | None = None,
    options: dict | None = None,
    max_steps: int | None = None,
) -> list[np.ndarray]:
    """Run one episode of a single env with render_mode='rgb_array' and return its rendered frames.

    `policy(obs, info) -> action`; None takes random actions from the env's action space (seeded by `seed`).
    """
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError("record_episode: the env needs render_mode='rgb_array'")
    obs, info = env.reset(seed=seed, options=options)
    if policy is None:
        env.action_space.seed(seed)
    frames = [env.render()]
    steps = 0
    while max_steps is None or steps < max_steps:
        action = env.action_space.sample() if policy is None else policy(obs, info)
        obs, _, terminated, truncated, info = env.step(action)
        frames.append(env.render())
        steps += 1
        if terminated or truncated:
            break
    return frames
