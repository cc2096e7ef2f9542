"""Agents on the oracle-solvable episodes of a finished `firenav bench` run (the raw protocol's episodes that the
harness's oracle labelled solvable; a stand-in for issue 10's certified protocol until it is on main).

Runs only the solvable episodes (about a fifth of the paper protocol), reuses the run's planner records for the
same episodes, and prints JSON: success by coverage level and overall, with 95 % Wilson intervals.

    .venv/bin/python benchmarks/camera_eval.py --bench results/camera/bench_paper_raw100 \\
        --agents dqn:firenav/agents/models/dqn_camera.safetensors --out results/camera/certified_eval.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import defaultdict

import numpy as np


def wilson(k: int, n: int, z: float = 1.96) -> list[float]:
    if n == 0:
        return [0.0, 1.0]
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return [round(float(c - h), 3), round(float(c + h), 3)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bench", required=True, help="a finished `firenav bench` output folder")
    ap.add_argument("--agents", default="", help="comma-separated agents to run on its solvable episodes")
    ap.add_argument("--reuse", default="dstar-lite,astar-replan,random-walk", help="agents whose records to reuse")
    ap.add_argument("--limit", type=int, default=0, help="at most this many solvable episodes per level (0: all)")
    ap.add_argument("--batched", default="", help="comma-separated DQN checkpoints to evaluate all at once in one "
                    "vector env (firenav.agents.peers.evaluate_specs: same episodes, much faster than the harness)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    import torch

    from firenav.bench import harness as H

    torch.set_num_threads(1)
    with open(os.path.join(args.bench, "run.json"), encoding="utf-8") as f:
        run = json.load(f)
    proto, building = H.resolve(H.Protocol.from_json(run["protocol"]))
    specs = H.episode_specs(building, proto)
    recs = [json.loads(line) for line in open(os.path.join(args.bench, "episodes.jsonl"), encoding="utf-8")]
    solvable = {(r["coverage"], r["episode"]) for r in recs if r["solvable"]}
    chosen: list[tuple[int, int]] = []
    for ci, cov in enumerate(proto.coverages):
        eps = [i for i in range(len(specs[ci])) if (float(cov), i) in solvable]
        chosen += [(ci, i) for i in (eps[: args.limit] if args.limit else eps)]
    keys = {(float(proto.coverages[ci]), i) for ci, i in chosen}
    results: dict[str, dict] = defaultdict(dict)
    for r in recs:
        if r["agent"] in args.reuse.split(",") and (r["coverage"], r["episode"]) in keys:
            results[r["agent"]][(r["coverage"], r["episode"])] = bool(r["success"])
    runner = H.EpisodeRunner(proto, building)
    timing = {}
    for name in [a for a in args.agents.split(",") if a]:
        t0 = time.perf_counter()
        for ci, i in chosen:
            spec = specs[ci][i]
            rec = runner.run(name, spec, i, label=runner.label(spec))
            results[name][(float(spec.coverage), i)] = bool(rec["success"])
        timing[name] = round(time.perf_counter() - t0, 1)
    for path in [p for p in args.batched.split(",") if p]:
        from firenav.agents.dqn.config import DQNConfig
        from firenav.agents.dqn.policy import DQNAgent
        from firenav.agents.peers import dqn_policy_fn, evaluate_specs

        t0 = time.perf_counter()
        agent = DQNAgent(path)
        cfg = DQNConfig.from_dict(agent.meta["config"])
        sl = [specs[ci][i] for ci, i in chosen]
        res = evaluate_specs(dqn_policy_fn(agent.policy), cfg, sl, epsilon=agent.epsilon, seed=0, per_episode=True)
        for spec, (ci, i), ok in zip(sl, chosen, res["per_episode"]):
            results["batched:" + path][(float(spec.coverage), i)] = bool(ok)
        timing["batched:" + path] = round(time.perf_counter() - t0, 1)
    out = {"bench": args.bench, "protocol": run["protocol"], "episodes": len(chosen),
           "note": "raw protocol episodes the harness oracle labelled solvable (not issue 10's certified sampler)",
           "agent_seconds": timing, "agents": {}}
    for name, res in results.items():
        by = {}
        for cov in proto.coverages:
            v = [s for (c, _), s in res.items() if c == float(cov)]
            by[f"{cov:g}"] = {"n": len(v), "success": round(float(np.mean(v)), 3) if v else None,
                              "wilson95": wilson(int(sum(v)), len(v))}
        allv = list(res.values())
        out["agents"][name] = {"by_coverage": by, "all": {"n": len(allv), "success": round(float(np.mean(allv)), 3),
                                                          "wilson95": wilson(int(sum(allv)), len(allv))}}
    tmp = args.out + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(out, f, indent=2)
    os.replace(tmp, args.out)
    print(json.dumps({k: v["all"] for k, v in out["agents"].items()}, indent=1))


if __name__ == "__main__":
    main()
