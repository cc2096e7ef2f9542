"""The oracle's policy for every state: a backward dynamic program over an episode's actual future fire.

`firenav.planners.oracle` searches forward from the start and returns one optimal path. A privileged teacher
for a learner (issue 24, "learning by cheating": Chen et al. 2019) needs the oracle's action in whatever state
the *student* has walked into, so this module solves the same space-time problem backward, once per episode,
for every (t, state) at once:

    V[t, s] = fewest further agent steps from state s after t steps to the target without burning
    A[t, s] = an action achieving V[t, s]

with exactly the env's step semantics as `oracle._search` applies them (the same graph and option helpers,
`graph.n_options` / `graph.option`): a move fails if the cell entered or the furniture jumped over burns in
slice t; entering the target cell is success after that step; otherwise the agent burns if its cell burns in
slice t + 1; after max_steps steps the episode is a timeout (V[max_steps, .] = unreachable).

**The heat dose.** The forward search keeps the lowest dose per (t, state) and prunes any path whose dose
reaches 1 (incapacitated). A backward value cannot carry the dose already taken, so here it enters in two
exact-where-possible ways:
1. a single step whose own dose reaches 1 is refused (dose only grows, so no path can take it);
2. ties in V are broken by the lowest dose to go: `D[t, s]` is the least heat dose among the fewest-step
   paths (a lexicographic (steps, dose) program, exact for that order).

V therefore relaxes the dose limit: V[0, start] <= the forward search's length, with equality exactly when
the fewest-step paths' least dose D[0, start] is below 1 (`policy_table` reports D[0, start]; the measured
share of certified episodes where they differ is in docs/RL_AGENTS.md, "privileged teacher").

States with no winning action (V = UNREACHABLE, A = -1) are flagged; `OracleTeacher`'s callers label them
with a fallback (the trainer uses the `seen_waypoint` route's action). States on the target cell have V = 0
and A = -1 (the episode has ended there).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba as nb
import numpy as np

from firenav.env.kernels import convective_fed_per_min
from firenav.fire.kernels import BURNING
from firenav.fire.scenario import EpisodeSpec, FireTimeline
from firenav.planners.graph import StateGraph, n_options, option

UNREACHABLE = np.int16(32767)
"""V of a state from which no action sequence reaches the target (within the steps left)."""

# per (slice, cell) codes kept for the labels' look-ups (`option_value`): burning now, a lethal one-step dose
_BURN = np.uint8(1)
_LETHAL = np.uint8(2)


@dataclass(frozen=True, eq=False)
class PolicyTable:
    """The oracle's value and action for every (t, state) of one episode (see the module docstring)."""

    value: np.ndarray
    """int16 [horizon + 1, N]: fewest further steps to the target (UNREACHABLE: none)."""
    action: np.ndarray
    """int8 [horizon + 1, N]: an action achieving `value` (-1 where unreachable or on the target)."""
    code: np.ndarray
    """uint8 [horizon + 1, cells]: bit 1 the cell burns in that slice, bit 2 entering it then is a lethal dose."""
    goal_cell: int
    start: int
    start_dose: float
    """D[0, start]: the least heat dose among the fewest-step paths from the start (inf: unreachable); the DP's
    length equals the forward oracle's exactly when this is below 1."""

    @property
    def horizon(self) -> int:
        return int(self.value.shape[0] - 1)

    @property
    def nbytes(self) -> int:
        return int(self.value.nbytes + self.action.nbytes + self.code.nbytes)

    def start_value(self) -> int | None:
        v = int(self.value[0, self.start])
        return None if v == int(UNREACHABLE) else v


@nb.njit(cache=True, nogil=True)
def _codes(burn, temp, cells, dose_per_step):
    """Per (slice, cell): the code bits (burning; a lethal one-step dose) and the one-step dose of entering it.
    The dose is computed for `cells` only (the cells some move enters): its pow was half the program's time."""
    nt = burn.shape[0]
    ncells = burn.shape[1] * burn.shape[2] * burn.shape[3]
    b = burn.reshape(nt, ncells)
    tp = temp.reshape(nt, ncells)
    code = np.zeros((nt, ncells), np.uint8)
    fed = np.zeros((nt, ncells), np.float32)
    ambient = convective_fed_per_min(20.0) * dose_per_step
    for t in range(nt):
        for c in range(ncells):
            if b[t, c] == BURNING:
                code[t, c] = _BURN
        for i in range(cells.shape[0]):
            c = cells[i]
            x = tp[t, c]
            d = ambient if x <= 20.0 else convective_fed_per_min(x) * dose_per_step
            fed[t, c] = d
            if d >= 1.0:
                code[t, c] |= _LETHAL
    return code, fed


