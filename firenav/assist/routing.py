"""Route decisions: the lifeline to an exit, the air margin, the mode (to the target, or out), the route to the
target with the policy, the hold when fire cuts it, and the shaping that keeps a route one a person can follow
(kept while it is safe and no longer, carry on the way the person faces, within the heat-dose budget, never a
long back-out).

`RoutingMixin` is one part of `firenav.assist.assistant.Assistant`; its stage `_routes` returns the update's
`Decision`, which `guidance.GuidanceMixin` turns into a cue. Split out of `assistant.py` (issue 28).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from firenav.assist.cues import MAX_BACK_OUT_MOVES
from firenav.assist.schema import CueKind, Mode, Observation, Request, Step
from firenav.env.kernels import BACK, FORWARD, JUMP, TURN_LEFT, TURN_RIGHT
from firenav.planners.searches import Plan, position_heuristic


@dataclass
class _RouteState:
    states: np.ndarray | None = None
    actions: np.ndarray | None = None
    index: int = 0


@dataclass
class Decision:
    """One update's decision: the routes and mode (`RoutingMixin._routes`), then the cue said from them
    (`GuidanceMixin._cue`)."""

    state: int
    fire_blocked: np.ndarray
    """Flat bool per cell: believed fire (and, without a plan, what the map shows solid)."""
    blocked: np.ndarray
    """What the routes avoid: `fire_blocked`, with gas above `hot_block_c` while an exit is open without it."""
    target_blocked: np.ndarray
    """What the target route avoids (with the hot gas when the dose check reroutes)."""
    exit_plan: Plan | None
    exit_kind: str | None
    tte: float | None
    """Seconds to the exit at the person's pace."""
    margin: float | None
    """Seconds of air above the reserve minus `tte`."""
    air_short: bool
    reason: str
    alert: CueKind | None
    """TURN_BACK or MAYDAY when the mode or the routes call for it."""
    prev_mode: Mode
    target_plan: Plan | None
    raw_len: int | None
    """Length of the policy's own route this update (before it is kept or shaped)."""
    route_cut: tuple[int, int] | None
    """(cell, moves ahead) of fire now on the previous route."""
    holding: bool
    plan: Plan | None
    """The route of the current mode."""
    # the cue (GuidanceMixin._cue)
    first: Step | None = None
    cue: CueKind | None = None
    seg_key: tuple = ()
    then: list[Step] = field(default_factory=list)
    covers: tuple[tuple, ...] = ()
    spoken: str = ""
    plan_said: Plan | None = None
    released: bool = False


