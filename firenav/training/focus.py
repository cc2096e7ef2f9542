"""The focus list of a certified training pool, and a pool that draws a set share of its episodes from it
(`PPOConfig.train_pool_focus`, docs/RL_AGENTS.md round 4).

Every pool episode is won by the oracle (that is what certified means). The focus list is those the route rule
loses: the action the `seen_waypoint` route names at every step (`expert_actions`, cut-off routes wait), which
is rl-residual's untrained greedy policy and D* Lite's rule on the agent's own camera memory. Those episodes are
where a residual learner can gain anything, and in a uniform pool they are about one draw in seven.

The route rule is played once per pool, all episodes in vector envs of up to 256, and the list is cached
atomically next to the certified lists (`firenav.bench.certify.cache_dir()`), keyed by the pool's episodes and
the env settings that change what the route rule does.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from typing import Any

import numpy as np

import firenav
from firenav.agents.expert import expert_actions
from firenav.bench.runner import spec_options
from firenav.fire.scenario import EpisodeSpec
from firenav.io import atomic_write_json

FOCUS_VERSION = 1
"""Bumped when what the focus list means changes (its cache entries then miss)."""


def route_rule_outcomes(specs: list[EpisodeSpec], env_kwargs: dict[str, Any], chunk: int = 256) -> np.ndarray:
    """Whether the `seen_waypoint` route rule wins each spec (bool [len(specs)]), greedy, sparse reward, in the
    env of env_kwargs (its sensors aside)."""
    # the route rule reads seen_waypoint alone (its camera memory follows the view cone, not the thermal image):
    # no other sensor is computed
    kw = dict(env_kwargs, sensors=("seen_waypoint",))
    won = np.zeros(len(specs), np.bool_)
    for lo in range(0, len(specs), chunk):
        part = specs[lo : lo + chunk]
        n = len(part)
        env = firenav.make_vec("firenav/Building-v0", n, **kw)
        opts = [spec_options(s) for s in part]
        obs, _ = env.reset(seed=list(range(n)), options=opts)
        done = np.zeros(n, np.bool_)
        while not done.all():
            obs, _, term, trunc, info = env.step(expert_actions(obs["seen_waypoint"]))
            ended = (term | trunc) & ~done
            won[lo : lo + n] |= ended & (info["outcome"] == "success")
            done |= ended
        env.close()
    return won


def focus_list(pool: list[EpisodeSpec], env_kwargs: dict[str, Any], cache: bool = True) -> list[EpisodeSpec]:
    """The pool episodes the route rule loses (in pool order), from the cache when it has them."""
    from firenav.bench.certify import cache_dir

    key = json.dumps(
        {
            "v": FOCUS_VERSION,
            "pool": [asdict(s) for s in pool],
            "env": {k: env_kwargs[k] for k in sorted(env_kwargs) if k != "sensors"},
        },
        sort_keys=True,
        default=list,
    )
    path = cache_dir() / f"focus-{hashlib.sha256(key.encode()).hexdigest()[:16]}.json"
    if cache and path.exists():
        try:
            with open(path, encoding="utf-8") as f:
                idx = json.load(f)["lost"]
            return [pool[int(i)] for i in idx]
        except (OSError, ValueError, KeyError, IndexError, TypeError):
            pass  # a damaged entry: play the pool again
    won = route_rule_outcomes(pool, env_kwargs)
    lost = [int(i) for i in np.flatnonzero(~won)]
    if cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_json(path, {"episodes": len(pool), "lost": lost})
        except OSError:
            pass  # a read-only home: it is played again next time
    return [pool[i] for i in lost]


def mix_pool(
    pool: list[EpisodeSpec], focus: list[EpisodeSpec], fraction: float, max_copies: int = 16
) -> tuple[list[EpisodeSpec], float]:
    """A pool whose uniform draws come from the focus list with probability `fraction` (and from the whole pool
    otherwise): `a` copies of the pool and `b` of the focus list, the integers a <= max_copies and b that come
    nearest; returns (the mixed pool, the share it realises, b|F| / (a|P| + b|F|)). The env draws uniformly
    from a pool list, so this needs no change to the env and its state (and resume) stay as they are."""
    if not 0.0 <= fraction < 1.0:
        raise ValueError(f"train_pool_focus must be a fraction in [0, 1), got {fraction!r}")
    if fraction == 0.0:
        return list(pool), 0.0
    if not pool or not focus:
        raise ValueError("train_pool_focus > 0 needs a non-empty pool and focus list (the route rule lost none?)")
    P, Fn = len(pool), len(focus)
    best = None
    for a in range(1, max_copies + 1):
        # b |F| / (a |P| + b |F|) = f  <=>  b = f a |P| / ((1 - f) |F|)
        ideal = fraction * a * P / ((1.0 - fraction) * Fn)
        for b in {max(1, int(np.floor(ideal))), max(1, int(np.ceil(ideal)))}:
            share = b * Fn / (a * P + b * Fn)
            err = abs(share - fraction)
            if best is None or err < best[0] - 1e-12:
                best = (err, a, b, share)
    _, a, b, share = best
    return list(pool) * a + list(focus) * b, float(share)
