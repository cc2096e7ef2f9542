"""Where a native vector env step spends its time: the fire step, motion and rewards, each sensor's observe and
on_reset, autoreset (episode draws and fire warm-ups) and `info`, for a PPO preset's training env.

Prints JSON: microseconds per frame of each part and the frames/s of the wrapped run (timers add a little).
The env is the preset's training env (`firenav.training.ppo.env_kwargs`: its sensors plus the teacher's),
SAME_STEP autoreset, the certified episode pool, random actions: what `benchmarks/ppo_throughput.py --env-only`
steps. The fire step is split from motion and rewards by re-running each timed step, on a copy of the state,
with zero fire steps (`fire_steps = 0`): that difference is the fire's share of `core.step`.

    .venv/bin/python benchmarks/env_profile.py [--config rl-residual] [--seconds 8] [--num-envs 64]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import defaultdict

import firenav  # first: it sets OMP_WAIT_POLICY

# isort: split

import numpy as np  # noqa: E402


def build(config: str, num_envs: int, pool_per_level: int):
    from firenav.bench.certify import training_pool
    from firenav.training.config import preset
    from firenav.training.ppo import env_kwargs

    cfg = preset(config, bc_frames=0)
    env = firenav.make_vec("firenav/Building-v0", num_envs, autoreset_mode="SameStep", **env_kwargs(cfg, True))
    pool = training_pool(cfg.scenario, cfg.coverage, pool_per_level, seed=cfg.seed, max_steps=cfg.max_steps)
    if pool:
        env.set_episode_pool(pool)
    return env.unwrapped if hasattr(env, "unwrapped") else env


def instrument(env, split_fire: bool) -> dict[str, float]:
    """Wrap the parts of `env.step` with timers; returns the dict they add seconds to."""
    acc: dict[str, float] = defaultdict(float)

    def timed(name, fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            out = fn(*a, **k)
            acc[name] += time.perf_counter() - t0
            return out

        return wrapper

    core = env.core
    step = core.step
    names = core.state_arrays()

    def core_step(actions, active=None):
        if split_fire:  # the same step without the fire, on a copy of the state, then the real one
            tc = time.perf_counter()
            saved = {n: getattr(core, n).copy() for n in names}
            acc["_copies"] += time.perf_counter() - tc
            recs = list(core._kernel_records)
            params = list(recs[4])
            params[0] = 0
            recs[4] = tuple(params)
            from firenav.env import kernels as AK

            t0 = time.perf_counter()
            AK.step_batch(core.num_envs, actions, core._all if active is None else active, *recs)
            acc["core.step without fire (motion, contact, reward)"] += time.perf_counter() - t0
            tc = time.perf_counter()
            for n in names:
                getattr(core, n)[...] = saved[n]
            acc["_copies"] += time.perf_counter() - tc
        t0 = time.perf_counter()
        step(actions, active)
        acc["core.step (fire + motion + reward)"] += time.perf_counter() - t0

    core.step = core_step
    env._autoreset = timed("autoreset (reset_env copies)", env._autoreset)
    env._prefetch = timed("autoreset: prefetch (draws, fire warm-ups)", env._prefetch)
    env._info = timed("info dict", env._info)
    for s in env.sensors:
        s.observe = timed(f"{s.name} observe", s.observe)
        s.on_reset = timed(f"{s.name} on_reset", s.on_reset)
    return acc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="rl-residual", help="PPO preset (rl-residual, rl-camera)")
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--num-envs", type=int, default=64)
    ap.add_argument("--pool-per-level", type=int, default=32)
    ap.add_argument("--warmup-steps", type=int, default=200)
    args = ap.parse_args()
    env = build(args.config, args.num_envs, args.pool_per_level)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for _ in range(args.warmup_steps):  # compile or load kernels, first prefetches, thread choice
        env.step(rng.integers(0, 5, args.num_envs))
    result: dict = {"config": args.config, "num_envs": args.num_envs, "sensors": [s.name for s in env.sensors]}
    # plain run first (the rate without timers), then the instrumented one
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < args.seconds / 2:
        env.step(rng.integers(0, 5, args.num_envs))
        n += args.num_envs
    result["frames_per_s_plain"] = round(n / (time.perf_counter() - t0), 1)
    acc = instrument(env, split_fire=True)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < args.seconds:
        env.step(rng.integers(0, 5, args.num_envs))
        n += args.num_envs
    wall = time.perf_counter() - t0
    nofire = acc.pop("core.step without fire (motion, contact, reward)")
    copies = acc.pop("_copies", 0.0)
    total_step = acc["core.step (fire + motion + reward)"]
    parts = dict(acc)
    parts["  of which the fire step (core.step minus a step without fire)"] = total_step - nofire
    parts["  of which motion, contact, reward, nearest fire"] = nofire
    timed_sum = sum(v for k, v in acc.items() if k != "autoreset: prefetch (draws, fire warm-ups)")
    # the no-fire re-run is not part of a step: leave it (and the state copies around it) out of the wall time
    wall_step = wall - nofire - copies
    parts["rest of step (python, checks, dict building)"] = max(wall_step - timed_sum, 0.0)
    result["us_per_frame"] = {k: round(1e6 * v / n, 2) for k, v in sorted(parts.items(), key=lambda kv: -kv[1])}
    result["frames"] = n
    result["frames_per_s_instrumented"] = round(n / wall_step, 1)
    result["load_average_1min"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
