"""The lifeline: the way back to a safe exit from wherever the firefighter is, always ready.

Crews navigate by wall contact, landmarks and lifelines, and retrace their way in (Denef et al., DIS 2008;
turn-by-turn cues made firefighters retrace paths more often, PubMed 40474838;
../shared/reference/firefighter-guidance.md). So the exit route prefers the way the person came:

- the trail: every cell the person has stood on, in order, loop-erased (walking in a circle and back leaves
  no loop), so it is a simple path from the entry;
- `retrace`: A* to the exit nearest the entry, where leaving the trail costs `off_trail_cost` extra per cell,
  on the believed fire (burning cells blocked) - it follows the trail while the trail is safe and detours
  only around fire;
- `nearest_exit`: A* to the nearest exit reachable around believed fire;
- the retrace is used when its length is at most `retrace_slack` times the nearest exit's plus `retrace_extra`
  moves, else the nearest exit. No exit reachable: None (the assistant calls a mayday).
"""

from __future__ import annotations

import numpy as np

from firenav.planners.graph import StateGraph
from firenav.planners.searches import GraphSearch, Plan, position_heuristic
from firenav.world.cells import CellKind
from firenav.world.geodesic import UNREACHABLE, distance_field, shortest_cell_path


class Lifeline:
    """Trail bookkeeping and exit routes over one building's state graph."""

    def __init__(
        self,
        graph: StateGraph,
        search: GraphSearch,
        off_trail_cost: float = 1.0,
        retrace_slack: float = 1.5,
        retrace_extra: int = 6,
    ) -> None:
        self.graph = graph
        self.search = search
        b = graph.building
        self.kind = np.ascontiguousarray(b.kind, np.uint8)
        self.exits = np.argwhere(self.kind == CellKind.EXIT).astype(np.int64)
        self.exit_cells = np.array([graph.cell(*e) for e in self.exits], np.int64)
        self.off_trail_cost = float(off_trail_cost)
        self.retrace_slack = float(retrace_slack)
        self.retrace_extra = int(retrace_extra)
        self.trail: list[int] = []
        self._index: dict[int, int] = {}
        self._cost = np.full(graph.num_cells, self.off_trail_cost, np.float64)
        self._heur: dict[int, np.ndarray] = {}
        self.entry_exit: int | None = None

    # --- the trail ----------------------------------------------------------------------------------------
    def record(self, cell: int) -> None:
        """The person stands on flat cell `cell` now: extend the trail (gaps filled by a shortest path) and erase
        loops."""
        cell = int(cell)
        if self.trail and cell == self.trail[-1]:
            return
        if cell in self._index:  # back on the trail: cut the loop
            k = self._index[cell]
            for x in self.trail[k + 1 :]:
                del self._index[x]
                self._cost[x] = self.off_trail_cost
            del self.trail[k + 1 :]
            return
        if self.trail and not self._adjacent(self.trail[-1], cell):
            gap = shortest_cell_path(self.kind, np.array(self._fcr(self.trail[-1])), np.array(self._fcr(cell)))
            if gap is not None:
                for fcr in gap[1:-1]:
                    self.record(self.graph.cell(*fcr))
                if cell in self._index:
                    return self.record(cell)
        self._index[cell] = len(self.trail)
        self.trail.append(cell)
        self._cost[cell] = 0.0
        if self.entry_exit is None and len(self.exit_cells):
            d = distance_field(self.kind, np.array([self._fcr(cell)]))
            de = d[self.exits[:, 0], self.exits[:, 1], self.exits[:, 2]]
            if (de < UNREACHABLE).any():
                self.entry_exit = int(self.exit_cells[int(np.argmin(de))])

    def _fcr(self, cell: int) -> tuple[int, int, int]:
        _, nh, nw = self.graph.shape
        f, rest = divmod(int(cell), nh * nw)
        r, c = divmod(rest, nw)
        return f, r, c

    def _adjacent(self, a: int, b: int) -> bool:
        fa, ra, ca = self._fcr(a)
        fb, rb, cb = self._fcr(b)
        if fa != fb:
            return ra == rb and ca == cb and abs(fa - fb) == 1
        return abs(ra - rb) + abs(ca - cb) == 1 or (abs(ra - rb) + abs(ca - cb) == 2 and (ra == rb or ca == cb))

    # --- routes --------------------------------------------------------------------------------------------
    def _h(self, exit_cell: int) -> np.ndarray:
        h = self._heur.get(exit_cell)
        if h is None:
            h = self._heur[exit_cell] = position_heuristic(self.graph, self._fcr(exit_cell))
        return h

    def nearest_exit(self, cell: int, blocked: np.ndarray) -> int | None:
        """The exit cell fewest moves away around blocked cells, or None."""
        if not len(self.exit_cells):
            return None
        d = distance_field(self.kind, np.array([self._fcr(cell)]), blocked.reshape(self.kind.shape)).reshape(-1)
        de = d[self.exit_cells]
        if not (de < UNREACHABLE).any():
            return None
        return int(self.exit_cells[int(np.argmin(de))])

    def route(
        self, state: int, blocked: np.ndarray, extra_cost: np.ndarray | None = None
    ) -> tuple[Plan | None, str | None]:
        """(route to an exit, 'retrace' | 'nearest_exit'), or (None, None) when no exit is reachable."""
        cell = int(state) >> 2
        near = self.nearest_exit(cell, blocked)
        if near is None:
            return None, None
        direct = self.search.astar(state, near, blocked, self._h(near), extra_cost)
        if direct is None:
            return None, None
        if self.entry_exit is not None and len(self.trail) > 1 and not blocked[self.entry_exit]:
            back = self._retrace(state, blocked)
            if back is None:  # the way in is cut somewhere: follow it where safe, detour round the fire
                cost = self._cost if extra_cost is None else self._cost + extra_cost
                back = self.search.astar(state, self.entry_exit, blocked, self._h(self.entry_exit), cost)
            if back is not None and len(back) <= self.retrace_slack * len(direct) + self.retrace_extra:
                return back, "retrace"
        return direct, "nearest_exit"

    def _retrace(self, state: int, blocked: np.ndarray) -> Plan | None:
        """The trail walked backwards from `state` (on its last cell), then the shortest way from its first
        cell to the entry's exit; None if a trail cell is blocked or the walk does not chain."""
        if int(state) >> 2 != self.trail[-1]:
            return None
        cells = np.asarray(self.trail[::-1], np.int64)
        if bool(blocked[cells].any()):
            return None
        states, actions = [int(state)], []
        s = int(state)
        for nxt in cells[1:]:
            for a in _moves_to(self.graph, s, int(nxt)):
                s2 = self.graph.step(s, a)
                if s2 == s:
                    return None
                s = s2
                states.append(s)
                actions.append(a)
            if s >> 2 != int(nxt):
                return None
        tail = self.search.astar(s, self.entry_exit, blocked, self._h(self.entry_exit))
        if tail is None:
            return None
        st = np.concatenate([np.asarray(states, np.int64), tail.states[1:]])
        ac = np.concatenate([np.asarray(actions, np.int8), tail.actions])
        return Plan(st, ac, float(len(ac)))


def _moves_to(graph: StateGraph, state: int, cell: int) -> list[int]:
    """Actions from `state` to the neighbouring (or jump-away) flat cell `cell`: turn the short way and step,
    step back when it lies behind (as the planners do), jump over furniture or up/down linked stairs."""
    from firenav.env.kernels import BACK, FORWARD, JUMP, TURN_LEFT, TURN_RIGHT

    _, nh, nw = graph.shape
    f0, r0, c0, h = graph.pose(state)
    f1, rest = divmod(int(cell), nh * nw)
    r1, c1 = divmod(rest, nw)
    if f1 != f0:
        return [JUMP]
    dr, dc = r1 - r0, c1 - c0
    far = abs(dr) + abs(dc) == 2
    if far:
        dr, dc = dr // 2, dc // 2
    d = {(-1, 0): 0, (0, 1): 1, (1, 0): 2, (0, -1): 3}.get((dr, dc))
    if d is None:
        return []
    turn = (d - h) % 4
    if not far and turn == 2:
        return [BACK]
    turns = {0: [], 1: [TURN_RIGHT], 2: [TURN_RIGHT, TURN_RIGHT], 3: [TURN_LEFT]}[turn]
    return turns + [JUMP if far else FORWARD]
