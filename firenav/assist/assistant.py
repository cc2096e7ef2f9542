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
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from firenav.assist.air import AirClock, AirModel
from firenav.assist.cues import MAX_BACK_OUT_MOVES, compose, metres, minutes, segments
from firenav.assist.lifeline import Lifeline
from firenav.assist.locate import PositionFilter
from firenav.assist.policy import EpisodePrior, make_route_policy
from firenav.assist.schema import (
    CueKind,
    Guidance,
    Hazard,
    HazardKind,
    Mode,
    Observation,
    PositionFix,
    PositionStatus,
    Request,
    Step,
)
from firenav.env.kernels import BACK, FORWARD, JUMP, TURN_LEFT, TURN_RIGHT, convective_fed_per_min
from firenav.planners.graph import state_graph, without_actions
from firenav.planners.searches import GraphSearch, Plan, position_heuristic
from firenav.planners.visibility import mark_visible
from firenav.world.building import Building
from firenav.world.cells import WALKABLE

KNOWLEDGE = ("plan", "initial", "observed", "full")
#: cues that ask the person to move (an unheeded one is said again)
_MOVES = (
    CueKind.FORWARD,
    CueKind.BACK_OUT,
    CueKind.TURN_LEFT,
    CueKind.TURN_RIGHT,
    CueKind.TURN_AROUND,
    CueKind.STAIRS_UP,
    CueKind.STAIRS_DOWN,
    CueKind.CLIMB_OVER,
)
HEADINGS = ("N", "E", "S", "W")


