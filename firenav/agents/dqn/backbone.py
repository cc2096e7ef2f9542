"""`firenav backbone train`: the paper network's VGG-like backbone, trained on simulated thermal frames.

The paper's backbone comes from a network trained to recognise objects in thermal imagery. Here the simulator
labels frames for free: the `semantic` camera, rendered with the same pose as `thermal`, says which classes are
in view. The backbone (+ a linear head) learns multi-label presence of the classes that vary between frames
(fire, people at targets, doors, windows, stairs, furniture, exits, walls...), is scored on held-out frames
against the always-guess-the-majority baseline, and its weights are saved for the paper config, which loads them
frozen.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np
import torch
from torch import nn

from firenav.agents.dqn.checkpoint import save_checkpoint
from firenav.agents.dqn.networks import FEATURE_DIM, VGGBackbone

#: a class is "present" in a frame when it covers at least this fraction of the pixels
PRESENCE_FRACTION = 0.002
_SKIP = ("outside", "floor", "ceiling")  # (nearly) always in view: nothing to learn


def collect_frames(
    frames: int, resolution: int, scenario: str, seed: int, num_envs: int = 32, every: int = 3
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(thermal uint8 [n, R, R], labels float32 [n, C], class names) over coverages 0.05..0.8: random-walk
    episodes whose agent is moved to a random walkable, unburnt cell and heading before each kept frame (so the
    frames cover the whole building, not just the corridors near the start cells); one frame kept every
    `every` steps per env."""
    import firenav
    from firenav.sensors import available_sensors

    if "thermal" not in available_sensors() or "semantic" not in available_sensors():
        raise ValueError("the backbone needs the 'thermal' and 'semantic' camera sensors")
    classes = {k: v for k, v in firenav.SEMANTIC_CLASSES.items() if k not in _SKIP}
    kw: dict[str, Any] = {
        "sensors": ("thermal", "semantic"),
        "camera_resolution": int(resolution),
        "fire_coverage": (0.05, 0.8),
        "max_steps": 120,
    }
    if scenario == "generated":
        kw.update(
            plan=None, regenerate_each_episode=True, generator={"seed": seed, "floors": 3, "height": 21, "width": 41}
        )
    else:
        kw["plan"] = scenario
    env = firenav.make_vec("firenav/Building-v0", num_envs, autoreset_mode="SameStep", **kw)
    obs, _ = env.reset(seed=[200_000 + seed * 1000 + i for i in range(num_envs)])
    rng = np.random.default_rng(seed)
    X = np.empty((frames, resolution, resolution), np.uint8)
    Y = np.empty((frames, len(classes)), np.float32)
    ids = np.array(list(classes.values()))
    n = 0
    step = 0
    while n < frames:
        if step % every == 0:
            from firenav.fire.kernels import BURNING
            from firenav.world.cells import WALKABLE

            core = env.core
            for b in range(num_envs):  # a random pose: read-only use of the frame, the env then walks on
                free = np.flatnonzero(WALKABLE[core.kind[b]] & (core.burn[b] != BURNING))
                f, r, c = np.unravel_index(int(rng.choice(free)), core.kind.shape[1:])
                core.pos[b] = (f, r, c)
                core.heading[b] = int(rng.integers(4))
            obs = env._obs()
            take = min(num_envs, frames - n)
            X[n : n + take] = obs["thermal"][:take]
            sem = obs["semantic"][:take].reshape(take, -1)
            frac = (sem[:, :, None] == ids[None, None, :]).mean(axis=1)
            Y[n : n + take] = frac >= PRESENCE_FRACTION
            n += take
        obs, *_ = env.step(rng.integers(0, 5, num_envs).astype(np.int64))
        step += 1
    return X, Y, list(classes)


def train_backbone(
    out: str,
    frames: int = 6000,
    epochs: int = 3,
    resolution: int = 224,
    scenario: str = "paper",
    seed: int = 0,
    device: str = "auto",
    batch_size: int = 32,
    lr: float = 1e-3,
    progress: bool = True,
) -> dict[str, Any]:
    """Collect frames, train backbone + linear head (BCE), report held-out accuracy, save the backbone."""
    from firenav.agents.dqn.inference import resolve_device

    if frames < 20:
        raise ValueError(f"frames must be >= 20, got {frames}")
    dev = resolve_device(device)
    torch.manual_seed(seed)
    t0 = time.perf_counter()
    X, Y, names = collect_frames(frames, resolution, scenario, seed)
    t_collect = time.perf_counter() - t0
    perm = np.random.default_rng(seed).permutation(len(X))
    n_test = max(len(X) // 10, 1)
    test, trn = perm[:n_test], perm[n_test:]
    model = VGGBackbone(resolution).to(dev)
    head = nn.Linear(FEATURE_DIM, len(names)).to(dev)
    opt = torch.optim.Adam([*model.parameters(), *head.parameters()], lr=lr)
    pos = Y[trn].mean(0)
    loss_fn = nn.BCEWithLogitsLoss()
    rng = np.random.default_rng(seed + 1)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=epochs * len(trn), unit="frame", desc="backbone")
    for _ in range(epochs):
        order = rng.permutation(trn)
        model.train()
        for i in range(0, len(order), batch_size):
            idx = np.sort(order[i : i + batch_size])
            x = torch.as_tensor(X[idx], device=dev)
            y = torch.as_tensor(Y[idx], device=dev)
            loss = loss_fn(head(model(x)), y)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if bar is not None:
                bar.update(len(idx))
                bar.set_postfix(loss=f"{loss.item():.3f}", refresh=False)
    if bar is not None:
        bar.close()
    model.eval()
    preds = []
    with torch.no_grad():
        for i in range(0, n_test, 64):
            idx = test[i : i + 64]
            preds.append((head(model(torch.as_tensor(X[idx], device=dev))) > 0).float().cpu().numpy())
    P = np.concatenate(preds)
    acc = (P == Y[test]).mean(0)
    majority = np.maximum(Y[test].mean(0), 1 - Y[test].mean(0))
    result = {
        "out": out,
        "frames": int(len(X)),
        "held_out": int(n_test),
        "resolution": resolution,
        "epochs": epochs,
        "held_out_accuracy": float(acc.mean()),
        "majority_baseline_accuracy": float(majority.mean()),
        "per_class": {
            n: {
                "accuracy": round(float(a), 4),
                "majority": round(float(m), 4),
                "train_positive_rate": round(float(p), 4),
            }
            for n, a, m, p in zip(names, acc, majority, pos, strict=True)
        },
        "collect_s": round(t_collect, 1),
        "total_s": round(time.perf_counter() - t0, 1),
    }
    tensors = {f"backbone.{k}": v.half() for k, v in model.state_dict().items()}
    tensors.update({f"head.{k}": v.half() for k, v in head.state_dict().items()})
    save_checkpoint(
        out,
        tensors,
        {
            "kind": "backbone",
            "classes": names,
            "scenario": scenario,
            "seed": seed,
            "presence_fraction": PRESENCE_FRACTION,
            **{k: v for k, v in result.items() if k != "out"},
        },
    )
    return result


__all__ = ["collect_frames", "train_backbone", "os"]
