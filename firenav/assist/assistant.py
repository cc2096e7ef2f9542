"""The navigation assistant: from a stream of observations to sparse, step-by-step guidance.

`Assistant(building, policy=..., knowledge=..., target=...)` keeps a belief of the fire, plans with a route
policy (`firenav.assist.policy`: the planners of `firenav.planners`, or any registered agent), keeps the
lifeline to an exit ready (`firenav.assist.lifeline`), watches the air (`firenav.assist.air`) and answers each
`update(observation)` with one `Guidance` (`firenav.assist.schema`).

Knowledge (the project's tiers, ../../docs/ARCHITECTURE.md): what the belief may hold.
- ``plan``: the floor plan only; fire reports are ignored.
- ``initial``: the first fire report only.
- ``observed``: what the firefighter's own senses reported: cells seen burning or clear, the camera's view cone
  (`ViewCone`, the same line-of-sight cone as `firenav.planners.visibility`), measured temperatures; each cell
  remembered as last seen. `complete` snapshots are not used (that would be the command feed).
- ``full``: an incident-command feed of the whole current fire (`complete` snapshots), plus local reports.

When a new cue is said (everything else is suppressed unless the firefighter asks for a repeat):
the next action changes (a turn's look-ahead "then 6 metres" counts as already said), the route changes
because of fire, the person is off the route, the mode changes (turn back, back to the target), or a hazard is
new. Sparse guidance: ../shared/reference/firefighter-guidance.md, "Guidance must be sparse".

The assistant is one class made of its parts (issue 28 split this file; each part is a mixin over the one
state of `Assistant`, and `Assistant` re-exports the names that lived here):
- `config.py`: `AssistConfig` (thresholds, sources), knowledge tiers, headings;
- `position.py`: fixes, the position filter, heading and the release when the position is too uncertain;
- `fire_belief.py`: the belief of the fire by knowledge tier;
- `routing.py`: the lifeline, air, mode, target route, hold and the shaping of routes (the `Decision`);
- `guidance.py`: the cue from the route, the hazards, the `Guidance` message;
- this file: the decision loop (`update`): the stages in order, then whether the cue is new (sparse guidance,
  do no harm, the settle window, watch first, an unheeded cue said again).
"""

from __future__ import annotations

import time
from collections import deque
from typing import Any

import numpy as np

from firenav.assist.air import AirClock
from firenav.assist.config import HEADINGS, KNOWLEDGE, MOVE_CUES, AssistConfig
from firenav.assist.cues import metres
from firenav.assist.fire_belief import FireBeliefMixin, _thermal_frame_centre_max
from firenav.assist.guidance import GuidanceMixin
from firenav.assist.lifeline import Lifeline
from firenav.assist.locate import PositionFilter
from firenav.assist.policy import EntryPrior, EpisodePrior, check_policy_name, make_route_policy
from firenav.assist.position import PositionMixin, _motion_heading
from firenav.assist.routing import Decision, RoutingMixin, _RouteState
from firenav.assist.schema import CueKind, Guidance, Mode, Observation, PositionStatus, Request, Step
from firenav.env.kernels import BACK, convective_fed_per_min
from firenav.planners.graph import state_graph, without_actions
from firenav.planners.searches import GraphSearch
from firenav.world.building import Building

_MOVES = MOVE_CUES  # the name this module used before the split


