"""Graph searches over the state graph (numba): BFS, DFS, Dijkstra and A*, with reusable scratch arrays.

All searches take a flat bool mask of blocked cells (e.g. burning ones): an edge is usable when neither the
cell it enters nor the furniture cell it jumps over is blocked. The goal is a cell (any heading). Dijkstra and
A* optionally add a per-cell entry cost (>= 0) to the unit step cost (risk-aware planning).

A*'s heuristic is the position-only geodesic distance to the goal cell (`position_heuristic`: BFS over
walkable cells with 4-neighbour steps, stairs links and furniture jumps, fire ignored): every state-graph
edge either keeps the cell (turns) or moves along one position-graph edge, and every edge costs >= 1, so it
is admissible and consistent, and it accounts for floors exactly (the way to another floor goes through
its stairs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from firenav.planners.graph import StateGraph
from firenav.world.cells import WALKABLE, CellKind
from firenav.world.geodesic import UNREACHABLE, distance_field
from firenav.world.motion import DC as _DC
from firenav.world.motion import DR as _DR
from firenav.world.motion import stairs_partner

_WALK = WALKABLE.copy()
_FURN = np.uint8(CellKind.FURNITURE)


@dataclass(frozen=True)
class Plan:
    """A path over the state graph: states[0] is the start, states[-1] is on the goal cell."""

    states: np.ndarray
    """int64 [L + 1] state indices."""
    actions: np.ndarray
    """int8 [L]: actions[i] leads from states[i] to states[i + 1]."""
    cost: float
    """Sum of edge costs (= L agent steps when no extra cost was used)."""
    expanded: int = 0
    """Nodes the search expanded (popped), for diagnostics."""

    def __len__(self) -> int:
        return int(self.actions.shape[0])


# --- binary heap on parallel arrays, lexicographic (k1, k2) keys ---------------------------------------------


@nb.njit(cache=True, nogil=True, inline="always")
def _less(a1: float, a2: float, b1: float, b2: float) -> bool:
    return a1 < b1 or (a1 == b1 and a2 < b2)


@nb.njit(cache=True, nogil=True)
def heap_push(hk1: np.ndarray, hk2: np.ndarray, hv: np.ndarray, size: int, k1: float, k2: float, v: int) -> int:
    """Push (k1, k2, v); returns the new size."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if _less(k1, k2, hk1[p], hk2[p]):
            hk1[i], hk2[i], hv[i] = hk1[p], hk2[p], hv[p]
            i = p
        else:
            break
    hk1[i], hk2[i], hv[i] = k1, k2, v
    return size + 1


@nb.njit(cache=True, nogil=True)
def heap_pop(hk1: np.ndarray, hk2: np.ndarray, hv: np.ndarray, size: int) -> tuple[float, float, int, int]:
    """Pop the smallest entry: (k1, k2, v, new size). size must be > 0."""
    k1, k2, v = hk1[0], hk2[0], hv[0]
    size -= 1
    if size > 0:
        x1, x2, xv = hk1[size], hk2[size], hv[size]
        i = 0
        while True:
            lc = 2 * i + 1
            if lc >= size:
                break
            m = lc
            rr = lc + 1
            if rr < size and _less(hk1[rr], hk2[rr], hk1[lc], hk2[lc]):
                m = rr
            if _less(hk1[m], hk2[m], x1, x2):
                hk1[i], hk2[i], hv[i] = hk1[m], hk2[m], hv[m]
                i = m
            else:
                break
        hk1[i], hk2[i], hv[i] = x1, x2, xv
    return k1, k2, v, size


# --- searches ---------------------------------------------------------------------------------------------


@nb.njit(cache=True, nogil=True, inline="always")
def _usable(e: int, dst: np.ndarray, via: np.ndarray, blocked: np.ndarray) -> bool:
    if blocked[dst[e] >> 2]:
        return False
    w = via[e]
    return w < 0 or not blocked[w]


@nb.njit(cache=True, nogil=True)
def _bfs(indptr, dst, via, blocked, start, goal_cell, mark, stamp, parent, queue):
    mark[start] = stamp
    parent[start] = -1
    if start >> 2 == goal_cell:
        return start, 0
    head = 0
    tail = 1
    queue[0] = start
    while head < tail:
        s = queue[head]
        head += 1
        for e in range(indptr[s], indptr[s + 1]):
            v = dst[e]
            if mark[v] == stamp or not _usable(e, dst, via, blocked):
                continue
            mark[v] = stamp
            parent[v] = e
            if v >> 2 == goal_cell:
                return v, head
            queue[tail] = v
            tail += 1
    return -1, head