class RoutingMixin:
    """Routes, modes and their shaping (a part of `Assistant`)."""

    def _routes(self, obs: Observation, now: float, state: int, f: int, r: int, c: int) -> Decision:
        """The lifeline, the mode, the target route and the hold for this update."""
        cfg = self.config
        cell = state >> 2
        fire_blocked = self._flat_burning
        if self.map_blocked is not None:
            fire_blocked = fire_blocked | self.map_blocked  # --plan none: what the map shows solid blocks too
        blocked = fire_blocked
        if math.isfinite(cfg.hot_block_c):
            # gas believed too hot to walk through counts as fire for the routes (not the cell stood on)
            rb = self._route_blocked
            np.greater_equal(self.temp.reshape(-1), cfg.hot_block_c, out=rb)
            rb |= fire_blocked
            rb[cell] = fire_blocked[cell]
            blocked = rb
        dose_per_step = 1.0 / 60.0

        # the lifeline, then the target route
        exit_plan, exit_kind = self.lifeline.route(state, blocked)
        if exit_plan is None and blocked is not fire_blocked:
            blocked = fire_blocked  # no exit without crossing hot gas: fire alone blocks
            exit_plan, exit_kind = self.lifeline.route(state, blocked)
        exit_plan, _ = self._sticky(self._exit, state, exit_plan, blocked, None)
        tte = self._time_to_exit(exit_plan)
        margin = self.air.margin_s(tte)
        air_short = self.air.alarm or (margin is not None and margin <= 0.0)
        reason = ""
        alert: CueKind | None = None
        prev_mode = self.mode

        if obs.request == Request.EXIT and self.mode != Mode.EXIT:
            self.mode, self._exit_reason, reason = Mode.EXIT, "request", "exit requested"
        elif obs.request == Request.TARGET and self.mode == Mode.EXIT and self.target is not None:
            if air_short:
                reason = "target refused: air is short"
            else:
                self.mode, self._exit_reason, reason = Mode.TARGET, None, "back to the target on request"
        if self.mode == Mode.TARGET and air_short:
            self.mode, self._exit_reason = Mode.EXIT, "air"
            alert = CueKind.TURN_BACK
            reason = (
                "low-air alarm: air at 33 percent"
                if self.air.alarm
                else "air above the reserve will not cover the way out"
            )

        target_plan: Plan | None = None
        raw_len: int | None = None
        target_blocked = blocked  # what the target route avoids (with the hot gas when the dose check reroutes)
        route_cut: tuple[int, int] | None = None
        want_target = self.target is not None and (self.mode == Mode.TARGET or self._exit_reason == "cut")
        if want_target:
            route_cut = self._cut_ahead(self._route, state, blocked)
            if route_cut is not None and self.map_blocked is not None and self.map_blocked[route_cut[0]]:
                route_cut = None  # a wall newly seen on the route, not fire: replanned without a word
            raw = self.policy.route(state, blocked, self.temp, dose_per_step)
            raw_len = None if raw is None else len(raw)
            target_plan, _ = self._sticky(self._route, state, raw, blocked, getattr(self.policy, "sticky", True))
            if target_plan is not None and math.isfinite(cfg.dose_limit):
                target_plan, target_blocked = self._within_dose(state, target_plan, blocked)
            if self.mode == Mode.EXIT and self._exit_reason == "cut" and target_plan is not None and not air_short:
                self.mode, self._exit_reason, reason = Mode.TARGET, None, "route to the target is open again"
        at_target = self.target is not None and (f, r, c) == self.target
        holding = False
        if target_plan is not None or self.mode != Mode.TARGET:
            self._cut_since = None
        if self.mode == Mode.TARGET and not at_target and target_plan is None:
            if self._cut_since is None:
                self._cut_since = now
            hot = float(self.temp[f, r, c]) >= cfg.hot_gas_c
            if exit_plan is not None and now - self._cut_since < cfg.hold_on_cut_s and not hot:
                holding = True  # like the planners' safe wait: fire moves and burns out; hold, bounded in time
                reason = "route to the target is cut by fire: hold and watch for a way"
            elif exit_plan is not None:
                self.mode, self._exit_reason = Mode.EXIT, "cut"
                alert = CueKind.TURN_BACK
                reason = "route to the target is cut by fire"
            else:
                alert = CueKind.MAYDAY
                reason = "no safe route to the target or to an exit"
        if self.mode == Mode.EXIT and exit_plan is None:
            alert = CueKind.MAYDAY
            reason = (
                "no safe route to an exit"
                if not reason or reason.startswith("route")
                else reason + "; no safe route to an exit"
            )
        if self.mode != prev_mode and not reason:
            reason = f"mode {self.mode.value}"

        if target_plan is not None and self.mode == Mode.TARGET and not holding:
            if cfg.do_no_harm:
                target_plan = self._carry_on(state, target_plan, target_blocked)
            target_plan = self._no_long_back_out(state, target_plan, target_blocked)
        if exit_plan is not None and self.mode == Mode.EXIT:
            exit_plan = self._no_long_back_out(state, exit_plan, blocked)
        plan = target_plan if self.mode == Mode.TARGET else exit_plan
        return Decision(
            state=state,
            fire_blocked=fire_blocked,
            blocked=blocked,
            target_blocked=target_blocked,
            exit_plan=exit_plan,
            exit_kind=exit_kind,
            tte=tte,
            margin=margin,
            air_short=air_short,
            reason=reason,
            alert=alert,
            prev_mode=prev_mode,
            target_plan=target_plan,
            raw_len=raw_len,
            route_cut=route_cut,
            holding=holding,
            plan=plan,
        )

    def _was_on_route(self, state: int) -> bool:
        st = self._route if self.mode == Mode.TARGET else self._exit
        if st.states is None:
            return True
        return bool(np.any(st.states == state))

    def _remainder(self, st: _RouteState, state: int) -> tuple[np.ndarray, np.ndarray] | None:
        if st.states is None:
            return None
        hit = np.flatnonzero(st.states == state)
        if hit.size == 0:
            return None
        k = int(hit[0])
        return st.states[k:], st.actions[k:]

    def _cut_ahead(self, st: _RouteState, state: int, blocked: np.ndarray) -> tuple[int, int] | None:
        """(cell, moves ahead) of the first now-blocked cell on the remaining previous route, else None."""
        rem = self._remainder(st, state)
        if rem is None:
            return None
        cells = rem[0][1:] >> 2
        hit = np.flatnonzero(blocked[cells])
        if hit.size == 0:
            return None
        k = int(hit[0])
        head = rem[1][: k + 1]
        moves = int(np.count_nonzero((head == FORWARD) | (head == BACK) | (head == JUMP)))
        return int(cells[k]), moves

    def _sticky(
        self, st: _RouteState, state: int, new: Plan | None, blocked: np.ndarray, sticky: bool | None
    ) -> tuple[Plan | None, bool]:
        """Keep the previous route's remainder while it is safe and no longer than the new one (ties between
        equally short routes would otherwise flip the cue)."""
        if new is None or sticky is False:
            return new, False
        rem = self._remainder(st, state)
        if rem is None:
            return new, False
        states, actions = rem
        if len(actions) > len(new) or bool(np.any(blocked[states >> 2])):
            return new, False
        if hasattr(self.policy, "weights") and st is self._route:
            return new, False  # risk costs change with the fire: trust the risk search
        return Plan(states, actions, float(len(actions))), True

    def _time_to_exit(self, plan: Plan | None) -> float | None:
        if plan is None:
            return None
        a = plan.actions
        moves = int(np.count_nonzero((a == FORWARD) | (a == BACK) | (a == JUMP)))
        turns = int(len(a)) - moves
        return moves * self.cell_m / self._pace() + turns * self.config.turn_s

    def _pace(self) -> float:
        cfg = self.config
        if len(self._moves) >= 2:
            (t0, m0), (t1, m1) = self._moves[0], self._moves[-1]
            if t1 - t0 >= 20.0:
                return max((m1 - m0) * self.cell_m / (t1 - t0), cfg.min_pace_m_s)
        return cfg.default_pace_m_s

    def _heuristic(self, goal_cell: int) -> np.ndarray:
        h = self._heuristics.get(goal_cell)
        if h is None:
            f, r, c, _ = self.graph.pose(goal_cell * 4)
            h = self._heuristics[goal_cell] = position_heuristic(self.graph, (f, r, c))
        return h

    def _carry_on(self, state: int, plan: Plan, blocked: np.ndarray) -> Plan:
        """Between equally short routes, the one that starts by walking on the way the person faces: a cue to
        turn where walking on is as good would only cost a reaction (never a cue that makes the route worse)."""
        if len(plan) == 0 or int(plan.actions[0]) == FORWARD or hasattr(self.policy, "weights"):
            return plan
        nxt = self.route_graph.step(state, FORWARD)
        if nxt == state or blocked[nxt >> 2]:
            return plan
        goal = int(plan.states[-1]) >> 2
        rest = self.search.astar(nxt, goal, blocked, self._heuristic(goal))
        if rest is None or 1 + len(rest) > len(plan):
            return plan
        return Plan(
            np.concatenate([[state], rest.states]).astype(plan.states.dtype),
            np.concatenate([[FORWARD], rest.actions]).astype(plan.actions.dtype),
            float(1 + len(rest)),
        )

    def _route_dose(self, plan: Plan) -> float:
        """Heat dose (FED) the person would take walking `plan` at the believed gas temperatures and their pace."""
        if len(plan) == 0:
            return 0.0
        cells = plan.states[1:] >> 2
        t = self.temp.reshape(-1)[cells].astype(np.float64)
        per_min = np.maximum(t, 20.0) ** 3.61 / 4.1e8  # ISO 13571 convective heat (as convective_fed_per_min)
        a = plan.actions
        walk = (a == FORWARD) | (a == BACK) | (a == JUMP)
        secs = np.where(walk, self.cell_m / self._pace(), self.config.turn_s)
        return float(np.sum(per_min * secs) / 60.0)

    def _within_dose(self, state: int, plan: Plan, blocked: np.ndarray) -> tuple[Plan | None, np.ndarray]:
        """(`plan`, blocked), or the way round hot gas and the mask it avoids when walking `plan` would take the
        dose past `dose_limit`; (None, blocked) when no way within the budget is known."""
        cfg = self.config
        budget = cfg.dose_limit - self.heat_dose
        if self._route_dose(plan) < budget:
            return plan, blocked
        hot = np.asarray(blocked, np.bool_) | (self.temp.reshape(-1) >= cfg.hot_gas_c)
        hot[int(state) >> 2] = bool(blocked[int(state) >> 2])
        goal = int(plan.states[-1]) >> 2
        alt = self.search.astar(int(state), goal, hot, self._heuristic(goal))
        if alt is not None and self._route_dose(alt) < budget:
            return alt, hot
        return None, blocked

    def _hazard_just_ahead(self, state: int) -> bool:
        """Fire believed, or gas of `hot_gas_c`, in the two cells ahead: backing away from it is a retreat."""
        f, r, c, h = self.graph.pose(state)
        _, H, W = self.building.shape
        for k in (1, 2):
            r2, c2 = r + k * (-1 if h == 0 else 1 if h == 2 else 0), c + k * (1 if h == 1 else -1 if h == 3 else 0)
            if not (0 <= r2 < H and 0 <= c2 < W):
                break
            if self.burning[f, r2, c2] or self.temp[f, r2, c2] >= self.config.hot_gas_c:
                return True
        return False

    def _no_long_back_out(self, state: int, plan: Plan, blocked: np.ndarray) -> Plan:
        """Never "Back out" farther than `MAX_BACK_OUT_MOVES` except to retreat from a hazard just ahead: the
        route turns round and walks forward instead (issue 25; people do not walk backwards far in smoke)."""
        a = np.asarray(plan.actions)
        back = np.concatenate([[0], (a == BACK).astype(np.int8), [0]])
        edges = np.flatnonzero(np.diff(back))
        runs = edges[1::2] - edges[0::2]  # lengths of the runs of backward steps, in route order
        if runs.size == 0 or int(runs.max()) <= MAX_BACK_OUT_MOVES:
            return plan
        first_long = int(np.flatnonzero(runs > MAX_BACK_OUT_MOVES)[0])
        i = int(edges[0::2][first_long])
        if i == 0 and self._hazard_just_ahead(state):
            return plan  # retreating from what is just ahead
        # keep the route up to the turns that set up the long back-out; from there, forward-facing only
        j = i
        while j > 0 and int(a[j - 1]) in (TURN_LEFT, TURN_RIGHT):
            j -= 1
        goal = int(plan.states[-1]) >> 2
        fwd = self.fwd_search.astar(int(plan.states[j]), goal, blocked, self._heuristic(goal))
        if fwd is None:
            return plan
        states = np.concatenate([plan.states[:j], fwd.states]).astype(plan.states.dtype)
        actions = np.concatenate([a[:j], fwd.actions]).astype(plan.actions.dtype)
        return Plan(states, actions, float(len(actions)))
