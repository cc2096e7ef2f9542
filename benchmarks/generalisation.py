"""Per-plan success and margin over a reference planner from `firenav bench` runs on several plans (prints JSON).

Issue 24 §3 "Generalisation": each `:generated` learner must keep its paper-building margin over D* Lite within 5
points on the hand-drawn plans and on held-out generated plans. This reads one bench folder per plan (each
holding episodes.jsonl of the same agents on that plan's certified episodes) and reports, per plan and pooled
over the hand-drawn and the generated plans:

- each agent's success with its 95 % Wilson interval;
- its margin over the reference (success difference, points) with a 95 % interval for the paired difference
  (normal approximation on the per-episode differences) and the exact two-sided sign test on the episodes won by
  one agent alone (`benchmarks/paired.py`'s test);
- with --paper-margin AGENT=POINTS (the agent's margin on the paper building, from the full certified sweep):
  whether the margin on the plan is no more than 5 points below it (`keeps_paper_margin`), and the change.

    python benchmarks/generalisation.py --runs runs/geneval --hand office,warehouse,apartments \
        --generated gen90001,gen90002,gen90003 --reference dstar-lite \
        --paper-margin rl-camera=-17.5 --paper-margin rl-camera:generated=-17.5 > results/rl/generated/plans_eval.json
"""

from __future__ import annotations

import argparse
import gzip
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from paired import sign_test  # noqa: E402

from firenav.bench.metrics import wilson_interval  # noqa: E402

TOLERANCE = 5.0
"""Points a margin may fall below its paper-building value (issue 24 §3)."""


def load(runs: str, plan: str) -> dict[str, dict[tuple[float, int], bool]]:
    """agent -> {(coverage, episode): success} of one plan: RUNS/PLAN/episodes.jsonl (a bench folder), else the
    published records RUNS/episodes_PLAN.jsonl.gz (results/rl/generated/)."""
    path = os.path.join(runs, plan, "episodes.jsonl")
    if not os.path.exists(path):
        path = os.path.join(runs, f"episodes_{plan}.jsonl.gz")
    if not os.path.exists(path):
        raise SystemExit(
            f"{runs}: neither {plan}/episodes.jsonl nor episodes_{plan}.jsonl.gz (run firenav bench first)"
        )
    out: dict[str, dict[tuple[float, int], bool]] = {}
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt", encoding="utf-8") as fh:
        for line in fh:
            if line.strip():
                r = json.loads(line)
                out.setdefault(r["agent"], {})[(float(r["coverage"]), int(r["episode"]))] = bool(r["success"])
    return out


def compare(a: dict, ref: dict) -> dict:
    """Margin of `a` over `ref` on their common episodes (keys (plan, coverage, episode))."""
    keys = sorted(set(a) & set(ref))
    n = len(keys)
    d = [int(a[k]) - int(ref[k]) for k in keys]
    mean = sum(d) / n
    var = sum((x - mean) ** 2 for x in d) / max(n - 1, 1)
    half = 1.96 * math.sqrt(var / n)
    only_a = sum(x > 0 for x in d)
    only_ref = sum(x < 0 for x in d)
    return {
        "episodes": n,
        "margin_points": round(100 * mean, 1),
        "margin_ci95": [round(100 * (mean - half), 1), round(100 * (mean + half), 1)],
        "only_agent": only_a,
        "only_reference": only_ref,
        "sign_test_p": sign_test(only_a, only_ref),
    }


