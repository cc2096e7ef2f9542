"""The privileged oracle teacher of the PPO trainer (`PPOConfig.teacher = 'oracle'`; training only).

One backward program per episode (`firenav.planners.oracle_policy.policy_table` over the episode's actual future
fire, `EpisodeContext.future_fire()`), computed when a training env resets; every label after that is a
look-up at the env's (t, state). The label keeps the observed route's action (`seen_waypoint`, the rule the
residual student starts from) wherever that action still wins within `slack` steps of the oracle's best, and
departs to the oracle's action only where the route's action loses, so the student is shown where leaving
the route pays. Where nothing wins any more the label is the route's action (flagged).

A student that sees only what it has seen learns the best action given its observations from a teacher that
knows the future ("learning by cheating", Chen et al. 2019, CoRL); the network never reads the teacher.
"""

from __future__ import annotations

import dataclasses
import time
from collections import OrderedDict
from typing import Any

import numpy as np

from firenav.agents.expert import env_context
from firenav.planners.graph import state_graph
from firenav.planners.oracle_policy import PolicyTable, policy_table, teacher_label, winning_set

KEPT, DEPARTED, LOST = 0, 1, 2
"""Label flags: the route's action kept, an oracle departure from it, no winning action (the route's kept)."""
SET_SHIFT = 8
"""labels='set': the label is action | (winning-set mask << SET_SHIFT) in one int64 (`split_labels`)."""


def split_labels(teacher: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(actions, 5-bit winning-set masks) of labels made with sets."""
    return teacher & ((1 << SET_SHIFT) - 1), teacher >> SET_SHIFT


class OracleTeacher:
    """Oracle tables for the envs of one `FireVectorEnv`, and their labels at the envs' current states."""

    def __init__(self, env: Any, slack: int = 0, horizon: int = 0, cache: int = 0, sets: bool = False) -> None:
        self.env = env
        #: also label with the set of actions that still win (within slack): the student learns to put its mass
        #: on that set, i.e. the action most likely to keep the episode winnable given what it observes
        self.sets = bool(sets)
        self.slack = int(slack)
        #: steps the programs look ahead from each episode's start (0: the env's max_steps, exact); a shorter
        #: horizon labels states after it, and routes that win only after it, as lost (the route's action)
        self.horizon = int(horizon) if horizon else int(env.config.max_steps)
        self.tables: list[PolicyTable | None] = [None] * env.num_envs
        #: the last `cache` episodes' tables by spec (a pool episode comes back; its fire is a function of it)
        self.cache_size = int(cache)
        self._cache: OrderedDict[Any, PolicyTable] = OrderedDict()
        #: seconds in the fire replays and the programs, and how many (docs/RL_AGENTS.md); not state
        self.timing = {"rollout": 0.0, "program": 0.0, "episodes": 0, "hits": 0}
        self.counts = np.zeros(3, np.int64)

    def reset(self, ids: Any = None) -> None:
        """Solve the current episodes of envs `ids` (default all), right after they reset."""
        core = self.env.core
        for b in range(self.env.num_envs) if ids is None else ids:
            b = int(b)
            ctx = env_context(self.env, b)
            key = (id(ctx.building), dataclasses.replace(ctx.spec, heading=0))  # the fire ignores the heading
            hit = self._cache.get(key) if self.cache_size else None
            if hit is not None:
                self._cache.move_to_end(key)
                self.tables[b] = hit
                self.timing["hits"] += 1
                continue
            t0 = time.perf_counter()
            timeline = ctx.future_fire(self.horizon)
            t1 = time.perf_counter()
            self.tables[b] = policy_table(
                state_graph(ctx.building), ctx.spec, timeline, self.horizon, float(core._dose_min_per_step)
            )
            self.timing["rollout"] += t1 - t0
            self.timing["program"] += time.perf_counter() - t1
            self.timing["episodes"] += 1
            if self.cache_size:
                self._cache[key] = self.tables[b]
                while len(self._cache) > self.cache_size:
                    self._cache.popitem(last=False)

    def labels(self, route: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(int64 [N] labels, int8 [N] flags KEPT / DEPARTED / LOST) at every env's current (t, state), given the
        route's actions `route` [N]; with sets the labels carry their winning sets (`split_labels`)."""
        core = self.env.core
        n = self.env.num_envs
        out = np.empty(n, np.int64)
        flags = np.empty(n, np.int8)
        _, nh, nw = core.shape
        state = ((core.pos[:, 0] * nh + core.pos[:, 1]) * nw + core.pos[:, 2]) * 4 + core.heading
        for b in range(n):  # one look-up per env: the programs ran at reset
            tab = self.tables[b]
            if tab is None:
                raise RuntimeError(f"OracleTeacher.labels: env {b} was never reset")
            g = state_graph(core.buildings[b])
            a, f = teacher_label(
                tab.value, tab.action, tab.code, tab.goal_cell, g.indptr, g.dst, g.via, g.act, g.bump_action,
                int(core.t[b]), int(state[b]), int(route[b]), self.slack,
            )  # fmt: skip
            out[b] = a
            flags[b] = f
            if self.sets:  # where nothing wins the set is the route's action alone
                m = winning_set(
                    tab.value, tab.code, tab.goal_cell, g.indptr, g.dst, g.via, g.act, g.bump_action,
                    int(core.t[b]), int(state[b]), self.slack,
                )  # fmt: skip
                out[b] |= (m if m else 1 << int(route[b])) << SET_SHIFT
        np.add.at(self.counts, flags, 1)
        return out, flags
