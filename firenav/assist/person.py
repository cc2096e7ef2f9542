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

Person models (`PersonModel`, `PERSON_MODELS`, `Firefighter`; issue 25): `expert` (the plan, its exact position,
the target: the idealised unaided person below), `disoriented` (knows the plan, not exactly where it is: heading
veer and miscounted distances between landmarks, re-plans only at landmarks) and `unfamiliar` (no plan: the
target's floor and rough direction, a wall-contact search remembering where it has been with the same drift).
Each parameter's source or "assumption" is in `Drift` and `PersonModel`; docs/ASSIST.md has the table.

`UnaidedFirefighter` is the same person with no assistant: they know the floor plan, plan the shortest way to
the target around the fire they have felt (D* Lite over a sense-radius-1 fire memory) and act on it with the
same pace and heading slips.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from firenav.assist.schema import CueKind, Guidance, Request, Step
from firenav.env.kernels import BACK, FORWARD, JUMP, TURN_LEFT, TURN_RIGHT
from firenav.planners.dstar_lite import DStarLite
from firenav.planners.graph import StateGraph
from firenav.planners.searches import GraphSearch, position_heuristic
from firenav.planners.visibility import FireMemory
from firenav.world.cells import WALKABLE, CellKind
from firenav.world.motion import DC, DR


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


# --- person models: who is inside (issue 25) ------------------------------------------------------------------
#
# `expert` is the unaided model above: the plan, its exact position and the target. Real crews entering an
# unfamiliar building in smoke have none of that: disorientation recurs as a contributing factor in NIOSH Fire
# Fighter Fatality Investigation reports, people without a directional reference veer and walk in circles
# (Souman, Frissen, Sreenivasa, Ernst, "Walking straight into circles", Curr Biol 19:1538-1542, 2009), and crews
# search by wall contact, re-orienting at doors, stairs and windows (IFSTA Essentials of Fire Fighting; Denef et
# al., DIS 2008). Sources: ../shared/reference/learning-beyond-the-teacher.md, firefighter-guidance.md.


@dataclass(frozen=True)
class Drift:
    """How a person without a directional reference loses track of where they are (per metre walked)."""

    veer_per_m: float = 1.0 / 16.0
    """Chance per metre walked in open space (no wall beside the person) that the heading drifts by a quarter turn
    unnoticed. Souman et al. 2009 (Curr Biol 19:1538): without a reference people walk in circles, often under
    20 m in diameter; a 20 m circle is about 63 m round, a quarter turn per ~16 m. The grid quantises the veer
    to 90 degrees (a modelling choice). Walking along a wall (wall contact) does not veer."""
    miscount_per_m: float = 0.1
    """Chance per metre that the distance walked is misjudged by one metre (assumption: stride counting in
    smoke; no figure in the project's references)."""
    recall_radius_m: float = 3.0
    """A landmark is matched to the nearest one of its kind within this distance of where the person believes
    they are (assumption); a farther match is not made, and a nearer wrong one misleads."""
    replan_s: float = 1.0
    """Seconds standing to re-plan at a landmark (assumption: the same ~1 s as reacting to a cue)."""

    def __post_init__(self) -> None:
        for name in ("veer_per_m", "miscount_per_m"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"Drift.{name} must be in [0, 1], got {v!r}")
        if self.recall_radius_m < 0 or self.replan_s < 0:
            raise ValueError("Drift: recall_radius_m and replan_s must be >= 0")


@dataclass(frozen=True)
class PersonModel:
    """What a person knows and how they navigate without help."""

    name: str
    knows_plan: bool
    """Has the floor plan (pre-incident plan, or has been in the building)."""
    exact_position: bool
    """Always knows their exact cell and heading (the `expert`: an idealisation)."""
    drift: Drift | None = None
    """How their position belief drifts (None: it does not)."""
    find_radius_cells: int = 1
    """An unfamiliar searcher finds the target when it is this close (a sweep by touch or the tool: assumption)."""
    hint_sectors: int = 8
    """The target's direction from the entry is known to one of this many compass sectors (a radio report: 'the
    north-east of floor 2'; assumption)."""


PERSON_MODELS: dict[str, PersonModel] = {
    "expert": PersonModel("expert", knows_plan=True, exact_position=True),
    "disoriented": PersonModel("disoriented", knows_plan=True, exact_position=False, drift=Drift()),
    "unfamiliar": PersonModel("unfamiliar", knows_plan=False, exact_position=False, drift=Drift()),
}


def person_model(name: str, **drift: float) -> PersonModel:
    """A named model (`expert`, `disoriented`, `unfamiliar`), its Drift fields overridden; ValueError naming it."""
    from dataclasses import replace

    if name not in PERSON_MODELS:
        raise ValueError(f"unknown person model {name!r}; known: {', '.join(PERSON_MODELS)}")
    m = PERSON_MODELS[name]
    if drift:
        if m.drift is None:
            raise ValueError(f"person model {name!r} has no drift to override ({', '.join(drift)})")
        m = replace(m, drift=replace(m.drift, **drift))
    return m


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


class Firefighter:
    """One person model (`PersonModel`), unaided or acting on the assistant's cues.

    Unaided: `expert` re-plans D* Lite from its exact pose at every step (as `UnaidedFirefighter`); `disoriented`
    plans on the plan from where it believes it is, walks that plan by dead reckoning and re-plans only at
    landmarks (a door, stairs, an exit or a window stood beside, a wall bumped), standing `Drift.replan_s` to
    do so; `unfamiliar` has no plan: it searches by wall contact, preferring cells it does not remember
    visiting and the reported direction of the target, finds stairs by touch and takes them towards the
    target's floor, and finds the target within `find_radius_cells`.

    Drift (disoriented, unfamiliar): walking in open space the heading veers by a quarter turn unnoticed
    (`veer_per_m`), distances are misjudged by a metre (`miscount_per_m`) and slipped turns go unnoticed; the
    belief is re-anchored at landmarks (to the nearest landmark of the kind within `recall_radius_m`: from the
    plan for the disoriented, from the person's own memory of landmarks for the unfamiliar).

    Aided (`hear` before `act`): heard cues are followed within `HumanLimits` (reaction delay, misses,
    mishearing; `SimulatedFirefighter`), with the same veer and miscounting; the person keeps their own senses
    (never steps into fire they feel). Between cues the expert walks its own plan; the disoriented walks its
    own plan only when it made that plan after the last cue it followed; otherwise (and the unfamiliar always)
    it waits for the next cue and asks for a repeat after `repeat_after_s`.
    """

    def __init__(
        self,
        model: PersonModel,
        graph: StateGraph,
        limits: HumanLimits,
        seed: int,
        target: tuple[int, int, int],
        start_state: int,
        step_s: float = 1.0,
        aided: bool = False,
    ) -> None:
        self.model = model
        self.graph = graph
        self.limits = limits
        self.aided = bool(aided)
        self.rng = np.random.default_rng([int(seed) & (2**63 - 1), 0xF20])
        self.cues = SimulatedFirefighter(graph, limits, seed, step_s)
        self.body = self.cues.body
        self.body.rng = self.rng
        self.target = tuple(int(x) for x in target)
        self.target_cell = graph.cell(*self.target)
        self.drift = model.drift
        self.memory = FireMemory(graph.building.kind, 90.0, view_range=0, sense_radius=1)
        self._layout = _Layout(graph) if model.drift is not None else None
        f, r, c, h = graph.pose(int(start_state))
        # the entry is a known point: the belief starts exact (the person knows where they came in)
        self.bpos = [f, r, c]
        self.bh = h
        self.request: Request | None = None
        self.busy_until = -1.0
        self.own_valid = True
        self.plan: list[int] = []
        self.replans = 0
        self.resets = 0
        self.veers = 0
        self._felt = 0
        self._feel_along = False
        self._unmatched = 0
        self.told_route: list[tuple[int, int, int]] = []
        self.told_kind: CueKind | None = None
        self.pending_routes: list[tuple[float, list[tuple[int, int, int]], CueKind]] = []
        self.sensed: set[tuple[int, int, int]] = set()
        if model.exact_position:
            self.dsl = DStarLite(graph, self.target, int(start_state), None)
        elif model.knows_plan:
            self.search = GraphSearch(graph)
            self.heur = position_heuristic(graph, self.target)
            self.busy_until = 0.0  # plans on entry
        else:
            self.visits: dict[tuple[int, int, int], int] = {}
            self.known: dict[str, list[tuple[int, int, int]]] = {}
            self.hint = self._hint(graph.pose(int(start_state)))

    # --- what the person knows -------------------------------------------------------------------------------
    def _hint(self, start: tuple[int, int, int, int]) -> np.ndarray:
        """The radio report's direction of the target from the entry, to one of `hint_sectors` sectors."""
        dr, dc = self.target[1] - start[1], self.target[2] - start[2]
        if dr == 0 and dc == 0:
            return np.zeros(2)
        sec = 2 * math.pi / self.model.hint_sectors
        ang = round(math.atan2(dr, dc) / sec) * sec
        return np.array([math.sin(ang), math.cos(ang)])  # (row, col) unit vector

    def belief_error_m(self, state: int) -> float:
        """Distance between where the person believes they are and where they are (metres; other floor: inf)."""
        f, r, c, _ = self.graph.pose(int(state))
        if f != self.bpos[0]:
            return math.inf
        return math.hypot(r - self.bpos[1], c - self.bpos[2]) * float(self.graph.building.cell_m)

    # --- cues ------------------------------------------------------------------------------------------------
    def hear(self, g: Guidance, now: float) -> None:
        if not self.aided:
            return
        if not self.model.exact_position:
            self.cues.hear(g, now)
            return
        # An expert who knows the plan and where they are takes a cue as information: the route it names (said
        # "forward 7 metres, then left" on a plan they know) replaces their own where they are on it. Acting on
        # the steps one by one made them do each manoeuvre twice, their own and the cue's, a second after
        # (first measurement of issue 25: 81 corrections in one episode). Misses and mishearing lose the cue.
        if not g.new:
            return
        lim = self.limits
        if self.rng.random() < lim.p_miss:
            self.cues.missed += 1
            return
        if self.rng.random() < lim.p_mishear:
            self.cues.misheard += 1
            return
        self.cues.heard += 1
        route = [tuple(int(x) for x in cell) for cell in g.route]
        self.pending_routes.append((now + lim.reaction_s, route, g.step.kind))

    # --- one step --------------------------------------------------------------------------------------------
    def act(self, state: int, burning: np.ndarray, now: float) -> int:
        """The action this step; burning: bool [F, H, W] true fire (only what is within 1 m is felt)."""
        pose = self.graph.pose(int(state))
        felt = self.memory.observe(pose, burning).reshape(-1)
        self.request = None
        if self.model.exact_position:
            ready = [p for p in self.pending_routes if p[0] <= now + 1e-9]
            if ready:
                self.pending_routes = [p for p in self.pending_routes if p[0] > now + 1e-9]
                _, self.told_route, self.told_kind = ready[-1]
        elif self.aided and self.cues.take_ready(now):
            if self.cues.taken == CueKind.OWN_WAY:
                # "carry on your own way" (the assistant confirms, or its fix is too uncertain to direct): back to
                # their own navigation; after following cues, re-planned from where they believe they are (the
                # plan-knowing) or the search resumed. Already on their own: nothing changes.
                if not self.own_valid:
                    self.own_valid, self.plan = True, []
                    if self.model.knows_plan and self.drift is not None:
                        self.busy_until = now + self.drift.replan_s
            else:
                self.own_valid = False
                self._skip_stale(pose)
        self.body.tick()
        if self.body.undo is not None:
            return self.body.hold(state)
        n_felt = int(np.count_nonzero(felt))
        new_fire = n_felt > self._felt
        self._felt = n_felt
        following = self.aided and self.cues.busy
        waits = (CueKind.STOP, CueKind.MAYDAY)
        told_to_wait = self.aided and (self.told_kind in waits or self.cues.last_heard in waits)
        if not following and told_to_wait:
            return self.body.hold(state)  # told to stop: holds until the next cue
        if following:
            a = self.cues._next_action()
        else:
            a = self._own(state, pose, felt, now, new_fire)
            if a is None:
                if self.aided and not self.own_valid:
                    self.cues.idle(now)
                    self.request = self.cues.request
                    self.cues.request = None
                return self.body.hold(state)
        self.cues.idle_s = 0.0
        return self._do(state, pose, int(a), felt, following, now)

    def _skip_stale(self, pose: tuple) -> None:
        """Stairs already taken while the cue was being understood are not taken again (felt underfoot)."""
        t = self.cues.task
        if t is None or t.kind not in (CueKind.STAIRS_UP, CueKind.STAIRS_DOWN):
            return
        want = int(CellKind.STAIRS_UP) if t.kind == CueKind.STAIRS_UP else int(CellKind.STAIRS_DOWN)
        f, r, c, _ = pose
        if int(self.graph.building.kind[f, r, c]) != want:
            self.cues.left = 1
            self.cues._advance()

    def _do(self, state: int, pose: tuple, a: int, felt: np.ndarray, following: bool, now: float) -> int:
        """Carry out intended action `a` through the body, with veer and miscounting; update the belief."""
        dr = self.drift
        f, r, c, h = pose
        if dr is not None and a == FORWARD and self._open(f, r, c, h) and self.rng.random() < dr.veer_per_m:
            # veers a quarter turn unnoticed while believing they walk straight on
            self.veers += 1
            turn = TURN_LEFT if self.rng.random() < 0.5 else TURN_RIGHT
            self._believe_forward(1)
            if following:
                self.cues.moved(state, FORWARD, True)
            return turn
        if dr is None:
            taken, ok = self.body.move(state, a, felt)
        else:
            taken, ok = self._move_unnoticed_slip(state, a, felt)
        if following:
            walk = self.cues.task
            self.cues.moved(state, a, ok)
            if ok and a == FORWARD and dr is not None and self.rng.random() < dr.miscount_per_m:
                more = self.rng.random() < 0.5
                c = self.cues
                if c.task is walk:  # still on that walk: it ends a metre later or sooner
                    c.left = max(c.left + (1 if more else -1), 0)
                    if c.left == 0:
                        c._advance()
                elif more and walk is not None:
                    # the walk just ended but feels a metre short: one more metre before the next step (a
                    # metre too many counted at its end changes nothing: it is already over)
                    if c.task is not None:
                        c.queue.insert(0, c.task)
                    c.task, c.left = walk, 1
        else:
            if ok and a in (FORWARD, BACK):
                self.cues.moves_made += 1  # walking of its own counts towards the distance of a cue being taken in
            if ok and self.plan and self.plan[0] == a:
                self.plan.pop(0)
        if dr is not None:
            self._update_belief(state, a, ok, now)
        return taken

    def _move_unnoticed_slip(self, state: int, a: int, felt: np.ndarray) -> tuple[int, bool]:
        """As `_Body.move`, but a slipped turn is believed done (drift models do not notice it)."""
        taken, ok = self.body.move(state, a, felt)
        if a in (TURN_LEFT, TURN_RIGHT) and not ok:
            return taken, True  # believed turned as intended
        return taken, ok

    def _open(self, f: int, r: int, c: int, h: int) -> bool:
        """No wall beside the person (left or right): open space, where people veer."""
        lay = self._layout
        kind = lay.kind
        _, H, W = kind.shape
        for side in ((h + 1) % 4, (h + 3) % 4):
            r2, c2 = r + int(DR[side]), c + int(DC[side])
            if not (0 <= r2 < H and 0 <= c2 < W) or int(kind[f, r2, c2]) in _WALL_KINDS:
                return False
        return True

    # --- the belief of where one is ----------------------------------------------------------------------------
    def _believe_forward(self, n: int) -> None:
        self.bpos[1] += n * int(DR[self.bh])
        self.bpos[2] += n * int(DC[self.bh])

    def _update_belief(self, state: int, a: int, ok: bool, now: float) -> None:
        dr = self.drift
        after = self.graph.step(int(state), a) if ok else int(state)
        f2, r2, c2, h2 = self.graph.pose(after)
        if ok and a in (FORWARD, BACK):
            n = 1
            if self.rng.random() < dr.miscount_per_m:
                n += 1 if self.rng.random() < 0.5 else -1
            self._believe_forward(n if a == FORWARD else -n)
        elif ok and a == TURN_LEFT:
            self.bh = (self.bh + 3) % 4
        elif ok and a == TURN_RIGHT:
            self.bh = (self.bh + 1) % 4
        elif ok and a == JUMP:
            f0 = self.graph.pose(int(state))[0]
            if f2 != f0:
                self.bpos[0] = f2
            else:
                self._believe_forward(2)
        lm = None
        bumped = a in (FORWARD, BACK) and self.graph.step(int(state), a) == int(state)
        if bumped:
            lm = "wall" if a == FORWARD else "wall behind"
        elif a == JUMP and self.graph.step(int(state), a) == int(state):
            # no stairs or furniture where the plan said: a surprise, not a landmark; feel along and re-plan
            self.plan, self._feel_along = [], True
            self.busy_until = now + dr.replan_s
        elif ok and a in (FORWARD, BACK, JUMP):
            lm = self._layout.landmark(f2, r2, c2)  # entering a landmark cell (turning on one is no news)
        if lm is not None:
            self._reanchor(lm, (f2, r2, c2, h2), now)

    def _reanchor(self, lm: str, true_pose: tuple[int, int, int, int], now: float) -> None:
        """At a landmark: match it to the nearest of its kind near the belief (plan or own memory)."""
        dr = self.drift
        f, r, c = self.bpos
        # each landmark that matches nothing near the belief widens the search (a lost person considers farther
        # places: an assumption), until one matches
        rad = dr.recall_radius_m / float(self.graph.building.cell_m) * (1 + self._unmatched)
        before = (list(self.bpos), self.bh)
        if self.model.knows_plan:
            if lm in ("wall", "wall behind"):
                mask = self._layout.wall_at[self.bh if lm == "wall" else (self.bh + 2) % 4]
            else:
                mask = self._layout.classes[lm]
            cells = np.argwhere(mask)
            hit = _nearest(cells, f, r, c, rad)
        else:
            mem = self.known.setdefault(lm, [])
            hit = _nearest(np.asarray(mem, np.int64).reshape(-1, 3), f, r, c, rad)
            if hit is None:
                mem.append((f, r, c))  # a new landmark, remembered where the person believes it is
        self._unmatched = 0 if hit is not None else self._unmatched + 1
        if hit is not None:
            self.resets += int(list(hit) != [f, r, c] or self.bh != true_pose[3])
            self.bpos = list(hit)
            if not lm.startswith("wall"):
                self.bh = true_pose[3]  # the door frame / stair / window gives the heading back (assumption)
        if self.model.knows_plan and not self.model.exact_position:
            self.plan = []
            self.busy_until = now + dr.replan_s  # stands to re-plan
            # a wall where the plan said there is none and no better idea of where one is: feel along it first
            self._feel_along = lm.startswith("wall") and (list(self.bpos), self.bh) == before

    # --- own navigation --------------------------------------------------------------------------------------
    def _own(self, state: int, pose: tuple, felt: np.ndarray, now: float, new_fire: bool) -> int | None:
        if self.model.exact_position:
            a = self.dsl.replan(int(state), felt)
            told = self._along_told_route(pose, felt) if self.aided else None
            return a if told is None else told
        if self.aided and not self.own_valid:
            return None
        if self.model.knows_plan:
            return self._own_disoriented(state, felt, now, new_fire)
        return self._own_search(state, pose, felt)

    def _along_told_route(self, pose: tuple, felt: np.ndarray) -> int | None:
        """The move along the route last said (None: not on it, at its end, or fire felt on the next cell)."""
        f, r, c, h = pose
        try:
            i = self.told_route.index((f, r, c))
        except ValueError:
            return None
        if i + 1 >= len(self.told_route):
            return None
        f2, r2, c2 = self.told_route[i + 1]
        if felt[self.graph.cell(f2, r2, c2)]:
            return None
        if f2 != f:
            return JUMP  # stairs
        if (r2, c2) == (r + 2 * int(DR[h]), c + 2 * int(DC[h])):
            return JUMP  # over the furniture ahead
        if abs(r2 - r) + abs(c2 - c) != 1:
            self.told_route = []  # not a step from here: the told route no longer fits; own plan
            return None
        want = (0 if r2 < r else 2) if r2 != r else (1 if c2 > c else 3)
        if want == (h + 2) % 4:
            return BACK if (r2, c2) == (r - int(DR[h]), c - int(DC[h])) else TURN_RIGHT
        return _turn_towards(h, want)

    def _believed_state(self) -> int | None:
        f, r, c = self.bpos
        F, H, W = self.graph.shape
        if not 0 <= f < F:
            return None
        walk = self._layout.walk[f]
        rr, cc = min(max(r, 0), H - 1), min(max(c, 0), W - 1)
        if not walk[rr, cc]:
            # believes to stand in a wall: takes the nearest walkable cell of the plan
            ys, xs = np.nonzero(walk)
            if ys.size == 0:
                return None
            k = int(np.argmin((ys - r) ** 2 + (xs - c) ** 2))
            rr, cc = int(ys[k]), int(xs[k])
        return self.graph.state(f, rr, cc, self.bh)

    def _own_disoriented(self, state: int, felt: np.ndarray, now: float, new_fire: bool) -> int | None:
        if new_fire and self.plan:
            self.plan = []
            self.busy_until = now + self.drift.replan_s  # felt fire: stops to re-plan
        if now < self.busy_until - 1e-9:
            return None
        if self._feel_along:
            self._feel_along = False
            return self._wander(state)
        if not self.plan:
            s = self._believed_state()
            if s is None:
                return None
            p = self.search.astar(s, self.target_cell, felt, self.heur)
            self.replans += 1
            self.own_valid = True
            if p is None or len(p) == 0:
                # the plan says "here" (or no way): lost; it walks on searching until the next landmark
                self.plan = []
                return self._wander(state)
            self.plan = [int(x) for x in p.actions]
        return self.plan[0]

    def _wander(self, state: int) -> int:
        """Lost with a plan that says 'you are there': follow the wall until the next landmark re-anchors."""
        f, r, c, h = self.graph.pose(int(state))
        for a, hh in ((TURN_RIGHT, (h + 1) % 4), (FORWARD, h), (TURN_LEFT, (h + 3) % 4)):
            if self._walkable(f, r + int(DR[hh]), c + int(DC[hh])):
                return a
        return TURN_LEFT

    def _walkable(self, f: int, r: int, c: int) -> bool:
        """Felt by touch: the person reaches only the cells around them."""
        self.sensed.add((f, r, c))
        kind = self.graph.building.kind
        _, H, W = kind.shape
        return 0 <= r < H and 0 <= c < W and bool(WALKABLE[kind[f, r, c]])

    def _own_search(self, state: int, pose: tuple, felt: np.ndarray) -> int:
        """Wall-contact search with no plan (the unfamiliar model)."""
        f, r, c, h = pose
        kind = self.graph.building.kind
        key = (self.bpos[0], self.bpos[1], self.bpos[2])
        self.visits[key] = self.visits.get(key, 0) + 1
        tf, tr, tc = self.target
        # the target within reach: go to it
        if tf == f and abs(tr - r) + abs(tc - c) <= self.model.find_radius_cells:
            dr_, dc_ = tr - r, tc - c
            if dr_ == 0 and dc_ == 0:
                return FORWARD
            want = (0 if dr_ < 0 else 2) if abs(dr_) >= abs(dc_) else (1 if dc_ > 0 else 3)
            return _turn_towards(h, want)
        # stairs under foot towards the target's floor: take them
        here = int(kind[f, r, c])
        self.sensed.add((f, r, c))
        if (here == int(CellKind.STAIRS_UP) and tf > f) or (here == int(CellKind.STAIRS_DOWN) and tf < f):
            return JUMP
        off = (self.bh - h) % 4  # believed heading minus true heading
        best, best_s = None, -math.inf
        for d in range(4):
            r2, c2 = r + int(DR[d]), c + int(DC[d])
            if not self._walkable(f, r2, c2) or felt[self.graph.cell(f, r2, c2)]:
                continue
            bd = (d + off) % 4
            bcell = (self.bpos[0], self.bpos[1] + int(DR[bd]), self.bpos[2] + int(DC[bd]))
            s = -2.0 * self.visits.get(bcell, 0)
            k2 = int(kind[f, r2, c2])
            if tf != f:
                if (k2 == int(CellKind.STAIRS_UP) and tf > f) or (k2 == int(CellKind.STAIRS_DOWN) and tf < f):
                    s += 6.0  # stairs found by touch, the right way
            else:
                s += 1.0 * float(self.hint[0] * int(DR[bd]) + self.hint[1] * int(DC[bd]))
            # wall contact: a wall beside the next cell keeps the hand on it
            if any(not self._walkable(f, r2 + int(DR[s2]), c2 + int(DC[s2])) for s2 in ((d + 1) % 4, (d + 3) % 4)):
                s += 0.5
            turns = (d - h) % 4
            s -= {0: 0.0, 1: 0.3, 3: 0.4, 2: 1.0}[turns]  # right-hand search: right turns before left
            s += 0.05 * float(self.rng.random())
            if s > best_s:
                best, best_s = d, s
        if best is None:
            return TURN_RIGHT
        return _turn_towards(h, best)


def _turn_towards(h: int, want: int) -> int:
    """The action that faces `want` from heading `h` (forward when already facing it)."""
    d = (want - h) % 4
    return FORWARD if d == 0 else TURN_RIGHT if d in (1, 2) else TURN_LEFT
