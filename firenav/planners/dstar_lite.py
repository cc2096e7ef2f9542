"""D* Lite (Koenig and Likhachev 2002, "D* Lite", AAAI; the optimised version, their Fig. 4) on the state graph.

The search runs backwards from the goal (the 4 states on the target cell all have rhs = 0), so g(s) is the
cost from s to the goal and the agent's moving start only shifts the heuristic, accounted for by the key
modifier k_m. Edge costs are 1, or infinite when the cell entered (or the furniture jumped over) is blocked.
When cells start or stop being blocked, every edge into them (and every jump over them) may change cost;
each such edge goes once through the paper's update rule (a cheaper edge lowers rhs of its source; a
dearer one recomputes rhs only if the edge was the source's best), and the search repairs only what changed.

Heuristic h(a, b): ALT landmarks (Goldberg and Harrelson 2005) on the position graph: max over landmarks L
of |d(L, a) - d(L, b)| with d the fire-free geodesic distance (stairs links and furniture jumps included).
d is a metric on cells, so h satisfies the triangle inequality and is a lower bound of the state-graph cost
(turns only make paths longer, fire only removes edges): exactly what D* Lite's k_m bookkeeping needs.
Landmarks: the target, the first start and every stairs cell, so h accounts for floors.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from firenav.planners.graph import StateGraph
from firenav.planners.searches import Plan
from firenav.world.cells import CellKind
from firenav.world.geodesic import UNREACHABLE, distance_field

INF = np.inf


@nb.njit(cache=True, nogil=True, inline="always")
def _less(a1: float, a2: float, b1: float, b2: float) -> bool:
    return a1 < b1 or (a1 == b1 and a2 < b2)


@nb.njit(cache=True, nogil=True)
def _h(lm: np.ndarray, ca: int, cb: int) -> float:
    best = 0.0
    for k in range(lm.shape[0]):
        x = lm[k, ca]
        y = lm[k, cb]
        if x < INF and y < INF:
            d = abs(x - y)
            if d > best:
                best = d
    return best


@nb.njit(cache=True, nogil=True, inline="always")
def _cost(e: int, dst: np.ndarray, via: np.ndarray, blocked: np.ndarray) -> float:
    if blocked[dst[e] >> 2]:
        return INF
    w = via[e]
    if w >= 0 and blocked[w]:
        return INF
    return 1.0


# --- indexed binary heap: hv[i] is a state, hpos[state] its slot (-1: not queued), keys per state ----------


@nb.njit(cache=True, nogil=True, inline="always")
def _place(hv, hpos, i, s):
    """Put state s in slot i."""
    hv[i] = s
    hpos[s] = i


@nb.njit(cache=True, nogil=True)
def _sift_up(hv, hpos, k1, k2, i):
    s = hv[i]
    a1 = k1[s]
    a2 = k2[s]
    while i > 0:
        p = (i - 1) >> 1
        ps = hv[p]
        if not _less(a1, a2, k1[ps], k2[ps]):
            break
        _place(hv, hpos, i, ps)  # the parent moves down
        i = p
    _place(hv, hpos, i, s)


@nb.njit(cache=True, nogil=True)
def _sift_down(hv, hpos, k1, k2, i, size):
    s = hv[i]
    a1 = k1[s]
    a2 = k2[s]
    while True:
        lc = 2 * i + 1
        if lc >= size:
            break
        m = lc
        r = lc + 1
        if r < size and _less(k1[hv[r]], k2[hv[r]], k1[hv[lc]], k2[hv[lc]]):
            m = r
        ms = hv[m]
        if not _less(k1[ms], k2[ms], a1, a2):
            break
        _place(hv, hpos, i, ms)  # the smaller child moves up
        i = m
    _place(hv, hpos, i, s)


@nb.njit(cache=True, nogil=True)
def _hset(hv, hpos, k1, k2, meta, s, a1, a2):
    """Insert s or change its key."""
    k1[s] = a1
    k2[s] = a2
    i = hpos[s]
    if i < 0:
        i = meta[M_HEAP_SIZE]
        meta[M_HEAP_SIZE] += 1
        _place(hv, hpos, i, s)
        _sift_up(hv, hpos, k1, k2, i)
    else:
        _sift_up(hv, hpos, k1, k2, i)
        _sift_down(hv, hpos, k1, k2, hpos[s], meta[M_HEAP_SIZE])


@nb.njit(cache=True, nogil=True)
def _hremove(hv, hpos, k1, k2, meta, s):
    i = hpos[s]
    hpos[s] = -1
    meta[M_HEAP_SIZE] -= 1
    size = meta[M_HEAP_SIZE]
    if i < size:
        last = hv[size]
        _place(hv, hpos, i, last)
        _sift_up(hv, hpos, k1, k2, i)
        _sift_down(hv, hpos, k1, k2, hpos[last], size)


# --- D* Lite ------------------------------------------------------------------------------------------------
# meta (int64) and fmeta (float64) hold the search's mutable scalars (arrays, so kernels update them in place)
M_START = 0  # the agent's current state
M_LAST = 1  # the start at the last k_m update
M_HEAP_SIZE = 2  # states in the open list
M_EXPANSIONS = 3  # states expanded so far
F_KM = 0  # k_m: the key modifier (sum of heuristic moves of the start)


@nb.njit(cache=True, nogil=True, inline="always")
def _key(s, g, rhs, lm, meta, fmeta):
    m = min(g[s], rhs[s])
    return m + _h(lm, meta[M_START] >> 2, s >> 2) + fmeta[F_KM], m


@nb.njit(cache=True, nogil=True)
def _update_vertex(u, g, rhs, hv, hpos, k1, k2, lm, meta, fmeta):
    if g[u] != rhs[u]:
        a1, a2 = _key(u, g, rhs, lm, meta, fmeta)
        _hset(hv, hpos, k1, k2, meta, u, a1, a2)
    elif hpos[u] >= 0:
        _hremove(hv, hpos, k1, k2, meta, u)


@nb.njit(cache=True, nogil=True, inline="always")
def _best_succ(u, indptr, dst, via, blocked, g):
    """min over u's open out-edges e of c(e) + g(dst e), and the first edge that reaches it: (value, edge),
    (INF, -1) when every edge is blocked."""
    best = INF
    be = -1
    for e in range(indptr[u], indptr[u + 1]):
        c = _cost(e, dst, via, blocked)
        if c < INF:
            v = c + g[dst[e]]
            if v < best:
                best = v
                be = e
    return best, be


@nb.njit(cache=True, nogil=True)
def _min_succ(u, indptr, dst, via, blocked, g):
    return _best_succ(u, indptr, dst, via, blocked, g)[0]


@nb.njit(cache=True, nogil=True)
def _compute(indptr, dst, via, src, rindptr, redge, blocked, is_goal, g, rhs, hv, hpos, k1, k2, lm, meta, fmeta):
    """ComputeShortestPath(); returns the number of vertices popped."""
    n = 0
    while meta[M_HEAP_SIZE] > 0:
        ss = meta[M_START]
        u = hv[0]
        ko1 = k1[u]
        ko2 = k2[u]
        ks1, ks2 = _key(ss, g, rhs, lm, meta, fmeta)
        if not (_less(ko1, ko2, ks1, ks2) or rhs[ss] > g[ss]):
            break
        n += 1
        kn1, kn2 = _key(u, g, rhs, lm, meta, fmeta)
        if _less(ko1, ko2, kn1, kn2):
            _hset(hv, hpos, k1, k2, meta, u, kn1, kn2)
        elif g[u] > rhs[u]:
            g[u] = rhs[u]
            _hremove(hv, hpos, k1, k2, meta, u)
            gu = g[u]
            for j in range(rindptr[u], rindptr[u + 1]):
                e = redge[j]
                s = src[e]
                if is_goal[s]:
                    continue
                c = _cost(e, dst, via, blocked)
                if c < INF and c + gu < rhs[s]:
                    rhs[s] = c + gu
                    _update_vertex(s, g, rhs, hv, hpos, k1, k2, lm, meta, fmeta)
        else:
            g_old = g[u]
            g[u] = INF
            for j in range(rindptr[u], rindptr[u + 1]):
                e = redge[j]
                s = src[e]
                if not is_goal[s] and rhs[s] == _cost(e, dst, via, blocked) + g_old:
                    rhs[s] = _min_succ(s, indptr, dst, via, blocked, g)
                _update_vertex(s, g, rhs, hv, hpos, k1, k2, lm, meta, fmeta)
            if not is_goal[u]:
                rhs[u] = _min_succ(u, indptr, dst, via, blocked, g)
            _update_vertex(u, g, rhs, hv, hpos, k1, k2, lm, meta, fmeta)
    meta[M_EXPANSIONS] += n
    return n


@nb.njit(cache=True, nogil=True, inline="always")
def _cost_old(e: int, dst: np.ndarray, via: np.ndarray, blocked: np.ndarray, cmark: np.ndarray, stamp: int) -> float:
    """Cost of edge e under the mask before this update (cells marked in cmark flipped)."""
    x = dst[e] >> 2
    if blocked[x] != (cmark[x] == stamp):
        return INF
    w = via[e]
    if w >= 0 and blocked[w] != (cmark[w] == stamp):
        return INF
    return 1.0


@nb.njit(cache=True, nogil=True)
def _relax_edge(e, G, S, stamp):
    """The changed-edge step of D* Lite's main loop for edge e (once per update). G: the graph's arrays, S: the
    search's (see `DStarLite._graph` and `DStarLite._state`)."""
    indptr, dst, via, src = G[0], G[1], G[2], G[3]
    blocked, is_goal, g, rhs, hv, hpos, k1, k2, lm, meta, fmeta, cmark, emark = S
    if emark[e] == stamp:
        return
    emark[e] = stamp
    u = src[e]
    if is_goal[u]:
        return
    c_old = _cost_old(e, dst, via, blocked, cmark, stamp)
    c_new = _cost(e, dst, via, blocked)
    if c_old == c_new:
        return
    gv = g[dst[e]]
    old = rhs[u]
    if c_old > c_new:
        if c_new + gv < old:
            rhs[u] = c_new + gv
    elif old < INF and old == c_old + gv:
        rhs[u] = _min_succ(u, indptr, dst, via, blocked, g)
    if rhs[u] != old:
        _update_vertex(u, g, rhs, hv, hpos, k1, k2, lm, meta, fmeta)


