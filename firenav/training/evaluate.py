"""Periodic evaluation of a learner on oracle-certified episodes (`firenav.bench.certify.certified_eval_specs`:
fire seeds from 500,000, below the benchmark's 1,000,000, so training never selects on benchmark episodes).

All episodes run together in one native vector env with the paper's sparse reward; the policy acts greedily on
the batch. Besides success it reports how often the policy departs from the `seen_waypoint` route (the rule D*
Lite follows), the measure of whether a residual learner does anything of its own.

`evaluate_dqn` plays a DQN policy (frame stacking, epsilon) the same way on its trainer's certified episodes, or
on `eval_plan`'s raw seeds where there are none (a generated building per episode).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

import firenav
from firenav.agents.dqn.config import EVAL_SEED_BASE, DQNConfig
from firenav.agents.dqn.inference import Policy as DQNPolicy
from firenav.agents.dqn.inference import env_kwargs as dqn_env_kwargs
from firenav.agents.expert import expert_actions
from firenav.bench.runner import spec_options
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
    opts = [spec_options(s) for s in specs]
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


def eval_plan(cfg: DQNConfig) -> tuple[list[int], list[float]]:
    """The fixed evaluation episodes: seeds EVAL_SEED_BASE + i, coverages spread evenly over eval_coverages."""
    n = int(cfg.eval_episodes)
    covs = [cfg.eval_coverages[i % len(cfg.eval_coverages)] for i in range(n)]
    return [EVAL_SEED_BASE + i for i in range(n)], covs


@torch.no_grad()
def evaluate_dqn(
    policy: DQNPolicy,
    cfg: DQNConfig,
    seeds: list[int],
    coverages: list[float],
    epsilon: float | None = None,
    plan_seed: int = EVAL_SEED_BASE,
    specs: list | None = None,
) -> dict[str, Any]:
    """A DQN policy (its frame stacker kept aside) greedy, or epsilon-greedy with `epsilon` (default
    cfg.eval_epsilon), for one episode per (seed, coverage) with the paper's sparse reward: success, return,
    length, success by coverage, outcomes.
    specs: EpisodeSpecs to play instead (start, target, heading, fire seed and coverage each; the trainer's
    certified evaluation episodes), seeds and coverages then being theirs."""
    env_id, kw = dqn_env_kwargs(cfg, train=False, seed=plan_seed)
    if specs:
        seeds, coverages = [int(sp.seed) for sp in specs], [float(sp.coverage) for sp in specs]
        opts = [
            {"start": tuple(sp.start), "target": tuple(sp.target), "heading": int(sp.heading)}
            | {"fire_seed": int(sp.seed), "coverage": float(sp.coverage)}
            for sp in specs
        ]
    else:
        opts = [{"coverage": float(c)} for c in coverages]
    n = len(seeds)
    env = firenav.make_vec(env_id, n, fire_coverage=0.5, **kw)
    obs, _ = env.reset(seed=list(seeds), options=opts)
    eps = cfg.eval_epsilon if epsilon is None else float(epsilon)
    rng = np.random.default_rng(plan_seed)
    saved = policy.stacker.buf
    policy.stacker.buf = None
    done = np.zeros(n, np.bool_)
    outcome = np.empty(n, dtype=object)
    ret = np.zeros(n)
    length = np.zeros(n, np.int64)
    first = np.ones(n, np.bool_)
    while not done.all():
        state = policy.observe(policy.encode(obs), first)
        first[:] = False
        a = policy.q_values(state).argmax(1)
        rand = rng.random(n) < eps
        a = np.where(rand, rng.integers(0, 5, n), a).astype(np.int64)
        obs, r, term, trunc, info = env.step(a)
        ret += np.where(done, 0.0, r)
        new = (term | trunc) & ~done
        for i in np.flatnonzero(new):
            outcome[i] = info["outcome"][i]
            length[i] = info["steps"][i]
        done |= term | trunc
    policy.stacker.buf = saved
    succ = np.array([o == "success" for o in outcome])
    by_cov = {}
    for c in sorted(set(coverages)):
        m = np.array(coverages) == c
        by_cov[f"{c:g}"] = float(succ[m].mean())
    return {
        "episodes": "certified" if specs else "raw",
        "success": float(succ.mean()),
        "return": float(ret.mean()),
        "length": float(length.mean()),
        "success_by_coverage": by_cov,
        "outcomes": {str(k): int((outcome == k).sum()) for k in set(outcome)},
    }
