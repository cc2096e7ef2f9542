"""The assistant against each person model: headline runs, the sensitivity table and position noise (issue 25).

Every run is `firenav assist evaluate` (the certified protocol, the same episodes for every condition) with one
change; the summary of each goes to OUT_DIR/NAME.json and a compact table of all of them to OUT_DIR/table.json
(also printed). Runs one after another in this process (the certified lists are cached after the first).

    nice -n 10 .venv/bin/python benchmarks/assist_people.py --episodes 6 --out-dir out/assist/people
    nice -n 10 .venv/bin/python benchmarks/assist_people.py --only sens --episodes 4      # sensitivity rows only

Rows: `head-<model>` (the defaults, with the oracle); `sens-<model>-<what>` (one assumption changed: heading
veer, miscounting, reaction time, missed cues); `noise-<model>-<sigma>` (the assistant gets the position with
sigma metres of noise and dropouts); `abl-disoriented-<rule>` (one of the assistant's rules off, AssistConfig).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

PLANS = "paper,tests/plans/office.plan,tests/plans/warehouse.plan,tests/plans/apartments.plan"
NO_ORACLE = ("unaided", "assisted-observed", "assisted-full")


def variants() -> list[tuple[str, dict]]:
    """(name, EvalConfig overrides): 'drift' and 'limits' are dicts of field overrides."""
    rows: list[tuple[str, dict]] = []
    for m in ("expert", "disoriented", "unfamiliar"):
        rows.append((f"head-{m}", {"person": m}))
    for m in ("disoriented", "unfamiliar"):
        rows += [
            (f"sens-{m}-veer-1of32", {"person": m, "drift": {"veer_per_m": 1 / 32}}),
            (f"sens-{m}-veer-1of8", {"person": m, "drift": {"veer_per_m": 1 / 8}}),
            (f"sens-{m}-miscount-0", {"person": m, "drift": {"miscount_per_m": 0.0}}),
            (f"sens-{m}-miscount-0.2", {"person": m, "drift": {"miscount_per_m": 0.2}}),
            (f"sens-{m}-reaction-0.5", {"person": m, "limits": {"reaction_s": 0.5}}),
            (f"sens-{m}-reaction-2", {"person": m, "limits": {"reaction_s": 2.0}}),
            (f"sens-{m}-miss-0", {"person": m, "limits": {"p_miss": 0.0}}),
            (f"sens-{m}-miss-0.15", {"person": m, "limits": {"p_miss": 0.15}}),
        ]
    rows += [
        ("sens-expert-reaction-2", {"person": "expert", "limits": {"reaction_s": 2.0}}),
        ("sens-expert-miss-0.15", {"person": "expert", "limits": {"p_miss": 0.15}}),
    ]
    for m in ("expert", "disoriented", "unfamiliar"):
        for s in (1, 2, 3):
            rows.append((f"noise-{m}-{s}", {"person": m, "position_noise_m": float(s)}))
    # ablations: each of this round's assistant rules off in turn (AssistConfig fields)
    for name, over in (
        ("watch-off", {"watch_first": False}),
        ("settle-off", {"settle_s": 0.0}),
        ("unheeded-off", {"unheeded_s": 0.0}),
        ("dose-0.6", {"dose_limit": 0.6}),
        ("hot200", {"dose_limit": float("inf"), "hot_block_c": 200.0}),
    ):
        rows.append((f"abl-disoriented-{name}", {"person": "disoriented", "assist": over}))
    for s in (2, 3):
        rows.append(
            (
                f"abl-disoriented-noise{s}-release-off",
                {
                    "person": "disoriented",
                    "position_noise_m": float(s),
                    "assist": {"release_uncertainty_m": float("inf")},
                },
            )
        )
    return rows


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plans", default=PLANS)
    ap.add_argument("--coverage", default="0.1,0.2,0.3,0.4")
    ap.add_argument("--episodes", type=int, default=6, help="certified slots per plan and coverage level")
    ap.add_argument("--policy", default="dstar-lite")
    ap.add_argument("--only", default="", help="comma-separated name prefixes (head, sens, noise, sens-unfamiliar...)")
    ap.add_argument("--out-dir", default="out/assist/people")
    args = ap.parse_args(argv)

    from firenav.assist.evaluate import EvalConfig, evaluate, write_json_atomic
    from firenav.assist.person import HumanLimits

    prefixes = tuple(x for x in args.only.split(",") if x)
    rows = [(n, o) for n, o in variants() if not prefixes or n.startswith(prefixes)]
    base = EvalConfig(
        plans=tuple(p for p in args.plans.split(",") if p),
        coverages=tuple(float(x) for x in args.coverage.split(",")),
        episodes=args.episodes,
        policy=args.policy,
    )
    table: dict = {"command": "benchmarks/assist_people.py " + " ".join(sys.argv[1:] if argv is None else argv)}
    os.makedirs(args.out_dir, exist_ok=True)
    for name, over in rows:
        t0 = time.perf_counter()
        cfg = replace(
            base,
            person=over["person"],
            drift=tuple(over.get("drift", {}).items()),
            limits=replace(HumanLimits(), **over.get("limits", {})),
            position_noise_m=over.get("position_noise_m", 0.0),
            assist=replace(base.assist, **over.get("assist", {})),
            conditions=base.conditions if name.startswith("head") else NO_ORACLE,
        )
        res = evaluate(cfg, progress=False)
        s = res["summary"]
        o = s["overall"]
        row = {
            "person": cfg.person,
            "change": {k: v for k, v in over.items() if k != "person"},
            "episodes": o["unaided"]["episodes"],
            "success_pct": {c: o[c]["success_pct"] for c in o},
            "harm_pct": {c: o[c]["harm_pct"] for c in o},
            "paired": s["paired"],
            "goals": s["goals"],
            "decision_ms_p99": {c: o[c].get("decision_ms_p99") for c in o if c.startswith("assisted")},
            "decision_cpu_ms_p99": {c: o[c].get("decision_cpu_ms_p99") for c in o if c.startswith("assisted")},
            "wall_s": round(time.perf_counter() - t0, 1),
            "load_average": list(os.getloadavg()),
        }
        table[name] = row
        write_json_atomic(os.path.join(args.out_dir, f"{name}.json"), {"config": res["config"], "summary": s})
        write_json_atomic(os.path.join(args.out_dir, "table.json"), table)
        print(name, json.dumps({k: row[k] for k in ("success_pct", "harm_pct", "wall_s")}), flush=True)
    return table


if __name__ == "__main__":
    main()
