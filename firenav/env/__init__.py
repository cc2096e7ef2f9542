"""Gymnasium shells over the batched core: `FireEnv` (single), `FireVectorEnv` (native batch), registration."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from firenav.env.config import EnvConfig
from firenav.env.fire_env import FireEnv
from firenav.env.vector import FireVectorEnv

ENV_IDS = ("firenav/Building-v0", "firenav/PaperBuilding-v0")
_DEFAULTS = {"firenav/Building-v0": {"plan": None}, "firenav/PaperBuilding-v0": {"plan": "paper"}}


def register_envs() -> None:
    for env_id, defaults in _DEFAULTS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="firenav.env.fire_env:FireEnv",
                vector_entry_point="firenav.env.vector:FireVectorEnv",
                kwargs=dict(defaults),
                max_episode_steps=None,
            )


def make_vec(env_id: str, num_envs: int, **kwargs: Any) -> FireVectorEnv:
    """The native batched vector env for a registered firenav id (kwargs as for the single env)."""
    if env_id not in _DEFAULTS:
        raise ValueError(f"unknown env id {env_id!r}; firenav ids: {', '.join(ENV_IDS)}")
    merged = dict(_DEFAULTS[env_id])
    merged.update(kwargs)
    return FireVectorEnv(num_envs=num_envs, **merged)


__all__ = ["ENV_IDS", "EnvConfig", "FireEnv", "FireVectorEnv", "make_vec", "register_envs"]
