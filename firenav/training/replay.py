"""Replay memory on numpy ring buffers: one single-frame slot per (time, env), stacks and n-step returns built
at sampling time, never across an episode boundary.

Layout: every array is [T, N, ...] with T = capacity // N time slots for N envs. Slot (t, e) holds the
observation env e acted from at its t-th vector step, the action, the reward, whether the episode ended after
it (`ended`: terminated or truncated), whether it was terminated (`terminal`), and whether the observation is
the first of its episode (`first`). The next observation of (t, e) is slot (t + 1, e) unless the episode ended.
A truncated (timeout) transition is not bootstrapped: its final observation is not stored (documented choice).
"""

from __future__ import annotations

import json
from typing import NamedTuple

import numpy as np

from firenav.agents.dqn.frames import CODECS, _decode, _encode
from firenav.io import atomic_path


class ReplayBatch(NamedTuple):
    """A minibatch of n-step transitions (the shape of SB3's `ReplayBufferSamples`). States are dicts of decoded
    entries: "frames" [B, stack, ...] (the frame key, stacked) and every other stored entry [B, ...]."""

    state: dict[str, np.ndarray]
    """The stacked state acted from."""
    action: np.ndarray
    """int64 [B] actions taken."""
    ret: np.ndarray
    """float32 [B] n-step discounted returns (stopping at the episode's end)."""
    discount: np.ndarray
    """float32 [B] gamma^n on the bootstrap, 0 where the episode ended within the n steps."""
    next_state: dict[str, np.ndarray]
    """The stacked state n steps later (meaningless where discount is 0)."""
    is_demo: np.ndarray
    """bool [B] samples drawn from a demonstration memory (`mix`)."""

    def __len__(self) -> int:  # the batch size, not the tuple's field count
        return len(self.action)

    @staticmethod
    def mix(demo: ReplayBatch, own: ReplayBatch) -> ReplayBatch:
        """One minibatch: the demonstration samples first (is_demo True), then the agent's own replay samples."""
        cat = lambda a, b: {k: np.concatenate([a[k], b[k]]) for k in a}  # noqa: E731
        return ReplayBatch(
            state=cat(demo.state, own.state),
            action=np.concatenate([demo.action, own.action]),
            ret=np.concatenate([demo.ret, own.ret]),
            discount=np.concatenate([demo.discount, own.discount]),
            next_state=cat(demo.next_state, own.next_state),
            is_demo=np.concatenate([np.ones(len(demo.action), np.bool_), np.zeros(len(own.action), np.bool_)]),
        )


def stack_indices(first: np.ndarray, t: np.ndarray, e: np.ndarray, k: int, oldest: int, T: int) -> np.ndarray:
    """Absolute time indices [len(t), k] (oldest frame first) of the k-frame stack ending at (t, e): going back
    one slot at a time, but never before the episode's first slot (repeating it) nor before `oldest`."""
    out = np.empty((len(t), k), np.int64)
    cur = t.copy()
    out[:, k - 1] = cur
    for j in range(k - 2, -1, -1):
        can = (~first[cur % T, e]) & (cur - 1 >= oldest)
        cur = np.where(can, cur - 1, cur)
        out[:, j] = cur
    return out