def rate(wins: dict) -> dict:
    k, n = sum(wins.values()), len(wins)
    lo, hi = wilson_interval(k, n)
    return {"successes": k, "episodes": n, "success": round(k / n, 4), "success_ci95": [round(lo, 4), round(hi, 4)]}


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--runs", required=True, help="folder holding one bench folder per plan (or the episodes_PLAN.jsonl.gz files)"
    )
    ap.add_argument("--hand", required=True, help="comma-separated plan folder names: the hand-drawn plans")
    ap.add_argument("--generated", required=True, help="comma-separated plan folder names: held-out generated plans")
    ap.add_argument("--reference", default="dstar-lite")
    ap.add_argument("--paper-margin", action="append", default=[], help="AGENT=POINTS (repeatable)")
    ap.add_argument("--markdown", action="store_true", help="print the docs' tables instead of JSON")
    args = ap.parse_args(argv)
    paper: dict[str, float] = {}
    for item in args.paper_margin:
        name, _, pts = item.rpartition("=")
        if not name:
            raise SystemExit(f"--paper-margin expects AGENT=POINTS, got {item!r}")
        paper[name] = float(pts)
    groups = {"hand_drawn": args.hand.split(","), "generated": args.generated.split(",")}
    runs = {p: load(args.runs, p) for ps in groups.values() for p in ps}
    ref = args.reference
    for p, run in runs.items():
        if ref not in run:
            raise SystemExit(f"{p}: the reference {ref!r} has no episodes there")
    agents = sorted({a for run in runs.values() for a in run})
    out: dict = {"reference": ref, "tolerance_points": TOLERANCE, "paper_margin_points": paper, "plans": {}}
    pooled: dict[str, dict[str, dict]] = {g: {} for g in groups}
    for g, plans in groups.items():
        for p in plans:
            row = {}
            for a in agents:
                if a not in runs[p]:
                    continue
                wins = runs[p][a]
                row[a] = rate(wins)
                for k, v in wins.items():
                    pooled[g].setdefault(a, {})[(p, *k)] = v
                if a != ref:
                    row[a]["vs_reference"] = compare(
                        {(p, *k): v for k, v in wins.items()}, {(p, *k): v for k, v in runs[p][ref].items()}
                    )
            out["plans"][p] = {"group": g, "agents": row}
    out["pooled"] = {}
    for g in groups:
        row = {}
        for a, wins in pooled[g].items():
            row[a] = rate(wins)
            if a != ref:
                row[a]["vs_reference"] = compare(wins, pooled[g][ref])
        out["pooled"][g] = row
    # the goal: on every plan (and pooled), margin >= paper margin - 5 points
    verdict = {}
    for a, m in paper.items():
        rows = {p: out["plans"][p]["agents"].get(a) for p in out["plans"]}
        rows.update({f"pooled:{g}": out["pooled"][g].get(a) for g in groups})
        v = {}
        for name, r in rows.items():
            if r is None:
                continue
            margin = r["vs_reference"]["margin_points"]
            v[name] = {"margin": margin, "change": round(margin - m, 1), "keeps": margin >= m - TOLERANCE}
        verdict[a] = {"paper_margin": m, "per_plan": v, "keeps_on_every_plan": all(x["keeps"] for x in v.values())}
    out["keeps_paper_margin"] = verdict
    print(markdown(out, agents) if args.markdown else json.dumps(out, indent=1))


def markdown(out: dict, agents: list[str]) -> str:
    """Two tables: success % [95 % CI] per plan and pooled; margin over the reference, points [95 % CI] (sign
    test p, episodes won alone by each), per plan and pooled."""
    ref = out["reference"]
    others = [a for a in agents if a != ref]
    rows = [(p, v["agents"]) for p, v in out["plans"].items()]
    rows += [(f"**all {g.replace('_', '-')}**", r) for g, r in out["pooled"].items()]

    def pct(r: dict) -> str:
        lo, hi = r["success_ci95"]
        return f"{100 * r['success']:.1f} [{100 * lo:.0f}, {100 * hi:.0f}]"

    lines = ["| plan | episodes | " + " | ".join([ref, *others]) + " |", "|---|---:|" + "---:|" * (1 + len(others))]
    for name, r in rows:
        n = r[ref]["episodes"]
        lines.append(f"| {name} | {n} | " + " | ".join(pct(r[a]) if a in r else "-" for a in [ref, *others]) + " |")
    lines += ["", "| plan | " + " | ".join(f"{a} − {ref}" for a in others) + " |", "|---|" + "---:|" * len(others)]
    for name, r in rows:
        cells = []
        for a in others:
            if a not in r:
                cells.append("-")
                continue
            v = r[a]["vs_reference"]
            lo, hi = v["margin_ci95"]
            cells.append(
                f"{v['margin_points']:+.1f} [{lo:+.0f}, {hi:+.0f}] ({v['only_agent']}:{v['only_reference']}, "
                f"p={v['sign_test_p']:.2g})"
            )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    main(sys.argv[1:])
