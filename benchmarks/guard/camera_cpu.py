"""CPU time (the thread's, not wall-clock: a busy machine's preemption drops out) per frame of a PPO preset's
thermal camera, `ThermalSensor.observe` and the same columns rendered `semantic` (the column geometry and a
trivial shader), over 64 envs after 300 random steps; and a digest of the frames. For side-by-side runs.

    PYTHONPATH=. python benchmarks/guard/camera_cpu.py --config rl-residual
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path.cwd() / "benchmarks"))

from env_profile import build  # noqa: E402  (imports firenav first)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="rl-residual")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    from firenav.sensors import raycast as RC

    env = build(args.config, 64, 32)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for _ in range(300):
        env.step(rng.integers(0, 5, 64))
    core = env.core
    th = next(s for s in env.sensors if s.name == "thermal")
    cam = th.camera
    sem = np.zeros((core.num_envs, cam.height, cam.width), np.uint8)
    fns = {
        "thermal_observe": lambda: th.observe(core),
        "semantic": lambda: th._render_view(core, RC.MODE_SEMANTIC, th._all(core), out_u8=sem),
    }
    res: dict[str, list[float]] = {}
    for _ in range(args.rounds):
        for name, fn in fns.items():
            fn()
            t0, n = time.thread_time(), 0
            while time.thread_time() - t0 < 0.4:
                fn()
                n += 1
            res.setdefault(name, []).append(1e6 * (time.thread_time() - t0) / n / core.num_envs)
    out = {f"{k}_cpu_us_per_frame": round(statistics.median(v), 2) for k, v in res.items()}
    out["frames_sha256_prefix"] = int(hashlib.sha256(th.observe(core).tobytes()).hexdigest()[:12], 16)
    out["load_average_1min"] = os.getloadavg()[0]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
