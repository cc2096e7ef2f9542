"""DQfD's demonstration memory filled from recorded datasets (the `--demos` path of `firenav train`).

The dataset format (validation, loading, observation-space checks, shaped rewards from recorded infos) is
`firenav.dataset`; this module lays the loaded episodes into the trainer's `ReplayMemory`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from firenav.dataset import DatasetError, Episode, check_spaces, load_episodes, shaped_rewards, validate
from firenav.training.replay import ReplayMemory


def demo_memory(datasets: Sequence[str], cfg: Any, obs_space: spaces.Dict, specs: dict, encode: Any):
    """DQfD's demonstration memory filled from datasets (the `--demos` path of `firenav train`).

    Every dataset is validated and loaded in full before anything is built; observation spaces are checked against
    the training env's (`obs_space`, the keys in cfg.sensors); rewards get the training envs' shaping
    (cfg.train_shaping) recomputed from the recorded infos. Episodes are laid end to end in one lane of a
    `ReplayMemory` (N = 1) with `specs`' storage codecs (`encode`: the policy's observation encoder), followed by
    n_step empty slots so every recorded transition can be sampled. Returns (memory, stats)."""
    if not datasets:
        raise DatasetError("no demonstration datasets given")
    keys = list(cfg.sensors)
    loaded: list[tuple[str, list[Episode], float]] = []
    for name in datasets:
        info = validate(name, deep=False)
        check_spaces(str(name), info["observation_space"], obs_space, keys)
        loaded.append((str(name), load_episodes(name), float(info["firenav"].get("cell_m", 1.0))))
    episodes = [(ep, cell) for _, eps, cell in loaded for ep in eps]
    total = sum(ep.steps for ep, _ in episodes)
    pad = int(cfg.n_step)
    mem = ReplayMemory(
        max(total + pad, cfg.frame_stack + cfg.n_step + 1),
        1,
        specs,
        cfg.frame_key,
        cfg.frame_stack,
        cfg.n_step,
        cfg.gamma,
    )
    shaping = dict(cfg.train_shaping)
    pos = 0
    succ = []
    for ep, cell in episodes:
        L = ep.steps
        enc = encode({k: ep.observations[k][:L] for k in keys})
        for k in specs:
            mem.obs[k][pos : pos + L, 0] = enc[k]
        mem.action[pos : pos + L, 0] = ep.actions
        mem.reward[pos : pos + L, 0] = shaped_rewards(ep, shaping, cell)
        mem.terminal[pos : pos + L, 0] = ep.terminations
        mem.ended[pos : pos + L, 0] = ep.terminations | ep.truncations
        mem.first[pos, 0] = True
        pos += L
        succ.append(ep.outcome == "success")
    mem.first[pos:, 0] = True  # the padding: empty one-slot "episodes", never sampled as transitions
    mem.ended[pos:, 0] = True
    mem.t = pos + pad
    stats = {
        "frames": int(total),
        "episodes": len(episodes),
        "success": float(np.mean(succ)) if succ else 0.0,
        "length": float(total / max(len(episodes), 1)),
        "datasets": [n for n, _, _ in loaded],
        "source": "datasets",
    }
    return mem, stats
