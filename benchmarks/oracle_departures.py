"""Where the oracle teacher departs from the seen_waypoint route, with and without flare-ups.

Plays the route rule (`seen_waypoint`, D* Lite's rule, rl-residual's start; 32 x 32 camera) on N episodes of
the certified training pool, once as certified (the scenario's flare-ups on) and once with `flareups=0` (same
starts, targets and fire seeds), and at every step asks the oracle teacher (`OracleTeacher`, slack -1: keep the
route wherever it still wins) for its label. Reports the route's success, and the oracle's labels per episode:
departures (the route's action loses, another wins) and lost states. Prints JSON.

    PYTHONPATH=. python benchmarks/oracle_departures.py --episodes 200
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

import firenav
from firenav.agents.expert import IDLE, expert_actions
from firenav.bench.certify import training_pool
from firenav.training.oracle_teacher import OracleTeacher


def play(specs: list, flareups: int | None, horizon: int) -> dict:
    kw = {"flareups": flareups} if flareups is not None else {}
    n = len(specs)
    env = firenav.make_vec(
        "firenav/Building-v0", n, plan="paper", max_steps=400, sensors=("seen_waypoint",), camera_resolution=32, **kw
    )
    opts = [
        dict(start=s.start, target=s.target, heading=s.heading, fire_seed=s.seed, coverage=s.coverage) for s in specs
    ]
    obs, _ = env.reset(seed=0, options=opts)
    oracle = OracleTeacher(env, slack=-1, horizon=horizon)
    oracle.reset()
    live = np.ones(n, bool)
    won = np.zeros(n, bool)
    flags = np.zeros((n, 3), np.int64)
    first_departure = []
    steps = np.zeros(n, np.int64)
    while live.any():
        route = expert_actions(obs["seen_waypoint"], IDLE)
        _, f = oracle.labels(route)
        for k in range(3):
            flags[live & (f == k), k] += 1
        for b in np.flatnonzero(live & (f == 1) & (flags[:, 1] == 1)):
            first_departure.append(int(steps[b]))
        obs, _, term, trunc, info = env.step(route)
        steps[live] += 1
        ended = live & (term | trunc)
        won[ended] = info["outcome"][ended] == "success"
        live &= ~ended
    dep = flags[:, 1]
    return {
        "flareups": "as certified" if flareups is None else flareups,
        "episodes": n,
        "route_success": round(float(won.mean()), 4),
        "departure_labels_per_episode": round(float(dep.mean()), 3),
        "episodes_with_a_departure": int((dep > 0).sum()),
        "route_lost_episodes_with_a_departure": int(((dep > 0) & ~won).sum()),
        "lost_label_share": round(float(flags[:, 2].sum() / flags.sum()), 4),
        "departure_label_share": round(float(dep.sum() / flags.sum()), 4),
        "first_departure_step_median": float(np.median(first_departure)) if first_departure else None,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--horizon", type=int, default=200)
    args = ap.parse_args()
    pool = training_pool("paper", (0.1, 0.8), 128, seed=0, max_steps=400)
    idx = np.random.default_rng(0).choice(len(pool), size=min(args.episodes, len(pool)), replace=False)
    specs = [pool[int(i)] for i in idx]
    out = {
        "runs": [play(specs, None, args.horizon), play(specs, 0, args.horizon)],
        "horizon": args.horizon,
        "load_average": [round(x, 2) for x in os.getloadavg()],
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
