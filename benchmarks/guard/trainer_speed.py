"""Training frames/s of the `fast` preset (no demonstrations) and of the `camera` preset (demonstration mixing),
learning included, for side-by-side runs across a refactor (prints JSON; `side_by_side.py` runs it in two trees).

    PYTHONPATH=. python benchmarks/guard/trainer_speed.py --frames 6000
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path.cwd() / "benchmarks"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=6000)
    args = ap.parse_args()
    from train_throughput import bench_firenav

    from firenav.agents.dqn.config import camera_config, fast_config

    torch.set_num_threads(1)
    fast = fast_config(scenario="paper", demo_expert="", demo_frames=0, pretrain_updates=0)
    camera = camera_config(scenario="paper", demo_frames=2048, pretrain_updates=0, buffer_frames=20_000)
    print(
        json.dumps(
            {
                "fast": bench_firenav(fast, args.frames)["frames_per_s"],
                "camera": bench_firenav(camera, args.frames // 2)["frames_per_s"],
            }
        )
    )


if __name__ == "__main__":
    main()
