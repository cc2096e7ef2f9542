"""How a simulated person moves and follows cues: the body (pace, heading slips, holding still, never stepping into
fire felt), the landmarks a person recognises by touch, the cue follower (`SimulatedFirefighter`: reaction delay,
misses, mishearing, asking for a repeat) and the idealised unaided person (`UnaidedFirefighter`: the plan, its
exact position, D* Lite around the fire felt).

These are the parts `person.Firefighter` (the three person models) is built from. Split out of `person.py`
(issue 28: files under ~500 lines); `firenav.assist.person` re-exports every name.
"""

from __future__ import annotations

import numpy as np

from firenav.assist.person_params import HumanLimits
from firenav.assist.schema import CueKind, Guidance, Request, Step
from firenav.env.kernels import BACK, FORWARD, JUMP, TURN_LEFT, TURN_RIGHT
from firenav.planners.dstar_lite import DStarLite
from firenav.planners.graph import StateGraph
from firenav.planners.visibility import FireMemory
from firenav.world.cells import WALKABLE, CellKind
from firenav.world.motion import DC, DR


class _Body:
    """Pace, slips, holding still and refusing to step into felt fire: shared by aided and unaided persons."""

    def __init__(self, graph: StateGraph, limits: HumanLimits, rng: np.random.Generator, step_s: float) -> None:
        self.graph = graph
        self.limits = limits
        self.rng = rng
        self.step_s = float(step_s)
        self.cell_m = float(graph.building.cell_m)
        self.credit = 0.0
        self.undo: int | None = None

    def hold(self, state: int) -> int:
        """Stand still: an action that bumps; where none does (on stairs), turn left now and back next step."""
        if self.undo is not None:
            a, self.undo = self.undo, None
            return a
        a = int(self.graph.bump_action[state])
        if a >= 0:
            return a
        self.undo = TURN_RIGHT
        return TURN_LEFT

    def standing_heading(self, heading: int) -> int:
        """The heading the person stands with: mid turn-and-back (the simulator has no 'wait' action on
        stairs) it is the heading before the turn, so the assistant sees someone standing still."""
        return (heading + 1) % 4 if self.undo is not None else heading

    def tick(self) -> None:
        # capped at 2: a little is banked while holding, so the mean pace is pace_m_s, not rounded down to 1/k
        self.credit = min(self.credit + self.limits.pace_m_s * self.step_s / self.cell_m, 2.0)

    def move(self, state: int, a: int, burning_near: np.ndarray) -> tuple[int, bool]:
        """(action actually taken, whether the intended action happened)."""
        if a in (TURN_LEFT, TURN_RIGHT):
            u = self.rng.random()
            if u < self.limits.p_slip / 2:
                return self.hold(state), False
            if u < self.limits.p_slip:
                return (TURN_RIGHT if a == TURN_LEFT else TURN_LEFT), False
            return a, True
        nxt = self.graph.step(state, a)
        if nxt == state:
            return self.hold(state), False  # would bump: they feel the wall
        if burning_near[nxt >> 2] or self._via_burning(state, a, burning_near):
            return self.hold(state), False  # feels the fire: will not step in
        if self.credit < 1.0:
            return self.hold(state), False  # not there yet: walking pace
        self.credit -= 1.0
        return a, True

    def _via_burning(self, state: int, a: int, burning: np.ndarray) -> bool:
        if a != JUMP:
            return False
        lo, hi = int(self.graph.indptr[state]), int(self.graph.indptr[state + 1])
        for e in range(lo, hi):
            if int(self.graph.act[e]) == a and int(self.graph.via[e]) >= 0:
                return bool(burning[int(self.graph.via[e])])
        return False


