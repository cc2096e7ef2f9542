"""Batch-first on-policy storage over the native vector env (CleanRL's ppo.py buffers, as one object).

Arrays are [T, N, ...] (time, env) in the observations' stored dtypes (uint8 thermal, int8 seen_fire), filled
one vector step at a time without per-env Python; `gae` computes advantages over the whole batch at once.
"""

from __future__ import annotations

import numpy as np


class RolloutStorage:
    """`num_steps` vector steps of `num_envs` envs: observations, actions, log-probs, values, rewards, dones
    (the episode ended at this step) and the teacher's action (for imitation, -1 when there is none)."""

    def __init__(self, num_steps: int, num_envs: int, obs_specs: dict[str, tuple[tuple[int, ...], np.dtype]]) -> None:
        T, N = int(num_steps), int(num_envs)
        self.T, self.N = T, N
        self.obs = {k: np.zeros((T, N, *shape), dtype) for k, (shape, dtype) in obs_specs.items()}
        self.actions = np.zeros((T, N), np.int64)
        self.logp = np.zeros((T, N), np.float32)
        self.values = np.zeros((T, N), np.float32)
        self.rewards = np.zeros((T, N), np.float32)
        self.dones = np.zeros((T, N), np.bool_)
        self.teacher = np.full((T, N), -1, np.int64)
        self.t = 0

    def add(self, obs, action, logp, value, reward, done, teacher=None) -> None:
        t = self.t
        if t >= self.T:
            raise IndexError("RolloutStorage is full: call reset() after the update")
        for k, buf in self.obs.items():
            buf[t] = obs[k]
        self.actions[t] = action
        self.logp[t] = logp
        self.values[t] = value
        self.rewards[t] = reward
        self.dones[t] = done
        if teacher is not None:
            self.teacher[t] = teacher
        self.t = t + 1

    def put_step(self, t: int, envs: slice, obs, action, logp, value, teacher=None) -> None:
        """Row t of envs `envs` (a slice: a double-buffered learner's half), the part known when acting: the
        observation acted on, action, log-prob, value, teacher's action. `put_outcome` adds the step's result."""
        if not 0 <= t < self.T:
            raise IndexError(f"RolloutStorage row {t} is outside 0..{self.T - 1}")
        for k, buf in self.obs.items():
            buf[t, envs] = obs[k]
        self.actions[t, envs] = action
        self.logp[t, envs] = logp
        self.values[t, envs] = value
        if teacher is not None:
            self.teacher[t, envs] = teacher

    def put_outcome(self, t: int, envs: slice, reward, done) -> None:
        """Reward and done of row t, envs `envs` (after their env step)."""
        self.rewards[t, envs] = reward
        self.dones[t, envs] = done

    def reset(self) -> None:
        self.t = 0

    def gae(self, last_value: np.ndarray, gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
        """(advantages, returns) [T, N] by generalised advantage estimation (Schulman et al. 2016). An episode
        that ended at step t does not bootstrap from t + 1 (timeouts are treated as ends, as CleanRL does)."""
        adv = np.zeros((self.T, self.N), np.float32)
        last = np.zeros(self.N, np.float32)
        for t in range(self.T - 1, -1, -1):  # T steps of vector arithmetic, never a loop over envs
            nxt = last_value if t == self.T - 1 else self.values[t + 1]
            nonterm = 1.0 - self.dones[t].astype(np.float32)
            delta = self.rewards[t] + gamma * nxt * nonterm - self.values[t]
            last = delta + gamma * lam * nonterm * last
            adv[t] = last
        return adv, adv + self.values

    def flat(self) -> dict[str, np.ndarray]:
        """Observations flattened to [T * N, ...] (views)."""
        return {k: v.reshape(self.T * self.N, *v.shape[2:]) for k, v in self.obs.items()}
