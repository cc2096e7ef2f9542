"""The inference side of the PPO learner (`firenav.training.ppo`): observation codec, the actor-critic network and
`PPOAgent`, a trained checkpoint as a benchmark agent (`rl-residual`, `rl-camera`, their `:generated` variants
trained on a new generated building per episode, `ppo:PATH`).

The network is sized for two CPU cores (docs/PERFORMANCE.md): a Nature-sized CNN on 4 x 64^2 frames costs about
10^8 FLOP per frame, this one about 4 x 10^5 (forward):

    thermal  uint8 [32, 32]      -> conv 8 @ 4x4 /4 -> conv 16 @ 3x3 /2 -> 256   (a coarse thermal summary)
    seen_fire int8 [6, 15, 15]   -> conv 16 @ 3x3 /2 -> conv 32 @ 3x3 /2 -> 288
    vectors  float32 (pointgoal, waypoint, vitals, seen_waypoint, ...) -> concatenated
    trunk    Linear(256 + 288 + V, hidden) -> ReLU -> Linear(hidden, hidden) -> ReLU -> logits [5], value [1]
    ppo-mlp  (the CPU-sized network, `network='ppo-mlp'`) no convolution: thermal average-pooled 32^2 -> 8^2 = 64
             inside the net (the coarse thermal summary), seen_fire flattened (1,350), vectors -> the same trunk;
             about 2 x 10^5 multiply-adds per frame, all in matrix products (fast on CPU, also backwards)
    residual (rl-residual) logits += prior_scale * onehot(the seen_waypoint route's action): the untrained
             policy's greedy action is D* Lite's rule, and RL learns where to depart from it; with
             prior_sensor='waypoint' (rl-camera) the prior is the fire-ignoring route's action instead

Observations travel as the env gives them except `seen_fire`, stored as int8 (x * 127, rounded): rollouts stay
small and acting and learning read the same bytes. A shipped model's tier is that of the sensors it reads.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from firenav.agents.base import Agent, EpisodeContext, register_agent, tier_of_sensors
from firenav.agents.dqn.checkpoint import (
    CheckpointError,
    check_obs_shapes,
    load_checkpoint,
    load_state_into,
    resolve_model_file,
)

MODELS_DIR = os.path.join(os.path.dirname(__file__), "models")
SHIPPED = {"rl-residual": "rl_residual.safetensors", "rl-camera": "rl_camera.safetensors"}
# issue 24 §3 "Generalisation": each recipe on a new generated building per training episode
SHIPPED.update({"rl-residual:generated": "rl_residual_generated.safetensors"})
SHIPPED.update({"rl-camera:generated": "rl_camera_generated.safetensors"})
"""Agent names of the shipped PPO models -> files in firenav/agents/models/ (docs/RL_AGENTS.md)."""

IMAGE_KEYS = ("thermal", "seen_fire")
"""Entries read by a conv branch; every other sensor is a flat vector."""
INT8_SCALE = 127.0
"""seen_fire values in [-1, 1] are stored as round(x * 127) (int8)."""


def encode_obs(obs: dict[str, np.ndarray], sensors: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The stored form of a batch of observations: seen_fire as int8, the rest as given (thermal is uint8)."""
    out = {}
    for k in sensors:
        x = obs[k]
        if k == "seen_fire":
            x = np.rint(np.clip(x, -1.0, 1.0) * INT8_SCALE).astype(np.int8)
        out[k] = x
    return out


def route_rule(w: torch.Tensor) -> torch.Tensor:
    """`firenav.agents.expert.expert_actions` in torch: the action the route vector [B, 8] names (D* Lite's rule
    on `seen_waypoint`), int64 [B]. Later assignments win, lowest priority first, as there."""
    from firenav.agents.expert import _AHEAD, _BEHIND, _CUT, _FURN, _LEFT, _RIGHT, _STAIRS, IDLE

    w = w > 0.5
    a = torch.full((w.shape[0],), IDLE, dtype=torch.int64)
    a = torch.where(w[:, _BEHIND] & w[:, _FURN], 2, a)
    a = torch.where(w[:, _BEHIND] & ~w[:, _FURN], 1, a)
    a = torch.where(w[:, _LEFT], 2, a)
    a = torch.where(w[:, _RIGHT], 3, a)
    a = torch.where(w[:, _AHEAD], 0, a)
    a = torch.where(w[:, _AHEAD] & w[:, _FURN], 4, a)
    a = torch.where(w[:, _STAIRS], 4, a)
    if w.shape[1] > _CUT:
        a = torch.where(w[:, _CUT], IDLE, a)
    return a