@nb.njit(cache=True, nogil=True)
def _dfs(indptr, dst, via, blocked, start, goal_cell, mark, stamp, parent, stack_s, stack_e):
    mark[start] = stamp
    parent[start] = -1
    if start >> 2 == goal_cell:
        return start, 0
    top = 0
    stack_s[0] = start
    stack_e[0] = indptr[start]
    n = 1
    while top >= 0:
        s = stack_s[top]
        e = stack_e[top]
        if e >= indptr[s + 1]:
            top -= 1
            continue
        stack_e[top] = e + 1
        v = dst[e]
        if mark[v] == stamp or not _usable(e, dst, via, blocked):
            continue
        mark[v] = stamp
        parent[v] = e
        n += 1
        if v >> 2 == goal_cell:
            return v, n
        top += 1
        stack_s[top] = v
        stack_e[top] = indptr[v]
    return -1, n


@nb.njit(cache=True, nogil=True)
def _astar(
    indptr, dst, via, blocked, cost, use_cost, hcell, start, goal_cell, mark, closed, stamp, g, parent, hk1, hk2, hv
):
    """A* (Dijkstra with hcell = 0). Ties on f go to the larger g. Returns (goal state or -1, expansions)."""
    mark[start] = stamp
    g[start] = 0.0
    parent[start] = -1
    h0 = hcell[start >> 2]
    if not h0 < np.inf:
        return -1, 0
    size = heap_push(hk1, hk2, hv, 0, h0, 0.0, start)
    n_exp = 0
    while size > 0:
        k1, k2, s, size = heap_pop(hk1, hk2, hv, size)
        if closed[s] == stamp:
            continue
        closed[s] = stamp
        n_exp += 1
        if s >> 2 == goal_cell:
            return s, n_exp
        gs = g[s]
        for e in range(indptr[s], indptr[s + 1]):
            v = dst[e]
            if closed[v] == stamp or not _usable(e, dst, via, blocked):
                continue
            cv = v >> 2
            hv_ = hcell[cv]
            if not hv_ < np.inf:
                continue
            ng = gs + 1.0
            if use_cost:
                ng += cost[cv]
            if mark[v] != stamp or ng < g[v]:
                mark[v] = stamp
                g[v] = ng
                parent[v] = e
                size = heap_push(hk1, hk2, hv, size, ng + hv_, -ng, v)
    return -1, n_exp


