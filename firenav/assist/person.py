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

The module is in three parts (issue 28): `person_params.py` (the parameters and limits above: `HumanLimits`,
`Drift`, `PersonModel`, `PERSON_MODELS`), `person_motion.py` (the body, landmarks, the cue follower
`SimulatedFirefighter` and `UnaidedFirefighter`) and this file (`Firefighter`: the three person models' own
navigation and how each takes cues); every name is importable from here as before. This file is a little over
issue 28's ~500 lines because it is one class: cutting `Firefighter` further would split one model's rules across
files.
"""

from __future__ import annotations

import math

import numpy as np

from firenav.assist.person_motion import (
    _WALL_KINDS,
    SimulatedFirefighter,
    UnaidedFirefighter,
    _Layout,
    _nearest,
)
from firenav.assist.person_params import PERFECT, PERSON_MODELS, Drift, HumanLimits, PersonModel, person_model
from firenav.assist.schema import CueKind, Guidance, Request
from firenav.env.kernels import BACK, FORWARD, JUMP, TURN_LEFT, TURN_RIGHT
from firenav.planners.dstar_lite import DStarLite
from firenav.planners.graph import StateGraph
from firenav.planners.searches import GraphSearch, position_heuristic
from firenav.planners.visibility import FireMemory
from firenav.world.cells import WALKABLE, CellKind
from firenav.world.motion import DC, DR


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


__all__ = [
    "PERFECT",
    "PERSON_MODELS",
    "Drift",
    "Firefighter",
    "HumanLimits",
    "PersonModel",
    "SimulatedFirefighter",
    "UnaidedFirefighter",
    "person_model",
]
