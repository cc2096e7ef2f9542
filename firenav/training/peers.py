"""Peers of the camera agent: Stable-Baselines3's DQN, PPO and A2C on the same observations, and the certified
evaluation that measures every learner (ours included) against wall-clock time.

- `SB3FireVecEnv`: an SB3 `VecEnv` over `firenav.make_vec` (SAME_STEP autoreset, so SB3 gets the next
  episode's first observation and `terminal_observation` in the infos), with the frame entry stacked as
  [K, H, W] uint8 (the layout SB3's image policies expect) and the other entries as they are.
- `certified_specs`: the harness's certified episodes (seeds >= 1,000,000, never trained on; all solvable).
- `evaluate_specs`: success of any batched policy on those episodes, all at once in one vector env.
- `train_sb3` / `train_ours`: a training run of a given wall-clock length, evaluated every `eval_every_s`
  seconds on the certified episodes (evaluation time is not counted as training time), returning the curve.

SB3 is an optional dependency (the `peers` extra); nothing here imports it until a peer is trained.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import firenav
from firenav.agents.dqn.config import DQNConfig
from firenav.agents.dqn.frames import FrameStacker
from firenav.agents.dqn.inference import env_kwargs
from firenav.io import atomic_write_text

PolicyFn = Callable[[dict[str, np.ndarray], np.ndarray], np.ndarray]
"""(observations [N, ...] by key, first [N] bool: episode starts) -> actions [N]."""


def certified_specs(
    scenario: str = "paper",
    coverages: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8),
    per_level: int = 4,
    seed: int = 1,
    max_steps: int = 400,
    cache: str | None = None,
) -> list:
    """`per_level` episodes per coverage level of the harness's certified protocol `seed` (every one solvable by
    the oracle; `firenav.bench.certify`). Protocol seed 1 by default: the final benchmark uses seed 0, so
    selection and reporting never share episodes. Cached as JSON in `cache` when given."""
    from firenav.bench import harness as H
    from firenav.fire.scenario import EpisodeSpec

    if cache and os.path.exists(cache):
        with open(cache, encoding="utf-8") as f:
            return [
                EpisodeSpec(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}) for d in json.load(f)
            ]
    proto, building = H.resolve(
        H.Protocol(scenario=scenario, coverages=coverages, episodes=per_level, seed=seed, max_steps=max_steps)
    )
    out = [s for level in H.episode_specs(building, proto) for s in level if s is not None]
    if cache:
        atomic_write_text(
            cache, json.dumps([{k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(s).items()} for s in out])
        )
    return out


def evaluate_specs(
    policy: PolicyFn, cfg: DQNConfig, specs: list, epsilon: float = 0.02, seed: int = 0, per_episode: bool = False
) -> dict[str, Any]:
    """Success rate (and by coverage) of `policy` on `specs`, one env per spec, the paper's sparse reward."""
    env_id, kw = env_kwargs(cfg, train=False)
    kw["max_steps"] = int(cfg.max_steps)
    n = len(specs)
    env = firenav.make_vec(env_id, n, fire_coverage=0.5, **kw)
    opts = [
        {
            "start": tuple(s.start),
            "target": tuple(s.target),
            "heading": int(s.heading),
            "fire_seed": int(s.seed),
            "coverage": float(s.coverage),
        }
        for s in specs
    ]
    obs, _ = env.reset(seed=list(range(n)), options=opts)
    rng = np.random.default_rng(seed)
    done = np.zeros(n, np.bool_)
    succ = np.zeros(n, np.bool_)
    first = np.ones(n, np.bool_)
    while not done.all():
        a = np.asarray(policy(obs, first), np.int64)
        first[:] = False
        rand = rng.random(n) < epsilon
        a = np.where(rand, rng.integers(0, 5, n), a)
        obs, _, term, trunc, info = env.step(a)
        new = (term | trunc) & ~done
        succ[new] = info["outcome"][new] == "success"
        done |= term | trunc
    covs = np.array([s.coverage for s in specs])
    out = {
        "success": float(succ.mean()),
        "episodes": n,
        "success_by_coverage": {f"{c:g}": float(succ[covs == c].mean()) for c in sorted(set(covs.tolist()))},
    }
    if per_episode:
        out["per_episode"] = succ.tolist()
    return out


