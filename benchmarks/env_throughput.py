"""Env throughput: steps/s of one env and of the native 64-env vector env on the paper building.

Prints JSON. Random actions, coverage 0.5 (episodes reset as they end, resets included in the timing).
MiniGrid-Dynamic-Obstacles-16x16 is stepped the same way in the same run as a reference ratio.

    .venv/bin/python benchmarks/env_throughput.py [--seconds 3] [--repeats 3] [--sensors pose,pointgoal]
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
    ap.add_argument("--seconds", type=float, default=3.0, help="measuring time per case and repeat")
    ap.add_argument("--repeats", type=int, default=3, help="round-robin repeats of every case (medians reported)")
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--coverage", type=float, default=0.5)
    ap.add_argument("--sensors", default=None, help="comma-separated sensors of every firenav env (default: the env's)")
    args = ap.parse_args()

    import firenav

    kw = {"fire_coverage": args.coverage}
    if args.sensors:
        kw["sensors"] = tuple(x.strip() for x in args.sensors.split(",") if x.strip())
    warm = gym.make("firenav/PaperBuilding-v0", **kw)
    single_env_rate(warm.unwrapped, 0.5)  # compile / load numba caches outside the timing
    # same batch size as the timed run, so its threaded kernel is compiled / loaded outside the timing
    v = firenav.make_vec("firenav/PaperBuilding-v0", args.num_envs, **kw)
    vector_rate(v, 0.3)

    out: dict[str, object] = {
        "coverage": args.coverage,
        "building": "paper (3 x 21 x 41)",
        "repeats": args.repeats,
        "sensors": list(kw.get("sensors", ("pose", "pointgoal", "local_map"))),
    }
    env = gym.make("firenav/PaperBuilding-v0", **kw)
    vec = firenav.make_vec("firenav/PaperBuilding-v0", args.num_envs, **kw)
    cases: dict[str, tuple] = {
        "single_env": (single_env_rate, env.unwrapped),
        "single_env_gym_make_wrapped": (single_env_rate, env),
        f"vector_{args.num_envs}_envs": (vector_rate, vec),
    }
    try:
        import minigrid  # noqa: F401

        mg = gym.make("MiniGrid-Dynamic-Obstacles-16x16-v0")
        single_env_rate(mg, 0.3)
        cases["minigrid_dynamic_obstacles_16x16"] = (single_env_rate, mg)
    except ImportError:
        out["minigrid_dynamic_obstacles_16x16_steps_per_s"] = None
    # round-robin repeats: this machine's speed drifts (shared cores), so every case sees the same drift and
    # the medians and ratios compare like with like
    rates: dict[str, list[float]] = {k: [] for k in cases}
    for r in range(args.repeats):
        for name, (fn, obj) in cases.items():
            rates[name].append(fn(obj, args.seconds, seed=r))
    for name, xs in rates.items():
        out[f"{name}_steps_per_s"] = round(float(np.median(xs)))
        out[f"{name}_steps_per_s_runs"] = [round(x) for x in xs]
    if "minigrid_dynamic_obstacles_16x16" in rates:
        mg_rate = float(np.median(rates["minigrid_dynamic_obstacles_16x16"]))
        out["ratio_single_vs_minigrid"] = round(out["single_env_steps_per_s"] / mg_rate, 2)
        out[f"ratio_vector_{args.num_envs}_vs_minigrid"] = round(
            out[f"vector_{args.num_envs}_envs_steps_per_s"] / mg_rate, 2
        )
    out["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
