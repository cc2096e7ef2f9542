"""Pictures of recorded episodes: replayed in the env from their seed, options and actions (`firenav demos show`).

The replay is checked against the recording: a position that differs from the stored one at any step means the
dataset was made with another plan or simulator version, and is reported as such.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from firenav.io import atomic_path


def replay_env(info: dict[str, Any]):
    """A rendering env for a dataset's plan and settings (from its `firenav` metadata)."""
    from firenav import parse_plan
    from firenav.dataset import DatasetError
    from firenav.env.fire_env import FireEnv

    fm = info["firenav"]
    text = fm.get("plan_text") or ""
    if not text:
        raise DatasetError(f"dataset {info['root']}: no plan text in its metadata, cannot replay")
    building = parse_plan(text, source=f"{info['root']} (plan_text)")
    return FireEnv(
        plan=building,
        sensors=("pose",),
        render_mode="rgb_array",
        max_steps=int(fm["max_steps"]),
        **dict(fm.get("env_kwargs") or {}),
    )


def episode_frames(dataset: str | os.PathLike[str], index: int) -> list[np.ndarray]:
    """Rendered frames (top-down map + thermal view) of episode `index`, replayed and checked step by step."""
    from firenav.dataset import DatasetError, load_episodes, validate

    info = validate(dataset, deep=False)
    ep = load_episodes(dataset, [index])[0]
    env = replay_env(info)
    opts = {
        k: (tuple(v) if isinstance(v, list) else v)
        for k, v in ep.options.items()
        if k not in ("protocol_slot", "protocol_episode")
    }
    env.reset(seed=ep.seed, options=opts)
    frames = [env.render()]
    pos = ep.infos["position"]
    for t, a in enumerate(ep.actions):
        _, _, term, trunc, inf = env.step(int(a))
        if tuple(inf["position"]) != tuple(int(x) for x in pos[t + 1]):
            raise DatasetError(
                f"dataset {info['root']}, episode {index}: the replay left the recording at step "
                f"{t + 1} (position {inf['position']} against {tuple(pos[t + 1])})"
            )
        frames.append(env.render())
        if term or trunc:
            break
    return frames


def write_strip(frames: list[np.ndarray], path: str | os.PathLike[str], n: int = 8) -> None:
    """n frames evenly spaced from first to last, downscaled by 2, in rows (two per row when frames are wide, as
    the three-floor paper building's are); PNG, atomic."""
    import imageio.v3 as iio

    idx = np.unique(np.linspace(0, len(frames) - 1, max(1, min(n, len(frames)))).round().astype(int))
    pics = [frames[i][::2, ::2] for i in idx]
    h = max(p.shape[0] for p in pics)
    w = max(p.shape[1] for p in pics)
    cols = 2 if w > 2.5 * h else max(1, min(len(pics), 4))
    rows = -(-len(pics) // cols)
    gap = 4
    canvas = np.full((rows * (h + gap) - gap, cols * (w + gap) - gap, 3), 255, np.uint8)
    for k, p in enumerate(pics):
        r, c = divmod(k, cols)
        canvas[r * (h + gap) : r * (h + gap) + p.shape[0], c * (w + gap) : c * (w + gap) + p.shape[1]] = p
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        iio.imwrite(tmp, canvas)


def write_gif(frames: list[np.ndarray], path: str | os.PathLike[str], fps: int = 8) -> None:
    """The frames as a looping GIF (atomic)."""
    import imageio.v2 as iio2

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        iio2.mimsave(tmp, frames, duration=1.0 / fps, loop=0)
