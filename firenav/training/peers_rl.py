"""Peers of the PPO agents (`rl-residual`, `rl-camera`): Stable-Baselines3's PPO and DQN on the Dict observations
our PPO trainer (firenav/training/ppo.py) sees, with our network, on our trainer's certified evaluation.

- `FireDictVecEnv`: an SB3 `VecEnv` over `firenav.make_vec` built exactly as `PPOTrainer` builds its training env
  (same env kwargs and shaping, same certified training pool, reset seeds `seed * 1000 + i`, SAME_STEP autoreset
  with `terminal_observation` in the infos, the trainer's `timeout_cost`); it exposes the preset's sensors as the
  env gives them (thermal uint8 [32, 32], seen_fire float32 [6, 15, 15], the vectors).
- `OurNetExtractor`: SB3's features extractor is our `ActorCritic` trunk (firenav/agents/ppo.py), fed the int8
  codec's values of seen_fire (so both read the same numbers); `net_arch=[]`, so SB3's heads are
  Linear(hidden, 5) and Linear(hidden, 1) as ours. `PriorPPOPolicy` / `PriorDQNPolicy` add the residual prior
  (logits, or for DQN the Q-values, += prior_scale * onehot(route rule of the prior sensor)), so the untrained
  greedy policy is the same route rule as ours. The network is therefore ours, layer for layer
  (tests/test_peers_rl.py copies our weights into SB3's policy and gets our logits).
- `train_sb3` / `train_ours`: a run of a given training wall-clock, evaluated every `eval_every_s` seconds on
  the certified episodes (evaluation time is not training time), returning the curve.
- `thresholds`: time (and frames) until a curve first reaches each level: D* Lite's, `astar-replan-observed`'s.

SB3 is an optional dependency (the `peers` extra): nothing here imports it until a peer is built.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

import firenav
from firenav.agents.ppo import INT8_SCALE, ActorCritic, architecture
from firenav.training.config import PPOConfig
from firenav.training.evaluate import evaluate_certified
from firenav.training.peers import LEARN_FOREVER, _Clock, learn_within
from firenav.training.ppo import PPOTrainer, env_kwargs

SB3_DQN_BUFFER = 50_000
"""SB3 DQN's replay size in transitions. Its Dict buffer keeps obs and next_obs in the space's dtypes: thermal
uint8 1 KB plus seen_fire float32 5.4 KB plus vectors, about 13 KB a transition, 0.65 GB for 50,000."""


def arch_of(cfg: PPOConfig, shapes: dict[str, tuple[int, ...]]) -> dict[str, Any]:
    """Our network's architecture for a preset (the one `PPOTrainer` builds)."""
    return architecture(tuple(cfg.sensors), shapes, cfg.hidden, cfg.prior_scale, cfg.network, cfg.prior_sensor)


def training_pool(cfg: PPOConfig, seed: int | None = None) -> list:
    """The certified training pool `firenav train` gives the trainer for cfg (protocol seed of `seed`, default
    cfg.seed; cached after the first call); [] for random training episodes."""
    if cfg.train_episodes != "certified":
        return []
    from firenav.bench.certify import training_pool as certified_pool

    s = int(cfg.seed if seed is None else seed)
    return certified_pool(
        cfg.scenario, cfg.coverage, cfg.train_pool_per_level, seed=s, max_steps=cfg.max_steps, workers=1
    )


