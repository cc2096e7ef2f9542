"""Q-networks: the paper's frozen VGG-like backbone + Q-head, and the small fast network.

Every Q-network maps a batch dict to Q-values [B, 5]: the stacked frame entry `frames` [B, K, ...] plus the
other sensor entries by name. The paper network's frames are backbone features [B, 4, 4096] (the backbone is
frozen, so features are computed once per frame, outside the Q-network, and kept in replay).
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

import torch
from torch import nn

N_ACTIONS = 5
FEATURE_DIM = 4096
VECTOR_SENSORS = ("pointgoal", "waypoint", "pose")


def vector_input(batch: dict[str, torch.Tensor], keys: tuple[str, ...]) -> torch.Tensor:
    """The low-dimensional sensors concatenated and normalised: pointgoal distance d -> d / (d + 10),
    floor difference clipped to [-2, 2] / 2; waypoint as is."""
    parts = []
    for k in keys:
        x = batch[k].float()
        if k == "pointgoal":
            d = x[:, :1]
            parts.append(torch.cat([d / (d + 10.0), x[:, 1:3], x[:, 3:4].clamp(-2, 2) / 2], dim=1))
        else:
            parts.append(x.reshape(x.shape[0], -1))
    return torch.cat(parts, dim=1)


class VGGBackbone(nn.Module):
    """VGG-like feature extractor (Simonyan & Zisserman 2015 layout, slimmed widths for a CPU): five blocks of
    3x3 conv + ReLU (+ a second conv in the last three) with 2x2 max-pooling, a 1x1 conv to 32 channels, then
    fc-4096 + ReLU (12.8 MB in float16, so it can ship with the package).

    Input: uint8 or float [B, 1, R, R] thermal frames (uint8 scaled by 1/255), R a multiple of 32 (paper: 224).
    Output: [B, 4096].
    """

    widths = (16, 32, 64, 128, 128)

    def __init__(self, resolution: int = 224) -> None:
        super().__init__()
        if resolution % 32 or resolution < 32:
            raise ValueError(f"backbone resolution must be a multiple of 32 (e.g. 224), got {resolution}")
        layers: list[nn.Module] = []
        cin = 1
        for i, w in enumerate(self.widths):
            layers += [nn.Conv2d(cin, w, 3, padding=1), nn.ReLU(inplace=True)]
            if i >= 2:
                layers += [nn.Conv2d(w, w, 3, padding=1), nn.ReLU(inplace=True)]
            layers.append(nn.MaxPool2d(2))
            cin = w
        layers += [nn.Conv2d(cin, 32, 1), nn.ReLU(inplace=True)]
        self.features = nn.Sequential(*layers)
        side = resolution // 32
        self.resolution = resolution
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(32 * side * side, FEATURE_DIM), nn.ReLU(inplace=True))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dtype == torch.uint8:
            x = x.float() / 255.0
        if x.dim() == 3:
            x = x.unsqueeze(1)
        # channels-last convolutions run 1.7x faster on the CPU (measured: 32 -> 56 frames/s at 224, 2 threads)
        return self.fc(self.features(x.contiguous(memory_format=torch.channels_last)))


class PaperQHead(nn.Module):
    """The paper's Q-head: 4 x 4096 stacked features -> 512-d embedding (ReLU); the target input (the
    `target_view` frame's 4096 backbone features, as the paper's pi(s_i, s_t) reads a target observation, or
    pointgoal), 64-d after a ReLU layer, joins it; one fully connected layer to 5 Q-values."""

    def __init__(self, frame_stack: int, vector_keys: tuple[str, ...], vector_dim: int) -> None:
        super().__init__()
        self.vector_keys = vector_keys
        self.embed = nn.Sequential(nn.Flatten(), nn.Linear(frame_stack * FEATURE_DIM, 512), nn.ReLU(inplace=True))
        self.target = nn.Sequential(nn.Linear(vector_dim, 64), nn.ReLU(inplace=True)) if vector_dim else None
        self.out = nn.Linear(512 + (64 if vector_dim else 0), N_ACTIONS)

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        h = self.embed(batch["frames"].float())
        if self.target is not None:
            h = torch.cat([h, self.target(vector_input(batch, self.vector_keys))], dim=1)
        return self.out(h)


class FastQNet(nn.Module):
    """Small conv over the stacked local map (or a small image) + MLP over the vector sensors, with an
    optional dueling head (Wang et al. 2016): Q = V + A - mean(A)."""

    def __init__(
        self,
        frame_shape: tuple[int, ...],
        frame_stack: int,
        vector_keys: tuple[str, ...],
        vector_dim: int,
        hidden: int = 256,
        dueling: bool = True,
    ) -> None:
        super().__init__()
        self.vector_keys = vector_keys
        c = frame_shape[0] * frame_stack if len(frame_shape) == 3 else frame_stack
        # one strided conv: measured 5x cheaper per update on the 2-core CPU than a stride-1 conv stack
        self.conv = nn.Sequential(nn.Conv2d(c, 32, 3, stride=2, padding=1), nn.ReLU(inplace=True), nn.Flatten())
        side = [(s + 1) // 2 for s in frame_shape[-2:]]
        conv_out = 32 * side[0] * side[1]
        self.vec = nn.Sequential(nn.Linear(vector_dim, 64), nn.ReLU(inplace=True)) if vector_dim else None
        self.trunk = nn.Sequential(nn.Linear(conv_out + (64 if vector_dim else 0), hidden), nn.ReLU(inplace=True))
        self.dueling = dueling
        if dueling:
            self.value = nn.Sequential(nn.Linear(hidden, hidden // 2), nn.ReLU(inplace=True), nn.Linear(hidden // 2, 1))
            self.adv = nn.Sequential(
                nn.Linear(hidden, hidden // 2), nn.ReLU(inplace=True), nn.Linear(hidden // 2, N_ACTIONS)
            )
        else:
            self.head = nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, N_ACTIONS))

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        x = batch["frames"]
        if x.dtype == torch.uint8:
            x = x.float() / 255.0
        x = x.float()
        x = x.reshape(x.shape[0], -1, *x.shape[-2:])  # [B, K, C, S, S] -> [B, K*C, S, S]
        h = self.conv(x)
        if self.vec is not None:
            h = torch.cat([h, self.vec(vector_input(batch, self.vector_keys))], dim=1)
        h = self.trunk(h)
        if self.dueling:
            a = self.adv(h)
            return self.value(h) + a - a.mean(dim=1, keepdim=True)
        return self.head(h)


class CameraQNet(nn.Module):
    """The `camera` network: a Nature-DQN-style conv tower (Mnih et al. 2015, slimmed for a 2-core CPU) over the
    stacked uint8 thermal frames [B, K, R, R] (plus any 2-D uint8 entries of the same size as extra channels,
    e.g. target_view), a small conv over 3-D egocentric maps (seen_fire), an MLP over the vector sensors, all
    joined by a hidden layer and a dueling head (Wang et al. 2016)."""

    def __init__(
        self,
        frame_shape: tuple[int, ...],
        frame_stack: int,
        image_keys: tuple[str, ...],
        map_keys: tuple[str, ...],
        map_shapes: list[tuple[int, ...]],
        vector_keys: tuple[str, ...],
        vector_dim: int,
        hidden: int = 256,
        dueling: bool = True,
    ) -> None:
        super().__init__()
        self.image_keys, self.map_keys, self.vector_keys = image_keys, map_keys, vector_keys
        res = int(frame_shape[-1])
        cin = frame_stack + len(image_keys)
        self.conv = nn.Sequential(
            nn.Conv2d(cin, 16, 8, stride=4),
            nn.ReLU(inplace=True),
            nn.Conv2d(16, 32, 4, stride=2),
            nn.ReLU(inplace=True),
            nn.Conv2d(32, 32, 3, stride=1),
            nn.ReLU(inplace=True),
            nn.Flatten(),
        )
        with torch.no_grad():
            conv_out = int(self.conv(torch.zeros(1, cin, int(frame_shape[-2]), res)).shape[1])
        mc = sum(int(s[0]) for s in map_shapes)
        self.maps = None
        map_out = 0
        if map_keys:
            side = int(map_shapes[0][-1])
            self.maps = nn.Sequential(
                nn.Conv2d(mc, 16, 3, padding=1),
                nn.ReLU(inplace=True),
                nn.Conv2d(16, 16, 3, stride=2, padding=1),
                nn.ReLU(inplace=True),
                nn.Flatten(),
            )
            map_out = 16 * ((side + 1) // 2) ** 2
        self.vec = nn.Sequential(nn.Linear(vector_dim, 64), nn.ReLU(inplace=True)) if vector_dim else None
        joined = conv_out + map_out + (64 if vector_dim else 0)
        self.trunk = nn.Sequential(nn.Linear(joined, hidden), nn.ReLU(inplace=True))
        self.dueling = dueling
        if dueling:
            self.value = nn.Sequential(nn.Linear(hidden, hidden // 2), nn.ReLU(inplace=True), nn.Linear(hidden // 2, 1))
            self.adv = nn.Sequential(
                nn.Linear(hidden, hidden // 2), nn.ReLU(inplace=True), nn.Linear(hidden // 2, N_ACTIONS)
            )
        else:
            self.head = nn.Sequential(nn.Linear(hidden, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, N_ACTIONS))

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        imgs = [batch["frames"]] + [batch[k][:, None] for k in self.image_keys]
        x = torch.cat([i.reshape(i.shape[0], -1, *i.shape[-2:]) for i in imgs], dim=1)
        x = x.float() / 255.0 if x.dtype == torch.uint8 else x.float()
        parts = [self.conv(x)]
        if self.maps is not None:
            parts.append(self.maps(torch.cat([batch[k].float() for k in self.map_keys], dim=1)))
        if self.vec is not None:
            parts.append(self.vec(vector_input(batch, self.vector_keys)))
        h = self.trunk(torch.cat(parts, dim=1))
        if self.dueling:
            a = self.adv(h)
            return self.value(h) + a - a.mean(dim=1, keepdim=True)
        return self.head(h)


def vector_dim(obs_shapes: dict[str, tuple[int, ...]], keys: tuple[str, ...]) -> int:
    n = 0
    for k in keys:
        s = obs_shapes[k]
        m = 1
        for v in s:
            m *= int(v)
        n += m
    return n


def architecture(cfg: Any, obs_shapes: dict[str, tuple[int, ...]]) -> dict[str, Any]:
    """What fixes the Q-network's parameter shapes and meaning (stored in checkpoints and hashed)."""
    vkeys = tuple(k for k in cfg.sensors if k != cfg.frame_key)
    if cfg.network == "camera":  # 2-D entries join the frames as channels, 3-D ones go through the map conv
        return {
            "network": "camera",
            "frame_key": cfg.frame_key,
            "frame_stack": int(cfg.frame_stack),
            "image_keys": [k for k in vkeys if len(obs_shapes[k]) == 2],
            "map_keys": [k for k in vkeys if len(obs_shapes[k]) == 3],
            "vector_keys": [k for k in vkeys if len(obs_shapes[k]) == 1],
            "hidden": int(cfg.hidden),
            "dueling": bool(cfg.dueling),
            "obs_shapes": {k: list(map(int, obs_shapes[k])) for k in cfg.sensors},
        }
    arch = {
        "network": cfg.network,
        "frame_key": cfg.frame_key,
        "frame_stack": int(cfg.frame_stack),
        "vector_keys": list(vkeys),
        "hidden": int(cfg.hidden),
        "dueling": bool(cfg.dueling),
        "obs_shapes": {k: list(map(int, obs_shapes[k])) for k in cfg.sensors},
    }
    if cfg.network == "paper":  # other image entries (target_view) go through the frozen backbone too
        feature_keys = [k for k in vkeys if len(obs_shapes[k]) == 2]
        if feature_keys:  # only then, so that older paper architectures keep their hash
            arch["feature_keys"] = feature_keys
    return arch


def architecture_hash(arch: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(arch, sort_keys=True).encode()).hexdigest()[:16]


def build_qnet(arch: dict[str, Any]) -> nn.Module:
    """The Q-network of an architecture dict (see `architecture`)."""
    shapes = {k: tuple(v) for k, v in arch["obs_shapes"].items()}
    vkeys = tuple(arch["vector_keys"])
    for k in arch.get("feature_keys", ()):
        shapes[k] = (FEATURE_DIM,)
    vdim = vector_dim(shapes, vkeys)
    if arch["network"] == "paper":
        return PaperQHead(int(arch["frame_stack"]), vkeys, vdim)
    if arch["network"] == "camera":
        mkeys = tuple(arch["map_keys"])
        return CameraQNet(
            shapes[arch["frame_key"]],
            int(arch["frame_stack"]),
            tuple(arch["image_keys"]),
            mkeys,
            [shapes[k] for k in mkeys],
            vkeys,
            vdim,
            int(arch["hidden"]),
            bool(arch["dueling"]),
        )
    return FastQNet(
        shapes[arch["frame_key"]], int(arch["frame_stack"]), vkeys, vdim, int(arch["hidden"]), bool(arch["dueling"])
    )