def dqn_policy_fn(policy: Any) -> PolicyFn:
    """A `PolicyFn` of firenav.s `inference.Policy` (its own frame stacker, reset per call of evaluate_specs)."""
    policy.stacker.buf = None

    def act(obs: dict[str, np.ndarray], first: np.ndarray) -> np.ndarray:
        state = policy.observe(policy.encode(obs), first)
        return policy.q_values(state).argmax(1)

    return act


class _Stacked:
    """The SB3 view of raw observations: the frame entry stacked [N, K, H, W], the rest unchanged."""

    def __init__(self, cfg: DQNConfig) -> None:
        self.keys = tuple(cfg.sensors)
        self.frame_key = cfg.frame_key
        self.stacker = FrameStacker(int(cfg.frame_stack))

    def __call__(self, obs: dict[str, np.ndarray], first: np.ndarray) -> dict[str, np.ndarray]:
        out = {k: np.asarray(obs[k]) for k in self.keys if k != self.frame_key}
        out[self.frame_key] = self.stacker.push(np.asarray(obs[self.frame_key]), first)
        return out


def sb3_policy_fn(model: Any, cfg: DQNConfig) -> PolicyFn:
    view = _Stacked(cfg)

    def act(obs: dict[str, np.ndarray], first: np.ndarray) -> np.ndarray:
        a, _ = model.predict(view(obs, first), deterministic=True)
        return np.asarray(a)

    return act