@dataclass(frozen=True)
class AssistConfig:
    """Thresholds of the assistant (sources in the comments)."""

    fire_ahead_m: float = 10.0
    """Warn of fire beside or on the route within this many metres ahead."""
    hot_gas_c: float = 100.0
    """Warn of gas this hot on the route ahead: the 10-minute screening limit at 2 m height (ISO 13571 / SFPE,
    ../shared/reference/fire-and-safety.md)."""
    hot_ahead_m: float = 5.0
    """How far ahead along the route hot gas is warned of."""
    dose_warnings: tuple[float, ...] = (0.3, 0.6)
    """Heat-dose (FED) levels announced: 0.3 is the incapacitation threshold for sensitive people (ISO 13571)."""
    low_confidence_m: float = 3.0
    """Position uncertainty above which guidance is 'low' confidence: under 3 m at 95 % is the NIST PSCR target."""
    default_pace_m_s: float = 0.5
    """Walking pace assumed until 20 s of movement have been seen (an assumption: a cautious pace in smoke)."""
    min_pace_m_s: float = 0.3
    """Lowest pace used for the time to the exit (a person standing still still has to walk out)."""
    pace_window_s: float = 60.0
    """Pace is estimated over the last this many seconds."""
    turn_s: float = 1.0
    """Seconds a turn (or climbing over furniture) adds to the time to the exit."""
    hold_on_cut_s: float = 30.0
    """When fire cuts every route to the target, hold (in gas below `hot_gas_c`) this long for a way to open
    before turning back (the replanning planners' safe wait, bounded; an assumption)."""
    anticipate_moves: int = 2
    """A manoeuvre is announced this many moves before it ("In 2 metres, turn left"), so the person can react."""
    hazard_rearm_s: float = 5.0
    """A hazard that cleared is announced again only after being absent this long (no chatter at its edge)."""
    camera_fov_deg: float = 90.0
    """Field of view for registry agents' belief-world cameras."""
    walk_backwards: bool = True
    """Allow routes that back out ("Back out 3 metres"). False: forward-facing routes only, turning round
    instead (two turns), so the thermal camera looks where the person walks. Measured (docs/ASSIST.md): False
    costs 2.8 points observed and 4.1 full on the certified evaluation, the turns' time outweighing what the
    camera sees; kept as an option."""
    do_no_harm: bool = True
    """Do no harm (issue 25): between equally short routes prefer the one that carries on the way the person
    faces, and stay quiet when the person leaves the announced route for one as short (they know their way)."""
    position_filter: bool = True
    """Positions reported with an uncertainty go through a histogram filter over the plan (`locate.py`)."""
    uncertain_spread_m: float = 1.5
    """Above this spread (m, one sigma) of the filtered position, cues name landmarks ("to the door") and the
    position is said to be uncertain (half the 3 m at 95 % of NIST PSCR)."""
    settle_s: float = 1.0
    """Seconds after a new cue during which an off-route correction waits: a person reacts in about 1 s
    (`person.HumanLimits.reaction_s`), so where they stand then is not yet their response to the cue, and a
    correction computed from it is stale when it is acted on. Measured on traced disoriented episodes: without
    the wait, corrections chased the person's lag ("Turn right, then forward 6 metres" / "Turn around, then
    forward 6 metres" alternating for 16 s in hot gas). 0: correct at once."""
    unheeded_s: float = 3.0
    """A cue that asks for a move is said again when the person still stands as they stood when it was said this
    many seconds later (it was probably missed: 5 % of cues in the person models). Longer than a 2 s reaction,
    so a slow person is not told twice; shorter than waiting for them to ask (3 s idle, then 1 s to react)."""
    hot_block_c: float = math.inf
    """Routes do not enter gas believed this hot (the cells are treated like fire; the cell stood on is not).
    inf (default): off. Measured (docs/ASSIST.md): 200 deg C halves the disoriented person's harm but turns a
    quarter of them back out (success -8 points); `dose_limit` does better. When no exit is open without such
    cells, the exit route may cross them."""
    dose_limit: float = math.inf
    """A route to the target along which the person's heat dose (FED, ISO 13571 convective heat, at the
    believed gas temperatures and the person's pace) would pass this is not given: the way round the gas of
    `hot_gas_c` or more is taken, and with none the route counts as cut (hold, then turn back). The person feels
    only the fire beside them, not the gas ahead (traced: "Forward 22 metres" into 180-530 deg C gas,
    incapacitated). inf (default): off. Measured (docs/ASSIST.md, ablations): 0.6 cost the disoriented person
    3 points observed and 5 full with no less harm once the assistant watches first, so it is not the default."""
    release_uncertainty_m: float = 3.0
    """Above this 95 % radius of the position (the larger of the fix's reported uncertainty and twice the
    filter's spread) the assistant stops directing: "Position uncertain to N metres: carry on your own way"
    (`CueKind.OWN_WAY`), hazards still called; directions resume once it is back under. 3 m at 95 % is the NIST
    PSCR target for indoor positioning. Measured (docs/ASSIST.md): directions computed from a cell 2-3 m off
    sent the disoriented person the wrong way (-17 points at sigma 2 m against unaided); the filter's own
    spread stays near 1 m at sigma 2 m, so the fix's reported radius is read too. inf: always direct."""
    watch_first: bool = False
    """Confirm, then watch: the first update says "Carry on your own way" (`CueKind.OWN_WAY`) and nothing more
    is said while the person's own moves keep to a shortest way under the assistant's belief; directions start
    at the first move that does not, or at the first thing the person cannot know (fire cutting the route, gas
    too hot to cross, a turn back, a request). Off in the library and the stream (directions from the start);
    on in `firenav assist evaluate` (`EvalConfig.assist`), where it was measured better for every person model
    (docs/ASSIST.md)."""
    air: AirModel = field(default_factory=AirModel)
    """Cylinder, consumption and alarm figures."""


@dataclass
class _RouteState:
    states: np.ndarray | None = None
    actions: np.ndarray | None = None
    index: int = 0


