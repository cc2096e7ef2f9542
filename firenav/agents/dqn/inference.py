"""The inference side of a DQN: how a network's inputs are built from raw vector-env observations, shared by the
trainer (acting and learning) and the benchmark agents (`firenav.agents.dqn.policy`), which therefore never
import the trainer.

- `env_kwargs`: the env id and arguments of a config's training (shaped) or evaluation (sparse) envs;
- `stored_specs`: how replay stores each observation entry (backbone features as float16, int8, uint8);
- `Policy`: frozen backbone (paper net) + Q-network + frame stacker, applying replay's storage codec so acting
  and learning see identical inputs.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import torch

from firenav.agents.dqn.checkpoint import CheckpointError, load_checkpoint, load_state_into
from firenav.agents.dqn.config import DQNConfig
from firenav.agents.dqn.frames import FrameStacker, _decode, _encode
from firenav.agents.dqn.networks import FEATURE_DIM, VGGBackbone, build_qnet


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' requested but torch sees no CUDA device; use --device cpu or auto")
    return torch.device(name)


def env_kwargs(cfg: DQNConfig, train: bool, seed: int = 0) -> tuple[str, dict[str, Any]]:
    """(env id, kwargs) of the training (shaped) or evaluation (sparse reward) envs of a config."""
    sensors = tuple(cfg.sensors)
    if train and cfg.demo_expert and cfg.demo_expert not in sensors:
        from firenav.agents.expert import EXPERTS

        if cfg.demo_expert in EXPERTS:  # the expert acts from its sensor even if the network does not read it
            sensors = sensors + (cfg.demo_expert,)
        else:  # a teacher agent (AgentDemonstrator): the sensors it reads
            from firenav.agents.base import make_agent

            extra = tuple(s for s in make_agent(cfg.demo_expert).required_sensors() if s not in sensors)
            sensors = sensors + extra
    kw: dict[str, Any] = {"sensors": sensors, "max_steps": int(cfg.max_steps)}
    kw.update(cfg.env_kwargs)
    if cfg.scenario == "generated":
        kw.update(plan=None, regenerate_each_episode=True, generator=dict(cfg.generator, seed=int(seed)))
    else:
        kw["plan"] = cfg.scenario
    if train:
        kw["fire_coverage"] = tuple(cfg.coverage)
        kw.update(cfg.train_shaping)
    # scenario 'wildfire' / 'wildfire:SEED' / 'wildfire:PATH' is a terrain (issue 17), any other a building
    wildfire = str(cfg.scenario).split(":", 1)[0] == "wildfire"
    return ("firenav/Wildfire-v0" if wildfire else "firenav/Building-v0"), kw


def stored_specs(cfg: DQNConfig, obs_space) -> dict[str, tuple[tuple[int, ...], str]]:
    """How replay stores each entry: backbone features (float16) for the paper net, int8 for local_map."""
    specs = {}
    for k in cfg.sensors:
        sp = obs_space[k]
        if cfg.network == "paper" and (k == cfg.frame_key or len(sp.shape) == 2):
            specs[k] = ((FEATURE_DIM,), "float16")  # frames and target_view are stored as backbone features
        elif sp.dtype == np.uint8:
            specs[k] = (tuple(sp.shape), "uint8")
        elif k in ("local_map", "seen_fire"):  # values in [-1, 1]: int8 keeps replay small
            specs[k] = (tuple(sp.shape), "int8")
        else:
            specs[k] = (tuple(sp.shape), "float32")
    return specs


class Policy(torch.nn.Module):
    """Frame encoder (frozen backbone or identity) + Q-network + stacker: maps raw vector-env observations to
    Q-values, applying the same storage codec as replay so acting and learning see identical inputs."""

    def __init__(
        self, arch: dict[str, Any], specs: dict[str, tuple[tuple[int, ...], str]], device: torch.device
    ) -> None:
        super().__init__()
        self.arch = arch
        self.specs = specs
        self.device = device
        self.frame_key = arch["frame_key"]
        self.qnet = build_qnet(arch).to(device)
        self.backbone: VGGBackbone | None = None
        if arch["network"] == "paper":
            res = int(arch["obs_shapes"][self.frame_key][-1])
            self.backbone = VGGBackbone(res).to(device).eval()
            for p in self.backbone.parameters():
                p.requires_grad_(False)
        self.stacker = FrameStacker(int(arch["frame_stack"]))
        #: entries the frozen backbone turns into features before storage (paper net: frames and target_view)
        self.backbone_keys = (self.frame_key, *arch.get("feature_keys", ())) if self.backbone is not None else ()
        self._feature_cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    @torch.no_grad()
    def encode(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Per-entry stored (encoded) form of a batch of observations."""
        out = {}
        for k, (_, codec) in self.specs.items():
            x = obs[k]
            if k in self.backbone_keys:
                x = self._features(k, np.ascontiguousarray(x))
            out[k] = _encode(x, codec)
        return out

    def _features(self, key: str, x: np.ndarray) -> np.ndarray:
        """Backbone features of a batch of frames; for entries other than the camera (target_view, rendered
        once per episode) only the rows whose frame changed since the last call are recomputed."""
        cache = self._feature_cache.get(key) if key != self.frame_key else None
        if cache is not None and cache[0].shape == x.shape:
            rows = np.flatnonzero((cache[0] != x).reshape(len(x), -1).any(axis=1))
            feats = cache[1].copy()
        else:
            rows = np.arange(len(x))
            feats = np.empty((len(x), FEATURE_DIM), np.float32)
        assert self.backbone is not None
        for i in range(0, len(rows), 64):
            sel = rows[i : i + 64]
            feats[sel] = self.backbone(torch.as_tensor(x[sel], device=self.device)).cpu().numpy()
        if key != self.frame_key:
            self._feature_cache[key] = (x.copy(), feats.copy())
        return feats

    def to_batch(self, state: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
        """A stacked state (`observe`'s output, or a `ReplayBatch`'s state / next_state) as network inputs."""
        b = {"frames": torch.as_tensor(state["frames"], device=self.device)}
        for k in self.specs:
            if k != self.frame_key:
                b[k] = torch.as_tensor(state[k], device=self.device)
        return b

    @torch.no_grad()
    def observe(self, enc: dict[str, np.ndarray], first: np.ndarray) -> dict[str, np.ndarray]:
        """The decoded, stacked state of the newest encoded observations (first: episode starts)."""
        state = {}
        for k, (_, codec) in self.specs.items():
            dec = _decode(enc[k], codec)
            if k == self.frame_key:
                state["frames"] = self.stacker.push(dec, first)
            else:
                state[k] = dec
        return state

    @torch.no_grad()
    def q_values(self, state: dict[str, np.ndarray]) -> np.ndarray:
        return self.qnet(self.to_batch(state)).float().cpu().numpy()


def load_backbone(policy: Policy, path: str) -> None:
    """Load backbone weights (from `firenav backbone train`) into the policy's frozen backbone."""
    tensors, meta = load_checkpoint(path)
    assert policy.backbone is not None
    res = meta.get("resolution")
    if res is not None and int(res) != policy.backbone.resolution:
        raise CheckpointError(
            f"backbone {path} was trained on {res} x {res} frames, this network reads "
            f"{policy.backbone.resolution} x {policy.backbone.resolution}: train one for that resolution "
            f"(`firenav backbone train --resolution {policy.backbone.resolution} --out F`) and set backbone_path=F"
        )
    load_state_into(policy.backbone, tensors, "backbone.", path)
    policy._feature_cache.clear()  # features of the old weights


def default_backbone_path() -> str:
    return os.path.join(os.path.dirname(os.path.dirname(__file__)), "models", "backbone.safetensors")