@nb.njit(cache=True, nogil=True)
def _sync(new, new64, old64, G, S, stamp, cells):
    """Make blocked equal to `new`, applying D* Lite's edge-cost updates to every edge into (or jumping over) a
    changed cell, each edge once, then ComputeShortestPath (also when only the start moved, so an agent that
    left the path still gets a correct next step). Returns the number of cells that changed."""
    indptr, dst, via, src, rindptr, redge, via_indptr, via_edges = G
    blocked, is_goal, g, rhs, hv, hpos, k1, k2, lm, meta, fmeta, cmark = S[:12]
    n = 0
    for w in range(new64.shape[0]):  # compare 8 cells at a time (both masks are padded to a multiple of 8)
        if new64[w] != old64[w]:
            for x in range(8 * w, 8 * w + 8):
                if new[x] != blocked[x]:
                    cells[n] = x
                    n += 1
    if meta[M_START] != meta[M_LAST]:  # the start moved since the last k_m update
        fmeta[F_KM] += _h(lm, meta[M_LAST] >> 2, meta[M_START] >> 2)
        meta[M_LAST] = meta[M_START]
    for i in range(n):
        blocked[cells[i]] = new[cells[i]]
        cmark[cells[i]] = stamp
    for i in range(n):
        x = cells[i]
        # an edge into a state with g = inf changes no rhs either way (c + inf), so the unexplored majority of the
        # building costs nothing here
        for hh in range(4):
            v = x * 4 + hh
            if g[v] == INF:
                continue
            for j in range(rindptr[v], rindptr[v + 1]):
                _relax_edge(redge[j], G, S, stamp)
        for j in range(via_indptr[x], via_indptr[x + 1]):
            e = via_edges[j]
            if g[dst[e]] < INF:
                _relax_edge(e, G, S, stamp)
    _compute(indptr, dst, via, src, rindptr, redge, blocked, is_goal, g, rhs, hv, hpos, k1, k2, lm, meta, fmeta)
    return n