class Assistant:
    """Step-by-step guidance for one firefighter in one building.

    Args:
        building: the floor plan (`firenav.world.Building`).
        policy: 'dstar-lite', 'risk-astar', 'astar-replan' or any registered agent name (e.g. 'dqn-camera').
        knowledge: 'plan', 'initial', 'observed' or 'full' (see the module docstring).
        target: the cell to reach (floor, row, col); None: guide to the nearest safe exit only.
        config: thresholds (`AssistConfig`).
        prior: what the incident commander knows before entry (`policy.EpisodePrior`); `belief-replan` needs it.
    """

    def __init__(
        self,
        building: Building,
        policy: str = "dstar-lite",
        knowledge: str = "observed",
        target: tuple[int, int, int] | None = None,
        config: AssistConfig | None = None,
        prior: EpisodePrior | None = None,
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
            self.policy = make_route_policy(
                policy, self.route_graph, self.search, t, self.config.camera_fov_deg, prior=prior
            )
        else:
            from firenav.assist.policy import check_policy_name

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
        if self.target is not None:
            self.policy = make_route_policy(
                self.policy_name, self.route_graph, self.search, self.target, self.config.camera_fov_deg,
                prior=self._prior,
            )  # fmt: skip
        self.lifeline = Lifeline(self.route_graph, GraphSearch(self.route_graph))
        for cell in trail:
            self.lifeline.record(cell)
        self._route, self._exit = _RouteState(), _RouteState()

    # --- input --------------------------------------------------------------------------------------------
    def _fix(self, obs: Observation) -> PositionFix:
        p = obs.position
        F, H, W = self.building.shape
        if p.row is not None:
            f, r, c = int(p.floor), int(p.row), int(p.col)
        else:
            f, r, c = int(p.floor), int(math.floor(p.y_m / self.cell_m)), int(math.floor(p.x_m / self.cell_m))
        unc = float(p.uncertainty_m)
        if not (0 <= f < F and 0 <= r < H and 0 <= c < W):
            return PositionFix(status=PositionStatus.OFF_MAP, cell=self.cell, heading=self._hname(), uncertainty_m=unc)
        if WALKABLE[self.kind[f, r, c]]:
            return PositionFix(status=PositionStatus.OK, cell=(f, r, c), heading=None, uncertainty_m=unc)
        rad = int(math.floor(unc / self.cell_m))
        if rad >= 1:
            r0, r1, c0, c1 = max(r - rad, 0), min(r + rad + 1, H), max(c - rad, 0), min(c + rad + 1, W)
            ys, xs = np.nonzero(WALKABLE[self.kind[f, r0:r1, c0:c1]])
            if len(ys):
                d2 = (ys + r0 - r) ** 2 + (xs + c0 - c) ** 2
                k = int(np.argmin(d2))
                if d2[k] <= rad * rad:
                    return PositionFix(
                        status=PositionStatus.SNAPPED,
                        cell=(f, int(ys[k] + r0), int(xs[k] + c0)),
                        heading=None,
                        uncertainty_m=unc,
                    )
        return PositionFix(status=PositionStatus.IN_WALL, cell=self.cell, heading=self._hname(), uncertainty_m=unc)

    def _hname(self) -> str | None:
        return None if self.heading is None else HEADINGS[self.heading]

    @staticmethod
    def _heading(value: Any) -> int | None:
        if value is None:
            return None
        if isinstance(value, str):
            return HEADINGS.index(value)
        return int(round(float(value) / 90.0)) % 4

    def _update_fire(self, obs: Observation) -> np.ndarray:
        """Take the fire report into the belief; returns the cells it showed (flat bool, a reused buffer)."""
        sn = self._seen_now
        sn[:] = False
        rep = obs.fire
        if rep is None or self.knowledge == "plan":
            return sn
        if self.knowledge == "initial" and self._fire_reports > 0:
            return sn
        self._fire_reports += 1
        F, H, W = self.building.shape
        full = self.knowledge in ("full", "initial") and rep.complete

        def idx(cells: list) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
            if not cells:
                return None
            a = np.asarray(cells, np.int64).reshape(-1, 3)
            ok = (a[:, 0] >= 0) & (a[:, 0] < F) & (a[:, 1] >= 0) & (a[:, 1] < H) & (a[:, 2] >= 0) & (a[:, 2] < W)
            a = a[ok]
            return a[:, 0], a[:, 1], a[:, 2]

        seen: np.ndarray | None = None
        if full:
            self.burning[:] = False
            self.temp[:] = 20.0
        elif rep.view is not None and self.cell is not None and self.heading is not None:
            v = rep.view
            self._view[:] = False
            f, r, c = self.cell
            mark_visible(
                self.kind,
                f,
                r,
                c,
                self.heading,
                math.cos(math.radians(min(v.fov_deg, 359.999) / 2.0)),
                int(v.range_m / self.cell_m),
                int(v.sense_radius_m / self.cell_m),
                self._view,
            )
            seen = self._view
            self.burning[seen] = False
            self.temp[seen] = 20.0
        clear = idx(rep.clear)
        if clear is not None:
            self.burning[clear] = False
        burn = idx(rep.burning)
        if burn is not None:
            self.burning[burn] = True
        if full:
            sn[:] = True
        else:
            if seen is not None:
                sn |= seen.reshape(-1)
            s3 = sn.reshape(F, H, W)
            for cells in (clear, burn):
                if cells is not None:
                    s3[cells] = True
        if rep.temperatures:
            a = np.asarray(rep.temperatures, np.float64).reshape(-1, 4)
            cells = a[:, :3].astype(np.int64)
            ok = (
                (cells[:, 0] >= 0)
                & (cells[:, 0] < F)
                & (cells[:, 1] >= 0)
                & (cells[:, 1] < H)
                & (cells[:, 2] >= 0)
                & (cells[:, 2] < W)
            )
            self.temp[cells[ok, 0], cells[ok, 1], cells[ok, 2]] = a[ok, 3]
        self._frame_hot_c = None
        if rep.thermal_frame:
            self._frame_hot_c = _thermal_frame_centre_max(rep.thermal_frame)
        return sn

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
        dt = 0.0 if self.time_s is None else min(max(now - self.time_s, 0.0), 10.0)
        self.time_s = now if self.time_s is None else max(self.time_s, now)
        fix = self._fix(obs)
        if cfg.position_filter and obs.position.uncertainty_m > 0.0:
            fix = self._filtered(obs, fix)
        else:
            # an exact fix: the filter starts afresh from the next
            self.locator.p, self._uncertain, self._released = None, False, False
        hazards: dict[tuple, Hazard] = {}
        h = self._heading(obs.heading)
        moved = False
        if fix.status in (PositionStatus.OK, PositionStatus.SNAPPED):
            if self.cell is not None and fix.cell != self.cell and h is None:
                h = _motion_heading(self.cell, fix.cell, self.heading)
            moved = self.cell is not None and fix.cell != self.cell
            if moved:
                self._total_moves += 1
            self.cell = tuple(fix.cell)  # type: ignore[assignment]
        if h is not None:
            self.heading = h
        fix.heading = self._hname()
        self._moves.append((now, self._total_moves))
        while self._moves and now - self._moves[0][0] > cfg.pace_window_s:
            self._moves.popleft()
        self.air.read(now, obs.air_remaining)
        if fix.status != PositionStatus.OK or fix.uncertainty_m > cfg.low_confidence_m:
            msg = {
                PositionStatus.OFF_MAP: "Position is off the map: hold until the fix recovers",
                PositionStatus.IN_WALL: "Position is inside a wall: hold until the fix recovers",
                PositionStatus.SNAPPED: "Position snapped to the nearest walkable cell",
                PositionStatus.OK: f"Position uncertain to {metres(fix.uncertainty_m)}: follow the landmarks",
            }[fix.status]
            hazards[(HazardKind.POSITION, fix.status.value)] = Hazard(kind=HazardKind.POSITION, message=msg + ".")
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
        if hasattr(self.policy, "observe"):
            flat = self.burning.reshape(-1)
            self.policy.observe(int(round(now - self._t0_s)), seen_now, flat & seen_now)
        lost = fix.status in (PositionStatus.OFF_MAP, PositionStatus.IN_WALL)
        f, r, c = self.cell
        state = self.graph.state(f, r, c, self.heading)
        cell = state >> 2
        self.lifeline.record(cell)
        self.heat_dose += convective_fed_per_min(float(self.temp[f, r, c])) * dt / 60.0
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
        goal_cell = self.graph.cell(*self.target) if self.mode == Mode.TARGET and self.target else None
        goal_name = "the target" if self.mode == Mode.TARGET else "the exit"
        then: list[Step] = []
        covers: tuple[tuple, ...] = ()
        if holding:
            first, cue, seg_key = Step(kind=CueKind.STOP), CueKind.STOP, ("hold",)
            spoken = "Stop: route to the target is cut by fire. Hold here."
        elif alert == CueKind.MAYDAY or plan is None:
            first = Step(kind=CueKind.STOP)
            spoken = f"Mayday: {reason}. Stop and call a mayday."
            cue = CueKind.MAYDAY
            seg_key: tuple = ("mayday",)
        else:
            segs = segments(self.graph, plan.states, plan.actions, 3)
            comp = compose(
                self.graph, segs, self.cell_m, goal_cell, goal_name, cfg.anticipate_moves, uncertain=self._uncertain
            )
            first, then, spoken, seg_key, covers = comp.step, comp.then, comp.spoken, comp.key, comp.covers
            cue = first.kind
            if alert == CueKind.TURN_BACK:
                cue = CueKind.TURN_BACK
                spoken = f"Turn back: {reason}. " + spoken
        released = (self._released or self.release_reason is not None) and not (
            alert == CueKind.TURN_BACK and self._exit_reason in ("air", "request")
        )
        if released:
            # too uncertain to direct: a cue from a cell metres off sends the person the wrong way, and so does a
            # hold or a turn back for fire believed from there (the camera's view is placed at that cell); only
            # a turn back for air (position-free) is still said
            first, cue, then, covers, seg_key = Step(kind=CueKind.OWN_WAY), CueKind.OWN_WAY, [], (), ("own way",)
            if self._released:
                spoken = f"Position uncertain to {metres(2.0 * self._spread_m)}: carry on your own way."
            else:
                spoken = f"{self.release_reason}: carry on your own way."
            plan_said = None
        else:
            plan_said = plan
        if lost and not released:
            cue, first = CueKind.STOP, Step(kind=CueKind.STOP)
            spoken, reason = "Stop: position lost.", "position unusable: " + fix.status.value
            then, covers, seg_key = [], (), ("lost",)
            self._announced.clear()  # once the fix is back, the current cue is said again

        # hazards along the route ahead
        self._route_hazards(plan, hazards, route_cut)
        if obs.fire is not None and self._frame_hot_c is not None and self._frame_hot_c >= cfg.hot_gas_c:
            hazards.setdefault(
                (HazardKind.HOT_GAS,),
                Hazard(
                    kind=HazardKind.HOT_GAS,
                    temperature_c=round(self._frame_hot_c),
                    message=f"Hot gas ahead at {self._frame_hot_c:.0f} degrees (thermal camera).",
                ),
            )
        for lvl in cfg.dose_warnings:
            if self.heat_dose >= lvl:
                hazards[(HazardKind.HEAT_DOSE, lvl)] = Hazard(
                    kind=HazardKind.HEAT_DOSE,
                    message=f"Heat dose rising: {100 * self.heat_dose:.0f} percent of incapacitation.",
                )
        if self.air.alarm:
            hazards[(HazardKind.AIR_ALARM,)] = Hazard(kind=HazardKind.AIR_ALARM, message="Low-air alarm.")
        elif margin is not None and margin < cfg.air.warn_margin_s:
            hazards[(HazardKind.AIR_LOW,)] = Hazard(
                kind=HazardKind.AIR_LOW,
                message=f"Air: {minutes(max(margin, 0.0))} of air to spare for the way out.",
            )
        if exit_plan is None:
            hazards[(HazardKind.NO_EXIT,)] = Hazard(kind=HazardKind.NO_EXIT, message="No safe exit known.")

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

    # --- helpers ------------------------------------------------------------------------------------------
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

    def _route_hazards(self, plan: Plan | None, hazards: dict[tuple, Hazard], cut: tuple[int, int] | None) -> None:
        cfg = self.config
        if cut is not None:
            f, r, c = self.lifeline._fcr(cut[0])
            hazards[(HazardKind.ROUTE_CUT, cut[0])] = Hazard(
                kind=HazardKind.ROUTE_CUT,
                distance_m=cut[1] * self.cell_m,
                cell=(f, r, c),
                message=f"Route cut by fire {metres(cut[1] * self.cell_m)} ahead: replanned.",
            )
        if plan is None or len(plan) == 0:
            return
        F, H, W = self.building.shape
        pa = plan.actions
        walk = (pa == FORWARD) | (pa == BACK) | (pa == JUMP)
        moves = np.concatenate([[0], np.cumsum(walk)])
        dist_m = moves * self.cell_m
        ahead = dist_m <= cfg.fire_ahead_m
        cells = plan.states[ahead] >> 2
        fl, rest = np.divmod(cells, H * W)
        rr, cc = np.divmod(rest, W)
        near = self.burning[fl, rr, cc].copy()
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            r2 = np.clip(rr + dr, 0, H - 1)
            c2 = np.clip(cc + dc, 0, W - 1)
            near |= self.burning[fl, r2, c2]
        near[0] = False  # the person's own surroundings are not "ahead"
        hit = np.flatnonzero(near)
        if hit.size:
            d = float(dist_m[ahead][hit[0]])
            hazards[(HazardKind.FIRE_AHEAD,)] = Hazard(
                kind=HazardKind.FIRE_AHEAD,
                distance_m=d,
                message=(f"Fire ahead at {metres(d)}." if d >= 1 else "Fire beside the route."),
            )
        hot_mask = dist_m[ahead] <= cfg.hot_ahead_m
        temps = self.temp[fl[hot_mask], rr[hot_mask], cc[hot_mask]]
        if temps.size and float(temps.max()) >= cfg.hot_gas_c:
            hazards[(HazardKind.HOT_GAS,)] = Hazard(
                kind=HazardKind.HOT_GAS,
                temperature_c=round(float(temps.max())),
                message=f"Hot gas ahead at {float(temps.max()):.0f} degrees.",
            )

    def _status_text(self, tte: float | None, margin: float | None) -> str:
        """Air in minutes left, not percent or "0.0 minutes" (issue 25)."""
        parts = []
        if tte is not None:
            parts.append(f"Exit {minutes(tte)} away.")
        if self.air.fraction is not None:
            m = self.air.model
            left_s = self.air.fraction * m.cylinder_l / self.air.rate_l_min * 60.0
            parts.append(f"{minutes(left_s).capitalize()} of air left.")
        if margin is not None:
            parts.append(f"{minutes(max(margin, 0.0)).capitalize()} of air to spare.")
        return " ".join(parts) or "No status yet."

    # --- do no harm, cue language, noisy positions ---------------------------------------------------------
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

    def _filtered(self, obs: Observation, fix: PositionFix) -> PositionFix:
        """A noisy fix through the histogram filter (`locate.PositionFilter`); sets the 'uncertain' flag."""
        p = obs.position
        if p.row is not None:
            x, y = (p.col + 0.5) * self.cell_m, (p.row + 0.5) * self.cell_m
        else:
            x, y = float(p.x_m), float(p.y_m)
        F = self.building.shape[0]
        if not 0 <= int(p.floor) < F:
            return fix
        h = self._heading(obs.heading)
        est = self.locator.update(int(p.floor), x, y, float(p.uncertainty_m), self.heading if h is None else h)
        if est is None:
            return fix
        cell, spread = est
        cfg = self.config
        self._uncertain = spread > cfg.uncertain_spread_m
        unc = float(p.uncertainty_m)
        if unc < self.locator.dropout_m:
            self._fix_unc_m = unc  # a dropout says nothing about the tracker's accuracy
        self._spread_m = max(spread, 0.5 * self._fix_unc_m)
        self._released = 2.0 * self._spread_m > cfg.release_uncertainty_m
        status = PositionStatus.OK if fix.status == PositionStatus.OK else PositionStatus.SNAPPED
        return PositionFix(status=status, cell=cell, heading=None, uncertainty_m=round(2.0 * spread, 1))

    def _cells(self, plan: Plan | None) -> list[tuple[int, int, int]]:
        if plan is None:
            return []
        cells = plan.states >> 2
        keep = np.concatenate([[True], cells[1:] != cells[:-1]])
        cells = cells[keep]
        _, H, W = self.building.shape
        f, rest = np.divmod(cells, H * W)
        r, c = np.divmod(rest, W)
        return list(zip(f.tolist(), r.tolist(), c.tolist(), strict=True))

    def _emit(
        self,
        obs: Observation,
        fix: PositionFix,
        confidence: str,
        cue: CueKind,
        step: Step,
        plan: Plan | None,
        exit_plan: Plan | None,
        spoken: str,
        reason: str,
        hazards: dict[tuple, Hazard],
        exit_kind: str | None,
        tte: float | None,
        margin: float | None,
        force: bool,
        extra: str = "",
        then: list[Step] | None = None,
    ) -> Guidance:
        now = float(obs.time_s)
        out: list[Hazard] = []
        said: list[str] = []
        for k, hz in hazards.items():
            last = self._hazard_seen.get(k)
            fresh = k not in self._hazard_prev and (last is None or now - last >= self.config.hazard_rearm_s)
            hz.new = fresh
            if fresh:
                said.append(hz.message)
            self._hazard_seen[k] = now
            out.append(hz)
        self._hazard_prev = set(hazards)
        words = ([spoken] if force else []) + said + ([extra] if extra else [])
        dist = None
        if plan is not None:
            a = plan.actions
            dist = float(np.count_nonzero((a == FORWARD) | (a == BACK) | (a == JUMP))) * self.cell_m
        g = Guidance(
            time_s=now,
            cue=cue,
            step=step,
            then=list(then or []),
            new=bool(force),
            spoken=" ".join(words),
            reason=reason,
            mode=self.mode,
            hazards=out,
            route=self._cells(plan),
            exit_route=self._cells(exit_plan),
            exit_route_kind=exit_kind,
            distance_to_goal_m=dist,
            time_to_exit_s=None if tte is None else round(tte, 1),
            air_remaining=self.air.fraction,
            air_margin_s=None if margin is None else round(margin, 1),
            alarm=self.air.alarm,
            heat_dose=round(self.heat_dose, 4),
            position=fix,
            confidence=confidence,
            policy=self.policy_name,
            knowledge=self.knowledge,
        )
        self._last = g
        return g


def _motion_heading(a: tuple[int, int, int], b: tuple[int, int, int], old: int | None) -> int | None:
    """The heading of a one-cell move a -> b (None if not a straight move on one floor)."""
    if a[0] != b[0]:
        return old
    dr, dc = b[1] - a[1], b[2] - a[2]
    if dr == 0 and dc == 0:
        return old
    if abs(dr) >= abs(dc):
        return 0 if dr < 0 else 2
    return 1 if dc > 0 else 3


def _thermal_frame_centre_max(path: str) -> float | None:
    """Hottest deg C in the central third (columns) of a .npy thermal frame; None if unreadable."""
    try:
        frame = np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        return None
    if frame.ndim < 2 or frame.size == 0:
        return None
    w = frame.shape[1]
    centre = frame[:, w // 3 : max(w - w // 3, w // 3 + 1)]
    val = float(np.nanmax(centre)) if np.isfinite(centre).any() else None
    return val


__all__ = ["Assistant", "AssistConfig", "KNOWLEDGE"]
