"""Paired comparison of two agents on the same episodes of a `firenav bench` run (prints JSON).

Counts the episodes won by each agent alone and gives the two-sided exact sign test on them, per coverage level
and overall. Reads a run's episodes.jsonl, or the compressed episodes.jsonl.gz that ships beside a published
figure (results/certified_sweep/episodes.jsonl.gz).

    python benchmarks/paired.py results/certified_sweep/episodes.jsonl.gz dqn-camera dstar-lite
"""

from __future__ import annotations

import gzip
import json
import sys
from math import comb


def sign_test(a: int, b: int) -> float:
    n = a + b
    return 1.0 if n == 0 else min(1.0, 2 * sum(comb(n, i) for i in range(min(a, b) + 1)) / 2**n)


def main(argv: list[str]) -> None:
    if len(argv) != 3:
        raise SystemExit("usage: paired.py EPISODES.jsonl AGENT_A AGENT_B")
    path, a, b = argv
    won: dict[tuple[str, float, int], bool] = {}
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt", encoding="utf-8") as fh:
        for line in fh:
            if not line.strip():
                continue
            r = json.loads(line)
            won[(r["agent"], float(r["coverage"]), int(r["episode"]))] = bool(r["success"])
    keys = sorted(k[1:] for k in won if k[0] == a and (b,) + k[1:] in won)
    if not keys:
        raise SystemExit(f"{path}: no episodes that both {a!r} and {b!r} ran")

    def tally(ks: list[tuple[float, int]]) -> dict:
        only_a = sum(won[(a, *k)] and not won[(b, *k)] for k in ks)
        only_b = sum(won[(b, *k)] and not won[(a, *k)] for k in ks)
        return {
            "episodes": len(ks),
            f"{a} wins": sum(won[(a, *k)] for k in ks),
            f"{b} wins": sum(won[(b, *k)] for k in ks),
            f"only {a}": only_a,
            f"only {b}": only_b,
            "sign_test_p": round(sign_test(only_a, only_b), 3),
        }

    levels = sorted({k[0] for k in keys})
    out = {
        "run": path,
        "agents": [a, b],
        "overall": tally(keys),
        "by_coverage": {f"{c:g}": tally([k for k in keys if k[0] == c]) for c in levels},
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main(sys.argv[1:])
