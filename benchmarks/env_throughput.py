"""Env throughput: steps/s of one env and of the native 64-env vector env on the paper building.

Prints JSON. Random actions, coverage 0.5 (episodes reset as they end, resets included in the timing).
MiniGrid-Dynamic-Obstacles-16x16 is stepped the same way in the same run as a reference ratio.

    .venv/bin/python benchmarks/env_throughput.py [--seconds 3]
"""

from __future__ import annotations

import argparse
import json
import resource
import time

import gymnasium as gym
import numpy as np


def single_env_rate(env, seconds: float, seed: int = 0) -> float:
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    acts = rng.integers(0, env.action_space.n, 1 << 16)
    n = 0
    t0 = time.perf_counter()
    while True:
        for _ in range(1000):
            _, _, term, trunc, _ = env.step(int(acts[n & 0xFFFF]))
            n += 1
            if term or trunc:
                env.reset()
        if time.perf_counter() - t0 >= seconds:
            return n / (time.perf_counter() - t0)


def vector_rate(vec, seconds: float, seed: int = 0) -> float:
    vec.reset(seed=seed)
    rng = np.random.default_rng(seed)
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(20):
            vec.step(rng.integers(0, 5, vec.num_envs))
            n += vec.num_envs
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="measuring time per case")
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--coverage", type=float, default=0.5)
    args = ap.parse_args()

    import firenav

    warm = gym.make("firenav/PaperBuilding-v0", fire_coverage=args.coverage)
    single_env_rate(warm.unwrapped, 0.5)  # compile / load numba caches outside the timing
    # same batch size as the timed run, so its threaded kernel is compiled / loaded outside the timing
    v = firenav.make_vec("firenav/PaperBuilding-v0", args.num_envs, fire_coverage=args.coverage)
    vector_rate(v, 0.3)

    out: dict[str, object] = {"coverage": args.coverage, "building": "paper (3 x 21 x 41)"}
    env = gym.make("firenav/PaperBuilding-v0", fire_coverage=args.coverage)
    out["single_env_steps_per_s"] = round(single_env_rate(env.unwrapped, args.seconds))
    out["single_env_gym_make_wrapped_steps_per_s"] = round(single_env_rate(env, args.seconds))
    vec = firenav.make_vec("firenav/PaperBuilding-v0", args.num_envs, fire_coverage=args.coverage)
    out[f"vector_{args.num_envs}_envs_steps_per_s"] = round(vector_rate(vec, args.seconds))
    try:
        import minigrid  # noqa: F401

        mg = gym.make("MiniGrid-Dynamic-Obstacles-16x16-v0")
        single_env_rate(mg, 0.3)
        mg_rate = single_env_rate(mg, args.seconds)
        out["minigrid_dynamic_obstacles_16x16_steps_per_s"] = round(mg_rate)
        out["ratio_single_vs_minigrid"] = round(out["single_env_steps_per_s"] / mg_rate, 2)
        out[f"ratio_vector_{args.num_envs}_vs_minigrid"] = round(out[f"vector_{args.num_envs}_envs_steps_per_s"] / mg_rate, 2)
    except ImportError:
        out["minigrid_dynamic_obstacles_16x16_steps_per_s"] = None
    out["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
