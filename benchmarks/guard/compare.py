"""Compare two benchmark runs' episodes.jsonl record by record, timing fields (agent_ms, wall_ms) left out.

python benchmarks/guard/compare.py BEFORE/episodes.jsonl AFTER/episodes.jsonl
"""

from __future__ import annotations

import json
import sys

TIMING = ("agent_ms", "wall_ms")


def load(path: str) -> list[dict]:
    """The records of a run without their timing fields, in a canonical order."""
    out = []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            rec = json.loads(line)
            for k in TIMING:
                rec.pop(k, None)
            out.append(rec)
    return sorted(out, key=lambda r: json.dumps(r, sort_keys=True))


def main() -> None:
    a, b = load(sys.argv[1]), load(sys.argv[2])
    differing = sum(x != y for x, y in zip(a, b, strict=False)) + abs(len(a) - len(b))
    print(
        json.dumps(
            {
                "records_before": len(a),
                "records_after": len(b),
                "fields": sorted(a[0]) if a else [],
                "identical": a == b,
                "differing": differing,
            }
        )
    )


if __name__ == "__main__":
    main()
