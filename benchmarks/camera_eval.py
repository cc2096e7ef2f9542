"""Agents on the oracle-solvable episodes of a finished `firenav bench` run (the raw protocol's episodes that the
harness's oracle labelled solvable; a stand-in for issue 10's certified protocol until it is on main).

Runs only the solvable episodes (about a fifth of the paper protocol), reuses the run's planner records for the
same episodes, and prints JSON: success by coverage level and overall, with 95 % Wilson intervals.

    .venv/bin/python benchmarks/camera_eval.py --bench results/camera/bench_paper_raw100 \\
        --agents dqn:firenav/agents/models/dqn_camera.safetensors --out results/camera/certified_eval.json

With --certified SWEEP (a certified `firenav bench` folder holding certified.json and summary.json, e.g.
results/certified_sweep): the --batched checkpoints on every episode of its certified list, side by side with
the sweep's own per-level results for the agents in --reuse.

    .venv/bin/python benchmarks/camera_eval.py --certified results/certified_sweep \\
        --batched firenav/agents/models/dqn_camera.safetensors --out results/camera/certified_dqn_camera.json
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
    ap.add_argument("--bench", default="", help="a finished raw `firenav bench` output folder")
    ap.add_argument("--certified", default="", help="a finished certified `firenav bench` folder (see above)")
    ap.add_argument("--agents", default="", help="comma-separated agents to run on its solvable episodes")
    ap.add_argument("--reuse", default="dstar-lite,astar-replan,random-walk", help="agents whose records to reuse")
    ap.add_argument("--limit", type=int, default=0, help="at most this many solvable episodes per level (0: all)")
    ap.add_argument(
        "--batched",
        default="",
        help="comma-separated DQN checkpoints to evaluate all at once in one "
        "vector env (firenav.bench.peers.evaluate_specs: same episodes, much faster than the harness)",
    )
    ap.add_argument("--threads", type=int, default=1, help="torch threads (2 for the paper net's 224 x 224 backbone)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    import torch

    from firenav.bench import harness as H

    torch.set_num_threads(args.threads)
    if args.certified:
        certified_main(args)
        return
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
        from firenav.bench.peers import dqn_policy_fn, evaluate_specs

        t0 = time.perf_counter()
        agent = DQNAgent(path)
        cfg = DQNConfig.from_dict(agent.meta["config"])
        sl = [specs[ci][i] for ci, i in chosen]
        res = evaluate_specs(dqn_policy_fn(agent.policy), cfg, sl, epsilon=agent.epsilon, seed=0, per_episode=True)
        for spec, (_ci, i), ok in zip(sl, chosen, res["per_episode"], strict=True):
            results["batched:" + path][(float(spec.coverage), i)] = bool(ok)
        timing["batched:" + path] = round(time.perf_counter() - t0, 1)
    out = {
        "bench": args.bench,
        "protocol": run["protocol"],
        "episodes": len(chosen),
        "note": "raw protocol episodes the harness oracle labelled solvable (not issue 10's certified sampler)",
        "agent_seconds": timing,
        "agents": {},
    }
    for name, res in results.items():
        by = {}
        for cov in proto.coverages:
            v = [s for (c, _), s in res.items() if c == float(cov)]
            by[f"{cov:g}"] = {
                "n": len(v),
                "success": round(float(np.mean(v)), 3) if v else None,
                "wilson95": wilson(int(sum(v)), len(v)),
            }
        allv = list(res.values())
        out["agents"][name] = {
            "by_coverage": by,
            "all": {
                "n": len(allv),
                "success": round(float(np.mean(allv)), 3),
                "wilson95": wilson(int(sum(allv)), len(allv)),
            },
        }
    tmp = args.out + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(out, f, indent=2)
    os.replace(tmp, args.out)
    print(json.dumps({k: v["all"] for k, v in out["agents"].items()}, indent=1))


def certified_main(args) -> None:
    from firenav.agents.dqn.config import DQNConfig
    from firenav.agents.dqn.policy import DQNAgent
    from firenav.bench.certify import CertifiedSet
    from firenav.bench.peers import dqn_policy_fn, evaluate_specs

    cs = CertifiedSet.load(os.path.join(args.certified, "certified.json"))
    with open(os.path.join(args.certified, "summary.json"), encoding="utf-8") as f:
        summary = json.load(f)
    levels = [f"{c:g}" for c in cs.coverages]
    out: dict = {
        "certified": os.path.join(args.certified, "certified.json"),
        "fingerprint": cs.fingerprint,
        "protocol": cs.protocol,
        "agents": {},
        "agent_seconds": {},
    }
    n_slots = args.limit or max(len(lvl) for lvl in cs.levels)
    ep_path = os.path.join(args.certified, "episodes.jsonl")
    if os.path.exists(ep_path):  # per-episode records: the same slice as ours
        summary = {"rows": []}
        recs = [json.loads(line) for line in open(ep_path, encoding="utf-8")]
        for name in args.reuse.split(","):
            for c in cs.coverages:
                v = [
                    bool(r["success"])
                    for r in recs
                    if r["agent"] == name and r["coverage"] == float(c) and r["episode"] < n_slots
                ]
                if v:
                    summary["rows"].append(
                        {
                            "agent": name,
                            "coverage": float(c),
                            "episodes": len(v),
                            "successes": int(sum(v)),
                            "success_rate": round(float(np.mean(v)), 3),
                        }
                    )
    elif args.limit:
        raise SystemExit("--limit with --certified needs the sweep's episodes.jsonl (per-episode records)")
    for row in summary["rows"]:
        if row["agent"] in args.reuse.split(","):
            a = out["agents"].setdefault(row["agent"], {"by_coverage": {}, "source": "the sweep's summary.json"})
            a["by_coverage"][f"{row['coverage']:g}"] = {
                "n": row["episodes"],
                "success": row["success_rate"],
                "wilson95": wilson(row["successes"], row["episodes"]),
            }
    for _name, a in out["agents"].items():
        k = sum(round(v["success"] * v["n"]) for v in a["by_coverage"].values())
        n = sum(v["n"] for v in a["by_coverage"].values())
        a["all"] = {"n": n, "success": round(k / n, 3), "wilson95": wilson(k, n)}
    slice_specs = [lvl[:n_slots] for lvl in cs.specs()]
    out["slots_per_level"] = n_slots
    specs = [s for lvl in slice_specs for s in lvl]
    for path in [p for p in args.batched.split(",") if p]:
        t0 = time.perf_counter()
        agent = DQNAgent(path)
        cfg = DQNConfig.from_dict(agent.meta["config"])
        ok: list[bool] = []
        for i in range(0, len(specs), 200):  # 200 envs at a time keeps memory modest
            res = evaluate_specs(
                dqn_policy_fn(agent.policy), cfg, specs[i : i + 200], epsilon=agent.epsilon, seed=i, per_episode=True
            )
            ok += res["per_episode"]
            print(f"{path}: {len(ok)}/{len(specs)} episodes, success so far {np.mean(ok):.3f}", flush=True)
        by, j = {}, 0
        for lvl, c in zip(slice_specs, levels, strict=True):
            v = ok[j : j + len(lvl)]
            j += len(lvl)
            by[c] = {"n": len(v), "success": round(float(np.mean(v)), 3), "wilson95": wilson(int(sum(v)), len(v))}
        out["agents"][path] = {
            "by_coverage": by,
            "all": {"n": len(ok), "success": round(float(np.mean(ok)), 3), "wilson95": wilson(int(sum(ok)), len(ok))},
            "source": "firenav.bench.peers.evaluate_specs (batched, eval_epsilon)",
            "meta": {
                k: agent.meta.get(k) for k in ("tier", "frames", "rl_updates", "pretrain_updates", "wall_s", "command")
            },
        }
        out["agent_seconds"][path] = round(time.perf_counter() - t0, 1)
        tmp = args.out + ".tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)
        os.replace(tmp, args.out)
    print(json.dumps({k: v["all"] for k, v in out["agents"].items()}, indent=1))


if __name__ == "__main__":
    main()