def make_sb3_vec_env(cfg: DQNConfig, num_envs: int, seed: int = 0) -> Any:
    """An SB3 VecEnv of the camera observations over one native firenav vector env (training reward)."""
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnv

    env_id, kw = env_kwargs(cfg, train=True, seed=seed)
    kw["sensors"] = tuple(cfg.sensors)  # no expert sensor: the peers learn from the reward alone

    class SB3FireVecEnv(VecEnv):
        """SB3 VecEnv over `firenav.make_vec` (SAME_STEP autoreset), frames stacked as [K, H, W] uint8."""

        def __init__(self) -> None:
            self.env = firenav.make_vec(env_id, num_envs, autoreset_mode="SameStep", **kw)
            self.view = _Stacked(cfg)
            sp = self.env.single_observation_space
            fk = cfg.frame_key
            h, w = sp[fk].shape[-2:]
            obs_space = {k: sp[k] for k in cfg.sensors if k != fk}
            obs_space[fk] = spaces.Box(0, 255, (int(cfg.frame_stack), h, w), np.uint8)
            super().__init__(num_envs, spaces.Dict(obs_space), self.env.single_action_space)
            self._seed = seed
            self._actions = np.zeros(num_envs, np.int64)

        def reset(self):
            obs, _ = self.env.reset(seed=[self._seed * 1000 + i for i in range(self.num_envs)])
            return self.view(obs, np.ones(self.num_envs, np.bool_))

        def step_async(self, actions) -> None:
            self._actions = np.asarray(actions, np.int64).reshape(self.num_envs)

        def step_wait(self):
            obs, reward, term, trunc, info = self.env.step(self._actions)
            ended = term | trunc
            infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
            if ended.any():
                final = self.view.stacker.buf.copy()
                fo = info["final_obs"]
                for i in np.flatnonzero(ended):
                    term_obs = {k: np.asarray(fo[k][i]) for k in cfg.sensors if k != cfg.frame_key}
                    stack = np.concatenate([final[i, 1:], np.asarray(fo[cfg.frame_key][i])[None]])
                    term_obs[cfg.frame_key] = stack
                    infos[i] = {
                        "terminal_observation": term_obs,
                        "TimeLimit.truncated": bool(trunc[i] and not term[i]),
                        "outcome": str(info["final_info"]["outcome"][i]),
                    }
            return self.view(obs, ended), reward.astype(np.float32), ended, infos

        def close(self) -> None:
            self.env.close()

        def get_attr(self, attr_name, indices=None):
            return [getattr(self, attr_name)] * self.num_envs

        def set_attr(self, attr_name, value, indices=None) -> None:
            setattr(self, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * self.num_envs

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * self.num_envs

        def seed(self, seed=None):
            self._seed = int(seed or 0)
            return [seed] * self.num_envs

    return SB3FireVecEnv()


LEARN_FOREVER = 10**9
"""total_timesteps of SB3's learn(): the wall-clock callback stops it. SB3 schedules exploration as a fraction of
this, so DQN's fraction is scaled to it (below)."""

SB3_BUFFER = 10_000
"""SB3 DQN's replay size: its buffer keeps every stacked observation twice (obs and next_obs, 4 x 64 x 64 uint8
plus float32 seen_fire: about 43 KB a transition, 0.43 GB for 10,000), against 5.5 KB a frame in ours."""


def make_sb3_model(algo: str, venv: Any, cfg: DQNConfig, seed: int) -> Any:
    """SB3's DQN (its CNN policy on the stacked thermal frames, via MultiInputPolicy's NatureCNN branch), PPO or
    A2C with their documented defaults, except DQN's batch and replay ratio, which match ours (its buffer is
    `SB3_BUFFER`)."""
    import stable_baselines3 as sb3

    common = {"device": "cpu", "seed": seed, "verbose": 0}
    if algo == "dqn":
        return sb3.DQN(
            "MultiInputPolicy",
            venv,
            learning_rate=1e-4,
            buffer_size=min(int(cfg.buffer_frames), SB3_BUFFER),
            learning_starts=int(cfg.learning_starts),
            batch_size=int(cfg.batch_size),
            gamma=cfg.gamma,
            train_freq=max(1, cfg.train_every // cfg.num_envs),
            gradient_steps=1,
            target_update_interval=max(1, cfg.target_update_frames // cfg.num_envs),
            # ours: epsilon eps_start -> eps_end over eps_frames. SB3 counts the fraction of total_timesteps, which is
            # LEARN_FOREVER here; a plain 0.1 kept epsilon near 1 for the whole of a minutes-long budget (1e8 frames)
            exploration_initial_eps=float(cfg.eps_start),
            exploration_final_eps=float(cfg.eps_end),
            exploration_fraction=int(cfg.eps_frames) / LEARN_FOREVER,
            optimize_memory_usage=False,
            **common,
        )
    if algo == "ppo":
        return sb3.PPO("MultiInputPolicy", venv, n_steps=128, batch_size=256, gamma=cfg.gamma, **common)
    if algo == "a2c":
        return sb3.A2C("MultiInputPolicy", venv, gamma=cfg.gamma, **common)
    raise ValueError(f"unknown SB3 algorithm {algo!r}; known: dqn, ppo, a2c")


class _Clock:
    """Training wall-clock that excludes evaluation pauses."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.paused = 0.0
        self._since: float | None = None

    def now(self) -> float:
        t = self._since if self._since is not None else time.perf_counter()
        return t - self.t0 - self.paused

    def pause(self, fn: Callable[[], Any]) -> Any:
        """Run fn with the clock stopped (now() stays where it was)."""
        self._since = time.perf_counter()
        try:
            return fn()
        finally:
            self.paused += time.perf_counter() - self._since
            self._since = None


def learn_within(model: Any, clock: _Clock, seconds: float, eval_every_s: float, evaluate: Callable[[], Any]) -> None:
    """SB3's learn() until `clock` passes `seconds` of training, with `evaluate` run (clock stopped) every
    `eval_every_s`: the budget of every SB3 peer (here and in `peers_rl`)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Budget(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next_eval = eval_every_s

        def _on_step(self) -> bool:
            if clock.now() >= self.next_eval:
                clock.pause(evaluate)
                self.next_eval += eval_every_s
            return clock.now() < seconds

    model.learn(total_timesteps=LEARN_FOREVER, callback=Budget())


def train_sb3(
    algo: str, cfg: DQNConfig, specs: list, seconds: float, eval_every_s: float, seed: int = 0, num_envs: int = 8
) -> dict[str, Any]:
    """Train an SB3 peer for `seconds` of training wall-clock; the certified success every `eval_every_s`."""
    import torch

    torch.set_num_threads(int(cfg.threads))
    venv = make_sb3_vec_env(cfg, num_envs, seed)
    model = make_sb3_model(algo, venv, cfg, seed)
    clock = _Clock()
    curve: list[dict[str, Any]] = []

    def evaluate() -> None:
        res = evaluate_specs(sb3_policy_fn(model, cfg), cfg, specs, seed=seed)
        curve.append({"train_s": round(clock.now(), 1), "frames": int(model.num_timesteps), "success": res["success"]})

    clock.pause(evaluate)  # the untrained policy
    learn_within(model, clock, seconds, eval_every_s, evaluate)
    clock.pause(evaluate)
    return {
        "algo": f"sb3-{algo}",
        "seed": seed,
        "num_envs": num_envs,
        "train_s": round(clock.now(), 1),
        "frames": int(model.num_timesteps),
        "curve": curve,
    }


def train_ours(cfg: DQNConfig, out_dir: str, specs: list, seconds: float, eval_every_s: float) -> dict[str, Any]:
    """Our camera DQN for `seconds` of training wall-clock (demonstration collection and pretraining count)."""
    from firenav.training.dqn import Trainer

    clock = _Clock()
    curve: list[dict[str, Any]] = []
    tr = Trainer(
        cfg.replace(total_frames=10**9, eval_every=10**12, save_every=10**12, log_every=10**12), out_dir, progress=False
    )

    def evaluate() -> None:
        res = evaluate_specs(dqn_policy_fn(tr.policy), cfg, specs, seed=cfg.seed)
        saved = tr.policy.stacker.buf
        curve.append(
            {
                "train_s": round(clock.now(), 1),
                "frames": int(tr.frames),
                "updates": int(tr.updates),
                "success": res["success"],
            }
        )
        tr.policy.stacker.buf = saved

    saved = tr.policy.stacker.buf
    clock.pause(evaluate)
    tr.policy.stacker.buf = saved
    tr._pretrain()
    if tr.pretrained:  # the pretrained-only network is a shippable checkpoint in its own right
        saved = tr.policy.stacker.buf
        clock.pause(evaluate)
        tr.policy.stacker.buf = saved
    next_eval = max(eval_every_s, clock.now() + eval_every_s)
    step = 20 * cfg.num_envs
    while clock.now() < seconds:
        if clock.now() >= next_eval:
            saved = tr.policy.stacker.buf
            clock.pause(evaluate)
            tr.policy.stacker.buf = saved
            next_eval += eval_every_s
        tr.run(stop_at=tr.frames + step, snapshot=False)
    saved = tr.policy.stacker.buf
    clock.pause(evaluate)
    return {
        "algo": "firenav-dqn-camera",
        "seed": cfg.seed,
        "num_envs": cfg.num_envs,
        "train_s": round(clock.now(), 1),
        "frames": int(tr.frames),
        "updates": int(tr.updates),
        "pretrain_updates": int(tr.pretrained),
        "curve": curve,
    }


def time_to(curve: list[dict[str, Any]], level: float) -> float | None:
    """Training seconds until the certified success first reaches `level` (None: never)."""
    for p in curve:
        if p["success"] >= level:
            return float(p["train_s"])
    return None