PRIOR_SENSORS = ("seen_waypoint", "waypoint")
"""Route vectors a residual policy's prior may follow (`route_rule` reads both: waypoint has no cut_off entry)."""

CRITICS = ("shared", "separate")
"""Value function on the policy's trunk ('shared') or on its own trunk of the same width ('separate')."""

NETWORKS = ("ppo-small", "ppo-mlp")
"""`ppo-small`: conv branches (module docstring); `ppo-mlp`: the CPU-sized one, thermal average-pooled to 8 x 8
inside the net and seen_fire flattened, both into the MLP trunk (no convolution: on one CPU core a conv's
backward pass cost 47 % of an update, docs/PERFORMANCE.md)."""


def architecture(
    sensors: tuple[str, ...],
    obs_shapes: dict[str, tuple[int, ...]],
    hidden: int,
    prior_scale: float = 0.0,
    network: str = "ppo-small",
    prior_sensor: str = "seen_waypoint",
    critic: str = "shared",
) -> dict[str, Any]:
    """What the network is built from (saved in every checkpoint). prior_scale > 0 (needs the prior_sensor among
    the sensors) makes the policy residual: logits = head + prior_scale * onehot(route_rule(prior_sensor)).
    prior_sensor is `seen_waypoint` (rl-residual: D* Lite's rule) or `waypoint` (rl-camera: the pre-incident
    plan's fire-ignoring route, no planner output).
    critic 'separate' (ppo-mlp only) gives the value its own two-layer trunk, so value learning never moves the
    policy (round 4's value warm-up); 'shared' (the default, and every checkpoint before it) is one trunk."""
    if network not in NETWORKS:
        raise ValueError(f"unknown PPO network {network!r}; known: {', '.join(NETWORKS)}")
    if prior_sensor not in PRIOR_SENSORS:
        raise ValueError(f"prior_sensor must be one of {', '.join(PRIOR_SENSORS)}, got {prior_sensor!r}")
    if prior_scale > 0 and prior_sensor not in sensors:
        raise ValueError(f"a residual policy (prior_scale > 0) needs the {prior_sensor} sensor")
    if critic not in CRITICS:
        raise ValueError(f"critic must be one of {', '.join(CRITICS)}, got {critic!r}")
    if critic == "separate" and network != "ppo-mlp":
        raise ValueError("critic 'separate' is built for network 'ppo-mlp' only")
    for k in sensors:
        if k not in obs_shapes:
            raise ValueError(f"sensor {k!r} has no observation shape")
    if "thermal" in sensors and tuple(obs_shapes["thermal"]) != (32, 32):
        raise ValueError(f"the PPO network reads 32 x 32 thermal frames, got {tuple(obs_shapes['thermal'])}")
    if "seen_fire" in sensors and tuple(obs_shapes["seen_fire"])[0] != 6:
        raise ValueError(f"the PPO network reads 6-channel seen_fire, got {tuple(obs_shapes['seen_fire'])}")
    arch = {
        "network": network,
        "sensors": list(sensors),
        "obs_shapes": {k: list(obs_shapes[k]) for k in sensors},
        "vector_keys": [k for k in sensors if k not in IMAGE_KEYS],
        "hidden": int(hidden),
        "prior_scale": float(prior_scale),
        "prior_sensor": prior_sensor,
    }
    if critic != "shared":  # only then: a shared-trunk architecture (and its checkpoints) stays as it was
        arch["critic"] = critic
    return arch