class Assistant(PositionMixin, FireBeliefMixin, RoutingMixin, GuidanceMixin):
    """Step-by-step guidance for one firefighter in one building.

    Args:
        building: the floor plan (`firenav.world.Building`).
        policy: 'dstar-lite', 'risk-astar', 'astar-replan' or any registered agent name (e.g. 'dqn-camera').
        knowledge: 'plan', 'initial', 'observed' or 'full' (see the module docstring).
        target: the cell to reach (floor, row, col); None: guide to the nearest safe exit only.
        config: thresholds (`AssistConfig`).
        prior: what the incident commander knows before entry (`policy.EpisodePrior`); `belief-replan` needs it.
            A `policy.EntryPrior` (a live stream: coverage and fire model only) takes the entry and heading from
            the first located update, and the policy is made then.
    """

    def __init__(
        self,
        building: Building,
        policy: str = "dstar-lite",
        knowledge: str = "observed",
        target: tuple[int, int, int] | None = None,
        config: AssistConfig | None = None,
        prior: EpisodePrior | EntryPrior | None = None,
    ) -> None:
        if knowledge not in KNOWLEDGE:
            raise ValueError(f"knowledge must be one of {', '.join(KNOWLEDGE)}, got {knowledge!r}")
        self.building = building
        self.config = config or AssistConfig()
        self.knowledge = knowledge
        self.policy_name = policy
        self.graph = state_graph(building)
        # routes and the lifeline: forward-facing unless walking backwards is allowed (see AssistConfig)
        self.route_graph = self.graph if self.config.walk_backwards else without_actions(self.graph, (BACK,))
        self.search = GraphSearch(self.route_graph)
        # forward-facing routes for "turn around, then forward" instead of a long back-out
        self.fwd_search = GraphSearch(without_actions(self.graph, (BACK,)))
        self._heuristics: dict[int, np.ndarray] = {}
        self.locator = PositionFilter(building)
        self._uncertain = False
        self._released = False  # not directing: the fix is too uncertain (release_uncertainty_m)
        self._spread_m = 0.0
        self._fix_unc_m = 0.0  # the last reported uncertainty of a fix that was not a dropout
        self._directing = not self.config.watch_first  # watch_first: directions start at the first wrong move
        self._watch_state, self._watch_len = -1, None
        self._prev_len: int | None = None
        self.kind = np.ascontiguousarray(building.kind, np.uint8)
        self.cell_m = float(building.cell_m)
        self.target: tuple[int, int, int] | None = None
        self.policy = None
        self._prior = prior
        self._entry_prior = prior if isinstance(prior, EntryPrior) else None
        #: flat bool per cell, or None: cells a map built on the way shows impassable (walls, windows, furniture
        #: seen by the helmet cameras, `firenav.assist.mapped`); they block routes as fire does, but a route
        #: crossing one is replanned silently (it is not "cut by fire")
        self.map_blocked: np.ndarray | None = None
        #: why to leave the person to their own way whatever the route (the map shows no way to the target yet)
        self.release_reason: str | None = None
        if target is not None:
            t = tuple(int(x) for x in target)
            if len(t) != 3 or not building.is_walkable(*t):
                raise ValueError(f"target {target!r} is not a walkable cell (floor, row, col) of {building.name!r}")
            self.target = t
            if isinstance(prior, EntryPrior):
                check_policy_name(policy)  # made at the first located update, from the entry it shows
                self._prior = None
            else:
                self.policy = make_route_policy(
                    policy, self.route_graph, self.search, t, self.config.camera_fov_deg, prior=prior
                )
        else:
            check_policy_name(policy)
        self.lifeline = Lifeline(self.route_graph, GraphSearch(self.route_graph))
        self.air = AirClock(self.config.air)
        shape = building.shape
        self.burning = np.zeros(shape, np.bool_)
        self.temp = np.full(shape, 20.0, np.float32)
        self._flat_burning = self.burning.reshape(-1)
        self._view = np.zeros(shape, np.bool_)
        self._fire_reports = 0
        self.mode = Mode.TARGET if self.target is not None else Mode.EXIT
        self._exit_reason: str | None = None  # why exit mode: 'request', 'air', 'cut'
        self._cut_since: float | None = None
        self.cell: tuple[int, int, int] | None = None
        self.heading: int | None = None
        self.time_s: float | None = None
        self.heat_dose = 0.0
        self._moves: deque = deque()  # (time_s, cumulative moves)
        self._total_moves = 0
        self._route = _RouteState()
        self._exit = _RouteState()
        self._last_key: tuple | None = None
        self._announced: set[tuple] = set()
        self._last_state = -1
        self._last_new_s: float | None = None  # when the last new cue was given (the settle window)
        self._new_state = -1  # the state the person stood in when it was given
        self._t0_s: float | None = None  # time of the first located update (the prior's step 0)
        self._seen_now = np.zeros(building.kind.size, np.bool_)
        self._route_blocked = np.zeros(building.kind.size, np.bool_)
        self._last: Guidance | None = None
        self._hazard_seen: dict[tuple, float] = {}
        self._hazard_prev: set[tuple] = set()
        self.decision_ms: list[float] = []
        self._frame_hot_c: float | None = None

    def set_plan(self, building: Building) -> None:
        """Plan on a new floor plan of the same grid from now on (`firenav.assist.mapped` calls it when its map
        gains stairs or exits): graph, searches, position filter, route policy and lifeline are rebuilt; the
        fire belief, mode, air and cue history are kept, the lifeline's trail is carried over and the current
        routes are dropped (they were found on the old plan)."""
        if building.shape != self.building.shape:
            raise ValueError(f"set_plan: the new plan is {building.shape}, the assistant's grid {self.building.shape}")
        trail = list(self.lifeline.trail)
        self.building = building
        self.graph = state_graph(building)
        self.route_graph = self.graph if self.config.walk_backwards else without_actions(self.graph, (BACK,))
        self.search = GraphSearch(self.route_graph)
        self.fwd_search = GraphSearch(without_actions(self.graph, (BACK,)))
        self._heuristics = {}
        self.locator = PositionFilter(building)
        self.kind = np.ascontiguousarray(building.kind, np.uint8)
        if self.target is not None and (self._entry_prior is None or self._prior is not None):
            self.policy = make_route_policy(
                self.policy_name, self.route_graph, self.search, self.target, self.config.camera_fov_deg,
                prior=self._prior,
            )  # fmt: skip
        self.lifeline = Lifeline(self.route_graph, GraphSearch(self.route_graph))
        for cell in trail:
            self.lifeline.record(cell)
        self._route, self._exit = _RouteState(), _RouteState()

    # --- the decision -------------------------------------------------------------------------------------
    def update(self, observation: Observation | dict[str, Any]) -> Guidance:
        """Take one observation (an `Observation` or a dict of its fields) and return the guidance for it.

        A dict that does not validate raises pydantic's ValidationError (the CLI turns it into an ErrorReport).
        """
        t0 = time.perf_counter()
        obs = observation if isinstance(observation, Observation) else Observation.model_validate(observation)
        g = self._update(obs)
        self.decision_ms.append(1e3 * (time.perf_counter() - t0))
        return g

    def _update(self, obs: Observation) -> Guidance:
        cfg = self.config
        now = float(obs.time_s)
        fix, dt = self._locate(obs, now)
        self.air.read(now, obs.air_remaining)
        hazards = self._position_hazards(fix)
        if self.cell is None or self.heading is None:
            if self.cell is not None:
                self._update_fire(obs)
            why = "no usable position yet" if self.cell is None else "no heading yet"
            return self._emit(
                obs,
                fix,
                "lost",
                CueKind.STOP,
                Step(kind=CueKind.STOP),
                None,
                None,
                f"Stop: {why}.",
                why,
                hazards,
                None,
                None,
                None,
                force=True,
            )
        seen_now = self._update_fire(obs)
        if self._t0_s is None:
            self._t0_s = now
            if self._entry_prior is not None and self.target is not None:
                # a live stream's prior: the entry is where the first located update stands, facing its heading
                self._prior = self._entry_prior.at(self.cell, self.heading)
                self.policy = make_route_policy(
                    self.policy_name, self.route_graph, self.search, self.target, self.config.camera_fov_deg,
                    prior=self._prior,
                )  # fmt: skip
        if hasattr(self.policy, "observe"):
            flat = self.burning.reshape(-1)
            self.policy.observe(int(round(now - self._t0_s)), seen_now, flat & seen_now)
        lost = fix.status in (PositionStatus.OFF_MAP, PositionStatus.IN_WALL)
        f, r, c = self.cell
        state = self.graph.state(f, r, c, self.heading)
        cell = state >> 2
        self.lifeline.record(cell)
        self.heat_dose += convective_fed_per_min(float(self.temp[f, r, c])) * dt / 60.0
        d: Decision = self._routes(obs, now, state, f, r, c)
        self._cue(d, fix, lost)
        self._hazards(obs, d, hazards)
        # the stages' results, under the names the rest of the loop reads
        exit_plan, exit_kind, tte, margin, target_plan = d.exit_plan, d.exit_kind, d.tte, d.margin, d.target_plan
        reason, alert, prev_mode, raw_len, route_cut = d.reason, d.alert, d.prev_mode, d.raw_len, d.route_cut
        blocked, target_blocked, holding, plan = d.blocked, d.target_blocked, d.holding, d.plan
        first, cue, seg_key, then, covers, spoken = d.first, d.cue, d.seg_key, d.then, d.covers, d.spoken
        plan_said = d.plan_said

        # is it new?
        key = (self.mode, cue) + seg_key
        new = key != self._last_key and key not in self._announced
        off_route = state != self._last_state and self._last is not None and not self._was_on_route(state)
        if (
            new
            and not off_route
            and cue in (CueKind.TURN_LEFT, CueKind.TURN_RIGHT)
            and (self.mode, CueKind.TURN_AROUND, CueKind.TURN_AROUND) + seg_key[1:] in self._announced
        ):
            new = False  # the second half of an announced "turn around": the person is doing it already
        unheeded = (
            not new
            and cfg.unheeded_s > 0.0
            and self._last_new_s is not None
            and now - self._last_new_s >= cfg.unheeded_s - 1e-9
            and state == self._new_state
            and cue in _MOVES
            and not lost
        )
        self._last_state = state
        quiet = (
            cfg.do_no_harm
            and off_route
            and new
            and plan is not None
            and self._prev_len is not None
            and len(plan) <= self._prev_len - 1
            and first.kind == CueKind.FORWARD
            and self.mode == prev_mode
            and route_cut is None
            and obs.request is None
            and not lost
        )
        if quiet:
            # the person left the announced route for one as short (under the assistant's own belief): they know
            # their way; a correction would only cost them a reaction (do no harm). The route is re-anchored.
            new, reason = False, "on an equally short route of their own: confirmed silently"
        settling = (
            off_route
            and new
            and not quiet
            and cfg.settle_s > 0.0
            and self._last_new_s is not None
            and now - self._last_new_s <= cfg.settle_s + 1e-9
            and self.mode == prev_mode
            and route_cut is None
            and obs.request is None
            and not lost
        )
        if cfg.watch_first and not self._directing:
            # do no harm: while the person's own moves keep to a shortest way under the assistant's belief, say
            # nothing (a cue only costs them a reaction); the first move that does not, or anything the person
            # cannot know (fire cutting the route, gas too hot to cross, a mode change, a request), starts the
            # directions
            moved_now = state != self._watch_state
            progress = raw_len is not None and self._watch_len is not None and raw_len <= self._watch_len - 1
            if (
                self.mode != Mode.TARGET
                or self.mode != prev_mode
                or route_cut is not None
                or target_blocked is not blocked
                or plan is None
                or alert is not None
                or holding
                or lost
                or self._released
                or obs.request is not None
                or (moved_now and self._watch_len is not None and not progress)
            ):
                self._directing = True
            else:
                opening = self._watch_len is None
                if moved_now or opening:
                    self._watch_state, self._watch_len = state, raw_len
                return self._emit(
                    obs,
                    fix,
                    "low"
                    if fix.uncertainty_m > cfg.low_confidence_m or fix.status == PositionStatus.SNAPPED
                    else "good",
                    CueKind.OWN_WAY,
                    Step(kind=CueKind.OWN_WAY),
                    None,
                    exit_plan,
                    "Carry on your own way: I will call if the way goes wrong." if opening else "",
                    "watching: the person's own way is a shortest one",
                    hazards,
                    exit_kind,
                    tte,
                    margin,
                    force=opening or obs.request == Request.REPEAT,
                )
        if settling:
            # the person has not had time to act on the last cue: the correction waits, the announced route stays
            return self._emit(
                obs,
                fix,
                "low" if fix.uncertainty_m > cfg.low_confidence_m or fix.status == PositionStatus.SNAPPED else "good",
                self._last.cue if self._last is not None else cue,
                self._last.step if self._last is not None else first,
                plan,
                exit_plan,
                "",
                "off route just after a cue: waiting for the person to act on it",
                hazards,
                exit_kind,
                tte,
                margin,
                force=False,
            )
        if off_route and plan is not None and new:
            reason = reason or "off route: corrected"
        if route_cut is not None and self.mode == Mode.TARGET and plan is not None:
            new = True
            reason = reason or f"route cut by fire {metres(route_cut[1] * self.cell_m)} ahead: replanned"
        if obs.request == Request.REPEAT and not lost:
            new, reason = True, reason or "repeat requested"
        elif unheeded:
            new, reason = True, reason or "no move since the cue: said again"
        if self.mode != prev_mode:
            new = True
        if not reason:
            reason = "next action" if new else "unchanged"
        if new:
            self._last_new_s, self._new_state = now, state
        self._last_key = key
        self._prev_len = None if plan is None else len(plan)
        if quiet:
            self._announced.add(key)
        if new:
            if off_route or route_cut is not None or self.mode != prev_mode:
                self._announced.clear()
            self._announced.add(key)
            self._announced.update((self.mode, k[0]) + k for k in covers)
            if len(self._announced) > 64:
                self._announced = {key} | {(self.mode, k[0]) + k for k in covers}
        for st, p in ((self._route, target_plan if self.mode == Mode.TARGET else None), (self._exit, exit_plan)):
            st.states, st.actions, st.index = (None, None, 0) if p is None else (p.states, p.actions, 0)
        extra = ""
        if obs.request == Request.STATUS:
            new = True
            extra = self._status_text(tte, margin)
        return self._emit(
            obs,
            fix,
            "lost"
            if lost
            else (
                "low" if fix.uncertainty_m > cfg.low_confidence_m or fix.status == PositionStatus.SNAPPED else "good"
            ),
            cue,
            first,
            plan_said,
            exit_plan,
            spoken,
            reason,
            hazards,
            exit_kind,
            tte,
            margin,
            force=new,
            extra=extra,
            then=then,
        )


__all__ = [
    "Assistant",
    "AssistConfig",
    "Decision",
    "HEADINGS",
    "KNOWLEDGE",
    "MOVE_CUES",
    "_motion_heading",
    "_thermal_frame_centre_max",
]
