"""Cost and exactness of the oracle's per-state policy (`firenav.planners.oracle_policy`) on certified episodes.

For N episodes of the certified training pool (paper building, 400 steps, protocol seed 1,000,000 + seed): the
time of the fire replay (`fire_rollout`), of the backward program and of the forward search (`oracle.solve`),
the table's memory, and how often the program disagrees with the forward search at the start: its length
(the program relaxes the heat-dose limit; see the module docstring) and its first action (another optimal path
is fine: counted apart). Prints JSON.

    PYTHONPATH=. python benchmarks/oracle_policy_cost.py --episodes 200
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import firenav
from firenav.bench.certify import training_pool
from firenav.fire.scenario import fire_rollout
from firenav.planners.graph import state_graph
from firenav.planners.oracle import solve
from firenav.planners.oracle_policy import follow, policy_table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--per-level", type=int, default=128, help="the pool's episodes per level (128: 1,003 episodes)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=400)
    args = ap.parse_args()
    pool = training_pool("paper", (0.1, 0.8), args.per_level, seed=args.seed, max_steps=args.max_steps)
    env = firenav.make_vec("firenav/Building-v0", 1, plan="paper", max_steps=args.max_steps, sensors=("vitals",))
    env.reset(seed=0)
    core = env.core
    bld = core.buildings[0]
    g = state_graph(bld)
    dose = float(core._dose_min_per_step)
    idx = np.random.default_rng(args.seed).choice(len(pool), size=min(args.episodes, len(pool)), replace=False)
    # compile once outside the timings
    spec0 = pool[int(idx[0])]
    tl0 = fire_rollout(bld.kind, bld.cell_m, spec0, core.scenario.with_coverage(spec0.coverage), args.max_steps)
    policy_table(g, spec0, tl0, args.max_steps, dose)
    solve(g, spec0, tl0, args.max_steps, dose)
    t_roll, t_prog, t_fwd = [], [], []
    length_differs, first_action_differs, follow_ok = [], 0, 0
    nbytes = 0
    for i in idx:
        spec = pool[int(i)]
        sc = core.scenario.with_coverage(spec.coverage)
        a = time.process_time()
        tl = fire_rollout(bld.kind, bld.cell_m, spec, sc, args.max_steps)
        b = time.process_time()
        tab = policy_table(g, spec, tl, args.max_steps, dose)
        c = time.process_time()
        ref = solve(g, spec, tl, args.max_steps, dose)
        d = time.process_time()
        t_roll.append(b - a)
        t_prog.append(c - b)
        t_fwd.append(d - c)
        nbytes = tab.nbytes
        v = tab.start_value()
        if v != ref.length:
            length_differs.append({"pool_index": int(i), "program": v, "forward": ref.length, "dose": tab.start_dose})
        elif ref.length and int(tab.action[0, tab.start]) != int(ref.actions[0]):
            first_action_differs += 1
        follow_ok += follow(g, tab, 0, tab.start) == (v, True)
    n = len(idx)
    out = {
        "episodes": n,
        "building": list(bld.shape),
        "states": int(g.num_states),
        "max_steps": args.max_steps,
        "cpu_ms_per_episode": {
            "fire_rollout": round(1e3 * float(np.mean(t_roll)), 1),
            "program": round(1e3 * float(np.mean(t_prog)), 1),
            "forward_search": round(1e3 * float(np.mean(t_fwd)), 1),
        },
        "table_mb": round(nbytes / 1e6, 1),
        "start_length_differs": len(length_differs),
        "start_length_differs_share": round(len(length_differs) / n, 4),
        "differs": length_differs,
        "first_action_differs_same_length": first_action_differs,
        "table_actions_win_from_start": follow_ok,
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
