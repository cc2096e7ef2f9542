"""The env alone (random actions) and the PPO trainer (no evaluation) of a PPO preset, frames/s and the trainer's
split (`PPOTrainer.timing`, µs per frame), for side-by-side runs across a change (`side_by_side.py` runs it in two
trees, interleaved). The same measurements as `benchmarks/ppo_throughput.py` without its SB3 peer.

    PYTHONPATH=. python benchmarks/guard/ppo_speed.py --config rl-residual --frames 16384
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path.cwd() / "benchmarks"))

from ppo_throughput import bench_env, bench_ours, make_cfg, pool_for  # noqa: E402  (imports firenav first)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="rl-residual", help="PPO preset (rl-residual, rl-camera)")
    ap.add_argument("--frames", type=int, default=16384, help="trainer frames measured (0: the env alone only)")
    ap.add_argument("--pool-per-level", type=int, default=32)
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    cfg = make_cfg(args.config, args.frames).replace(threads=1)
    pool = pool_for(cfg, args.pool_per_level)
    out: dict = {"config": args.config, "load_average_1min_before": os.getloadavg()[0]}
    out["env_only_frames_per_s"] = bench_env(cfg, pool, seconds=5.0)
    if args.frames > 0:
        split: dict[str, float] = {}
        out["trainer_frames_per_s"] = bench_ours(cfg, pool, args.frames, split)
        out["trainer_us_per_frame"] = split
    out["load_average_1min_after"] = os.getloadavg()[0]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