@nb.njit(cache=True, nogil=True)
def _best_edge(s, indptr, dst, via, blocked, g):
    return _best_succ(s, indptr, dst, via, blocked, g)[1]


@nb.njit(cache=True, nogil=True)
def _replan(state, new, new64, old64, G, S, stamp, cells):
    """Move the start to `state`, sync the mask, repair, and return the edge to take (-1: at the goal / no path)."""
    meta = S[9]
    meta[M_START] = state
    _sync(new, new64, old64, G, S, stamp, cells)
    is_goal, rhs = S[1], S[3]
    if is_goal[state] or not rhs[state] < INF:
        return -1
    return _best_edge(state, G[0], G[1], G[2], S[0], S[2])


def landmark_table(graph: StateGraph, cells: list[tuple[int, int, int]]) -> np.ndarray:
    """float64 [K, cells]: fire-free geodesic distance from each landmark cell (inf where unreachable)."""
    kind = graph.building.kind
    rows = []
    for cell in cells:
        d = distance_field(kind, np.asarray(cell, dtype=np.int64).reshape(1, 3)).reshape(-1).astype(np.float64)
        d[d >= UNREACHABLE] = np.inf
        rows.append(d)
    return np.ascontiguousarray(np.stack(rows))


def default_landmarks(
    graph: StateGraph, target: tuple[int, int, int], start: tuple[int, int, int] | None
) -> list[tuple[int, int, int]]:
    """Target, start (if given) and every stairs cell of the building."""
    kind = graph.building.kind
    out = [tuple(int(x) for x in target)]
    if start is not None:
        out.append(tuple(int(x) for x in start))
    stairs = np.argwhere((kind == CellKind.STAIRS_UP) | (kind == CellKind.STAIRS_DOWN))
    out += [tuple(int(x) for x in s) for s in stairs]
    return out