class ReplayMemory:
    """Uniform replay of (stacked state, action, n-step return, discount, next stacked state)."""

    def __init__(
        self,
        capacity: int,
        num_envs: int,
        specs: dict[str, tuple[tuple[int, ...], str]],
        frame_key: str,
        frame_stack: int = 1,
        n_step: int = 1,
        gamma: float = 0.99,
    ) -> None:
        if capacity < num_envs * (frame_stack + n_step + 1):
            raise ValueError(f"replay capacity {capacity} is too small for {num_envs} envs")
        if frame_key not in specs:
            raise ValueError(f"frame_key {frame_key!r} is not among the stored entries {sorted(specs)}")
        for k, (_, codec) in specs.items():
            if codec not in CODECS:
                raise ValueError(f"codec of {k!r} must be one of {CODECS}, got {codec!r}")
        self.N = int(num_envs)
        self.T = int(capacity) // self.N
        self.specs = {k: (tuple(int(v) for v in s), c) for k, (s, c) in specs.items()}
        self.frame_key = frame_key
        self.frame_stack = int(frame_stack)
        self.n_step = int(n_step)
        self.gamma = float(gamma)
        T, N = self.T, self.N
        self.obs = {k: np.zeros((T, N, *s), c) for k, (s, c) in self.specs.items()}
        self.action = np.zeros((T, N), np.int8)
        self.reward = np.zeros((T, N), np.float32)
        self.terminal = np.zeros((T, N), np.bool_)
        self.ended = np.zeros((T, N), np.bool_)
        self.first = np.zeros((T, N), np.bool_)
        self.t = 0  # vector steps written

    # --- writing -----------------------------------------------------------------------------------------
    def add(
        self,
        obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        terminal: np.ndarray,
        ended: np.ndarray,
        first: np.ndarray,
    ) -> None:
        """Store one vector step: obs [N, ...] acted from, and what followed."""
        p = self.t % self.T
        for k, (_, codec) in self.specs.items():
            self.obs[k][p] = _encode(obs[k], codec)
        self.action[p] = action
        self.reward[p] = reward
        self.terminal[p] = terminal
        self.ended[p] = ended
        self.first[p] = first
        self.t += 1

    @property
    def frames(self) -> int:
        """Frames stored (at most the capacity)."""
        return min(self.t, self.T) * self.N

    def nbytes(self) -> int:
        arrays = [*self.obs.values(), self.action, self.reward, self.terminal, self.ended, self.first]
        return int(sum(a.nbytes for a in arrays))

    # --- sampling ------------------------------------------------------------------------------------------
    def valid_range(self) -> tuple[int, int]:
        """[lo, hi) of absolute time indices that can be sampled (all n later slots written)."""
        oldest = max(0, self.t - self.T)
        return oldest, self.t - self.n_step

    def sample(self, batch_size: int, rng: np.random.Generator) -> ReplayBatch:
        lo, hi = self.valid_range()
        if hi <= lo:
            raise ValueError("replay memory holds too few steps to sample")
        t = rng.integers(lo, hi, size=batch_size)
        e = rng.integers(0, self.N, size=batch_size)
        return self.gather(t, e)

    def gather(self, t: np.ndarray, e: np.ndarray) -> ReplayBatch:
        """The transitions starting at absolute times t of envs e (see `sample`)."""
        T, n = self.T, self.n_step
        oldest = max(0, self.t - self.T)
        ret = np.zeros(len(t), np.float32)
        alive = np.ones(len(t), np.bool_)
        for k in range(n):
            p = (t + k) % T
            ret += np.where(alive, self.gamma**k * self.reward[p, e], 0.0).astype(np.float32)
            alive &= ~self.ended[p, e]
        states = []
        for tt in (t, t + n):
            idx = stack_indices(self.first, tt, e, self.frame_stack, oldest, T)
            state: dict[str, np.ndarray] = {}
            for k, (_, codec) in self.specs.items():
                if k == self.frame_key:
                    state["frames"] = _decode(self.obs[k][idx % T, e[:, None]], codec)
                else:
                    state[k] = _decode(self.obs[k][tt % T, e], codec)
            states.append(state)
        return ReplayBatch(
            state=states[0],
            action=self.action[t % T, e].astype(np.int64),
            ret=ret,
            discount=np.where(alive, self.gamma**n, 0.0).astype(np.float32),
            next_state=states[1],
            is_demo=np.zeros(len(t), np.bool_),
        )

    # --- persistence ---------------------------------------------------------------------------------------
    def save(self, path: str) -> None:
        """Write every array and the write position to one .npz (atomic; no pickles)."""
        meta = {
            "T": self.T,
            "N": self.N,
            "t": self.t,
            "frame_key": self.frame_key,
            "frame_stack": self.frame_stack,
            "n_step": self.n_step,
            "gamma": self.gamma,
            "specs": {k: [list(s), c] for k, (s, c) in self.specs.items()},
        }
        arrays = {f"obs__{k}": v for k, v in self.obs.items()}
        arrays.update(
            action=self.action,
            reward=self.reward,
            terminal=self.terminal,
            ended=self.ended,
            first=self.first,
            meta=np.frombuffer(json.dumps(meta).encode(), np.uint8),
        )
        with atomic_path(path) as tmp:
            np.savez(tmp, **arrays)

    def load(self, path: str) -> None:
        """Restore from `save` output; ValueError if it does not match this memory's layout."""
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            mine = {"T": self.T, "N": self.N, "specs": {k: [list(s), c] for k, (s, c) in self.specs.items()}}
            if meta["T"] != mine["T"] or meta["N"] != mine["N"] or meta["specs"] != mine["specs"]:
                raise ValueError(f"replay file {path} does not match this run's replay layout")
            for k in self.obs:
                self.obs[k][:] = z[f"obs__{k}"]
            for name in ("action", "reward", "terminal", "ended", "first"):
                getattr(self, name)[:] = z[name]
            self.t = int(meta["t"])
