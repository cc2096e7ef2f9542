"""The planners' state graph: nodes (floor, row, col, heading), one unit-cost edge per useful action.

A state s = ((f * H + r) * W + c) * 4 + h covers every cell of the grid (non-walkable cells simply have no
edges), so `s >> 2` is the flat cell index and `s & 3` the heading (0 N, 1 E, 2 S, 3 W). The edges are the
env's actions: each comes from `firenav.world.motion.transition`, the function the env's step kernel moves
the agent with (a furniture jump's edge records the furniture cell as its `via`, which must not be burning
either).

An action that would bump (blocked move or jump) is no edge; `bump_action[s]` names one such action per
state (or -1) for planners that want to stand still (the space-time oracle). Every path length over this
graph is a number of agent steps, turns included, so it compares directly with the env's `steps`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba as nb
import numpy as np

from firenav.world.building import Building
from firenav.world.cells import WALKABLE
from firenav.world.motion import BACK, FORWARD, JUMP, NUM_ACTIONS, TURN_LEFT, TURN_RIGHT
from firenav.world.motion import transition as pose_transition

__all__ = [
    "BACK",
    "FORWARD",
    "JUMP",
    "NUM_ACTIONS",
    "TURN_LEFT",
    "TURN_RIGHT",
    "StateGraph",
    "state_graph",
    "transition",
]

_WALK = WALKABLE.copy()


@nb.njit(cache=True, nogil=True)
def transition(kind: np.ndarray, f: int, r: int, c: int, h: int, a: int) -> tuple[int, int, int, int, int, bool]:
    """(f2, r2, c2, h2, via_cell, moved_or_turned): `world.motion.transition` with the furniture cell jumped
    over as a flat cell index (-1: none), as the graph's edges record it. A bump returns the same pose and False."""
    f2, r2, c2, h2, jr, jc, ok = pose_transition(kind, f, r, c, h, a)
    nh, nw = kind.shape[1], kind.shape[2]
    via = (f * nh + jr) * nw + jc if jr >= 0 else -1
    return f2, r2, c2, h2, via, ok


@nb.njit(cache=True, nogil=True)
def _build(kind: np.ndarray):
    nf, nh, nw = kind.shape
    n = nf * nh * nw * 4
    indptr = np.zeros(n + 1, np.int64)
    dst = np.empty(n * NUM_ACTIONS, np.int32)
    via = np.empty(n * NUM_ACTIONS, np.int32)
    act = np.empty(n * NUM_ACTIONS, np.int8)
    src = np.empty(n * NUM_ACTIONS, np.int32)
    bump = np.full(n, -1, np.int8)
    e = 0
    for f in range(nf):
        for r in range(nh):
            for c in range(nw):
                walk = _WALK[kind[f, r, c]]
                for h in range(4):
                    s = ((f * nh + r) * nw + c) * 4 + h
                    if walk:
                        for a in range(NUM_ACTIONS):
                            f2, r2, c2, h2, v, ok = transition(kind, f, r, c, h, a)
                            if ok:
                                dst[e] = ((f2 * nh + r2) * nw + c2) * 4 + h2
                                via[e] = v
                                act[e] = a
                                src[e] = s
                                e += 1
                            elif bump[s] < 0:
                                bump[s] = a
                    indptr[s + 1] = e
    return indptr, dst[:e].copy(), via[:e].copy(), act[:e].copy(), src[:e].copy(), bump