class DStarLite:
    """Incremental shortest paths to one target cell while the start moves and cells get (un)blocked."""

    def __init__(
        self,
        graph: StateGraph,
        target: tuple[int, int, int],
        start_state: int,
        blocked: np.ndarray | None = None,
        landmarks: np.ndarray | None = None,
    ) -> None:
        self.graph = graph
        n = graph.num_states
        self.goal_cell = graph.cell(*target)
        pad = -(-graph.num_cells // 8) * 8
        self._blocked_buf = np.zeros(pad, np.bool_)  # padded so both masks can be compared as uint64 words
        self._new_buf = np.zeros(pad, np.bool_)
        self.blocked = self._blocked_buf[: graph.num_cells]
        if blocked is not None:
            self.blocked[:] = np.asarray(blocked, dtype=np.bool_).reshape(-1)
        if landmarks is None:
            f, r, c, _ = graph.pose(start_state)
            landmarks = landmark_table(graph, default_landmarks(graph, target, (f, r, c)))
        self.lm = np.ascontiguousarray(landmarks, dtype=np.float64)
        self.is_goal = np.zeros(n, np.bool_)
        self.is_goal[self.goal_cell * 4 : self.goal_cell * 4 + 4] = True
        self.g = np.full(n, INF)
        self.rhs = np.full(n, INF)
        self.hv = np.zeros(n, np.int64)
        self.hpos = np.full(n, -1, np.int64)
        self.k1 = np.zeros(n)
        self.k2 = np.zeros(n)
        self.meta = np.array([int(start_state), int(start_state), 0, 0], np.int64)
        self.fmeta = np.zeros(1)
        self._cells = np.zeros(graph.num_cells, np.int64)
        self._cmark = np.full(graph.num_cells, 0, np.int32)  # np.full touches the pages now, not in the first replan
        self._emark = np.full(graph.num_edges, 0, np.int32)
        self._stamp = 0
        gr = graph
        # the arrays the kernels read, packed once (every one is updated in place, never rebound)
        self._graph = (gr.indptr, gr.dst, gr.via, gr.src, gr.rindptr, gr.redge, gr.via_indptr, gr.via_edges)
        self._state = (self.blocked, self.is_goal, self.g, self.rhs, self.hv, self.hpos, self.k1, self.k2, self.lm)
        self._state += (self.meta, self.fmeta, self._cmark, self._emark)
        for s in range(self.goal_cell * 4, self.goal_cell * 4 + 4):
            self.rhs[s] = 0.0
            _update_vertex(s, self.g, self.rhs, self.hv, self.hpos, self.k1, self.k2, self.lm, self.meta, self.fmeta)
        self.last_expanded = 0
        self.compute()

    # --- the algorithm's entry points ------------------------------------------------------------------------
    def _args(self) -> tuple:
        """_compute's arguments: the graph's first six arrays and the search's first eleven."""
        return self._graph[:6] + self._state[:11]

    def compute(self) -> int:
        """ComputeShortestPath(); returns the vertices popped."""
        self.last_expanded = int(_compute(*self._args()))
        return self.last_expanded

    def set_start(self, state: int) -> None:
        """The agent is now in `state` (call before `update_blocked` / `next_action`)."""
        self.meta[M_START] = int(state)

    def _take_mask(self, blocked: np.ndarray) -> None:
        """Copy a new blocked-cell mask into the padded buffer and open a new change stamp."""
        new = np.asarray(blocked, dtype=np.bool_).reshape(-1)
        if new.shape[0] != self.blocked.shape[0]:
            raise ValueError(f"blocked mask must have {self.blocked.shape[0]} cells, got {new.shape[0]}")
        self._new_buf[: new.shape[0]] = new
        self._stamp += 1
        if self._stamp >= 2**31 - 1:
            self._cmark[:] = 0
            self._emark[:] = 0
            self._stamp = 1

    def _masks(self) -> tuple:
        """(new mask, new and current masks as uint64 words): what _sync compares."""
        return self._new_buf, self._new_buf.view(np.uint64), self._blocked_buf.view(np.uint64)

    def update_blocked(self, blocked: np.ndarray) -> int:
        """Make the blocked-cell mask `blocked` (bool [cells] or [F, H, W]) current and repair; returns the number
        of cells changed."""
        self._take_mask(blocked)
        before = int(self.meta[M_EXPANSIONS])
        n = _sync(*self._masks(), self._graph, self._state, self._stamp, self._cells)
        self.last_expanded = int(self.meta[M_EXPANSIONS]) - before
        return int(n)

    def replan(self, state: int, blocked: np.ndarray) -> int | None:
        """One agent step in one call: `set_start(state)`, `update_blocked(blocked)`, `next_action()`."""
        self._take_mask(blocked)
        e = _replan(int(state), *self._masks(), self._graph, self._state, self._stamp, self._cells)
        return None if e < 0 else int(self.graph.act[e])

    # --- reading the result -----------------------------------------------------------------------------------
    @property
    def start(self) -> int:
        return int(self.meta[M_START])

    @property
    def cost(self) -> float:
        """Cost of the shortest path from the start now (inf: none)."""
        s = self.start
        return 0.0 if self.is_goal[s] else float(self.rhs[s])

    def next_edge(self, state: int | None = None) -> int:
        """The edge to take from `state` (default: the start), or -1 if no finite path."""
        s = self.start if state is None else int(state)
        gr = self.graph
        return int(_best_edge(s, gr.indptr, gr.dst, gr.via, self.blocked, self.g))

    def next_action(self) -> int | None:
        """The action along the current shortest path (None: at the goal or no path)."""
        if self.is_goal[self.start]:
            return None
        e = self.next_edge()
        return None if e < 0 or not np.isfinite(self.cost) else int(self.graph.act[e])

    def path(self) -> Plan | None:
        """The whole current shortest path by greedy descent on c + g (for checks)."""
        if not np.isfinite(self.cost):
            return None
        s = self.start
        states = [s]
        actions = []
        limit = self.graph.num_states
        while not self.is_goal[s]:
            e = self.next_edge(s)
            if e < 0 or len(actions) > limit:
                return None
            actions.append(int(self.graph.act[e]))
            s = int(self.graph.dst[e])
            states.append(s)
        return Plan(np.array(states, np.int64), np.array(actions, np.int8), float(len(actions)), self.last_expanded)
