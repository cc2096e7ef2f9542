"""Markdown tables for the README from benchmark run folders (so every number there comes from a file).

    .venv/bin/python benchmarks/tables.py headline results/certified_sweep results/raw_sweep
    .venv/bin/python benchmarks/tables.py levels results/certified_sweep

`headline`: success % by tier and coverage on the certified run, with the raw run's overall success beside
it. `levels`: success % [95 % Wilson] per level for one run.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from firenav.bench.metrics import agents_by_tier


def _load(folder: str) -> dict:
    return json.loads((Path(folder) / "summary.json").read_text(encoding="utf-8"))


def _rows(s: dict) -> dict:
    return {(r["agent"], r["coverage"]): r for r in s["rows"]}


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f}"


def headline(cert_dir: str, raw_dir: str | None) -> str:
    cert = _load(cert_dir)
    raw = _load(raw_dir) if raw_dir else None
    rows = _rows(cert)
    covs = cert["coverages"]
    head = "| tier | agent | " + " | ".join(f"{c:g}" for c in covs) + " | all [95 % CI] |"
    sep = "|---|---|" + "---:|" * (len(covs) + 1)
    if raw is not None:
        head += " raw protocol, all |"
        sep += "---:|"
    out = [head, sep]
    for tier, names in agents_by_tier(cert):
        for a in names:
            o = cert["overall"][a]
            lo, hi = o["success_ci95"]
            line = f"| {tier} | {a} | " + " | ".join(
                _pct(rows[(a, c)]["success_rate"]) if (a, c) in rows else "-" for c in covs
            )
            line += f" | **{_pct(o['success_rate'])}** [{_pct(lo)}, {_pct(hi)}] |"
            if raw is not None:
                ro = raw["overall"].get(a)
                line += f" {_pct(ro['success_rate']) if ro else '-'} |"
            out.append(line)
    return "\n".join(out)


def levels(folder: str) -> str:
    s = _load(folder)
    rows = _rows(s)
    covs = s["coverages"]
    out = [
        "| tier | agent | " + " | ".join(f"{c:g}" for c in covs) + " | all |",
        "|---|---|" + "---:|" * (len(covs) + 1),
    ]
    for tier, names in agents_by_tier(s):
        for a in names:
            cells = []
            for c in covs + ["all"]:
                r = s["overall"][a] if c == "all" else rows.get((a, c))
                if r is None:
                    cells.append("-")
                    continue
                lo, hi = r["success_ci95"]
                cells.append(f"{_pct(r['success_rate'])} [{_pct(lo)}, {_pct(hi)}]")
            out.append(f"| {tier} | {a} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main(argv: list[str]) -> None:
    if len(argv) < 2 or argv[0] not in ("headline", "levels"):
        sys.exit(__doc__)
    if argv[0] == "headline":
        print(headline(argv[1], argv[2] if len(argv) > 2 else None))
    else:
        print(levels(argv[1]))


if __name__ == "__main__":
    main(sys.argv[1:])
