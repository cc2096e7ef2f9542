"""Run one benchmark in two source trees alternately (before, after, before, after, ...) and report the ratio
of medians of every number it prints, so a busy machine slows both sides alike.

    python benchmarks/guard/side_by_side.py --before /work/wt-base --after . --rounds 3 \\
        -- benchmarks/wildfire_throughput.py --seconds 2 --repeats 1

The benchmark runs as `python SCRIPT ARGS` from each tree's root with PYTHONPATH set to that root; its JSON
output is flattened to dotted keys and every numeric leaf is compared.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def flatten(obj, prefix: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(flatten(v, f"{prefix}{k}."))
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        out[prefix[:-1]] = float(obj)
    return out


def run(tree: str, argv: list[str]) -> dict[str, float]:
    env = dict(os.environ, PYTHONPATH=os.path.abspath(tree))
    out = subprocess.run([sys.executable, *argv], cwd=tree, env=env, capture_output=True, text=True, check=True)
    text = out.stdout[out.stdout.index("{") :]
    return flatten(json.loads(text))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", required=True)
    ap.add_argument("--after", required=True)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--keys", default="", help="comma-separated substrings: report only keys containing one")
    ap.add_argument("argv", nargs=argparse.REMAINDER)
    args = ap.parse_args()
    argv = [a for a in args.argv if a != "--"]
    runs: dict[str, list[dict[str, float]]] = {"before": [], "after": []}
    loads = []
    for _ in range(args.rounds):
        for side in ("before", "after"):
            loads.append(os.getloadavg()[0])
            runs[side].append(run(getattr(args, side), argv))
    keys = sorted(set(runs["before"][0]) & set(runs["after"][0]))
    if args.keys:
        keys = [k for k in keys if any(s in k for s in args.keys.split(","))]
    res = {}
    for k in keys:
        b = [r[k] for r in runs["before"] if k in r]
        a = [r[k] for r in runs["after"] if k in r]
        mb, ma = statistics.median(b), statistics.median(a)
        res[k] = {"before": b, "after": a, "ratio_of_medians": round(ma / mb, 3) if mb else None}
    print(
        json.dumps(
            {
                "command": " ".join(argv),
                "rounds": args.rounds,
                "load_average_1min": [round(x, 2) for x in loads],
                "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                "results": res,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
