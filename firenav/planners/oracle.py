"""The oracle: exact space-time search over an episode's actual future fire.

The fire never depends on the agent, so `fire_rollout` (what `EpisodeContext.future_fire()` returns) gives
the burn state and temperature at every agent step. The search is breadth-first over time layers t = 0, 1,
... of states (floor, row, col, heading), with the env's exact step semantics (`firenav.env.kernels`):

1. from state s at step t take an action (an edge of the state graph, or a bump: stay put);
2. the move fails (burnt) if the cell entered or the furniture jumped over burns in slice t;
3. reaching the target cell is success after t + 1 steps (the fire does not advance);
4. otherwise the fire advances to slice t + 1; the agent is burnt if its cell burns then;
5. the heat dose grows by the same ISO 13571 convective FED term the env adds (`convective_fed_per_min`),
   incapacitated at >= 1; after max_steps steps without success the episode is a timeout.

Per (t, state) only the lowest dose is kept: two agents in the same state at the same time face the same
future, so the lower dose dominates. The search is therefore exact: the first layer that reaches the target
gives the fewest agent steps of any successful action sequence (the optimal length for SPL), and if no layer
does, no action sequence can succeed (the episode is unsolvable).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import numba as nb
import numpy as np

from firenav.env.kernels import convective_fed_per_min
from firenav.fire.kernels import BURNING
from firenav.fire.scenario import EpisodeSpec, FireScenario, FireTimeline, fire_rollout
from firenav.planners.graph import StateGraph, n_options, option, state_graph
from firenav.world.building import Building


@dataclass(frozen=True)
class OracleResult:
    """Best achievable outcome of one episode."""

    solvable: bool
    length: int | None
    """Fewest agent steps to the target (None when unsolvable)."""
    states: np.ndarray | None
    """int64 [length + 1] states of an optimal path (consecutive equal states: standing still)."""
    actions: np.ndarray | None
    """int8 [length]: the actions to execute."""
    heat_dose: float | None
    """Heat dose on arrival along that path."""


@nb.njit(cache=True, nogil=True)
def _search(indptr, dst, via, act, bump, burn, temp, start, goal_cell, max_steps, dose_per_step):
    """Returns (length or -1, actions int8 [length], dose)."""
    nt = burn.shape[0]
    ncells = burn.shape[1] * burn.shape[2] * burn.shape[3]
    n = ncells * 4
    horizon = min(max_steps, nt - 1)
    empty = np.zeros(0, np.int8)
    b = burn.reshape(nt, ncells)
    tp = temp.reshape(nt, ncells)
    # like the env, the start pose counts as alive even if its cell burns at step 0 (the agent may step off)
    if start >> 2 == goal_cell:
        return 0, empty, 0.0
    parent = np.empty((horizon + 1, n), np.int32)
    pact = np.empty((horizon + 1, n), np.int8)
    cur_d = np.full(n, np.inf)
    nxt_d = np.full(n, np.inf)
    cur = np.empty(n, np.int64)
    nxt = np.empty(n, np.int64)
    # the dose rate of a cell at a slice is the same for every state that enters it: computed once (the pow
    # dominated the search at low coverage, where many states are alive)
    fed = np.empty(ncells, np.float64)
    fed_slice = np.full(ncells, -1, np.int64)
    cur[0] = start
    cur_d[start] = 0.0
    ncur = 1
    for t in range(horizon):
        nn = 0
        for i in range(ncur):
            s = cur[i]
            d = cur_d[s]
            lo, hi, nopt = n_options(s, indptr, bump)
            for k in range(nopt):
                s2, w, a = option(s, k, lo, hi, dst, via, act, bump)
                c2 = s2 >> 2
                if b[t, c2] == BURNING or (w >= 0 and b[t, w] == BURNING):
                    continue
                if c2 == goal_cell:
                    # success after t + 1 steps: trace back
                    L = t + 1
                    acts = np.empty(L, np.int8)
                    acts[t] = a
                    x = s
                    for tt in range(t, 0, -1):
                        acts[tt - 1] = pact[tt, x]
                        x = parent[tt, x]
                    return L, acts, d
                if b[t + 1, c2] == BURNING:
                    continue
                if fed_slice[c2] != t + 1:
                    fed[c2] = convective_fed_per_min(tp[t + 1, c2])
                    fed_slice[c2] = t + 1
                d2 = d + fed[c2] * dose_per_step
                if d2 >= 1.0:
                    continue
                if d2 < nxt_d[s2]:
                    if nxt_d[s2] == np.inf:
                        nxt[nn] = s2
                        nn += 1
                    nxt_d[s2] = d2
                    parent[t + 1, s2] = s
                    pact[t + 1, s2] = a
        if nn == 0:
            return -1, empty, 0.0
        for i in range(ncur):
            cur_d[cur[i]] = np.inf
        cur, nxt = nxt, cur
        cur_d, nxt_d = nxt_d, cur_d
        ncur = nn
    return -1, empty, 0.0


def solve(
    graph: StateGraph, spec: EpisodeSpec, timeline: FireTimeline, max_steps: int, dose_min_per_step: float
) -> OracleResult:
    """Space-time search of one episode over its fire timeline (slices 0..T, T >= max_steps for exactness)."""
    start = graph.state(*spec.start, spec.heading)
    goal = graph.cell(*spec.target)
    burn = np.ascontiguousarray(timeline.burn)
    temp = np.ascontiguousarray(timeline.temp)
    L, acts, dose = _search(
        graph.indptr,
        graph.dst,
        graph.via,
        graph.act,
        graph.bump_action,
        burn,
        temp,
        int(start),
        int(goal),
        int(max_steps),
        float(dose_min_per_step),
    )
    if L < 0:
        return OracleResult(False, None, None, None, None)
    states = np.empty(L + 1, np.int64)
    states[0] = start
    for i, a in enumerate(acts):  # one lookup per path step
        states[i + 1] = graph.step(int(states[i]), int(a))
    return OracleResult(True, int(L), states, acts.astype(np.int8), float(dose + 0.0))


_CACHE: OrderedDict[tuple, tuple[Building, OracleResult]] = OrderedDict()
_CACHE_SIZE = 64


def solve_episode(
    building: Building,
    spec: EpisodeSpec,
    scenario: FireScenario,
    max_steps: int,
    dose_min_per_step: float,
    timeline: FireTimeline | None = None,
    timeline_fn: Callable[[], FireTimeline] | None = None,
) -> OracleResult:
    """`solve` over the episode's fire: `timeline`, else `timeline_fn()` (e.g. `EpisodeContext.future_fire`),
    else `fire_rollout` of the spec for max_steps. Memoised per process for the last episodes (the fire is a
    function of building, spec and scenario), so the harness's solvability label and the oracle agent share
    one search."""
    key = (id(building), spec, scenario, int(max_steps), float(dose_min_per_step))
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is building:
        _CACHE.move_to_end(key)
        return hit[1]
    if timeline is None and timeline_fn is not None:
        timeline = timeline_fn()
    if timeline is None:
        timeline = fire_rollout(building.kind, building.cell_m, spec, scenario, int(max_steps))
    res = solve(state_graph(building), spec, timeline, max_steps, dose_min_per_step)
    _CACHE[key] = (building, res)
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return res
