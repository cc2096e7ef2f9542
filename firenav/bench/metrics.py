"""Benchmark statistics: Wilson score intervals, SPL and the per-agent, per-coverage summary.

Units: `steps` is the number of actions an episode took (turns and bumps included) and `optimal_length` the
oracle's fewest actions to the target on that episode's actual fire, so SPL compares like with like:
SPL = (1/N) sum_i S_i * l_i / max(p_i, l_i) with S_i success, l_i = optimal_length, p_i = steps (Anderson et
al. 2018, "On Evaluation of Embodied Navigation Agents", arXiv 1807.06757; ../shared/reference/
fire-and-safety.md). Unsolvable episodes (no l_i) count as 0, which they are for every agent since the oracle
is exact.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable
from typing import Any

Z95 = 1.959963984540054  # two-sided 95 % normal quantile

OUTCOMES = ("success", "burnt", "incapacitated", "timeout")


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval (Wilson 1927) for a binomial proportion; (0, 1) when n = 0."""
    if n < 0 or successes < 0 or successes > n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    den = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def episode_spl(success: bool, steps: int, optimal_length: int | None) -> float:
    """S * l / max(p, l) for one episode (0 when it failed or has no optimal length)."""
    if not success or optimal_length is None:
        return 0.0
    den = max(int(steps), int(optimal_length))
    return 1.0 if den == 0 else int(optimal_length) / den


def spl(records: Iterable[dict[str, Any]]) -> float:
    """Mean SPL over episode records (keys success, steps, optimal_length)."""
    vals = [episode_spl(bool(r["success"]), r["steps"], r.get("optimal_length")) for r in records]
    return sum(vals) / len(vals) if vals else 0.0


def _mean(xs: list[float]) -> float | None:
    return sum(xs) / len(xs) if xs else None


def summarize_group(recs: list[dict[str, Any]]) -> dict[str, Any]:
    """Summary statistics of one group of episode records."""
    n = len(recs)
    k = sum(1 for r in recs if r["success"])
    lo, hi = wilson_interval(k, n)
    solv = [r for r in recs if r.get("solvable")]
    k_solv = sum(1 for r in solv if r["success"])
    out: dict[str, Any] = {
        "episodes": n,
        "successes": k,
        "success_rate": k / n if n else None,
        "success_ci95": [lo, hi],
        "solvable": len(solv),
        "solvable_rate": len(solv) / n if n else None,
        "success_rate_solvable": k_solv / len(solv) if solv else None,
    }
    for o in OUTCOMES[1:]:
        out[f"{o}_rate"] = sum(1 for r in recs if r["outcome"] == o) / n if n else None
    out["spl"] = spl(recs) if n else None
    out["mean_steps"] = _mean([float(r["steps"]) for r in recs])
    out["mean_path_length"] = _mean([float(r["path_length"]) for r in recs])
    out["mean_heat_dose"] = _mean([float(r["heat_dose"]) for r in recs])
    out["mean_min_fire_distance_m"] = _mean([float(r["min_fire_distance_m"]) for r in recs])
    out["fire_contacts"] = sum(int(r["fire_contacts"]) for r in recs)
    return out


def summarize(
    records: Iterable[dict[str, Any]], agents: list[str] | None = None, coverages: list[float] | None = None
) -> dict[str, Any]:
    """Rows per (agent, coverage) plus per-agent totals over all coverages.

    Returns {"agents": [...], "coverages": [...], "rows": [{agent, coverage, ...stats}], "overall": {agent: stats},
    "tiers": {agent: knowledge tier recorded with its episodes}}.
    Agents keep the given order (then any others, sorted); coverages are sorted.
    """
    groups: dict[tuple[str, float], list[dict[str, Any]]] = defaultdict(list)
    by_agent: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        key = (str(r["agent"]), round(float(r["coverage"]), 6))
        groups[key].append(r)
        by_agent[key[0]].append(r)
    names = list(agents or [])
    names += sorted(a for a in by_agent if a not in names)
    names = [a for a in names if a in by_agent]
    covs = sorted({c for _, c in groups} | {round(float(c), 6) for c in (coverages or [])})
    rows = []
    for a in names:
        for c in covs:
            recs = groups.get((a, c))
            if recs:
                rows.append({"agent": a, "coverage": c, **summarize_group(recs)})
    overall = {a: summarize_group(by_agent[a]) for a in names}
    tiers = {a: str(by_agent[a][0].get("tier", "?")) for a in names}
    return {"agents": names, "coverages": covs, "rows": rows, "overall": overall, "tiers": tiers}


TIER_ORDER = ("plan", "initial", "observed", "full", "future")


def agents_by_tier(summary: dict[str, Any]) -> list[tuple[str, list[str]]]:
    """(tier, agents in the summary's order) from the least to the most knowing tier; unknown tiers last."""
    tiers = summary.get("tiers", {})
    known = [t for t in TIER_ORDER if any(tiers.get(a) == t for a in summary["agents"])]
    other = sorted({tiers.get(a, "?") for a in summary["agents"]} - set(TIER_ORDER))
    return [(t, [a for a in summary["agents"] if tiers.get(a, "?") == t]) for t in known + other]