class ActorCritic(nn.Module):
    """Policy logits [B, 5] and value [B] from stored observations (module docstring)."""

    def __init__(self, arch: dict[str, Any]) -> None:
        super().__init__()
        self.arch = arch
        sensors = tuple(arch["sensors"])
        shapes = {k: tuple(v) for k, v in arch["obs_shapes"].items()}
        self.vector_keys = tuple(arch["vector_keys"])
        self.prior_scale = float(arch.get("prior_scale", 0.0))
        self.prior_sensor = str(arch.get("prior_sensor", "seen_waypoint"))  # checkpoints before the field
        width = 0
        self.mlp = arch.get("network", "ppo-small") == "ppo-mlp"
        self.has_thermal, self.has_seen = "thermal" in sensors, "seen_fire" in sensors
        self.thermal = None
        self.seen = None
        if self.mlp:  # no parameters before the trunk: thermal pooled to 8 x 8, seen_fire flat
            width += 64 if "thermal" in sensors else 0
            width += int(np.prod(shapes["seen_fire"])) if "seen_fire" in sensors else 0
        elif "thermal" in sensors:
            self.thermal = nn.Sequential(
                nn.Conv2d(1, 8, 4, stride=4), nn.ReLU(), nn.Conv2d(8, 16, 3, stride=2, padding=1), nn.ReLU()
            )
            width += 16 * 4 * 4
        if "seen_fire" in sensors and not self.mlp:
            s = shapes["seen_fire"][-1]
            self.seen = nn.Sequential(
                nn.Conv2d(6, 16, 3, stride=2), nn.ReLU(), nn.Conv2d(16, 32, 3, stride=2), nn.ReLU()
            )
            side = ((s - 3) // 2 + 1 - 3) // 2 + 1
            width += 32 * side * side
        vdim = sum(int(np.prod(shapes[k])) for k in self.vector_keys)
        h = int(arch["hidden"])
        self.trunk = nn.Sequential(nn.Linear(width + vdim, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU())
        self.separate_critic = arch.get("critic", "shared") == "separate"
        self.critic = (
            nn.Sequential(nn.Linear(width + vdim, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU())
            if self.separate_critic
            else None
        )
        self.pi = nn.Linear(h, 5)
        self.v = nn.Linear(h, 1)
        # CleanRL's init: orthogonal, small policy head so the first policy is near uniform
        for m in self.modules():
            if isinstance(m, (nn.Linear, nn.Conv2d)):
                nn.init.orthogonal_(m.weight, np.sqrt(2))
                nn.init.zeros_(m.bias)
        nn.init.orthogonal_(self.pi.weight, 0.01)
        nn.init.orthogonal_(self.v.weight, 1.0)

    def prepare(self, x: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The parameter-free part of the forward pass, done once per batch: for `ppo-mlp` the trunk's float
        input `flat` [B, D] (pooled thermal, scaled seen_fire, vectors), for `ppo-small` the observations as
        given; plus `rule` [B], the route's action, for a residual policy. The learner prepares a rollout once
        and indexes minibatches of it, instead of converting uint8 / int8 again in every epoch."""
        p: dict[str, torch.Tensor] = {}
        if self.mlp:
            parts = []
            if self.has_thermal:
                t = x["thermal"].reshape(x["thermal"].shape[0], 1, 32, 32).float()
                parts.append(F.avg_pool2d(t, 4).flatten(1) * (1.0 / 255.0))
            if self.has_seen:
                parts.append(x["seen_fire"].flatten(1).float() * (1.0 / INT8_SCALE))
            for k in self.vector_keys:
                v = x[k]
                parts.append(v.reshape(v.shape[0], -1).float())
            p["flat"] = torch.cat(parts, dim=1)
        else:
            p.update(x)
        if self.prior_scale > 0:
            p["rule"] = route_rule(x[self.prior_sensor])
        return p

    def features_prepared(self, p: dict[str, torch.Tensor]) -> torch.Tensor:
        if self.mlp:
            return self.trunk(p["flat"])
        parts = []
        if self.thermal is not None:
            t = p["thermal"]
            parts.append(self.thermal(t.reshape(t.shape[0], 1, *t.shape[-2:]).float() * (1.0 / 255.0)).flatten(1))
        if self.seen is not None:
            parts.append(self.seen(p["seen_fire"].float() * (1.0 / INT8_SCALE)).flatten(1))
        for k in self.vector_keys:
            v = p[k]
            parts.append(v.reshape(v.shape[0], -1).float())
        return self.trunk(torch.cat(parts, dim=1))

    def features(self, x: dict[str, torch.Tensor]) -> torch.Tensor:
        """The trunk's output [B, hidden] (SB3's features extractor in benchmarks/ppo_throughput.py is this)."""
        return self.features_prepared(self.prepare(x))

    def value_parameters(self) -> list[nn.Parameter]:
        """The parameters only the value reads: its head, and its own trunk with critic 'separate'. Training
        these alone (the value warm-up) leaves the policy bit for bit as it was."""
        mods = [self.v] + ([self.critic] if self.critic is not None else [])
        return [p for m in mods for p in m.parameters()]

    def value_prepared(self, p: dict[str, torch.Tensor]) -> torch.Tensor:
        """The value [B] alone (with a shared trunk the trunk is run, but only the head is trained in warm-up)."""
        z = self.critic(p["flat"]) if self.critic is not None else self.features_prepared(p)
        return self.v(z).squeeze(1)

    def forward_prepared(self, p: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        z = self.features_prepared(p)
        logits = self.pi(z)
        if self.prior_scale > 0:  # residual policy: the route's action gets a fixed head start
            logits = logits + self.prior_scale * F.one_hot(p["rule"], 5).to(logits.dtype)
        zv = self.critic(p["flat"]) if self.critic is not None else z
        return logits, self.v(zv).squeeze(1)

    def forward(self, x: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_prepared(self.prepare(x))


def to_tensors(enc: dict[str, np.ndarray], device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
    return {k: torch.as_tensor(v, device=device) for k, v in enc.items()}


def resolve_checkpoint(name_or_path: str) -> str:
    """The checkpoint of a shipped name ('rl-residual') or of 'ppo:PATH' (a file or a run folder)."""
    return resolve_model_file(name_or_path, SHIPPED, MODELS_DIR, "ppo")


def load_policy(path: str) -> tuple[ActorCritic, dict[str, Any]]:
    """(network in eval mode, metadata) of a PPO checkpoint; CheckpointError for a foreign one."""
    tensors, meta = load_checkpoint(path)
    arch = meta.get("architecture") or {}
    if arch.get("network") not in NETWORKS:
        raise CheckpointError(f"checkpoint {path} is not a PPO checkpoint (network {arch.get('network')!r})")
    net = ActorCritic(arch)
    load_state_into(net, tensors, "net.", path)
    return net.eval(), meta


class PPOAgent(Agent):
    """Greedy (argmax) policy of a PPO checkpoint; its tier is that of the sensors it reads."""

    learned = True  # `firenav ablate` runs it (and refuses planners)

    def __init__(self, checkpoint: str, name: str = "ppo") -> None:
        self.name = name
        self.path = checkpoint
        self.net, self.meta = load_policy(checkpoint)
        self.sensors = tuple(self.meta["architecture"]["sensors"])
        self.knowledge = tier_of_sensors(self.sensors)
        self._env_kwargs = dict(self.meta.get("agent_env_kwargs") or {})

    def required_sensors(self) -> tuple[str, ...]:
        return self.sensors

    def env_kwargs(self) -> dict[str, Any]:
        return dict(self._env_kwargs)

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        check_obs_shapes(self.meta, {k: tuple(np.shape(v)) for k, v in obs.items()}, self.path)

    @torch.no_grad()
    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        enc = encode_obs({k: np.asarray(obs[k])[None] for k in self.sensors}, self.sensors)
        logits, _ = self.net(to_tensors(enc))
        return int(logits[0].argmax())


def _factory(name: str) -> PPOAgent:
    return PPOAgent(resolve_checkpoint(name), name=name)


for _name in SHIPPED:
    register_agent(_name, _factory)
register_agent("ppo", _factory, prefix=True)
