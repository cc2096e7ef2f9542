"""`DQNAgent`: a trained DQN checkpoint as a benchmark agent (`dqn-full`, `dqn-full:generated`, `dqn-camera`
(alias `dqn`), `dqn-camera:wildfire` (the camera agent fine-tuned on terrain), `dqn:PATH`).

An agent's knowledge tier is that of the most knowing sensor its network reads (`tier_of_sensors`). The two
shipped `dqn-full` models read `fire_waypoint` (a search over the whole building's current fire) and the
see-through-walls `local_map`, so their tier is `full`; they are the checkpoints taken right after
demonstration pretraining (their metadata records 0 RL frames and 0 RL updates) and act like the
`fire-waypoint` expert they imitated. The name `dqn` is kept for the camera agent (tier `observed`).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import torch

from firenav.agents.base import Agent, EpisodeContext, register_agent, tier_of_sensors
from firenav.agents.dqn.checkpoint import (
    CheckpointError,
    check_obs_shapes,
    load_checkpoint,
    load_state_into,
    resolve_model_file,
)
from firenav.env.config import PROTOCOL_ENV_KEYS

MODELS_DIR = os.path.join(os.path.dirname(os.path.dirname(__file__)), "models")
SHIPPED = {"dqn-full": "dqn_full_paper.safetensors", "dqn-full:generated": "dqn_full_generated.safetensors"}
"""Agent names of the shipped models -> files in firenav/agents/models/."""
SHIPPED.update({"dqn-camera": "dqn_camera.safetensors"})  # issue 12: tier 'observed' (docs/CAMERA_AGENT.md)
# issue 17: dqn-camera fine-tuned on terrain (firenav train --init dqn-camera --scenario wildfire, docs/WILDFIRE.md)
SHIPPED.update({"dqn-camera:wildfire": "dqn_camera_wildfire.safetensors"})
# issue 12: the camera recipe on a new procedural building per episode (docs/CAMERA_AGENT.md)
SHIPPED.update({"dqn-camera:generated": "dqn_camera_generated.safetensors"})
# issue 12: Algorithm 1's network (frozen VGG-like backbone on 4 x 224 x 224 thermal frames + target_view), 50,000
# of the paper's 100,000 frames, stored as float16 (docs/CAMERA_AGENT.md)
SHIPPED.update({"dqn-paper": "dqn_paper.safetensors"})
# issue 24: the paper's network with its smallest declared deviations (pointgoal and the plan's waypoint beside
# target_view, certified episodes, more same-tier demonstrations; `paper-plus` preset, docs/CAMERA_AGENT.md)
SHIPPED.update({"dqn-paper-plus": "dqn_paper_plus.safetensors"})
ALIASES = {"dqn": "dqn-camera"}
"""Agent names that stand for another shipped model."""

#: env arguments that a checkpoint's agent never sets (the benchmark protocol and the reward own them)
_NOT_AGENT_KWARGS = PROTOCOL_ENV_KEYS | {
    "target_reward",
    "fire_reward",
    "incapacitated_reward",
    "step_cost",
    "bump_cost",
    "progress_coef",
    "near_fire_coef",
    "near_fire_radius",
}


def resolve_checkpoint(name_or_path: str) -> str:
    """The checkpoint file of an agent name ('dqn', 'dqn:generated') or 'dqn:PATH' / PATH (a .safetensors file or
    a run directory, whose best checkpoint is used, else its last)."""
    return resolve_model_file(
        ALIASES.get(name_or_path, name_or_path),
        SHIPPED,
        MODELS_DIR,
        "dqn",
        ("checkpoints/best.safetensors", "checkpoints/last.safetensors", "best.safetensors"),
    )


class DQNAgent(Agent):
    """Greedy policy of a trained Q-network (epsilon = the run's eval_epsilon, seeded per episode); the frame
    stack is kept across act() calls and restarts at reset. Its tier is that of the sensors it reads."""

    knowledge = "plan"
    learned = True

    def __init__(self, checkpoint: str, name: str = "dqn", device: str = "cpu", epsilon: float | None = None) -> None:
        from firenav.agents.dqn.inference import Policy

        self.name = name
        self.path = checkpoint
        tensors, meta = load_checkpoint(checkpoint)
        self.meta = meta
        try:
            arch = meta["architecture"]
            specs = {k: (tuple(s), c) for k, (s, c) in meta["specs"].items()}
            self.sensors = tuple(meta["sensors"])
            self.knowledge = tier_of_sensors(self.sensors)
            self._env_kwargs = {k: v for k, v in (meta.get("env_kwargs") or {}).items() if k not in _NOT_AGENT_KWARGS}
            cfg = meta["config"]
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"checkpoint {checkpoint} has incomplete metadata ({exc})") from None
        self.policy = Policy(arch, specs, torch.device(device))
        load_state_into(self.policy.qnet, tensors, "qnet.", checkpoint)
        if self.policy.backbone is not None:
            load_state_into(self.policy.backbone, tensors, "backbone.", checkpoint)
        self.policy.eval()
        self.epsilon = float(cfg.get("eval_epsilon", 0.0)) if epsilon is None else float(epsilon)
        self._rng = np.random.default_rng(0)
        self._first = True

    def required_sensors(self) -> tuple[str, ...]:
        return self.sensors

    def env_kwargs(self) -> dict[str, Any]:
        return dict(self._env_kwargs)

    def check_env(self, observation_space: Any) -> None:
        """CheckpointError if the env's observation entries do not match the checkpoint's."""
        shapes = {k: tuple(observation_space[k].shape) for k in observation_space.spaces}
        check_obs_shapes(self.meta, shapes, self.path)

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        shapes = {k: tuple(np.shape(v)) for k, v in obs.items()}
        check_obs_shapes(self.meta, shapes, self.path)
        self._rng = np.random.default_rng([int(ctx.spec.seed) & (2**63 - 1), 0xD017])
        self._first = True
        self.policy.stacker.buf = None

    @torch.no_grad()
    def q_values(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Q-values [5] of the observation (advances the frame stack)."""
        batch = {k: np.asarray(obs[k])[None] for k in self.sensors}
        state = self.policy.observe(self.policy.encode(batch), np.array([self._first]))
        self._first = False
        return self.policy.q_values(state)[0]

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        q = self.q_values(obs)
        if self.epsilon > 0 and self._rng.random() < self.epsilon:
            return int(self._rng.integers(0, 5))
        return int(np.argmax(q))

    def batch_actor(self, specs: list[Any]) -> Any:
        """`reset` + `act` for many episodes at once: one batched forward per step, and per episode the generator
        that `reset` seeds, drawn in the same order as `act` draws it (so the actions are the per-episode ones)."""
        rngs = [np.random.default_rng([int(s.seed) & (2**63 - 1), 0xD017]) for s in specs]
        self.policy.stacker.buf = None
        started = [False]

        @torch.no_grad()
        def act(obs: dict[str, np.ndarray], live: np.ndarray) -> np.ndarray:
            if not started[0]:
                check_obs_shapes(self.meta, {k: tuple(np.shape(v))[1:] for k, v in obs.items()}, self.path)
            batch = {k: np.asarray(obs[k]) for k in self.sensors}
            first = np.full(len(rngs), not started[0])
            started[0] = True
            q = self.policy.q_values(self.policy.observe(self.policy.encode(batch), first))
            a = q.argmax(1).astype(np.int64)
            if self.epsilon > 0:
                for i in np.flatnonzero(live):
                    if rngs[i].random() < self.epsilon:
                        a[i] = int(rngs[i].integers(0, 5))
            return a

        return act


def _factory(name: str) -> DQNAgent:
    return DQNAgent(resolve_checkpoint(name), name=name)


register_agent("dqn", _factory, prefix=True)
register_agent("dqn-full", _factory, prefix=True)
register_agent("dqn-camera", _factory, prefix=True)
register_agent("dqn-paper", _factory, prefix=True)
register_agent("dqn-paper-plus", _factory, prefix=True)