def make_vec_env(cfg: PPOConfig, pool: list | None, seed: int | None = None) -> Any:
    """An SB3 VecEnv of cfg's observations over one native vector env of cfg.num_envs, as `PPOTrainer` makes it."""
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnv

    if float(cfg.departure_cost) > 0:
        raise ValueError("the SB3 peers do not implement departure_cost (it prices leaving the teacher's action)")
    seed = int(cfg.seed if seed is None else seed)
    sensors = tuple(cfg.sensors)
    n = int(cfg.num_envs)
    timeout_cost = float(cfg.timeout_cost)

    class FireDictVecEnv(VecEnv):
        """SB3 VecEnv over `firenav.make_vec` (SAME_STEP autoreset), the preset's sensors as the env gives them."""

        def __init__(self) -> None:
            self.env = firenav.make_vec("firenav/Building-v0", n, autoreset_mode="SameStep", **env_kwargs(cfg, True))
            if pool:
                self.env.set_episode_pool(list(pool))
            sp = self.env.single_observation_space
            super().__init__(n, spaces.Dict({k: sp[k] for k in sensors}), self.env.single_action_space)
            self._seed = seed
            self._actions = np.zeros(n, np.int64)

        def _view(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
            return {k: obs[k] for k in sensors}

        def reset(self):
            return self._view(self.env.reset(seed=[self._seed * 1000 + i for i in range(n)])[0])

        def step_async(self, actions) -> None:
            self._actions = np.asarray(actions, np.int64).reshape(n)

        def step_wait(self):
            obs, reward, term, trunc, info = self.env.step(self._actions)
            done = term | trunc
            if timeout_cost:  # the trainer's training shaping (PPOConfig.timeout_cost)
                reward = reward - timeout_cost * trunc
            infos: list[dict[str, Any]] = [{} for _ in range(n)]
            if done.any():
                fo, fi = info["final_obs"], info["final_info"]
                for i in np.flatnonzero(done):
                    infos[i] = {
                        "terminal_observation": {k: np.asarray(fo[k][i]) for k in sensors},
                        "TimeLimit.truncated": bool(trunc[i] and not term[i]),
                        "outcome": str(fi["outcome"][i]),
                    }
            return self._view(obs), reward.astype(np.float32), done, infos

        def close(self) -> None:
            self.env.close()

        def get_attr(self, attr_name, indices=None):
            return [getattr(self, attr_name, None)] * n

        def set_attr(self, attr_name, value, indices=None) -> None:
            setattr(self, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            return [None] * n

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * n

        def seed(self, seed=None):
            self._seed = int(seed or 0)
            return [seed] * n

    return FireDictVecEnv()


def _sb3_classes(cfg: PPOConfig, shapes: dict[str, tuple[int, ...]]) -> tuple[type, type, type]:
    """(features extractor, PPO policy, DQN policy) classes with our network and cfg's residual prior."""
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from stable_baselines3.dqn.policies import MultiInputPolicy as DQNMultiInputPolicy
    from stable_baselines3.dqn.policies import QNetwork

    arch = arch_of(cfg, shapes)
    scale = float(cfg.prior_scale)

    class OurNetExtractor(BaseFeaturesExtractor):
        """Our trunk on SB3's float observations; keeps the prior's route action of the batch it last saw."""

        def __init__(self, observation_space) -> None:
            super().__init__(observation_space, features_dim=int(cfg.hidden))
            self.net = ActorCritic(arch)
            self.rule: torch.Tensor | None = None

        def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
            x = dict(obs)
            if "seen_fire" in x:  # the int8 codec's numbers (encode_obs), so both networks read the same input
                x["seen_fire"] = torch.round(x["seen_fire"].clamp(-1.0, 1.0) * INT8_SCALE)
            p = self.net.prepare(x)  # with a prior, p["rule"] is the route's action (route_rule)
            self.rule = p.get("rule")
            return self.net.features_prepared(p)

        def prior(self, like: torch.Tensor) -> torch.Tensor:
            assert self.rule is not None and self.rule.shape[0] == like.shape[0]
            return scale * torch.nn.functional.one_hot(self.rule, 5).to(like.dtype)

    class PriorPPOPolicy(MultiInputActorCriticPolicy):
        """SB3's actor-critic with our residual prior on the logits (every SB3 path extracts features first)."""

        def _get_action_dist_from_latent(self, latent_pi: torch.Tensor):
            logits = self.action_net(latent_pi)
            if scale > 0:
                logits = logits + self.features_extractor.prior(logits)
            return self.action_dist.proba_distribution(action_logits=logits)

    class PriorQNetwork(QNetwork):
        def forward(self, obs) -> torch.Tensor:
            q = self.q_net(self.extract_features(obs, self.features_extractor))
            return q + self.features_extractor.prior(q) if scale > 0 else q

    class PriorDQNPolicy(DQNMultiInputPolicy):
        """SB3's DQN policy with our trunk and the prior added to the Q-values (an advantage head start)."""

        def make_q_net(self) -> QNetwork:
            net_args = self._update_features_extractor(self.net_args, features_extractor=None)
            return PriorQNetwork(**net_args).to(self.device)

    return OurNetExtractor, PriorPPOPolicy, PriorDQNPolicy


def make_model(algo: str, venv: Any, cfg: PPOConfig, seed: int | None = None, expected_frames: int = 10**6) -> Any:
    """SB3 PPO with our preset's recipe (rollout, epochs, minibatch, lr, clip, entropy, GAE, value and gradient
    clip), or SB3 DQN (its documented defaults except a batch of 256, one gradient step per vector step, and
    epsilon falling 1 -> 0.05 over the first 10 % of `expected_frames`), both on our network."""
    import stable_baselines3 as sb3

    shapes = {k: tuple(venv.observation_space[k].shape) for k in cfg.sensors}
    ext, ppo_policy, dqn_policy = _sb3_classes(cfg, shapes)
    seed = int(cfg.seed if seed is None else seed)
    pk = {"features_extractor_class": ext, "net_arch": []}
    common = {"device": "cpu", "seed": seed, "verbose": 0}
    if algo == "ppo":
        return sb3.PPO(
            ppo_policy,
            venv,
            n_steps=int(cfg.num_steps),
            batch_size=int(cfg.minibatch_size),
            n_epochs=int(cfg.update_epochs),
            learning_rate=float(cfg.lr),
            gamma=float(cfg.gamma),
            gae_lambda=float(cfg.gae_lambda),
            clip_range=float(cfg.clip_coef),
            ent_coef=float(cfg.ent_coef),
            vf_coef=float(cfg.vf_coef),
            max_grad_norm=float(cfg.max_grad_norm),
            policy_kwargs=dict(pk, share_features_extractor=True),
            **common,
        )
    if algo == "dqn":
        return sb3.DQN(
            dqn_policy,
            venv,
            learning_rate=1e-4,
            buffer_size=SB3_DQN_BUFFER,
            learning_starts=1_000,
            batch_size=256,
            gamma=float(cfg.gamma),
            train_freq=1,
            gradient_steps=1,
            target_update_interval=10_000,
            exploration_fraction=0.1 * expected_frames / LEARN_FOREVER,
            exploration_final_eps=0.05,
            policy_kwargs=pk,
            **common,
        )
    raise ValueError(f"unknown SB3 algorithm {algo!r}; known: ppo, dqn")


def sb3_greedy(model: Any, sensors: tuple[str, ...]) -> Callable[[dict[str, np.ndarray]], np.ndarray]:
    def act(obs: dict[str, np.ndarray]) -> np.ndarray:
        a, _ = model.predict({k: obs[k] for k in sensors}, deterministic=True)
        return np.asarray(a, np.int64)

    return act


def evaluate(policy: Callable[[dict[str, np.ndarray]], np.ndarray], cfg: PPOConfig, specs: list) -> dict[str, Any]:
    """Our trainer's evaluation: greedy, every spec once, the paper's sparse reward (`evaluate_certified`)."""
    return evaluate_certified(policy, specs, env_kwargs(cfg, False), tuple(cfg.sensors))


def _point(clock: _Clock, frames: int, res: dict[str, Any], **extra: Any) -> dict[str, Any]:
    return {
        "train_s": round(clock.now(), 1),
        "frames": int(frames),
        **extra,
        "success": res["success"],
        "departure": round(float(res["departure"]), 4),
        "load1": round(os.getloadavg()[0], 2),  # the shared machine's load at this evaluation
    }


def train_sb3(
    algo: str, cfg: PPOConfig, pool: list | None, specs: list, seconds: float, eval_every_s: float
) -> dict[str, Any]:
    """An SB3 peer on cfg's observations for `seconds` of training wall-clock, evaluated every `eval_every_s`."""

    torch.set_num_threads(int(cfg.threads))
    venv = make_vec_env(cfg, pool)
    # DQN's epsilon schedule needs a horizon: about 2,000 frames per training second (measured for both)
    model = make_model(algo, venv, cfg, expected_frames=int(seconds * 2_000))
    sensors = tuple(cfg.sensors)
    clock = _Clock()
    curve: list[dict[str, Any]] = []

    def ev() -> None:
        res = evaluate(sb3_greedy(model, sensors), cfg, specs)
        curve.append(_point(clock, model.num_timesteps, res))

    clock.pause(ev)  # the untrained policy (with the prior: the route rule)
    # predict() in the evaluations leaves training mode off, as collection has it anyway
    learn_within(model, clock, seconds, eval_every_s, ev)
    if curve[-1]["frames"] < model.num_timesteps:  # the callback's last evaluation may already be at the end
        clock.pause(ev)
    venv.close()
    return {"algo": f"sb3-{algo}", "seed": int(cfg.seed), "train_s": round(clock.now(), 1), "curve": curve}


def train_ours(
    cfg: PPOConfig, out_dir: str, pool: list | None, specs: list, seconds: float, eval_every_s: float
) -> dict[str, Any]:
    """Our PPO trainer (imitation, if the preset has it, counts as training time) for `seconds`, evaluated every
    `eval_every_s` by the same evaluation as the peers, on the same episodes."""
    cfg = cfg.replace(
        total_frames=10**10, eval_every=10**12, eval_during_imitation=False, save_every=10**12, time_limit_s=0.0
    )
    tr = PPOTrainer(cfg, out_dir, episode_pool=pool, quiet=True)
    # the trainer's own evaluations (its start, the end of imitation) would run inside the budget: only ours run
    tr._start_eval = False
    tr.c["next_eval"] = 10**15
    clock = _Clock()
    curve: list[dict[str, Any]] = []

    def ev() -> None:
        tr.net.eval()
        res = evaluate(tr.greedy, cfg, specs)
        tr.net.train()
        curve.append(_point(clock, tr.c["frames"], res, rl_frames=int(tr.c["rl_frames"])))

    clock.pause(ev)
    next_eval = eval_every_s
    while clock.now() < seconds:
        if clock.now() >= next_eval:
            clock.pause(ev)
            next_eval += eval_every_s
        tr.run(stop_at=tr.c["frames"] + cfg.batch, snapshot=False)
    clock.pause(ev)
    assert tr.timing["eval"] == 0.0, "the trainer evaluated inside the budget"
    return {
        "algo": f"firenav-ppo-{cfg.name}",
        "seed": int(cfg.seed),
        "train_s": round(clock.now(), 1),
        "imitation_frames": int(min(tr.c["frames"], cfg.bc_frames)),
        "updates": int(tr.c["updates"]),
        "timing_s": {k: round(v, 1) for k, v in tr.timing.items()},
        "curve": curve,
    }


def thresholds(curve: list[dict[str, Any]], levels: dict[str, float]) -> dict[str, dict[str, Any]]:
    """For each named level: the training seconds and frames at the first evaluation whose success reaches it
    (None: never, within the curve), whether the start (the first point) already did, and the best success."""
    out = {}
    for name, level in levels.items():
        hit = next((p for p in curve if p["success"] >= level - 1e-12), None)
        out[name] = {
            "level": float(level),
            "time_s": None if hit is None else float(hit["train_s"]),
            "frames": None if hit is None else int(hit["frames"]),
            "at_start": bool(curve) and curve[0]["success"] >= level - 1e-12,
        }
    return out


def curve_summary(curve: list[dict[str, Any]]) -> dict[str, Any]:
    """Start, final and best certified success of a curve, and its frames."""
    return {
        "start_success": curve[0]["success"],
        "final_success": curve[-1]["success"],
        "best_success": max(p["success"] for p in curve),
        "final_frames": curve[-1]["frames"],
        "final_departure": curve[-1]["departure"],
    }


def load_avg() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]
