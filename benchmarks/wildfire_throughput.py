"""Env throughput of Wildfire-v0 side by side with the building env, in one run.

Single env, random actions, episodes reset as they end (resets included), default sensors (pose, pointgoal,
local_map); round-robin repeats, medians reported. Also the cost of one episode's fire replay (what the
oracle and one-shot planners pay per episode), and both batched cores stepping --batch envs per kernel call
(resets excluded), and both vector envs of --batch envs (autoresets included). Prints JSON.

    .venv/bin/python benchmarks/wildfire_throughput.py [--seconds 2] [--repeats 3]
        [--out results/wildfire/throughput.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def env_rate(env, seconds: float, seed: int = 0) -> dict:
    env.reset(seed=seed)
    acts = np.random.default_rng(seed).integers(0, 5, 1 << 16)
    n = resets = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(500):
            _, _, term, trunc, _ = env.step(int(acts[n & 0xFFFF]))
            n += 1
            if term or trunc:
                env.reset()
                resets += 1
    dt = time.perf_counter() - t0
    return {"steps_per_s": n / dt, "steps": n, "resets": resets}


def vector_rate(vec, seconds: float, seed: int = 0) -> float:
    """Agent steps/s of a vector env (random actions, NEXT_STEP autoresets included)."""
    vec.reset(seed=seed)
    rng = np.random.default_rng(seed)
    n = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(20):
            vec.step(rng.integers(0, 5, vec.num_envs))
            n += vec.num_envs
    return n / (time.perf_counter() - t0)


def core_rate(core, seconds: float, seed: int = 0) -> float:
    """Agent steps/s of a batched core (all envs in one kernel call); envs that end wait until all have ended,
    then all reset (resets excluded from the timing)."""
    from firenav.env import kernels as AK

    rng = np.random.default_rng(seed)
    n, busy = 0, 0.0
    while busy < seconds:
        for b in range(core.num_envs):
            core.reset_env(b, core.draw_spec(b, rng))
        active = np.ones(core.num_envs, bool)
        while active.any() and busy < seconds:
            acts = rng.integers(0, 5, core.num_envs)
            t0 = time.perf_counter()
            core.step(acts, active)
            busy += time.perf_counter() - t0
            n += int(active.sum())
            active &= core.outcome == AK.RUNNING
    return n / busy


def rollout_ms(kind, cell_m, spec, scenario, steps: int = 400, reps: int = 5) -> float:
    from firenav.fire.scenario import fire_rollout

    fire_rollout(kind, cell_m, spec, scenario, steps)
    t0 = time.perf_counter()
    for _ in range(reps):
        fire_rollout(kind, cell_m, spec, scenario, steps)
    return 1e3 * (time.perf_counter() - t0) / reps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--coverage", type=float, default=0.3)
    ap.add_argument("--batch", type=int, default=16, help="envs of the batched-core measurement")
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    from firenav.env.fire_env import FireEnv
    from firenav.wildfire.env import WildfireEnv

    envs = {
        "building (paper, 3 x 21 x 41 cells)": FireEnv(plan="paper", fire_coverage=a.coverage),
        "wildfire (generated, 48 x 64 cells)": WildfireEnv(plan="wildfire", fire_coverage=a.coverage),
    }
    for e in envs.values():
        env_rate(e, 0.3)  # compile / load kernels
    runs: dict[str, list] = {k: [] for k in envs}
    for _ in range(a.repeats):
        for k, e in envs.items():
            runs[k].append(env_rate(e, a.seconds))
    out = {
        "coverage": a.coverage,
        "seconds": a.seconds,
        "repeats": a.repeats,
        "note": "2-core machine shared with other engineers' jobs: compare the rows, not absolute numbers",
        "envs": {},
    }
    for k, e in envs.items():
        e.reset(seed=1)
        spec = e.spec_episode
        sc = e.core.scenario.with_coverage(spec.coverage)
        rates = [r["steps_per_s"] for r in runs[k]]
        out["envs"][k] = {
            "steps_per_s_median": float(np.median(rates)),
            "steps_per_s_runs": rates,
            "cells": int(np.prod(e.building.shape)),
            "fire_steps_per_agent_step": int(e.core.k_fire),
            "fire_rollout_400_steps_ms": rollout_ms(e.building.kind, e.building.cell_m, spec, sc),
        }
    b, w = (out["envs"][k]["steps_per_s_median"] for k in envs)
    out["wildfire_over_building"] = w / b
    from firenav.env.core import BatchCore
    from firenav.wildfire.env import WildfireCore

    bld, wf = envs.values()
    cores = {
        "building": BatchCore(bld.config, a.batch),
        "wildfire": WildfireCore(wf.config, a.batch, wf.terrain, wf.wf_params),
    }
    for c in cores.values():
        core_rate(c, 0.2)
    batched: dict[str, list] = {k: [] for k in cores}
    for _ in range(a.repeats):
        for k, c in cores.items():
            batched[k].append(core_rate(c, a.seconds))
    out["batched_core"] = {
        "envs": a.batch,
        **{k: {"steps_per_s_median": float(np.median(v)), "runs": v} for k, v in batched.items()},
    }
    import gymnasium as gym

    import firenav

    vecs = {
        "building": firenav.make_vec("firenav/PaperBuilding-v0", a.batch, fire_coverage=a.coverage),
        "wildfire": gym.make_vec(
            "firenav/Wildfire-v0", a.batch, vectorization_mode="vector_entry_point", fire_coverage=a.coverage
        ),
    }
    for v in vecs.values():
        vector_rate(v, 0.2)
    vr: dict[str, list] = {k: [] for k in vecs}
    for _ in range(a.repeats):
        for k, v in vecs.items():
            vr[k].append(vector_rate(v, a.seconds))
    out["vector_env"] = {
        "envs": a.batch,
        **{k: {"steps_per_s_median": float(np.median(v)), "runs": v} for k, v in vr.items()},
    }
    out["vector_env"]["wildfire_over_building"] = (
        out["vector_env"]["wildfire"]["steps_per_s_median"] / out["vector_env"]["building"]["steps_per_s_median"]
    )
    out["batched_core"]["wildfire_over_building"] = (
        out["batched_core"]["wildfire"]["steps_per_s_median"] / out["batched_core"]["building"]["steps_per_s_median"]
    )
    text = json.dumps(out, indent=1)
    print(text)
    if a.out:
        from firenav.io import atomic_write_text

        atomic_write_text(a.out, text + "\n")


if __name__ == "__main__":
    main()
