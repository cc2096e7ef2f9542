"""Time the certification of a PPO / DQN training pool (prints JSON): `training_pool` on the paper building,
coverage 0.1-0.8 in 8 levels, PER_LEVEL slots each, protocol seed 1,000,000 + SEED (pick an unused SEED: a
cached pool is a hit and times nothing), 2 worker processes.

    python benchmarks/training_pool_timing.py 4 8
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    from firenav.bench.certify import training_pool

    per_level = int(sys.argv[1]) if len(sys.argv) > 1 else 4
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    t0 = time.perf_counter()
    pool = training_pool("paper", (0.1, 0.8), per_level, seed=seed, max_steps=400, workers=2)
    dt = time.perf_counter() - t0
    print(
        json.dumps(
            {
                "per_level": per_level,
                "seed": seed,
                "episodes": len(pool),
                "seconds": round(dt, 1),
                "seconds_per_episode": round(dt / max(len(pool), 1), 4),
            }
        )
    )


if __name__ == "__main__":  # worker processes are spawned: the guard keeps them from re-running main
    main()