def _transpose(n: int, key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CSR over `n` rows of the edge ids grouped by key[e] (edges with key < 0 are left out)."""
    ok = key >= 0
    ids = np.flatnonzero(ok).astype(np.int32)
    k = key[ok]
    order = np.argsort(k, kind="stable")
    counts = np.bincount(k, minlength=n)
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(counts, out=indptr[1:])
    return indptr, np.ascontiguousarray(ids[order])


@dataclass(frozen=True, eq=False)
class StateGraph:
    """CSR arrays of the state graph of one building (see the module docstring)."""

    building: Building
    indptr: np.ndarray
    """int64 [N + 1]: out-edges of state s are indptr[s] .. indptr[s + 1] - 1, in action order."""
    dst: np.ndarray
    """int32 [E]: the state each edge leads to."""
    via: np.ndarray
    """int32 [E]: flat cell jumped over (furniture jumps), else -1."""
    act: np.ndarray
    """int8 [E]: the action of each edge."""
    src: np.ndarray
    """int32 [E]: the state each edge leaves."""
    rindptr: np.ndarray
    """int64 [N + 1]: in-edges of state s are redge[rindptr[s] .. rindptr[s + 1] - 1]."""
    redge: np.ndarray
    """int32 [E]: edge ids grouped by destination state."""
    via_indptr: np.ndarray
    """int64 [cells + 1]: edges jumping over cell x are via_edges[via_indptr[x] .. via_indptr[x + 1] - 1]."""
    via_edges: np.ndarray
    bump_action: np.ndarray
    """int8 [N]: an action that bumps (leaves the pose unchanged) in state s, or -1."""

    def __post_init__(self) -> None:
        # rows and columns kept: `state`, `cell` and `pose` run in per-decision Python loops, and
        # `Building.shape` builds a new tuple on each call
        _, nh, nw = self.building.shape
        object.__setattr__(self, "_nh", int(nh))
        object.__setattr__(self, "_nw", int(nw))

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.building.shape

    @property
    def num_cells(self) -> int:
        f, h, w = self.building.shape
        return f * h * w

    @property
    def num_states(self) -> int:
        return self.num_cells * 4

    @property
    def num_edges(self) -> int:
        return int(self.dst.shape[0])

    def state(self, f: int, r: int, c: int, h: int) -> int:
        """State index of a pose."""
        nh, nw = self._nh, self._nw
        return ((int(f) * nh + int(r)) * nw + int(c)) * 4 + int(h)

    def cell(self, f: int, r: int, c: int) -> int:
        """Flat cell index."""
        nh, nw = self._nh, self._nw
        return (int(f) * nh + int(r)) * nw + int(c)

    def pose(self, s: int) -> tuple[int, int, int, int]:
        """(floor, row, col, heading) of a state."""
        nh, nw = self._nh, self._nw
        cell, h = divmod(int(s), 4)
        f, rest = divmod(cell, nh * nw)
        r, c = divmod(rest, nw)
        return f, r, c, h

    def step(self, s: int, a: int) -> int:
        """The state after action a in state s (the same state for a bump)."""
        f, r, c, h = self.pose(s)
        f2, r2, c2, h2, _, _ = transition(self.building.kind, f, r, c, h, int(a))
        return self.state(f2, r2, c2, h2)

    def edge_action(self, s: int, s2: int) -> int:
        """The action of the edge s -> s2 (s2 == s: a bumping action); ValueError if there is none."""
        s, s2 = int(s), int(s2)
        if s == s2 and self.bump_action[s] >= 0:
            return int(self.bump_action[s])
        lo, hi = int(self.indptr[s]), int(self.indptr[s + 1])
        hit = np.flatnonzero(self.dst[lo:hi] == s2)
        if hit.size == 0:
            raise ValueError(f"no action leads from state {self.pose(s)} to {self.pose(s2)}")
        return int(self.act[lo + hit[0]])

    def blocked_cells(self, burning: np.ndarray) -> np.ndarray:
        """bool [cells]: a flat copy of a bool [F, H, W] mask (e.g. the burning cells)."""
        return np.ascontiguousarray(np.asarray(burning, dtype=np.bool_).reshape(-1))


@functools.lru_cache(maxsize=16)
def state_graph(building: Building) -> StateGraph:
    """The state graph of `building` (cached per Building object)."""
    kind = np.ascontiguousarray(building.kind, dtype=np.uint8)
    indptr, dst, via, act, src, bump = _build(kind)
    n = kind.size * 4
    rindptr, redge = _transpose(n, dst.astype(np.int64))
    via_indptr, via_edges = _transpose(kind.size, via.astype(np.int64))
    arrays = (indptr, dst, via, act, src, rindptr, redge, via_indptr, via_edges, bump)
    for a in arrays:
        a.setflags(write=False)
    return StateGraph(building, *arrays)


@functools.lru_cache(maxsize=16)
def without_actions(graph: StateGraph, actions: tuple[int, ...]) -> StateGraph:
    """The state graph with every edge of `actions` left out (same states; cached per graph). The assistant
    plans on `without_actions(g, (BACK,))`: a firefighter walks where the thermal camera looks, so a route
    turns round instead of backing into what nobody has seen (firenav.assist.AssistConfig.walk_backwards)."""
    drop = np.isin(graph.act, np.asarray(actions, np.int8))
    keep = np.flatnonzero(~drop)
    src = graph.src[keep]
    n = graph.num_states
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
    dst, via, act = graph.dst[keep], graph.via[keep], graph.act[keep]
    rindptr, redge = _transpose(n, dst.astype(np.int64))
    via_indptr, via_edges = _transpose(graph.num_cells, via.astype(np.int64))
    arrays = [indptr, np.ascontiguousarray(dst), np.ascontiguousarray(via), np.ascontiguousarray(act)]
    arrays += [np.ascontiguousarray(src), rindptr, redge, via_indptr, via_edges, graph.bump_action]
    for a in arrays:
        a.setflags(write=False)
    return StateGraph(graph.building, *arrays)


@nb.njit(cache=True, nogil=True, inline="always")
def n_options(s, indptr, bump):
    """The moves of state s: its out-edges indptr[s] .. indptr[s + 1], then its bump (the failed move that
    leaves it in place) when it has one. Returns (lo, hi, number of moves)."""
    lo = indptr[s]
    hi = indptr[s + 1]
    return lo, hi, hi - lo + (1 if bump[s] >= 0 else 0)


@nb.njit(cache=True, nogil=True, inline="always")
def option(s, j, lo, hi, dst, via, act, bump):
    """Move j of state s (`n_options`): (the state it leads to, the cell it jumps over or -1, its action)."""
    if lo + j < hi:
        e = lo + j
        return dst[e], via[e], act[e]
    return s, -1, bump[s]
