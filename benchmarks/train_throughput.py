"""DQN training throughput: firenav's `fast` and `paper` configs and Stable-Baselines3's DQN with the same
network on the same env, in one run. Prints JSON (frames/s of training, learning included, and the ratio).

    .venv/bin/python benchmarks/train_throughput.py [--fast-frames 20000] [--paper-frames 400] [--sb3-frames 8000]

With --camera: the `camera` config end to end (env, thermal cameras, seen_fire, acting, updates with
demonstration mixing) against SB3's DQN with its CNN policy (NatureCNN on the same stacked thermal frames,
MultiInputPolicy for the other entries) on the same native vector env, same envs, batch and replay ratio
(one update per `train_every` frames), in `--repeats` interleaved rounds; medians and [min, max].

    .venv/bin/python benchmarks/train_throughput.py --camera [--camera-frames 6400] [--sb3-frames 3200] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np
import torch


def bench_firenav(cfg, frames: int) -> dict:
    """frames/s of the firenav learner over `frames` frames after learning_starts (updates included)."""
    from firenav.training.dqn import Trainer

    with tempfile.TemporaryDirectory() as d:
        tr = Trainer(
            cfg.replace(
                total_frames=cfg.learning_starts + frames + 10 * cfg.num_envs, eval_every=10**12, save_every=10**12
            ),
            d,
            progress=False,
        )
        tr.run(stop_at=cfg.learning_starts + 2 * cfg.num_envs, snapshot=False)  # fill to learning_starts, compile
        f0, u0, t0 = tr.frames, tr.updates, time.perf_counter()
        tr.run(stop_at=f0 + frames, snapshot=False)
        dt = time.perf_counter() - t0
        return {
            "frames": tr.frames - f0,
            "updates": tr.updates - u0,
            "seconds": round(dt, 2),
            "frames_per_s": round((tr.frames - f0) / dt, 1),
            "replay_mb": round(tr.replay.nbytes() / 2**20, 1),
            "num_envs": cfg.num_envs,
            "batch_size": cfg.batch_size,
            "train_every": cfg.train_every,
        }


def bench_sb3(cfg, frames: int) -> dict:
    """Stable-Baselines3 DQN, same network (conv over local_map + MLP over pointgoal/waypoint, same widths),
    same replay ratio and batch, on FireEnv through SB3's DummyVecEnv."""
    import gymnasium as gym
    from stable_baselines3 import DQN
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from stable_baselines3.common.vec_env import DummyVecEnv
    from torch import nn

    from firenav.agents.dqn.networks import vector_input
    from firenav.env.fire_env import FireEnv
    from firenav.training.dqn import env_kwargs

    _, kw = env_kwargs(cfg, train=True)
    vkeys = tuple(k for k in cfg.sensors if k != cfg.frame_key)

    class Extractor(BaseFeaturesExtractor):
        def __init__(self, space: gym.spaces.Dict) -> None:
            super().__init__(space, features_dim=cfg.hidden)
            c, s, _ = space[cfg.frame_key].shape
            vdim = sum(int(np.prod(space[k].shape)) for k in vkeys)
            side = (s + 1) // 2
            self.conv = nn.Sequential(nn.Conv2d(c, 32, 3, stride=2, padding=1), nn.ReLU(), nn.Flatten())
            self.vec = nn.Sequential(nn.Linear(vdim, 64), nn.ReLU())
            self.trunk = nn.Sequential(nn.Linear(32 * side * side + 64, cfg.hidden), nn.ReLU())

        def forward(self, obs: dict) -> torch.Tensor:
            return self.trunk(torch.cat([self.conv(obs[cfg.frame_key]), self.vec(vector_input(obs, vkeys))], 1))

    venv = DummyVecEnv([lambda i=i: FireEnv(**kw) for i in range(cfg.num_envs)])
    venv.seed(0)
    model = DQN(
        "MultiInputPolicy",
        venv,
        learning_rate=cfg.lr,
        buffer_size=cfg.buffer_frames,
        learning_starts=cfg.learning_starts,
        batch_size=cfg.batch_size,
        gamma=cfg.gamma,
        train_freq=max(1, cfg.train_every // cfg.num_envs),
        gradient_steps=1,
        target_update_interval=cfg.target_update_frames,
        exploration_fraction=0.5,
        policy_kwargs={"features_extractor_class": Extractor, "net_arch": [cfg.hidden // 2]},
        device="cpu",
        seed=0,
        verbose=0,
    )
    model.learn(total_timesteps=cfg.learning_starts + 2 * cfg.num_envs)
    t0 = time.perf_counter()
    model.learn(total_timesteps=frames, reset_num_timesteps=False)
    dt = time.perf_counter() - t0
    return {"frames": frames, "seconds": round(dt, 2), "frames_per_s": round(frames / dt, 1), "num_envs": cfg.num_envs}


def bench_sb3_camera(cfg, frames: int) -> dict:
    """SB3 DQN (CNN policy on the stacked thermal frames) on the camera observations, same replay ratio."""
    from firenav.training.peers import make_sb3_model, make_sb3_vec_env

    venv = make_sb3_vec_env(cfg, cfg.num_envs, seed=0)
    model = make_sb3_model("dqn", venv, cfg, seed=0)
    model.learn(total_timesteps=cfg.learning_starts + 2 * cfg.num_envs)  # fill to learning_starts
    t0 = time.perf_counter()
    n0 = model.num_timesteps
    model.learn(total_timesteps=frames, reset_num_timesteps=False)
    dt = time.perf_counter() - t0
    return {
        "frames": int(model.num_timesteps - n0),
        "seconds": round(dt, 2),
        "frames_per_s": round((model.num_timesteps - n0) / dt, 1),
        "updates": int(model._n_updates),
        "num_envs": cfg.num_envs,
        "batch_size": cfg.batch_size,
    }


def camera_main(args) -> None:
    from firenav.agents.dqn.config import camera_config

    torch.set_num_threads(1)
    cfg = camera_config(scenario="paper", demo_frames=4_096, pretrain_updates=0, buffer_frames=20_000)
    out: dict = {"cpu_count": os.cpu_count(), "load_avg_before": os.getloadavg(), "ours": [], "sb3_dqn_cnn": []}
    for _ in range(args.repeats):  # interleaved, so both sides see the same machine load
        out["ours"].append(bench_firenav(cfg, args.camera_frames))
        out["sb3_dqn_cnn"].append(bench_sb3_camera(cfg, args.sb3_frames))
    for k in ("ours", "sb3_dqn_cnn"):
        v = [r["frames_per_s"] for r in out[k]]
        out[k + "_frames_per_s"] = {"median": float(np.median(v)), "min": min(v), "max": max(v)}
    ratios = [a["frames_per_s"] / b["frames_per_s"] for a, b in zip(out["ours"], out["sb3_dqn_cnn"], strict=True)]
    out["ratio_per_round"] = [round(r, 2) for r in ratios]
    out["ratio_median"] = round(float(np.median(ratios)), 2)
    out["load_avg_after"] = os.getloadavg()
    print(json.dumps(out, indent=2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--camera", action="store_true", help="the camera config against SB3 DQN's CNN policy")
    ap.add_argument("--camera-frames", type=int, default=6_400)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fast-frames", type=int, default=20_000)
    ap.add_argument("--paper-frames", type=int, default=400)
    ap.add_argument("--sb3-frames", type=int, default=8_000)
    ap.add_argument("--skip-paper", action="store_true")
    args = ap.parse_args()
    if args.camera:
        camera_main(args)
        return
    from firenav.agents.dqn.config import fast_config, paper_config
    from firenav.training.replay import ReplayMemory

    torch.set_num_threads(1)
    # the RL phase of the fast preset (demonstration mixing and margin loss included); a small demonstration
    # memory and no pretraining keep the set-up out of the measurement
    cfg = fast_config(scenario="paper", demo_frames=4_096, pretrain_updates=0)
    out: dict = {"cpu_count": os.cpu_count(), "load_avg_before": os.getloadavg()}
    out["fast"] = bench_firenav(cfg, args.fast_frames)
    out["sb3_same_network"] = bench_sb3(cfg, args.sb3_frames)
    out["fast_over_sb3"] = round(out["fast"]["frames_per_s"] / out["sb3_same_network"]["frames_per_s"], 2)
    pc = paper_config()
    if not args.skip_paper:
        # a small demonstration memory and no pretraining keep the set-up out of the measurement
        small = pc.replace(learning_starts=64, threads=2, demo_frames=256, pretrain_updates=0)
        out["paper"] = bench_firenav(small, args.paper_frames)
    specs = {"thermal": ((4096,), "float16"), "target_view": ((4096,), "float16")}  # both as backbone features
    mem = ReplayMemory(pc.buffer_frames, pc.num_envs, specs, "thermal", pc.frame_stack, pc.n_step, pc.gamma)
    demo = ReplayMemory(pc.demo_frames, pc.num_envs, specs, "thermal", pc.frame_stack, pc.n_step, pc.gamma)
    out["paper_replay_memory_mb"] = round(mem.nbytes() / 2**20, 1)
    out["paper_demo_memory_mb"] = round(demo.nbytes() / 2**20, 1)
    out["load_avg_after"] = os.getloadavg()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
