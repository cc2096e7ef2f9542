"""Does double-buffered sampling pay on this machine? The env of a PPO preset stepped three ways (prints JSON):
one vector env of N envs; two vector envs of N/2 stepped at once in two threads (the numba kernels release the
GIL); the two halves one after the other. Random actions, the preset's certified training pool, `--rounds`
interleaved rounds of `--steps` vector steps each. Report `uptime` beside it.

    python benchmarks/ppo_double_buffer.py [--config rl-residual] [--num-envs 128] [--steps 100] [--rounds 2]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from concurrent.futures import ThreadPoolExecutor

import firenav  # first: it sets OMP_WAIT_POLICY before anything loads an OpenMP runtime

# isort: split

import numpy as np  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="rl-residual")
    ap.add_argument("--num-envs", type=int, default=128)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    if args.num_envs < 2 or args.num_envs % 2:
        raise SystemExit(f"error: --num-envs must be even and >= 2, got {args.num_envs}")
    from firenav.bench.certify import training_pool
    from firenav.training.config import preset
    from firenav.training.ppo import env_kwargs

    cfg = preset(args.config)
    pool = training_pool(cfg.scenario, cfg.coverage, cfg.train_pool_per_level, seed=cfg.seed, max_steps=cfg.max_steps)
    N, H = args.num_envs, args.num_envs // 2

    def make(n: int, seed: int):
        env = firenav.make_vec("firenav/Building-v0", n, autoreset_mode="SameStep", **env_kwargs(cfg, True))
        env.set_episode_pool(pool)
        env.reset(seed=[seed + i for i in range(n)])
        return env

    full, a, b = make(N, 0), make(H, 0), make(H, H)
    rng = np.random.default_rng(0)
    for env, n in ((full, N), (a, H), (b, H)):  # warm-up: first episodes' fire, caches
        for _ in range(20):
            env.step(rng.integers(0, 5, n))
    pool_exec = ThreadPoolExecutor(1)
    res: dict[str, list[float]] = {"one_env": [], "two_halves_threaded": [], "two_halves_serial": []}
    load = [os.getloadavg()[0]]
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        for _ in range(args.steps):
            full.step(rng.integers(0, 5, N))
        t1 = time.perf_counter()
        for _ in range(args.steps):
            fut = pool_exec.submit(b.step, rng.integers(0, 5, H))
            a.step(rng.integers(0, 5, H))
            fut.result()
        t2 = time.perf_counter()
        for _ in range(args.steps):
            a.step(rng.integers(0, 5, H))
            b.step(rng.integers(0, 5, H))
        t3 = time.perf_counter()
        for key, dt in zip(res, (t1 - t0, t2 - t1, t3 - t2), strict=True):
            res[key].append(args.steps * N / dt)
        load.append(os.getloadavg()[0])
    out = {
        "config": args.config,
        "num_envs": N,
        "frames_per_s": {k: [round(x) for x in v] for k, v in res.items()},
        "threaded_over_one_env": round(
            statistics.median(res["two_halves_threaded"]) / statistics.median(res["one_env"]), 2
        ),
        "load_average_1min": [round(x, 2) for x in load],
        "cpus": os.cpu_count(),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