@nb.njit(cache=True, nogil=True, inline="always")
def _step_ok(code, t, c2, w, goal_cell):
    """Whether a move into cell c2 (over furniture cell w, or -1) at step t survives, and whether it wins."""
    if code[t, c2] & _BURN or (w >= 0 and code[t, w] & _BURN):
        return False, False
    if c2 == goal_cell:
        return True, True
    if code[t + 1, c2] & (_BURN | _LETHAL):
        return False, False
    return True, False


@nb.njit(cache=True, nogil=True)
def _backward(indptr, dst, via, act, bump, states, code, fed_step, goal_cell, horizon):
    """V, A over t = horizon .. 0 and the dose-to-go row of t = 0 (see the module docstring); `states`: the
    states with a move (the others stay unreachable)."""
    n = indptr.shape[0] - 1
    V = np.full((horizon + 1, n), UNREACHABLE, np.int16)
    A = np.full((horizon + 1, n), -1, np.int8)
    d_next = np.full(n, np.inf)
    d_cur = np.full(n, np.inf)
    for h in range(4):
        V[:, goal_cell * 4 + h] = 0
        d_next[goal_cell * 4 + h] = 0.0
    for t in range(horizon - 1, -1, -1):
        for i in range(states.shape[0]):
            s = states[i]
            if s >> 2 == goal_cell:
                d_cur[s] = 0.0
                continue
            lo, hi, nopt = n_options(s, indptr, bump)
            best = np.int32(UNREACHABLE)
            bd = np.inf
            ba = -1
            for k in range(nopt):
                s2, w, a = option(s, k, lo, hi, dst, via, act, bump)
                c2 = s2 >> 2
                ok, win = _step_ok(code, t, c2, w, goal_cell)
                if not ok:
                    continue
                if win:
                    v = np.int32(1)
                    d = 0.0
                else:
                    v2 = V[t + 1, s2]
                    if v2 == UNREACHABLE:
                        continue
                    v = np.int32(v2) + 1
                    d = fed_step[t + 1, c2] + d_next[s2]
                if v < best or (v == best and d < bd):
                    best, bd, ba = v, d, a
            V[t, s] = best
            A[t, s] = ba
            d_cur[s] = bd
        d_cur, d_next = d_next, d_cur
    return V, A, d_next


@functools.lru_cache(maxsize=16)
def _moving(graph: StateGraph) -> tuple[np.ndarray, np.ndarray]:
    """The states with at least one move, and the cells some move enters (per graph)."""
    has = (np.diff(graph.indptr) > 0) | (graph.bump_action >= 0)
    return np.flatnonzero(has).astype(np.int64), np.unique(graph.dst >> 2).astype(np.int64)


def policy_table(
    graph: StateGraph, spec: EpisodeSpec, timeline: FireTimeline, max_steps: int, dose_min_per_step: float
) -> PolicyTable:
    """The backward program of one episode over its fire timeline (slices 0..T; exact when T >= max_steps)."""
    burn = np.ascontiguousarray(timeline.burn)
    temp = np.ascontiguousarray(timeline.temp)
    shape = graph.shape
    if burn.ndim != 4 or burn.shape[1:] != shape or temp.shape != burn.shape:
        raise ValueError(
            f"policy_table: the timeline's burn {burn.shape} / temp {temp.shape} do not match the building's "
            f"[T + 1, {shape[0]}, {shape[1]}, {shape[2]}]"
        )
    if burn.shape[0] < 2:
        raise ValueError(f"policy_table: the timeline needs at least 2 slices, got {burn.shape[0]}")
    if int(max_steps) < 1:
        raise ValueError(f"policy_table: max_steps must be >= 1, got {max_steps}")
    if not np.isfinite(dose_min_per_step) or dose_min_per_step < 0:
        raise ValueError(f"policy_table: dose_min_per_step must be a finite number >= 0, got {dose_min_per_step}")
    for what, cell in (("start", spec.start), ("target", spec.target)):
        if len(cell) != 3 or not all(0 <= int(x) < n for x, n in zip(cell, shape, strict=True)):
            raise ValueError(f"policy_table: the spec's {what} {tuple(cell)} is outside the building {shape}")
    horizon = min(int(max_steps), burn.shape[0] - 1)
    goal = graph.cell(*spec.target)
    start = graph.state(*spec.start, spec.heading)
    states, cells = _moving(graph)
    code, fed = _codes(burn, temp, cells, float(dose_min_per_step))
    V, A, d0 = _backward(
        graph.indptr, graph.dst, graph.via, graph.act, graph.bump_action, states, code, fed, int(goal), horizon
    )
    return PolicyTable(V, A, code[: horizon + 1].copy(), int(goal), int(start), float(d0[start]))


