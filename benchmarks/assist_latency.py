"""Decision latency of the navigation assistant on the paper building (goal: p99 <= 10 ms per decision, 50 ms
with belief-replan).

One decision = `Assistant.update(observation_dict)`: validating the observation (pydantic), updating the fire
belief, repairing the route (D* Lite by default), the lifeline, hazards and the cue. Measured inside the
evaluation's episodes (the simulated firefighter following the cues, `firenav.assist.evaluate.run_episode`),
after one warm-up episode (numba compilation), for the 'observed' (the person's camera) and 'full'
(incident-command feed of the whole fire) knowledge tiers. Wall-clock percentiles, and the decision's CPU
time (`time.thread_time`: what the wall time would be on a core of its own; the shared machine's load
average is recorded beside them). Prints JSON; --out also writes it.

    .venv/bin/python benchmarks/assist_latency.py --episodes 6 --coverage 0.1,0.3 \
        --policy dstar-lite,forecast-replan,belief-replan --out results/assist/latency.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

# run from a checkout: its firenav wins over an installed one
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _goal(policy: str) -> float:
    """Issue 25's p99 goal per decision: 50 ms for belief-replan (K hypotheses), 10 ms for the others."""
    return 50.0 if policy.startswith("belief-replan") else 10.0


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plan", default="paper")
    ap.add_argument("--episodes", type=int, default=6, help="episodes per coverage level (certified ones are run)")
    ap.add_argument("--coverage", default="0.1,0.3")
    ap.add_argument("--policy", default="dstar-lite", help="comma-separated: each measured in this same run")
    ap.add_argument("--person", default="expert", help="the person model the cues are given to")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)

    from firenav.assist.evaluate import EvalConfig, certified_specs, load_plan, run_episode, write_json_atomic
    from firenav.env.fire_env import FireEnv

    covs = tuple(float(x) for x in args.coverage.split(","))
    policies = [p for p in args.policy.split(",") if p]
    cfg = EvalConfig(plans=(args.plan,), coverages=covs, episodes=args.episodes, person=args.person)
    building = load_plan(args.plan)
    env = FireEnv(plan=building, sensors=("pose",), max_steps=cfg.max_steps, fire_coverage=0.0)
    specs = certified_specs(args.plan, building, covs, args.episodes, 0, cfg.max_steps)
    if not specs:
        raise SystemExit("no certified episodes: raise --episodes")
    from dataclasses import replace

    t0 = time.perf_counter()
    for pol in policies:  # warm-up: numba compilation
        run_episode(building, env, specs[0][1], "assisted-observed", replace(cfg, policy=pol))
        run_episode(building, env, specs[0][1], "assisted-full", replace(cfg, policy=pol))
    out: dict = {
        "plan": building.name,
        "policy": args.policy,
        "person": args.person,
        "episodes": len(specs),
        "coverages": list(covs),
        "machine": f"{platform.machine()} {os.cpu_count()} cpus (shared; timings indicative)",
        "warmup_s": round(time.perf_counter() - t0, 2),
        "goal_p99_ms": "10 (belief-replan: 50)",
    }
    # the policies interleaved episode by episode, so each sees the same machine load
    acc = {(p, c): ([], [], []) for p in policies for c in ("assisted-observed", "assisted-full")}
    for cond in ("assisted-observed", "assisted-full"):
        for _, spec, _ in specs:
            for pol in policies:
                rec = run_episode(building, env, spec, cond, replace(cfg, policy=pol))
                lat, cpu, first = acc[(pol, cond)]
                lat += rec["_lat"]
                cpu += rec["_cpu"]
                first.append(rec["_lat"][0])
    for (pol, cond), (lat, cpu, first) in acc.items():
        a = np.asarray(lat)
        c = np.asarray(cpu)
        key = cond.split("-", 1)[1] if len(policies) == 1 else f"{pol}:{cond.split('-', 1)[1]}"
        out[key] = {
            "decisions": int(a.size),
            "mean_ms": round(float(a.mean()), 3),
            "p50_ms": round(float(np.percentile(a, 50)), 3),
            "p90_ms": round(float(np.percentile(a, 90)), 3),
            "p99_ms": round(float(np.percentile(a, 99)), 3),
            "max_ms": round(float(a.max()), 3),
            "first_decision_p50_ms": round(float(np.median(first)), 3),
            "cpu_p50_ms": round(float(np.percentile(c, 50)), 3),
            "cpu_p99_ms": round(float(np.percentile(c, 99)), 3),
            "goal_p99_ms": _goal(pol),
            "goal_met": bool(np.percentile(a, 99) <= _goal(pol)),
            "goal_met_cpu": bool(np.percentile(c, 99) <= _goal(pol)),
        }
    out["load_average"] = list(os.getloadavg())
    out["command"] = "benchmarks/assist_latency.py " + " ".join(sys.argv[1:] if argv is None else argv)
    if args.out:
        write_json_atomic(args.out, out)
    print(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
