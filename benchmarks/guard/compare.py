"""Compare two benchmark runs' episodes.jsonl (or .jsonl.gz) record by record, timing fields (agent_ms,
decision_ms, wall_ms) and the `reused_from` note left out.

python benchmarks/guard/compare.py BEFORE/episodes.jsonl AFTER/episodes.jsonl
python benchmarks/guard/compare.py --common --agents dqn-camera \
    results/certified_sweep/episodes.jsonl.gz OUT/episodes.jsonl

--common compares only the episodes (agent, coverage, slot) that both runs hold, e.g. a 20-slot run against
the 100-slot sweep it is a slice of; --agents keeps only those agents' records.
"""

from __future__ import annotations

import argparse
import gzip
import json

TIMING = ("agent_ms", "decision_ms", "wall_ms", "reused_from")
"""Fields that differ between two runs of the same episodes: timings (decision_ms is per step), and where a
record was reused from."""


def load(path: str, agents: set[str] | None = None) -> dict[tuple, dict]:
    """The records of a run without their timing fields, by (agent, coverage, slot)."""
    out = {}
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt", encoding="utf-8") as fh:
        for line in fh:
            if not line.strip():
                continue
            rec = json.loads(line)
            if agents is not None and rec["agent"] not in agents:
                continue
            for k in TIMING:
                rec.pop(k, None)
            out[(rec["agent"], round(float(rec["coverage"]), 6), int(rec["episode"]))] = rec
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--common", action="store_true", help="compare only the episodes both runs hold")
    ap.add_argument("--agents", default="", help="comma-separated agents to compare (default: all)")
    args = ap.parse_args()
    agents = {a for a in args.agents.split(",") if a} or None
    a, b = load(args.before, agents), load(args.after, agents)
    keys = sorted(set(a) & set(b)) if args.common else sorted(set(a) | set(b))
    differing = [k for k in keys if a.get(k) != b.get(k)]
    print(
        json.dumps(
            {
                "records_before": len(a),
                "records_after": len(b),
                "compared": len(keys),
                "fields": sorted(next(iter(a.values()))) if a else [],
                "identical": not differing and len(keys) > 0,
                "differing": len(differing),
                "first_differing": [list(k) for k in differing[:5]],
            }
        )
    )


if __name__ == "__main__":
    main()
