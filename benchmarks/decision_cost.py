"""Per-decision cost of each agent of a `firenav bench` run (prints JSON): p50 / p99 / max of `act()` in ms.

Reads the `decision_ms` list every episode record carries (one entry per `act` call; `reset` is not a
decision). Agents timed in the same run share the machine's load, so compare them as ratios there, and quote
the load average with the figures.

    python benchmarks/decision_cost.py results/forecast/sweep/episodes.jsonl [--agents a,b]
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("episodes", help="a run's episodes.jsonl")
    ap.add_argument("--agents", default="", help="comma-separated agents (default: all in the file)")
    args = ap.parse_args()
    keep = {a for a in args.agents.split(",") if a}
    per: dict[str, list[float]] = {}
    with open(args.episodes, encoding="utf-8") as fh:
        for n, line in enumerate(fh, 1):
            r = json.loads(line)
            if keep and r["agent"] not in keep:
                continue
            if "decision_ms" not in r:
                raise SystemExit(f"{args.episodes}:{n}: record without decision_ms (a run older than this field)")
            per.setdefault(r["agent"], []).extend(r["decision_ms"])
    out = {}
    for agent, xs in sorted(per.items()):
        a = np.asarray(xs, np.float64)
        out[agent] = {
            "decisions": int(a.size),
            "p50_ms": round(float(np.percentile(a, 50)), 3),
            "p99_ms": round(float(np.percentile(a, 99)), 3),
            "max_ms": round(float(a.max()), 3),
            "mean_ms": round(float(a.mean()), 3),
        }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
