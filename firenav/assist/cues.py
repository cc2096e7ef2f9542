"""From a planned route to one short cue: segment the route's actions and say the first segment.

Guidance must be sparse: turn-by-turn cues help firefighters (18 active-duty firefighters, blindfolded egress
with turn-by-turn cues: less wandering, better situation awareness; PubMed 40474838) and extra information
does not (Streefkerk et al., HFES 2012: no gain, information overload); NIST SP 1191 names alert fatigue as
a main barrier (../shared/reference/firefighter-guidance.md, "Guidance must be sparse"). So a route becomes
segments (a run of forward moves, a turn, a turn around, stairs, a climb over furniture, a run of backward
steps) and only the first one is said, with at most one look-ahead ("Turn left, then 6 metres to the door").

A segment is identified by its kind and the state it ends in: walking along a forward run keeps its end state,
so the cue stays the same (not repeated) while the distance counts down; it changes when the next action does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firenav.assist.schema import CueKind, Step
from firenav.env.kernels import BACK, FORWARD, JUMP, TURN_LEFT, TURN_RIGHT
from firenav.planners.graph import StateGraph
from firenav.world.cells import CellKind


@dataclass(frozen=True)
class Segment:
    """A run of route actions that one cue covers."""

    kind: CueKind
    moves: int
    """Grid moves covered (forward / back runs: cells; climb over: 2; stairs: 0 horizontal; turns: 0)."""
    start: int
    """Index into the route's actions where the segment starts."""
    end: int
    """Index one past its last action (route.states[end] is the state it ends in)."""
    end_state: int

    def step(self, cell_m: float) -> Step:
        walk = self.kind in (CueKind.FORWARD, CueKind.BACK_OUT)
        return Step(kind=self.kind, distance_m=round(self.moves * cell_m, 2) if walk else None, moves=self.moves)


def segments(graph: StateGraph, states: np.ndarray, actions: np.ndarray, limit: int = 2) -> list[Segment]:
    """The first `limit` segments of a route (states [L + 1], actions [L]); [ARRIVED] for an empty route."""
    out: list[Segment] = []
    L = int(len(actions))
    i = 0
    _, nh, nw = graph.shape
    while i < L and len(out) < limit:
        a = int(actions[i])
        if a in (FORWARD, BACK):
            j = i
            while j < L and int(actions[j]) == a:
                j += 1
            kind = CueKind.FORWARD if a == FORWARD else CueKind.BACK_OUT
            out.append(Segment(kind, j - i, i, j, int(states[j])))
        elif a in (TURN_LEFT, TURN_RIGHT):
            if i + 1 < L and int(actions[i + 1]) == a:
                out.append(Segment(CueKind.TURN_AROUND, 0, i, i + 2, int(states[i + 2])))
                j = i + 2
            else:
                kind = CueKind.TURN_LEFT if a == TURN_LEFT else CueKind.TURN_RIGHT
                out.append(Segment(kind, 0, i, i + 1, int(states[i + 1])))
                j = i + 1
        elif a == JUMP:
            f0 = (int(states[i]) >> 2) // (nh * nw)
            f1 = (int(states[i + 1]) >> 2) // (nh * nw)
            if f1 > f0:
                kind, moves = CueKind.STAIRS_UP, 0
            elif f1 < f0:
                kind, moves = CueKind.STAIRS_DOWN, 0
            else:
                kind, moves = CueKind.CLIMB_OVER, 2
            out.append(Segment(kind, moves, i, i + 1, int(states[i + 1])))
            j = i + 1
        else:  # a bump (standing still) in a route: hold
            out.append(Segment(CueKind.STOP, 0, i, i + 1, int(states[i + 1])))
            j = i + 1
        i = j
    if not out:
        s = int(states[-1]) if len(states) else -1
        out.append(Segment(CueKind.ARRIVED, 0, L, L, s))
    return out


_LANDMARK = {
    CellKind.DOOR: "the door",
    CellKind.STAIRS_UP: "the stairs",
    CellKind.STAIRS_DOWN: "the stairs",
    CellKind.EXIT: "the exit",
}


def landmark(graph: StateGraph, state: int, goal_cell: int | None, goal_name: str) -> str | None:
    """What lies where a forward run ends: the goal, a door, stairs or an exit (None: plain floor)."""
    cell = int(state) >> 2
    if goal_cell is not None and cell == int(goal_cell):
        return goal_name
    f, r, c, _ = graph.pose(int(state))
    return _LANDMARK.get(CellKind(int(graph.building.kind[f, r, c])))


def _metres(d: float) -> str:
    """'1 metre', '7 metres' (whole metres, singular for one)."""
    n = int(round(d))
    return "1 metre" if n == 1 else f"{n} metres"


metres = _metres


