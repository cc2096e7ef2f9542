"""Certify (and cache) the cross-building training pool of `rl-camera:generated` ahead of training.

    PYTHONPATH=. python benchmarks/certify_generated_pool.py --buildings 100 --per-building 8 --time-limit 1500

Prints one line per building, then a JSON summary (buildings certified, episodes, seconds, seconds per episode,
episodes per coverage level). Every building's list is cached (`firenav.bench.certify.generated_pool_cache`), so
`firenav train --config rl-camera:generated` later finds them all; a run cut by --time-limit is resumed by the
same command.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import Counter


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--buildings", type=int, default=96)
    ap.add_argument("--per-building", type=int, default=8)
    ap.add_argument("--levels", type=int, default=8)
    ap.add_argument("--coverage", default="0.1,0.8", help="lo,hi")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=400)
    ap.add_argument("--time-limit", type=float, default=None, help="stop after the building that passes it (s)")
    a = ap.parse_args()
    from firenav.bench.certify import generated_training_pool

    lo, hi = (float(x) for x in a.coverage.split(","))
    t0 = time.perf_counter()
    pool = generated_training_pool(
        (lo, hi),
        buildings=a.buildings,
        episodes_per_building=a.per_building,
        levels=a.levels,
        seed=a.seed,
        max_steps=a.max_steps,
        progress=True,
        time_limit_s=a.time_limit,
    )
    dt = time.perf_counter() - t0
    names = sorted({b.name for b, _ in pool})
    per_level = Counter(round(s.coverage, 3) for _, s in pool)
    print(
        json.dumps(
            {
                "buildings": len(names),
                "episodes": len(pool),
                "seconds": round(dt, 1),
                "seconds_per_episode": round(dt / max(1, len(pool)), 3),
                "episodes_per_level": {str(k): v for k, v in sorted(per_level.items())},
                "load_average": list(os.getloadavg()),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