class SimulatedFirefighter:
    """Acts on heard cues: `hear(guidance, now)` after each update, then `act(state, felt_burning, now)`."""

    def __init__(self, graph: StateGraph, limits: HumanLimits, seed: int, step_s: float = 1.0) -> None:
        self.rng = np.random.default_rng([int(seed) & (2**63 - 1), 0xF1F])
        self.body = _Body(graph, limits, self.rng, step_s)
        self.limits = limits
        self.pending: list[tuple[float, list[Step], int]] = []
        self.moves_made = 0
        self.task: Step | None = None
        self.queue: list[Step] = []
        self.left = 0
        self.idle_s = 0.0
        self.request: Request | None = None
        self.last_heard: CueKind | None = None
        self.taken: CueKind | None = None
        """Kind of the last cue taken up (`take_ready`)."""
        self.heard = 0
        self.missed = 0
        self.misheard = 0

    def hear(self, g: Guidance, now: float) -> None:
        if not g.new:
            return
        if self.rng.random() < self.limits.p_miss:
            self.missed += 1
            return
        steps = [g.step] + list(g.then)
        if self.rng.random() < self.limits.p_mishear:
            self.misheard += 1
            steps[0] = _mishear(steps[0], self.rng)
        self.heard += 1
        self.last_heard = steps[0].kind
        self.pending.append((now + self.limits.reaction_s, steps, self.moves_made))

    def act(self, state: int, felt_burning: np.ndarray, now: float) -> int:
        """The action this step (felt_burning: flat bool [cells], fire within the person's sense radius)."""
        self.request = None
        self.take_ready(now)
        self.body.tick()
        if self.body.undo is not None:
            return self.body.hold(state)
        a = self._next_action()
        if a is None:
            self.idle(now)
            return self.body.hold(state)
        self.idle_s = 0.0
        taken, ok = self.body.move(state, a, felt_burning)
        self.moved(state, a, ok)
        return taken

    @property
    def busy(self) -> bool:
        """A heard cue is being acted on."""
        return self.task is not None and self.left > 0

    def idle(self, now: float) -> None:
        """Nothing to do this step: after `repeat_after_s` the person asks for the cue again."""
        self.idle_s += self.body.step_s
        told_to_wait = self.last_heard in (CueKind.STOP, CueKind.ARRIVED, CueKind.MAYDAY)
        if self.idle_s >= self.limits.repeat_after_s and not self.pending and not told_to_wait:
            self.request = Request.REPEAT
            self.idle_s = 0.0

    def moved(self, state: int, a: int, ok: bool) -> None:
        """Book-keeping after the body tried the cue's action `a` (ok: it happened)."""
        if ok and a in (FORWARD, BACK):
            self.moves_made += 1
            t = self.task
            if t is not None and t.until in _UNTIL:
                f, r, c, _ = self.body.graph.pose(self.body.graph.step(state, a))
                if int(self.body.graph.building.kind[f, r, c]) in _UNTIL[t.until]:
                    self.left = 1  # reached the landmark: this walk is done
        if ok or a in (TURN_LEFT, TURN_RIGHT):
            self._advance()
        elif self.body.credit >= 1.0 or self.body.graph.step(state, a) == state:
            self.task, self.left, self.queue = None, 0, []  # blocked by a wall or felt fire: wait for a new cue

    def take_ready(self, now: float) -> bool:
        """Start on the latest cue understood by `now` (True when one was taken)."""
        ready = [p for p in self.pending if p[0] <= now + 1e-9]
        if ready:
            # of the cues understood by now the latest wins; later ones are still being taken in
            self.pending = [p for p in self.pending if p[0] > now + 1e-9]
            _, steps, at = ready[-1]
            self.taken = steps[0].kind if steps else None
            # distances count from where the cue was heard: walking done since then counts towards the first walk
            done = self.moves_made - at
            if done > 0 and steps[0].kind in (CueKind.FORWARD, CueKind.BACK_OUT):
                left = int(steps[0].moves) - done
                steps = (
                    [Step(kind=steps[0].kind, distance_m=left * self.body.cell_m, moves=left)] if left > 0 else []
                ) + steps[1:]
            if steps:
                self.queue = steps[1:]
                self._start(steps[0])
            else:
                self.task, self.left, self.queue = None, 0, []
            return True
        return False

    def _start(self, step: Step) -> None:
        self.task = step
        k = step.kind
        if k in (CueKind.FORWARD, CueKind.BACK_OUT):
            self.left = max(int(step.moves), 1)
            if step.until in _UNTIL:
                self.left += _UNTIL_SLACK  # walks on to the landmark named (a few metres past the estimate at most)
        elif k == CueKind.TURN_AROUND:
            self.left = 2
        elif k in (CueKind.TURN_LEFT, CueKind.TURN_RIGHT, CueKind.STAIRS_UP, CueKind.STAIRS_DOWN, CueKind.CLIMB_OVER):
            self.left = 1
        else:
            self.left = 0

    def _next_action(self) -> int | None:
        if self.task is None or self.left <= 0:
            return None
        return {
            CueKind.FORWARD: FORWARD,
            CueKind.BACK_OUT: BACK,
            CueKind.TURN_LEFT: TURN_LEFT,
            CueKind.TURN_RIGHT: TURN_RIGHT,
            CueKind.TURN_AROUND: TURN_LEFT,
            CueKind.STAIRS_UP: JUMP,
            CueKind.STAIRS_DOWN: JUMP,
            CueKind.CLIMB_OVER: JUMP,
        }.get(self.task.kind)

    def _advance(self) -> None:
        self.left -= 1
        if self.left <= 0:
            self.task = None
            if self.queue:
                self._start(self.queue.pop(0))