@nb.njit(cache=True, nogil=True)
def option_value(value, code, goal_cell, indptr, dst, via, act, bump, t, s, a):
    """V after taking action a in state s at step t, plus one (1: it wins now; UNREACHABLE: it loses)."""
    lo = indptr[s]
    hi = indptr[s + 1]
    s2 = s
    w = -1
    for e in range(lo, hi):  # an action that is no edge bumps: the agent stays put
        if act[e] == a:
            s2 = dst[e]
            w = via[e]
            break
    if t >= value.shape[0] - 1:
        return np.int32(UNREACHABLE)
    ok, win = _step_ok(code, t, s2 >> 2, w, goal_cell)
    if not ok:
        return np.int32(UNREACHABLE)
    if win:
        return np.int32(1)
    v2 = value[t + 1, s2]
    if v2 == UNREACHABLE:
        return np.int32(UNREACHABLE)
    return np.int32(v2) + 1


@nb.njit(cache=True, nogil=True)
def teacher_label(value, action, code, goal_cell, indptr, dst, via, act, bump, t, s, route, slack):
    """The oracle teacher's label at (t, s) given the route's action `route` (`OracleTeacher`):
    the route's action when it still wins within V[t, s] + slack steps (slack < 0: whenever it still wins at
    all), else the table's action; the route's action too where nothing wins (returns (label, flag): flag 0
    the route kept, 1 an oracle departure, 2 no winning action)."""
    t = min(t, value.shape[0] - 1)
    v = value[t, s]
    if v == UNREACHABLE or action[t, s] < 0:
        return route, 2
    vr = option_value(value, code, goal_cell, indptr, dst, via, act, bump, t, s, route)
    if vr != UNREACHABLE and (slack < 0 or vr <= np.int32(v) + slack):
        return route, 0
    return np.int64(action[t, s]), 1


@nb.njit(cache=True, nogil=True)
def winning_set(value, code, goal_cell, indptr, dst, via, act, bump, t, s, slack):
    """Bit mask over the 5 actions of those that still win at (t, s) within V[t, s] + slack steps (slack < 0:
    that still win at all); 0 where nothing wins. The set-valued label of `OracleTeacher` (labels='set')."""
    t = min(t, value.shape[0] - 1)
    v = value[t, s]
    if v == UNREACHABLE:
        return 0
    m = 0
    for a in range(5):
        va = option_value(value, code, goal_cell, indptr, dst, via, act, bump, t, s, a)
        if va != UNREACHABLE and (slack < 0 or va <= np.int32(v) + slack):
            m |= 1 << a
    return m


@nb.njit(cache=True, nogil=True)
def _follow(value, action, code, goal_cell, indptr, dst, via, act, bump, t, s):
    """Play the table's actions from (t, s) on the graph: (steps, won)."""
    n = 0
    while True:
        if t >= value.shape[0] - 1:
            return n, False
        a = action[t, s]
        if a < 0:
            return n, s >> 2 == goal_cell
        lo = indptr[s]
        hi = indptr[s + 1]
        s2 = s
        w = -1
        for e in range(lo, hi):
            if act[e] == a:
                s2 = dst[e]
                w = via[e]
                break
        ok, win = _step_ok(code, t, s2 >> 2, w, goal_cell)
        n += 1
        if not ok:
            return n, False
        if win:
            return n, True
        s = s2
        t += 1


def follow(graph: StateGraph, table: PolicyTable, t: int, s: int) -> tuple[int, bool]:
    """Steps taken and success when the table's actions are played from (t, s) (the DP's own check; the env's
    check is tests/test_oracle_policy.py)."""
    return _follow(
        table.value, table.action, table.code, table.goal_cell, graph.indptr, graph.dst, graph.via, graph.act,
        graph.bump_action, int(t), int(s),
    )  # fmt: skip
