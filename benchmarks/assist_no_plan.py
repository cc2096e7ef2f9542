"""The assistant without a floor plan beside the given-plan assistant, on the same certified episodes (issue 29 §2).

Two `firenav assist evaluate` runs with the same protocol (plans, coverages, slots, seed, person, policy): one
with `--plan given`, one with `--plan none` (the assistant guides from the map it builds from the person's
helmet cameras: depth + the shipped segmenter's detections). Prints one JSON object: per run the success,
harm and outcomes of each condition, the paired comparison with unaided, and the wall time; the unaided
condition is the same person on the same episodes in both runs (its figures must agree: a check on the setup).

    nice -n 15 .venv/bin/python benchmarks/assist_no_plan.py --episodes 1 --out out/assist/no_plan.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

KEYS = ("episodes", "success_pct", "harm_pct", "outcomes", "cues_per_min_mean", "decision_ms_p99")
PLANS = "paper,tests/plans/office.plan,tests/plans/warehouse.plan,tests/plans/apartments.plan"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plans", default=PLANS)
    ap.add_argument("--coverage", default="0.1,0.2,0.3,0.4")
    ap.add_argument("--episodes", type=int, default=1, help="certified slots per plan and coverage")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--person", default="unfamiliar")
    ap.add_argument("--policy", default="dstar-lite")
    ap.add_argument("--conditions", default="unaided,assisted-observed,assisted-full")
    ap.add_argument("--out", default="out/assist/no_plan.json")
    args = ap.parse_args()

    from firenav.assist.evaluate import EvalConfig, evaluate, strip_private, write_json_atomic

    base = EvalConfig(
        plans=tuple(p for p in args.plans.split(",") if p),
        coverages=tuple(float(c) for c in args.coverage.split(",") if c),
        episodes=args.episodes,
        seed=args.seed,
        person=args.person,
        policy=args.policy,
        conditions=tuple(c for c in args.conditions.split(",") if c),
    )
    out: dict = {"command": "python benchmarks/assist_no_plan.py " + " ".join(sys.argv[1:]), "runs": {}}
    records: dict[str, dict] = {}
    for mode in ("given", "none"):
        res = evaluate(replace(base, plan=mode), progress=False, log=lambda m: print(m, file=sys.stderr))
        s = res["summary"]
        out["runs"][mode] = {
            "overall": {c: {k: b[k] for k in KEYS if k in b} for c, b in s["overall"].items()},
            "by_building": {
                name: {c: b["success_pct"] for c, b in conds.items()} for name, conds in s["by_building"].items()
            },
            "paired": s.get("paired"),
            "wall_s": s["wall_s"],
        }
        key = ("building", "coverage", "seed", "episode", "condition")
        records[mode] = {tuple(r[k] for k in key): r["success"] for r in res["records"]}
        write_json_atomic(args.out.replace(".json", f"_{mode}.json"), {**res, "records": strip_private(res["records"])})
    # the two assistants on the same episodes: none wins / given wins, per assisted condition
    for c in base.conditions:
        if c.startswith("assisted"):
            keys = [k for k in records["given"] if k[4] == c and k in records["none"]]
            out[f"none_vs_given_{c}"] = {
                "episodes": len(keys),
                "none_only": sum(records["none"][k] and not records["given"][k] for k in keys),
                "given_only": sum(records["given"][k] and not records["none"][k] for k in keys),
            }
    u = [out["runs"][m]["overall"]["unaided"]["success_pct"] for m in ("given", "none") if "unaided" in
         out["runs"][m]["overall"]]  # fmt: skip
    out["unaided_agrees"] = len(set(u)) <= 1
    write_json_atomic(args.out, out)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
