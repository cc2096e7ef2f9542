"""Frame stacking of observation entries (the paper stacks 4 history frames of the thermal camera).

`FrameStack(env, num_stack=4, keys=("thermal",))` wraps a `FireEnv` (or any Gymnasium env with a Dict
observation) or a `FireVectorEnv` (any Gymnasium VectorEnv with a Dict observation). Each stacked entry gets a
new leading stack axis of length `num_stack`, oldest frame first and the newest last: [num_stack, *shape] per
env, [num_envs, num_stack, *shape] from the vector env. Other entries pass through unchanged.

On reset the stack of an env is filled with copies of its first frame. The vector wrapper does that per env,
following the wrapped env's autoreset mode: NEXT_STEP (the step after an episode ended is that env's reset step)
and SAME_STEP (the env resets inside the step that ended it; `info["final_obs"]` then holds the stacked final
observation: the previous history plus the final frame).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper
from gymnasium.vector.utils import batch_space


def _stack_space(space: spaces.Space, n: int, key: str) -> spaces.Box:
    if not isinstance(space, spaces.Box):
        raise ValueError(f"FrameStack: observation entry {key!r} must be a Box to stack, got {type(space).__name__}")
    low = np.broadcast_to(space.low, (n,) + space.shape)
    high = np.broadcast_to(space.high, (n,) + space.shape)
    return spaces.Box(low=low.copy(), high=high.copy(), shape=(n,) + space.shape, dtype=space.dtype)


def _check(space: spaces.Space, num_stack: int, keys: Sequence[str]) -> tuple[str, ...]:
    if isinstance(num_stack, (bool, np.bool_)) or not isinstance(num_stack, (int, np.integer)) or num_stack < 1:
        raise ValueError(f"FrameStack: num_stack must be an int >= 1, got {num_stack!r}")
    if isinstance(keys, str):
        keys = (keys,)
    keys = tuple(keys)
    if not keys:
        raise ValueError("FrameStack: keys must name at least one observation entry")
    if not isinstance(space, spaces.Dict):
        raise ValueError(f"FrameStack: the env must have a Dict observation space, got {type(space).__name__}")
    for k in keys:
        if k not in space.spaces:
            raise ValueError(
                f"FrameStack: keys names {k!r}, not an observation entry; entries: {', '.join(space.spaces)}"
            )
    return keys


def _stacked_dict_space(space: spaces.Dict, n: int, keys: tuple[str, ...]) -> spaces.Dict:
    return spaces.Dict({k: (_stack_space(s, n, k) if k in keys else s) for k, s in space.spaces.items()})


class FrameStackEnv(gym.Wrapper):
    """Frame stacking for a single env (see the module docstring)."""

    def __init__(self, env: gym.Env, num_stack: int = 4, keys: Sequence[str] = ("thermal",)) -> None:
        super().__init__(env)
        self.keys = _check(env.observation_space, num_stack, keys)
        self.num_stack = int(num_stack)
        self.observation_space = _stacked_dict_space(env.observation_space, self.num_stack, self.keys)
        self._buf: dict[str, np.ndarray] = {}

    def _fill(self, obs: dict[str, np.ndarray]) -> None:
        for k in self.keys:
            frame = np.asarray(obs[k])
            self._buf[k] = np.repeat(frame[None], self.num_stack, axis=0)

    def _push(self, obs: dict[str, np.ndarray]) -> None:
        for k in self.keys:
            buf = self._buf[k]
            buf[:-1] = buf[1:]
            buf[-1] = obs[k]

    def _out(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = dict(obs)
        for k in self.keys:
            out[k] = self._buf[k].copy()
        return out

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._fill(obs)
        return self._out(obs), info

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._push(obs)
        return self._out(obs), reward, terminated, truncated, info


class FrameStackVector(VectorWrapper):
    """Frame stacking for a vector env, reset per env on autoreset (see the module docstring)."""

    def __init__(self, env: VectorEnv, num_stack: int = 4, keys: Sequence[str] = ("thermal",)) -> None:
        super().__init__(env)
        self.keys = _check(env.single_observation_space, num_stack, keys)
        self.num_stack = int(num_stack)
        self.single_observation_space = _stacked_dict_space(env.single_observation_space, self.num_stack, self.keys)
        self.observation_space = batch_space(self.single_observation_space, env.num_envs)
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self.autoreset_mode = AutoresetMode(mode)
        if self.autoreset_mode == AutoresetMode.DISABLED:
            raise ValueError("FrameStack: a vector env with autoreset DISABLED is not supported")
        self._buf: dict[str, np.ndarray] = {}
        self._prev_done = np.zeros(env.num_envs, np.bool_)

    def _fill(self, obs: dict[str, np.ndarray], ids: np.ndarray | None = None) -> None:
        for k in self.keys:
            frame = np.asarray(obs[k])
            if ids is None:
                self._buf[k] = np.repeat(frame[:, None], self.num_stack, axis=1)
            else:
                self._buf[k][ids] = frame[ids][:, None]

    def _out(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = dict(obs)
        for k in self.keys:
            out[k] = self._buf[k].copy()
        return out

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._fill(obs)
        self._prev_done[:] = False
        return self._out(obs), info

    def step(self, actions):
        obs, reward, terminated, truncated, info = self.env.step(actions)
        done = np.asarray(terminated) | np.asarray(truncated)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            for k in self.keys:
                buf = self._buf[k]
                buf[:, :-1] = buf[:, 1:]
                buf[:, -1] = obs[k]
            reset_ids = np.flatnonzero(self._prev_done)
            if reset_ids.size:
                self._fill(obs, reset_ids)
            self._prev_done = done.copy()
            return self._out(obs), reward, terminated, truncated, info
        # SAME_STEP: envs that ended were reset inside this step; obs holds their first new frame
        ids = np.flatnonzero(done)
        final = None
        if ids.size and "final_obs" in info:
            final = dict(info["final_obs"])
            for k in self.keys:
                hist = self._buf[k][ids]
                stacked = np.concatenate([hist[:, 1:], np.asarray(final[k])[ids][:, None]], axis=1)
                full = np.repeat(np.asarray(final[k])[:, None], self.num_stack, axis=1)
                full[ids] = stacked
                final[k] = full
        for k in self.keys:
            buf = self._buf[k]
            buf[:, :-1] = buf[:, 1:]
            buf[:, -1] = obs[k]
        if ids.size:
            self._fill(obs, ids)
        if final is not None:
            info = dict(info)
            info["final_obs"] = final
        return self._out(obs), reward, terminated, truncated, info


def FrameStack(env: gym.Env | VectorEnv, num_stack: int = 4, keys: Sequence[str] = ("thermal",)):
    """Stack the last `num_stack` frames of observation entries `keys`: a `FrameStackVector` for a vector
    env, else a `FrameStackEnv`."""
    if isinstance(env, VectorEnv):
        return FrameStackVector(env, num_stack, keys)
    if isinstance(env, gym.Env):
        return FrameStackEnv(env, num_stack, keys)
    raise TypeError(f"FrameStack: env must be a gymnasium Env or VectorEnv, got {type(env).__name__}")
