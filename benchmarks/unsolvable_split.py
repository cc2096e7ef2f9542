"""Why raw-protocol episodes are unwinnable: the oracle with and without the heat dose on the same episodes.

For every raw episode the oracle (which knows the whole future fire) cannot solve, the reason is:
- `heat_dose`: solvable if heat did not count (every route that avoids the flames incapacitates);
- `target_burns_first`: the target's own cell is burning at or before the step the shortest fire-free route
  would arrive (nobody could be there in time);
- `routes_cut`: otherwise: the fire cuts every route in time.

Prints JSON (one object per coverage level, fractions of all episodes) and writes it to --out.

    .venv/bin/python benchmarks/unsolvable_split.py --episodes 100 --out results/unsolvable_split.json
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from firenav.bench import harness as H
from firenav.env.fire_env import FireEnv
from firenav.fire.kernels import BURNING
from firenav.fire.scenario import fire_rollout
from firenav.io import atomic_write_json
from firenav.planners.graph import state_graph
from firenav.planners.oracle import solve


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--coverage", default="0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8")
    ap.add_argument("--out", default="results/unsolvable_split.json")
    args = ap.parse_args()
    covs = tuple(float(c) for c in args.coverage.split(","))
    proto, b = H.resolve(H.Protocol(coverages=covs, episodes=args.episodes, kind="raw"))
    core = FireEnv(plan=b, sensors=("pose",), **proto.env_kwargs()).core
    dose = core.step_seconds / 60.0
    graph = state_graph(b)
    t0 = time.perf_counter()
    levels = []
    for ci, lvl in enumerate(H.raw_episode_specs(b, proto)):
        counts = {"solvable": 0, "heat_dose": 0, "target_burns_first": 0, "routes_cut": 0}
        for spec in lvl:
            tl = fire_rollout(b.kind, b.cell_m, spec, core.scenario.with_coverage(spec.coverage), proto.max_steps)
            if solve(graph, spec, tl, proto.max_steps, dose).solvable:
                counts["solvable"] += 1
                continue
            if solve(graph, spec, tl, proto.max_steps, 0.0).solvable:
                counts["heat_dose"] += 1
                continue
            # the fewest steps with no fire at all: the same search on a fire-free timeline
            calm = solve(graph, spec, _no_fire(tl), proto.max_steps, 0.0)
            f, r, c = spec.target
            burning = np.flatnonzero(tl.burn[:, f, r, c] == BURNING)
            first = int(burning[0]) if len(burning) else None
            if first is not None and calm.length is not None and first <= calm.length:
                counts["target_burns_first"] += 1
            else:
                counts["routes_cut"] += 1
        n = len(lvl)
        levels.append({"coverage": covs[ci], "episodes": n, **{k: v / n for k, v in counts.items()}})
    out = {
        "protocol": "raw",
        "scenario": "paper",
        "episodes_per_level": args.episodes,
        "levels": levels,
        "seconds": time.perf_counter() - t0,
        "command": f"benchmarks/unsolvable_split.py --episodes {args.episodes:d}",
    }
    atomic_write_json(args.out, out)
    print(json.dumps(out, indent=2))


def _no_fire(tl):
    from firenav.fire.scenario import FireTimeline

    return FireTimeline(np.zeros_like(tl.burn), np.full_like(tl.temp, 20.0), np.zeros_like(tl.smoke))


if __name__ == "__main__":
    main()
