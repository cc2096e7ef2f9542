"""A simulated firefighter who hears the assistant's cues and acts on them with human limits.

The simulator moves one 1 m cell per 1 s agent step at most, so every limit is expressed in those steps.
Each limit below is a documented assumption (no measured figure for these exact conditions was found in the
project's references); the sparse-cue design they test is sourced in ../shared/reference/
firefighter-guidance.md.

- reaction delay `reaction_s` (1 s): hearing a spoken cue, understanding it and starting to act. Simple
  auditory reaction is about 0.2-0.3 s; understanding a spoken instruction and committing to it under load
  takes longer (assumption: one simulator step).
- missing a cue `p_miss` (5 %) and mishearing one `p_mishear` (5 %: left and right swapped, a distance off
  by one metre): breathing-apparatus noise, radio traffic, PASS alarms (assumption).
- heading slips `p_slip` (5 % of turns do not happen or go the other way): disorientation in zero visibility,
  why crews keep wall contact (Denef et al., DIS 2008) (assumption on the rate).
- walking pace `pace_m_s` (0.8 m/s, under the simulator's 1 m/s cap): a moving person who knows where to go in
  smoke (assumption).
- the person senses fire only when it is adjacent (radiant heat; ../shared/reference/fire-and-safety.md) and
  never steps into a cell they feel burning; with nothing to do for `repeat_after_s` (3 s) they ask for a
  repeat.

`UnaidedFirefighter` is the same person with no assistant: they know the floor plan, plan the shortest way to
the target around the fire they have felt (D* Lite over a sense-radius-1 fire memory) and act on it with the
same pace and heading slips.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firenav.assist.schema import CueKind, Guidance, Request, Step
from firenav.env.kernels import BACK, FORWARD, JUMP, TURN_LEFT, TURN_RIGHT
from firenav.planners.dstar_lite import DStarLite
from firenav.planners.graph import StateGraph
from firenav.planners.visibility import FireMemory


@dataclass(frozen=True)
class HumanLimits:
    """The simulated firefighter's limits (assumptions: see the module docstring)."""

    reaction_s: float = 1.0
    """Seconds from hearing a cue to acting on it."""
    p_miss: float = 0.05
    """Chance a spoken cue is not heard at all."""
    p_mishear: float = 0.05
    """Chance a direction is misheard (left/right swapped, distance off by one metre)."""
    p_slip: float = 0.05
    """Chance a turn does not happen or goes the other way."""
    pace_m_s: float = 0.8
    """Walking pace, metres per second (the simulator caps it at one cell per step)."""
    repeat_after_s: float = 3.0
    """Idle seconds after which the person asks for the cue again."""
    self_reaction_s: float = 0.0
    """Unaided person only: seconds they stand to re-decide when fire they newly feel changes their next move
    (0: instant, the default, which favours the unaided person; `reaction_s` is the aided person's delay for
    every cue). An ablation for a symmetric comparison (docs/ASSIST.md)."""

    def __post_init__(self) -> None:
        for name in ("p_miss", "p_mishear", "p_slip"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"HumanLimits.{name} must be in [0, 1], got {v!r}")
        if self.pace_m_s <= 0 or self.reaction_s < 0 or self.repeat_after_s <= 0 or self.self_reaction_s < 0:
            raise ValueError(
                "HumanLimits: pace_m_s and repeat_after_s must be > 0, reaction_s and self_reaction_s >= 0"
            )


#: a person with no limits: hears everything at once, never slips, walks at the simulator's 1 m/s
PERFECT = HumanLimits(reaction_s=0.0, p_miss=0.0, p_mishear=0.0, p_slip=0.0, pace_m_s=10.0, repeat_after_s=3.0)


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
        ready = [p for p in self.pending if p[0] <= now + 1e-9]
        if ready:
            # of the cues understood by now the latest wins; later ones are still being taken in
            self.pending = [p for p in self.pending if p[0] > now + 1e-9]
            _, steps, at = ready[-1]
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
        self.body.tick()
        if self.body.undo is not None:
            return self.body.hold(state)
        a = self._next_action()
        if a is None:
            self.idle_s += self.body.step_s
            told_to_wait = self.last_heard in (CueKind.STOP, CueKind.ARRIVED, CueKind.MAYDAY)
            if self.idle_s >= self.limits.repeat_after_s and not self.pending and not told_to_wait:
                self.request = Request.REPEAT
                self.idle_s = 0.0
            return self.body.hold(state)
        self.idle_s = 0.0
        taken, ok = self.body.move(state, a, felt_burning)
        if ok and a in (FORWARD, BACK):
            self.moves_made += 1
        if ok or a in (TURN_LEFT, TURN_RIGHT):
            self._advance()
        elif self.body.credit >= 1.0 or self.body.graph.step(state, a) == state:
            self.task, self.left, self.queue = None, 0, []  # blocked by a wall or felt fire: wait for a new cue
        return taken

    def _start(self, step: Step) -> None:
        self.task = step
        k = step.kind
        if k in (CueKind.FORWARD, CueKind.BACK_OUT):
            self.left = max(int(step.moves), 1)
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


def _mishear(step: Step, rng: np.random.Generator) -> Step:
    k = step.kind
    if k == CueKind.TURN_LEFT:
        return Step(kind=CueKind.TURN_RIGHT)
    if k == CueKind.TURN_RIGHT:
        return Step(kind=CueKind.TURN_LEFT)
    if k in (CueKind.FORWARD, CueKind.BACK_OUT):
        m = max(1, int(step.moves) + (1 if rng.random() < 0.5 else -1))
        return Step(kind=k, distance_m=float(m), moves=m)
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
