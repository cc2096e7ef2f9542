"""DQfD's demonstration memory, filled from recorded datasets (the `--demos` path of `firenav train`,
`demo_memory`) or by an expert playing in the training envs (`collect_expert_demos`).

The dataset format (validation, loading, observation-space checks, shaped rewards from recorded infos) is
`firenav.dataset`; this module lays the loaded episodes into the trainer's `ReplayMemory`.
"""

from __future__ import annotations

import time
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


def collect_expert_demos(
    env: Any,
    memory: ReplayMemory,
    expert: str,
    obs: dict[str, np.ndarray],
    enc: dict[str, np.ndarray],
    first: np.ndarray,
    encode: Any,
    progress: bool = False,
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, dict[str, Any]]:
    """Fill `memory` (memory.T vector steps) with `expert` playing the vector env `env` from `obs`: a route
    sensor's rule (`firenav.agents.expert.EXPERTS`, read from obs) or a teacher agent, one per env. `enc`/`first`
    are the current encoded observations and episode starts (`encode`: the policy's observation encoder). The envs'
    running episodes go on afterwards; returns (enc, first, running returns, stats of the finished episodes)."""
    from firenav.agents.expert import EXPERTS, AgentDemonstrator, expert_actions

    N = env.num_envs
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=memory.T * N, unit="frame", desc="demonstrations", dynamic_ncols=True)
    t0 = time.perf_counter()
    ep_ret = np.zeros(N)
    rets, succ, lens = [], [], []
    teacher = None
    if expert not in EXPERTS:  # a teacher agent, one per env (firenav.agents.expert)
        teacher = AgentDemonstrator(expert, env)
        teacher.reset(obs, {})
    for _ in range(memory.T):
        actions = expert_actions(obs[expert]) if teacher is None else teacher.actions(obs, {})
        obs, reward, term, trunc, info = env.step(actions)
        ended = term | trunc
        if teacher is not None and ended.any():  # SAME_STEP: those envs already hold their next episode
            teacher.reset(obs, info, np.flatnonzero(ended))
        memory.add(enc, actions, reward, term, ended, first)
        ep_ret += reward
        for i in np.flatnonzero(ended):
            fi = info["final_info"]
            rets.append(float(ep_ret[i]))
            succ.append(float(fi["outcome"][i] == "success"))
            lens.append(int(fi["steps"][i]))
            ep_ret[i] = 0.0
        first = ended.copy()
        enc = encode(obs)
        if bar is not None:
            bar.update(N)
    if bar is not None:
        bar.close()
    stats = {
        "frames": memory.frames,
        "episodes": len(succ),
        "success": float(np.mean(succ)) if succ else 0.0,
        "return": float(np.mean(rets)) if rets else 0.0,
        "length": float(np.mean(lens)) if lens else 0.0,
        "wall_s": round(time.perf_counter() - t0, 2),
    }
    return enc, first, ep_ret, stats
