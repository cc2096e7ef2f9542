"""Camera throughput: microseconds per frame of each camera sensor at 64 x 64 and 224 x 224, and vector-env
steps/s with thermal + pointgoal (64 envs), printed as JSON.

    .venv/bin/python benchmarks/camera_throughput.py [--envs 64] [--steps 200] [--threads N] [--quick]

Frames are rendered batched over `--envs` envs of the paper building with a developed fire (coverage 0.5,
30 random steps in), the way the vector env renders them; us/frame = wall time of one batched `observe`
divided by the batch size, best of `--repeats` timed runs (the machine is shared: the best run is the
least disturbed). `cpu_us_per_frame` is process CPU time per frame (all threads). Steps/s are env steps
(num_envs per vector step) with random actions and autoreset, with and without the thermal camera, so the
camera's share of a step is visible on its own.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import time

import numba
import numpy as np

import firenav

SENSORS = ("thermal", "rgb", "depth", "semantic", "target_view")


def _frames(res: int, envs: int, repeats: int, budget_px: float) -> dict[str, dict[str, float]]:
    env = firenav.make_vec("firenav/PaperBuilding-v0", envs, sensors=SENSORS, camera_resolution=res, fire_coverage=0.5)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(30):
        env.step(rng.integers(0, 5, envs))
    out: dict[str, dict[str, float]] = {}
    core = env.unwrapped.core if hasattr(env, "unwrapped") else env.core
    for s in env.sensors:
        n = max(2, int(budget_px / (res * res * envs)))
        if s.name == "target_view":
            ids = np.arange(envs)
            call = functools.partial(s.on_reset, core, ids)  # its cost is the render at reset
        else:
            call = functools.partial(s.observe, core)
        call()
        best_wall, best_cpu = np.inf, np.inf
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            for _ in range(n):
                call()
            best_wall = min(best_wall, (time.perf_counter() - t0) / (n * envs))
            best_cpu = min(best_cpu, (time.process_time() - c0) / (n * envs))
        out[s.name] = {"us_per_frame": round(best_wall * 1e6, 2), "cpu_us_per_frame": round(best_cpu * 1e6, 2)}
    return out


def _single_env(res: int, repeats: int) -> float:
    from firenav.env import FireEnv

    env = FireEnv(plan="paper", sensors=("thermal",), camera_resolution=res, fire_coverage=0.5)
    env.reset(seed=0)
    for a in (3, 0, 0, 2, 0):
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            break
    s = env.sensors[0]
    s.observe(env.core)
    n = max(5, int(2e6 / (res * res)))
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            s.observe(env.core)
        best = min(best, (time.perf_counter() - t0) / n)
    return round(best * 1e6, 2)


def _steps_per_s(sensors: tuple[str, ...], envs: int, steps: int, repeats: int) -> float:
    env = firenav.make_vec("firenav/PaperBuilding-v0", envs, sensors=sensors, camera_resolution=64, fire_coverage=0.5)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.integers(0, 5, (steps, envs))
    for a in acts[:10]:
        env.step(a)
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a in acts:
            env.step(a)
        best = max(best, steps * envs / (time.perf_counter() - t0))
    return round(best, 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--envs", type=int, default=64, help="batch size (default 64)")
    ap.add_argument("--steps", type=int, default=200, help="vector steps per steps/s run (default 200)")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs; the best is reported (default 5)")
    ap.add_argument(
        "--threads",
        default=None,
        help="comma-separated numba thread counts to run, e.g. 1,2 (default: 1 and numba's default)",
    )
    ap.add_argument("--quick", action="store_true", help="fewer frames and steps (a smoke test)")
    args = ap.parse_args()
    if args.envs < 1 or args.steps < 1 or args.repeats < 1:
        ap.error("--envs, --steps and --repeats must be >= 1")
    max_threads = numba.config.NUMBA_NUM_THREADS
    try:
        threads = [int(t) for t in args.threads.split(",")] if args.threads else sorted({1, max_threads})
    except ValueError:
        ap.error(f"--threads must be comma-separated ints, got {args.threads!r}")
    if any(not 1 <= t <= max_threads for t in threads):
        ap.error(f"--threads must be in 1..{max_threads}, got {args.threads!r}")
    budget = 2e6 if args.quick else 2e7
    steps = max(10, args.steps // 10) if args.quick else args.steps
    repeats = 2 if args.quick else args.repeats
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    result: dict[str, object] = {
        "machine": {
            "cpu_count": os.cpu_count(),
            "python": platform.python_version(),
            "loadavg_at_start": [round(x, 2) for x in load] if load else None,
        },
        "envs": args.envs,
        "goals": {"thermal_64_us": 20, "thermal_224_us": 150, "vec_thermal_steps_per_s": 50000},
    }
    for t in threads:
        numba.set_num_threads(t)
        r: dict[str, object] = {}
        for res in (64, 224):
            r[f"frames_{res}x{res}"] = _frames(res, args.envs, repeats, budget)
            r[f"thermal_single_env_{res}x{res}_us"] = _single_env(res, repeats)
        with_cam = _steps_per_s(("thermal", "pointgoal"), args.envs, steps, repeats)
        without = _steps_per_s(("pointgoal",), args.envs, steps, repeats)
        r["vec_steps_per_s"] = {
            "thermal+pointgoal": with_cam,
            "pointgoal_only": without,
            "camera_us_per_env_step": round(1e6 / with_cam - 1e6 / without, 2),
        }
        result[f"threads_{t}"] = r
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    result["machine"]["loadavg_at_end"] = [round(x, 2) for x in load] if load else None  # type: ignore[index]
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