def minutes(seconds: float) -> str:
    """Time read naturally: 'under a minute', '1 minute', '4 minutes' (whole minutes, rounded down)."""
    if seconds < 60.0:
        return "under a minute"
    n = int(seconds // 60.0)
    return "1 minute" if n == 1 else f"{n} minutes"


#: the longest walk said as "Back out": farther, the person turns round and walks forward (issue 25: people
#: do not walk backwards far in smoke), except to retreat from a hazard just ahead
MAX_BACK_OUT_MOVES = 2


def say_step(step: Step, where: str | None = None) -> str:
    """The spoken words of one direction ("Forward 6 metres to the door")."""
    k = step.kind
    if k == CueKind.FORWARD:
        return f"Forward {_metres(step.distance_m or 0.0)}" + (f" to {where}" if where else "")
    if k == CueKind.BACK_OUT:
        return f"Back out {_metres(step.distance_m or 0.0)}" + (f" to {where}" if where else "")
    return {
        CueKind.TURN_LEFT: "Turn left",
        CueKind.TURN_RIGHT: "Turn right",
        CueKind.TURN_AROUND: "Turn around",
        CueKind.STAIRS_UP: "Stairs up",
        CueKind.STAIRS_DOWN: "Stairs down",
        CueKind.CLIMB_OVER: "Climb over the furniture",
        CueKind.STOP: "Stop",
        CueKind.ARRIVED: "Arrived" + (f" at {where}" if where else ""),
        CueKind.TURN_BACK: "Turn back",
        CueKind.MAYDAY: "Mayday",
        CueKind.OWN_WAY: "Carry on your own way",
    }[k]


def say_with_preview(first: Step, first_where: str | None, then: Step | None, then_where: str | None) -> str:
    """One cue with at most one look-ahead: a turn, stairs or climb previews the walk that follows it."""
    text = say_step(first, first_where)
    if then is not None and first.kind not in (CueKind.FORWARD, CueKind.BACK_OUT) and then.kind == CueKind.FORWARD:
        text += f", then forward {_metres(then.distance_m or 0.0)}" + (f" to {then_where}" if then_where else "")
    return text + "."


_TURNS = (CueKind.TURN_LEFT, CueKind.TURN_RIGHT, CueKind.TURN_AROUND, CueKind.STAIRS_UP, CueKind.STAIRS_DOWN)


_WALKS = (CueKind.FORWARD, CueKind.BACK_OUT)


@dataclass(frozen=True)
class Composed:
    """One cue made from a route's first segments."""

    step: Step
    then: list[Step]
    spoken: str
    key: tuple
    """Identity of what is said: an unchanged key is not said again."""
    covers: tuple[tuple, ...]
    """Keys of later segments this cue already announced (their own cue will be silent)."""


def segment_key(seg: Segment, approach: bool = False) -> tuple:
    return (seg.kind, seg.end_state, approach)


def compose(
    graph: StateGraph,
    segs: list[Segment],
    cell_m: float,
    goal_cell: int | None,
    goal_name: str,
    anticipate_moves: int = 2,
    uncertain: bool = False,
) -> Composed:
    """The cue for the first segment, with at most one manoeuvre of look-ahead:

    - a long walk: "Forward 7 metres to the door";
    - a walk of at most `anticipate_moves` before a manoeuvre: "In 2 metres, turn left, then 5 metres", said
      early enough for the person to react (the manoeuvre and the walk after it are not said again);
    - a manoeuvre: "Turn left, then 5 metres to the stairs" (the walk is not said again).
    """
    s0 = segs[0]
    st0 = s0.step(cell_m)

    def where(seg: Segment) -> str | None:
        return goal_name if seg.kind == CueKind.ARRIVED else landmark(graph, seg.end_state, goal_cell, goal_name)

    if s0.kind == CueKind.ARRIVED:
        return Composed(st0, [], say_step(st0, goal_name) + ".", segment_key(s0), ())
    if s0.kind in _WALKS:
        if s0.moves <= anticipate_moves and len(segs) > 1 and segs[1].kind not in _WALKS:
            s1 = segs[1]
            then = [s1.step(cell_m)]
            covers = [segment_key(s1)]
            what = say_step(then[0], where(s1) if s1.kind == CueKind.ARRIVED else None).lower()
            if s0.kind == CueKind.BACK_OUT:  # the words carry the action: never a bare "In 2 metres" backwards
                text = f"Back out {_metres(s0.moves * cell_m)}, then {what}"
            else:
                text = f"In {_metres(s0.moves * cell_m)}, {what}"
            if len(segs) > 2 and segs[2].kind == CueKind.FORWARD and s1.kind != CueKind.ARRIVED:
                s2 = segs[2]
                then.append(s2.step(cell_m))
                covers.append(segment_key(s2))
                text += f", then forward {_metres(s2.moves * cell_m)}" + (f" to {where(s2)}" if where(s2) else "")
            return Composed(st0, then, text + ".", segment_key(s0, True), tuple(covers))
        text = say_step(st0, where(s0))
        if uncertain and s0.kind == CueKind.FORWARD:
            # position uncertain: the landmark leads, the distance is approximate
            lm = where(s0)
            d = _metres(s0.moves * cell_m)
            text = f"Forward to {lm}, about {d}" if lm else f"Forward about {d}"
            if lm:
                until = "target" if lm == goal_name and s0.end_state >> 2 == goal_cell else lm.split()[-1]
                st0 = Step(kind=st0.kind, distance_m=st0.distance_m, moves=st0.moves, until=until)
        then = []
        if s0.kind == CueKind.FORWARD and len(segs) > 1 and segs[1].kind in _TURNS:
            # the turn is announced with the walk that leads to its door or corridor, before it is reached; the
            # "In 2 metres" reminder follows near it
            then = [segs[1].step(cell_m)]
            text += f", then {say_step(then[0]).lower()}"
        return Composed(st0, then, text + ".", segment_key(s0), ())
    then: list[Step] = []
    covers: list[tuple] = []
    text = say_step(st0, None)
    if len(segs) > 1 and segs[1].kind == CueKind.FORWARD:
        s1 = segs[1]
        then.append(s1.step(cell_m))
        covers.append(segment_key(s1))
        text += f", then forward {_metres(s1.moves * cell_m)}" + (f" to {where(s1)}" if where(s1) else "")
    return Composed(st0, then, text + ".", segment_key(s0), tuple(covers))
