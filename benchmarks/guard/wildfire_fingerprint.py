"""sha256 of what Wildfire-v0 emits under random actions with every shaping term on, for bit-identity checks
across a refactor of its step kernel (motion and reward rules). Run it from each worktree's root with
PYTHONPATH set to that root:

    PYTHONPATH=. python benchmarks/guard/wildfire_fingerprint.py
"""

from __future__ import annotations

import hashlib
import json

import numpy as np

from firenav.wildfire.env import WildfireVectorEnv

SHAPING = {"step_cost": 0.01, "bump_cost": 0.02, "progress_coef": 0.1, "near_fire_coef": 0.05, "heat_dose_coef": 3.0}


def main() -> None:
    out = {}
    for plan, n in (("wildfire:0", 6), ("wildfire:3", 2), ("wildfire:1", 9)):  # 9: the threaded kernel
        h = hashlib.sha256()
        env = WildfireVectorEnv(
            n,
            plan=plan,
            max_steps=60,
            fire_coverage=(0.2, 0.7),
            sensors=("pose", "pointgoal", "local_map", "fire_waypoint"),
            **SHAPING,
        )
        obs, _ = env.reset(seed=7)
        rng = np.random.default_rng(0)
        for _ in range(400):
            obs, r, term, trunc, info = env.step(rng.integers(0, 5, n))
            for k in sorted(obs):
                h.update(np.ascontiguousarray(obs[k]).tobytes())
            h.update(np.asarray(r, np.float64).tobytes())
            h.update(term.tobytes() + trunc.tobytes())
            h.update(json.dumps([str(x) for x in info["outcome"]]).encode())
        h.update(env.core.stats.tobytes())
        out[plan] = h.hexdigest()
    print(json.dumps(out, indent=2, sort_keys=True))


if __name__ == "__main__":
    main()
