"""PPO training throughput: firenav's PPO learner (firenav/training/ppo.py) against Stable-Baselines3's PPO with
the same network, observations, envs, rollout length, epochs and minibatch, on the same native vector env.
Prints JSON: frames/s of each (env, sensors, acting, updates; no evaluation), in `--repeats` interleaved rounds
(ours, SB3, ours, SB3, ...), medians and [min, max], and the ratio of the medians. Report `uptime` beside it.

    .venv/bin/python benchmarks/ppo_throughput.py [--config rl-residual] [--frames 16384] [--repeats 3] [--double]

Both learn from the same certified-pool episodes (`--pool-per-level`, default 32: the presets' cached pool; a
pool episode's developed fire is cached in both). SB3's policy is our network with our residual prior
(firenav/training/peers_rl.py). SB3 reads seen_fire as float32 and thermal as a float tensor (its rollout buffer
stores float32); ours keeps uint8 thermal and int8 seen_fire. Each learner's time split (µs per frame) is printed:
ours from `PPOTrainer.timing`, SB3's from timers around its collect_rollouts, train and the VecEnv's step_wait.
`--env-only` adds the env alone
under random actions (the ceiling of any learner on this machine). `--double` adds ours with
`double_buffer=True` (two half vector envs, each stepped in a worker thread while the network acts on the other)
to each round (ours, ours double-buffered, SB3, ...) and reports its ratios to ours and to SB3, and the trainer's
time split (`PPOTrainer.timing` over the measured frames; under double buffering "env" is the time spent
waiting for a step).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from typing import Any

import firenav  # first: it sets OMP_WAIT_POLICY before torch loads the OpenMP runtime

# isort: split

import numpy as np  # noqa: E402
import torch  # noqa: E402


def make_cfg(name: str, frames: int):
    from firenav.training.config import preset

    return preset(name, bc_frames=0, total_frames=10**9, eval_every=10**12, save_every=10**12, log_every=10**12)


def pool_for(cfg, per_level: int):
    from firenav.bench.certify import training_pool

    return training_pool(cfg.scenario, cfg.coverage, per_level, seed=cfg.seed, max_steps=cfg.max_steps)


def bench_ours(cfg, pool, frames: int, split: dict[str, float] | None = None) -> float:
    from firenav.training.ppo import PPOTrainer

    with tempfile.TemporaryDirectory() as d:
        tr = PPOTrainer(cfg, d, episode_pool=pool, quiet=True)
        tr._start_eval = False  # no evaluation in these figures (the residual start's would run first)
        tr.run(stop_at=cfg.batch * 2, snapshot=False)  # warm-up: compile, first prefetch
        f0, t0 = tr.c["frames"], time.perf_counter()
        before = dict(tr.timing)
        tr.run(stop_at=f0 + frames, snapshot=False)
        fps = (tr.c["frames"] - f0) / (time.perf_counter() - t0)
        if split is not None:  # µs per frame of each part over the measured frames, summed over repeats
            for k, v in tr.timing.items():
                split[k] = split.get(k, 0.0) + (v - before[k]) * 1e6 / (tr.c["frames"] - f0)
        return fps


def make_sb3(cfg, pool):
    """SB3 PPO over an SB3 VecEnv wrapping one native vector env built as our trainer builds its own, with our
    network as its policy (firenav/training/peers_rl.py: our trunk as the features extractor, net_arch [], our
    residual prior on the logits; tests/test_peers_rl.py checks that our weights give our logits in it)."""
    from firenav.training import peers_rl

    return peers_rl.make_model("ppo", peers_rl.make_vec_env(cfg, pool), cfg)


def _timed(obj: Any, name: str, acc: dict[str, float], key: str) -> None:
    """Wrap obj.name so that its seconds add up in acc[key] (SB3 calls these through self.)."""
    fn = getattr(obj, name)

    def wrapper(*a: Any, **kw: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return fn(*a, **kw)
        finally:
            acc[key] += time.perf_counter() - t0

    setattr(obj, name, wrapper)


def bench_sb3(cfg, pool, frames: int, split: dict[str, float] | None = None) -> float:
    model = make_sb3(cfg, pool)
    model.learn(total_timesteps=cfg.batch * 2)  # warm-up
    t = {"collect": 0.0, "env": 0.0, "learn": 0.0}
    _timed(model, "collect_rollouts", t, "collect")  # acting, buffer, env steps, GAE
    _timed(model, "train", t, "learn")  # epochs of minibatch updates
    _timed(model.env, "step_wait", t, "env")
    t0 = time.perf_counter()
    model.learn(total_timesteps=frames, reset_num_timesteps=False)
    dt = time.perf_counter() - t0
    n = model.num_timesteps - cfg.batch * 2
    if split is not None:  # µs per frame, summed over repeats; "act+store" is collection less the env's steps
        parts = {"act+store": t["collect"] - t["env"], "env": t["env"], "learn": t["learn"]}
        parts["other"] = dt - t["collect"] - t["learn"]
        for k, v in parts.items():
            split[k] = split.get(k, 0.0) + v * 1e6 / n
    return n / dt


def bench_env(cfg, pool, seconds: float = 5.0) -> float:
    from firenav.training.ppo import env_kwargs

    env = firenav.make_vec("firenav/Building-v0", cfg.num_envs, autoreset_mode="SameStep", **env_kwargs(cfg, True))
    if pool:
        env.set_episode_pool(pool)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(cfg.num_steps):
        env.step(rng.integers(0, 5, cfg.num_envs))
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(rng.integers(0, 5, cfg.num_envs))
        n += cfg.num_envs
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="rl-residual", help="PPO preset (rl-residual, rl-camera)")
    ap.add_argument("--frames", type=int, default=16384, help="measured frames per learner and repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--pool-per-level", type=int, default=32)
    ap.add_argument("--threads", type=int, default=1, help="torch threads of both learners")
    ap.add_argument("--num-envs", type=int, default=None, help="envs (default: the preset's)")
    ap.add_argument("--num-steps", type=int, default=None, help="rollout steps (default: the preset's)")
    ap.add_argument("--minibatch", type=int, default=None, help="minibatch size (default: the preset's)")
    ap.add_argument("--network", default=None, help="ppo-small | ppo-mlp (default: the preset's)")
    ap.add_argument("--env-only", action="store_true", help="also measure the env alone (random actions)")
    ap.add_argument("--double", action="store_true", help="also measure ours with double_buffer=True")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg = make_cfg(args.config, args.frames).replace(threads=args.threads)
    for field, val in (
        ("num_envs", args.num_envs),
        ("num_steps", args.num_steps),
        ("minibatch_size", args.minibatch),
        ("network", args.network),
    ):
        if val is not None:
            cfg = cfg.replace(**{field: val})
    pool = pool_for(cfg, args.pool_per_level)
    ours, double, sb3, env = [], [], [], []
    split: dict[str, float] = {}
    split_sb3: dict[str, float] = {}
    split_double: dict[str, float] = {}
    load = [os.getloadavg()[0]]
    for _ in range(args.repeats):
        ours.append(bench_ours(cfg, pool, args.frames, split))
        if args.double:
            double.append(bench_ours(cfg.replace(double_buffer=True), pool, args.frames, split_double))
        sb3.append(bench_sb3(cfg, pool, args.frames, split_sb3))
        if args.env_only:
            env.append(bench_env(cfg, pool))
        load.append(os.getloadavg()[0])

    def summ(xs: list[float]) -> dict[str, Any]:
        return {"median": round(statistics.median(xs), 1), "min": round(min(xs), 1), "max": round(max(xs), 1)}

    out = {
        "config": args.config,
        "sensors": list(cfg.sensors),
        "network": cfg.network,
        "num_envs": cfg.num_envs,
        "num_steps": cfg.num_steps,
        "update_epochs": cfg.update_epochs,
        "minibatch_size": cfg.minibatch_size,
        "frames_per_repeat": args.frames,
        "repeats": args.repeats,
        "torch_threads": args.threads,
        "ours_frames_per_s": summ(ours),
        "sb3_frames_per_s": summ(sb3),
        "ratio_of_medians": round(statistics.median(ours) / statistics.median(sb3), 2),
        "ratio_range": [round(min(ours) / max(sb3), 2), round(max(ours) / min(sb3), 2)],
        "load_average_1min": [round(x, 2) for x in load],
        "cpus": os.cpu_count(),
    }
    out["ours_us_per_frame"] = {k: round(v / args.repeats, 1) for k, v in split.items()}
    out["sb3_us_per_frame"] = {k: round(v / args.repeats, 1) for k, v in split_sb3.items()}
    out["ratio_per_round"] = [round(o / b, 2) for o, b in zip(ours, sb3, strict=True)]
    if double:
        med = statistics.median(double)
        out["ours_double_frames_per_s"] = summ(double)
        out["double_over_ours"] = round(med / statistics.median(ours), 2)
        out["double_over_sb3"] = round(med / statistics.median(sb3), 2)
        out["double_over_ours_per_round"] = [round(d / o, 2) for d, o in zip(double, ours, strict=True)]
        out["ours_double_us_per_frame"] = {k: round(v / args.repeats, 1) for k, v in split_double.items()}
    if env:
        out["env_only_frames_per_s"] = summ(env)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
