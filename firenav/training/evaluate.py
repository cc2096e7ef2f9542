"""Periodic evaluation of a learner on oracle-certified episodes (`firenav.bench.certify.certified_eval_specs`:
fire seeds from 500,000, below the benchmark's 1,000,000, so training never selects on benchmark episodes).

All episodes run together in one native vector env with the paper's sparse reward; the policy acts greedily on
the batch. Besides success it reports how often the policy departs from the `seen_waypoint` route (the rule D*
Lite follows), the measure of whether a residual learner does anything of its own.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from typing import Any

import numpy as np

import firenav
from firenav.agents.expert import expert_actions
from firenav.fire.scenario import EpisodeSpec

Policy = Callable[[dict[str, np.ndarray]], np.ndarray]
"""Batched greedy policy: observations of N envs -> int64 actions [N]."""


def certified_specs(
    scenario: str, coverages: list[float], max_steps: int, cache_path: str | None = None
) -> list[EpisodeSpec]:
    """The certified evaluation episodes (cached as JSON at cache_path, so a resumed run evaluates the same)."""
    if cache_path and os.path.exists(cache_path):
        with open(cache_path, encoding="utf-8") as f:
            rows = json.load(f)
        return [
            EpisodeSpec(tuple(r["start"]), tuple(r["target"]), r["heading"], r["seed"], r["coverage"]) for r in rows
        ]
    from firenav.bench.certify import certified_eval_specs
    from firenav.bench.harness import load_building

    specs = certified_eval_specs(load_building(scenario), list(coverages), max_steps=max_steps)
    if not specs:
        raise ValueError(f"no certified evaluation episode for scenario {scenario!r} at coverages {coverages}")
    if cache_path:
        from firenav.io import atomic_write_json

        rows = [
            {
                "start": list(s.start),
                "target": list(s.target),
                "heading": s.heading,
                "seed": s.seed,
                "coverage": s.coverage,
            }
            for s in specs
        ]
        atomic_write_json(cache_path, rows)
    return specs


def evaluate_certified(
    policy: Policy, specs: list[EpisodeSpec], env_kwargs: dict[str, Any], sensors: tuple[str, ...]
) -> dict[str, Any]:
    """Run every spec once, greedily: success, mean return and length, success by coverage, and `departure`
    (share of steps whose action differs from the `seen_waypoint` rule's)."""
    n = len(specs)
    sens = tuple(sensors) + (() if "seen_waypoint" in sensors else ("seen_waypoint",))
    kw = dict(env_kwargs, sensors=sens)
    env = firenav.make_vec("firenav/Building-v0", n, **kw)
    opts = [
        {"start": s.start, "target": s.target, "heading": s.heading, "fire_seed": s.seed, "coverage": s.coverage}
        for s in specs
    ]
    obs, _ = env.reset(seed=list(range(n)), options=opts)
    done = np.zeros(n, np.bool_)
    success = np.zeros(n, np.bool_)
    ret = np.zeros(n)
    length = np.zeros(n, np.int64)
    steps = departs = 0
    while not done.all():
        a = np.asarray(policy(obs), np.int64)
        rule = expert_actions(obs["seen_waypoint"])
        live = ~done
        steps += int(live.sum())
        departs += int((live & (a != rule)).sum())
        obs, r, term, trunc, info = env.step(a)
        ret += np.where(live, r, 0.0)
        ended = (term | trunc) & live
        success |= ended & (info["outcome"] == "success")
        length[ended] = info["steps"][ended]
        done |= ended
    covs = np.array([s.coverage for s in specs])
    return {
        "success": float(success.mean()),
        "return": float(ret.mean()),
        "length": float(length.mean()),
        "departure": departs / max(steps, 1),
        "episodes": n,
        "success_by_coverage": {f"{c:g}": float(success[covs == c].mean()) for c in sorted(set(covs.tolist()))},
    }