#: landmarks a person recognises by touch when told to walk "to the door" (cue `Step.until`)
_UNTIL = {
    "door": (int(CellKind.DOOR),),
    "stairs": (int(CellKind.STAIRS_UP), int(CellKind.STAIRS_DOWN)),
    "exit": (int(CellKind.EXIT),),
}
_UNTIL_SLACK = 3


def _mishear(step: Step, rng: np.random.Generator) -> Step:
    k = step.kind
    if k == CueKind.TURN_LEFT:
        return Step(kind=CueKind.TURN_RIGHT)
    if k == CueKind.TURN_RIGHT:
        return Step(kind=CueKind.TURN_LEFT)
    if k in (CueKind.FORWARD, CueKind.BACK_OUT):
        m = max(1, int(step.moves) + (1 if rng.random() < 0.5 else -1))
        return Step(kind=k, distance_m=float(m), moves=m, until=step.until)
    return step


class UnaidedFirefighter:
    """No assistant: knows the plan, feels fire only when adjacent, walks the shortest way around felt fire."""

    def __init__(
        self,
        graph: StateGraph,
        limits: HumanLimits,
        seed: int,
        target: tuple[int, int, int],
        start_state: int,
        step_s: float = 1.0,
    ) -> None:
        self.rng = np.random.default_rng([int(seed) & (2**63 - 1), 0xF1E])
        self.body = _Body(graph, limits, self.rng, step_s)
        self.memory = FireMemory(graph.building.kind, 90.0, view_range=0, sense_radius=1)
        self.dsl = DStarLite(graph, target, int(start_state), None)
        self.graph = graph
        self.request = None
        self.limits = limits
        self._felt = 0
        self._last_action: int | None = None
        self._deciding_until = -1.0

    def act(self, state: int, burning: np.ndarray, now: float) -> int:
        """burning: bool [F, H, W] true fire (only the cells within sense radius 1 are read, via FireMemory)."""
        pose = self.graph.pose(state)
        belief = self.memory.observe(pose, burning).reshape(-1)
        self.body.tick()
        a = self.dsl.replan(int(state), belief)
        felt = int(np.count_nonzero(belief))
        if self.limits.self_reaction_s > 0 and felt > self._felt and a != self._last_action:
            self._deciding_until = now + self.limits.self_reaction_s  # new fire changed the plan: re-decide
        self._felt = felt
        self._last_action = a
        if a is None or now < self._deciding_until - 1e-9:
            return self.body.hold(state)
        taken, _ = self.body.move(state, a, belief)
        return taken


_WALL_KINDS = (int(CellKind.WALL), int(CellKind.WINDOW))


class _Layout:
    """Landmark tables of a plan: which cells are doors, stairs, exits, beside a window, or against a wall."""

    def __init__(self, graph: StateGraph) -> None:
        kind = np.asarray(graph.building.kind)
        self.kind = kind
        F, H, W = kind.shape
        self.walk = WALKABLE[kind]
        pad = np.pad(kind, ((0, 0), (1, 1), (1, 1)), constant_values=int(CellKind.WALL))
        wall = np.isin(pad, _WALL_KINDS)
        # wall_at[h]: walkable cells with a wall (or window) straight ahead at heading h
        self.wall_at = [self.walk & wall[:, 1 + DR[h] : 1 + DR[h] + H, 1 + DC[h] : 1 + DC[h] + W] for h in range(4)]
        win = pad == int(CellKind.WINDOW)
        near_win = np.zeros_like(self.walk)
        for h in range(4):
            near_win |= win[:, 1 + DR[h] : 1 + DR[h] + H, 1 + DC[h] : 1 + DC[h] + W]
        self.classes = {
            "door": kind == int(CellKind.DOOR),
            "stairs": np.isin(kind, (int(CellKind.STAIRS_UP), int(CellKind.STAIRS_DOWN))),
            "exit": kind == int(CellKind.EXIT),
            "window": self.walk & near_win,
        }

    def landmark(self, f: int, r: int, c: int) -> str | None:
        """The landmark class of a cell stood on (None: plain floor)."""
        for name, mask in self.classes.items():
            if mask[f, r, c]:
                return name
        return None


def _nearest(cells: np.ndarray, f: int, r: float, c: float, radius: float) -> tuple[int, int, int] | None:
    """The cell of `cells` ([n, 3] floor, row, col) nearest (r, c) on floor f within radius, else None."""
    if cells.size == 0:
        return None
    on = cells[cells[:, 0] == f]
    if on.size == 0:
        return None
    d2 = (on[:, 1] - r) ** 2 + (on[:, 2] - c) ** 2
    k = int(np.argmin(d2))
    if d2[k] > radius * radius + 1e-9:
        return None
    return int(on[k, 0]), int(on[k, 1]), int(on[k, 2])


__all__ = ["SimulatedFirefighter", "UnaidedFirefighter"]