@nb.njit(cache=True, nogil=True)
def _reachable(kind, blocked, start_cell, goal_cell, mark, stamp, queue):
    """Position-level BFS (4-neighbour steps, furniture jumps, stairs links; entering blocked cells or jumping
    over blocked furniture not allowed): can the goal cell be reached at all? A superset of the state graph's
    moves (stairs do not pre-empt furniture jumps here), so False is exact."""
    nf, nh, nw = kind.shape
    if start_cell == goal_cell:
        return True
    mark[start_cell] = stamp
    queue[0] = start_cell
    head = 0
    tail = 1
    while head < tail:
        idx = queue[head]
        head += 1
        f = idx // (nh * nw)
        r = (idx // nw) % nh
        c = idx % nw
        for h in range(5):
            if h < 4:
                r1 = r + _DR[h]
                c1 = c + _DC[h]
                if r1 < 0 or r1 >= nh or c1 < 0 or c1 >= nw:
                    continue
                k1 = kind[f, r1, c1]
                nxt = (f * nh + r1) * nw + c1
                if not _WALK[k1]:
                    if k1 != _FURN or blocked[nxt]:
                        continue
                    r1 += _DR[h]
                    c1 += _DC[h]
                    if r1 < 0 or r1 >= nh or c1 < 0 or c1 >= nw or not _WALK[kind[f, r1, c1]]:
                        continue
                    nxt = (f * nh + r1) * nw + c1
            else:
                f2 = stairs_partner(kind, f, r, c)
                if f2 < 0:
                    continue
                nxt = (f2 * nh + r) * nw + c
            if blocked[nxt] or mark[nxt] == stamp:
                continue
            if nxt == goal_cell:
                return True
            mark[nxt] = stamp
            queue[tail] = nxt
            tail += 1
    return False


@nb.njit(cache=True, nogil=True)
def _trace(goal, parent, act, src):
    n = 0
    s = goal
    while parent[s] >= 0:
        n += 1
        s = src[parent[s]]
    states = np.empty(n + 1, np.int64)
    actions = np.empty(n, np.int8)
    s = goal
    i = n
    states[n] = goal
    while parent[s] >= 0:
        e = parent[s]
        i -= 1
        actions[i] = act[e]
        s = src[e]
        states[i] = s
    return states, actions


def position_heuristic(graph: StateGraph, goal: tuple[int, int, int]) -> np.ndarray:
    """float64 [cells]: fire-free geodesic moves to `goal` (inf where unreachable); admissible for A*."""
    d = distance_field(graph.building.kind, np.asarray(goal, dtype=np.int64).reshape(1, 3)).reshape(-1)
    out = d.astype(np.float64)
    out[d >= UNREACHABLE] = np.inf
    return out


class GraphSearch:
    """BFS / DFS / Dijkstra / A* over one state graph, reusing scratch arrays between calls (not thread-safe)."""

    def __init__(self, graph: StateGraph) -> None:
        self.graph = graph
        n = graph.num_states
        cap = graph.num_edges + n + 1
        self._mark = np.zeros(n, np.int32)
        self._closed = np.zeros(n, np.int32)
        self._stamp = 0
        self._g = np.zeros(n, np.float64)
        self._parent = np.full(n, -1, np.int32)
        self._queue = np.zeros(n + 1, np.int64)
        self._stack_e = np.zeros(n + 1, np.int64)
        self._hk1 = np.zeros(cap, np.float64)
        self._hk2 = np.zeros(cap, np.float64)
        self._hv = np.zeros(cap, np.int64)
        self._zero_h = np.zeros(graph.num_cells, np.float64)
        self._no_cost = np.zeros(1, np.float64)
        self._no_block = np.zeros(graph.num_cells, np.bool_)
        self._cmark = np.zeros(graph.num_cells, np.int32)
        self._cstamp = 0
        self._kind = np.ascontiguousarray(graph.building.kind, dtype=np.uint8)
        self.last_expanded = 0

    def _next_stamp(self) -> int:
        self._stamp += 1
        if self._stamp >= 2**31 - 1:
            self._mark[:] = 0
            self._closed[:] = 0
            self._stamp = 1
        return self._stamp

    def _blocked(self, blocked: np.ndarray | None) -> np.ndarray:
        if blocked is None:
            return self._no_block
        b = np.asarray(blocked, dtype=np.bool_).reshape(-1)
        if b.shape[0] != self.graph.num_cells:
            raise ValueError(f"blocked mask must have {self.graph.num_cells} cells, got {b.shape[0]}")
        return np.ascontiguousarray(b)

    def _plan(self, goal: int, cost: float | None, expanded: int) -> Plan | None:
        self.last_expanded = int(expanded)
        if goal < 0:
            return None
        g = self.graph
        states, actions = _trace(goal, self._parent, g.act, g.src)
        return Plan(states, actions, float(len(actions)) if cost is None else float(cost), int(expanded))

    def reachable(self, start: int, goal_cell: int, blocked: np.ndarray | None = None) -> bool:
        """Cheap exact test (position-level BFS) that rules out a path; True means one may exist."""
        self._cstamp += 1
        if self._cstamp >= 2**31 - 1:
            self._cmark[:] = 0
            self._cstamp = 1
        return bool(
            _reachable(
                self._kind,
                self._blocked(blocked),
                int(start) >> 2,
                int(goal_cell),
                self._cmark,
                self._cstamp,
                self._queue,
            )
        )

    def bfs(self, start: int, goal_cell: int, blocked: np.ndarray | None = None) -> Plan | None:
        """Breadth-first search: a fewest-steps path, or None."""
        g = self.graph
        goal, n = _bfs(
            g.indptr,
            g.dst,
            g.via,
            self._blocked(blocked),
            int(start),
            int(goal_cell),
            self._mark,
            self._next_stamp(),
            self._parent,
            self._queue,
        )
        return self._plan(goal, None, n)

    def dfs(self, start: int, goal_cell: int, blocked: np.ndarray | None = None) -> Plan | None:
        """Depth-first search (edges tried in action order): some path if one exists (not a shortest one)."""
        g = self.graph
        goal, n = _dfs(
            g.indptr,
            g.dst,
            g.via,
            self._blocked(blocked),
            int(start),
            int(goal_cell),
            self._mark,
            self._next_stamp(),
            self._parent,
            self._queue,
            self._stack_e,
        )
        return self._plan(goal, None, n)

    def astar(
        self,
        start: int,
        goal_cell: int,
        blocked: np.ndarray | None = None,
        heuristic: np.ndarray | None = None,
        cost: np.ndarray | None = None,
    ) -> Plan | None:
        """A* with a per-cell heuristic (float64 [cells]; None: 0, i.e. Dijkstra) and optional extra entry cost."""
        g = self.graph
        h = self._zero_h if heuristic is None else np.ascontiguousarray(heuristic, dtype=np.float64)
        use_cost = cost is not None
        c = np.ascontiguousarray(cost, dtype=np.float64) if use_cost else self._no_cost
        stamp = self._next_stamp()
        goal, n = _astar(
            g.indptr,
            g.dst,
            g.via,
            self._blocked(blocked),
            c,
            use_cost,
            h,
            int(start),
            int(goal_cell),
            self._mark,
            self._closed,
            stamp,
            self._g,
            self._parent,
            self._hk1,
            self._hk2,
            self._hv,
        )
        return self._plan(goal, float(self._g[goal]) if goal >= 0 else None, n)

    def dijkstra(
        self, start: int, goal_cell: int, blocked: np.ndarray | None = None, cost: np.ndarray | None = None
    ) -> Plan | None:
        """Dijkstra's shortest path (the paper's 'shortest path' planner)."""
        return self.astar(start, goal_cell, blocked, None, cost)
