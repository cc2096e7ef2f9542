"""Planner agents for `firenav bench`, registered by name (see `firenav.agents.base` for knowledge tiers).

| name                    | tier      | what it does                                                              |
|-------------------------|-----------|---------------------------------------------------------------------------|
| random-walk             | plan      | a uniformly random non-bumping action each step (seeded by the episode)   |
| bfs, dfs, dijkstra, astar | initial | plan once on the fire at step 0, then execute (the paper's baselines)     |
| astar-replan            | full      | A* from the current pose on the whole current fire, every step            |
| astar-replan-observed   | observed  | the same on the fire it has seen so far                                   |
| dstar-lite              | observed  | D* Lite, repaired every step as cells it sees start/stop burning          |
| dstar-lite-full         | full      | D* Lite on the whole current fire                                         |
| risk-astar              | full      | A* every step with entry costs from heat dose and nearness to fire        |
| risk-astar-oneshot      | initial   | risk-aware A* planned once at step 0                                      |
| oracle                  | future    | executes the space-time optimum over the episode's actual future fire      |
| forecast-replan         | observed  | space-time A* every step on a forecast of the fire it has seen, dose-aware |
| belief-replan[:K]       | observed  | the same plus K fire hypotheses from the scenario's prior (default K = 8)  |

'observed': cells seen by the camera (view cone of the env's `camera_fov_deg`, up to 20 cells, line of
sight on the grid through no wall or window) or sensed within 1 cell, remembered as last seen
(`firenav.planners.visibility`); the floor plan is known.

One-shot planners that find no fire-free path at step 0 commit to the fire-free route of the plain map
instead (they still walk). Replanning agents that find no path take the safest non-burning action (the one
whose cell is farthest from known fire, standing still on ties). The oracle, on an episode it finds
unsolvable, falls back to risk-astar (full knowledge): no action sequence can succeed there anyway.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from firenav.agents.base import Agent, EpisodeContext, register_agent
from firenav.fire.params import FireParams
from firenav.planners.belief import HypothesisBelief
from firenav.planners.dstar_lite import DStarLite
from firenav.planners.follower import PathFollower
from firenav.planners.forecast import Forecaster, ForecastWeights, SeenFire, SpaceTimeSearch
from firenav.planners.graph import NUM_ACTIONS, TURN_LEFT, StateGraph, state_graph
from firenav.planners.oracle import solve_episode
from firenav.planners.risk import RiskWeights, fire_distance, risk_costs
from firenav.planners.searches import GraphSearch, Plan, position_heuristic
from firenav.planners.visibility import FireMemory

_SEARCH_CACHE: dict[int, tuple[StateGraph, GraphSearch]] = {}


def _search_for(graph: StateGraph) -> GraphSearch:
    hit = _SEARCH_CACHE.get(id(graph))
    if hit is None or hit[0] is not graph:
        if len(_SEARCH_CACHE) > 8:
            _SEARCH_CACHE.clear()
        hit = (graph, GraphSearch(graph))
        _SEARCH_CACHE[id(graph)] = hit
    return hit[1]


class PlannerAgent(Agent):
    """Shared plumbing: the state graph, the search scratch, the goal and its A* heuristic."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.ctx: EpisodeContext | None = None

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.ctx = ctx
        self.graph = state_graph(ctx.building)
        self.search = _search_for(self.graph)
        self.goal_cell = self.graph.cell(*ctx.spec.target)
        self.heuristic = position_heuristic(self.graph, tuple(ctx.spec.target))
        self.kind = ctx.building.kind

    def state(self) -> int:
        return self.graph.state(*self.ctx.pose())

    def burning_flat(self) -> np.ndarray:
        return self.ctx.burning().reshape(-1)

    def safe_wait(self, believed_burning: np.ndarray) -> int:
        """The non-burning action whose cell is farthest (gas-open steps, up to 5) from believed fire."""
        g = self.graph
        s = self.state()
        fd = fire_distance(self.kind, believed_burning.reshape(self.kind.shape), 5).reshape(-1)
        bb = believed_burning.reshape(-1)
        best_a, best_d = TURN_LEFT, -1
        lo, hi = int(g.indptr[s]), int(g.indptr[s + 1])
        options = [(int(g.act[e]), int(g.dst[e]) >> 2, int(g.via[e])) for e in range(lo, hi)]
        if g.bump_action[s] >= 0:
            options.insert(0, (int(g.bump_action[s]), s >> 2, -1))
        for a, cell, via in options:  # at most 5 options
            if bb[cell] or (via >= 0 and bb[via]):
                continue
            d = int(fd[cell])
            if d > best_d:
                best_a, best_d = a, d
        return best_a


class RandomWalkAgent(PlannerAgent):
    """Random walk (tier 'plan'): a uniformly random action among those that do not bump, seeded by the
    episode's fire seed so every run of an episode is the same walk."""

    knowledge = "plan"

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        super().reset(ctx, obs, info)
        self.rng = np.random.default_rng([int(ctx.spec.seed) & (2**63 - 1), 0x7A1C])

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        g = self.graph
        s = self.state()
        lo, hi = int(g.indptr[s]), int(g.indptr[s + 1])
        if hi == lo:
            return int(self.rng.integers(NUM_ACTIONS))
        return int(g.act[lo + int(self.rng.integers(hi - lo))])


class OneShotAgent(PlannerAgent):
    """Plan once on the fire at step 0 (knowledge 'initial'), then execute the plan blind to the fire.

    method: 'bfs', 'dfs', 'dijkstra', 'astar', or 'risk-astar' (risk-aware costs from step 0's fire).
    """

    knowledge = "initial"

    def __init__(self, name: str, method: str) -> None:
        super().__init__(name)
        self.method = method

    def _plan(self, start: int, blocked: np.ndarray | None) -> Plan | None:
        m, S = self.method, self.search
        if m == "bfs":
            return S.bfs(start, self.goal_cell, blocked)
        if m == "dfs":
            return S.dfs(start, self.goal_cell, blocked)
        if m == "dijkstra":
            return S.dijkstra(start, self.goal_cell, blocked)
        if m == "astar":
            return S.astar(start, self.goal_cell, blocked, self.heuristic)
        if m == "risk-astar":
            cost = None
            if blocked is not None:
                ctx = self.ctx
                cost = risk_costs(self.kind, ctx.burning(), ctx.temperature(), ctx.core.step_seconds / 60.0)
            return S.astar(start, self.goal_cell, blocked, self.heuristic, cost)
        raise ValueError(f"unknown one-shot method {m!r}")

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        super().reset(ctx, obs, info)
        start = self.state()
        plan = self._plan(start, self.burning_flat())
        if plan is None:  # no fire-free route at step 0: commit to the plain map's route
            plan = self._plan(start, None)
        self.plan = plan
        self.follower = PathFollower(self.graph, plan.states, plan.actions) if plan is not None else None

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        a = self.follower.action(self.state()) if self.follower is not None else None
        return TURN_LEFT if a is None else a


class ReplanAStarAgent(PlannerAgent):
    """A* from the current pose every step, on the whole current fire ('full') or on the fire seen so far
    ('observed'); with risk=True the entry costs add heat dose and nearness to fire (full knowledge)."""

    def __init__(self, name: str, knowledge: str, risk: bool = False) -> None:
        super().__init__(name)
        self.knowledge = knowledge
        self.risk = risk
        self.weights = RiskWeights()

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        super().reset(ctx, obs, info)
        self.memory = FireMemory(self.kind, ctx.camera_fov_deg) if self.knowledge == "observed" else None
        self._no_path = False

    def believed_burning(self) -> np.ndarray:
        if self.memory is None:
            return self.burning_flat()
        return self.memory.observe(self.ctx.pose(), self.ctx.burning()).reshape(-1)

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        blocked = np.ascontiguousarray(self.believed_burning())
        s = self.state()
        # after a failed search, rule the next one out cheaply first (an exhaustive A* every step is the cost)
        if self._no_path and not self.search.reachable(s, self.goal_cell, blocked):
            return self.safe_wait(blocked)
        cost = None
        if self.risk:
            ctx = self.ctx
            cost = risk_costs(
                self.kind,
                blocked.reshape(self.kind.shape),
                ctx.temperature(),
                ctx.core.step_seconds / 60.0,
                self.weights,
            )
        plan = self.search.astar(s, self.goal_cell, blocked, self.heuristic, cost)
        self._no_path = plan is None
        if plan is None or len(plan) == 0:
            return self.safe_wait(blocked)
        return int(plan.actions[0])


class DStarLiteAgent(PlannerAgent):
    """D* Lite (Koenig and Likhachev 2002) replanning incrementally on the fire seen so far ('observed') or on
    the whole current fire ('full'): each step it moves its start to the current pose, feeds the cells whose
    believed burn state changed, and takes the first action of the repaired shortest path."""

    def __init__(self, name: str, knowledge: str) -> None:
        super().__init__(name)
        self.knowledge = knowledge

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        super().reset(ctx, obs, info)
        self.memory = FireMemory(self.kind, ctx.camera_fov_deg) if self.knowledge == "observed" else None
        self.dsl = DStarLite(self.graph, tuple(ctx.spec.target), self.state(), self.believed_burning())

    def believed_burning(self) -> np.ndarray:
        if self.memory is None:
            return self.burning_flat()
        return self.memory.observe(self.ctx.pose(), self.ctx.burning()).reshape(-1)

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        blocked = self.believed_burning()
        a = self.dsl.replan(self.state(), blocked)
        return self.safe_wait(blocked) if a is None else a


class OracleAgent(PlannerAgent):
    """The oracle (knowledge 'future'): executes the optimal action sequence of the space-time search over the
    episode's actual future fire (`EpisodeContext.future_fire()`); on an unsolvable episode it falls back to
    risk-aware A* replanning on the current fire."""

    knowledge = "future"

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        super().reset(ctx, obs, info)
        self.result = solve_episode(
            ctx.building,
            ctx.spec,
            ctx.scenario,
            ctx.max_steps,
            ctx.core.step_seconds / 60.0,
            timeline_fn=ctx.future_fire,
        )
        self.i = 0
        self.fallback: ReplanAStarAgent | None = None
        if not self.result.solvable:
            self.fallback = ReplanAStarAgent(self.name, "full", risk=True)
            self.fallback.reset(ctx, obs, info)

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        if self.fallback is not None:
            return self.fallback.act(obs, info)
        acts = self.result.actions
        if self.i < len(acts):
            self.i += 1
            return int(acts[self.i - 1])
        return TURN_LEFT


class ForecastReplanAgent(PlannerAgent):
    """Replans every step on a deterministic forecast of the fire it has seen (tier 'observed').

    Knowledge: what D* Lite reads (the floor plan, the target, the cells its camera has seen with their last
    seen burn state; unseen cells carry no fire) plus the gas temperature of those cells (a thermal camera's
    reading), its own heat dose (suit sensor), and the fire model's physics: the forecast is the env's own
    spread, heat and burn-out model run at its expected rates (`firenav.planners.forecast.forecast_rollout`),
    gated on the scenario's coverage level (an assumption: the simulator's model and coverage are known).
    The plan is the space-time A* `st_astar` over that forecast: step cost 1 + dose + failure probability,
    seen fire refused, routes whose forecast dose would incapacitate refused. With no route open it falls
    back to A* on the seen fire, then to the safest wait.
    """

    knowledge = "observed"

    def __init__(self, name: str, weights: ForecastWeights | None = None) -> None:
        super().__init__(name)
        self.weights = weights or ForecastWeights()

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        super().reset(ctx, obs, info)
        params = ctx.scenario.params
        # a scenario with a fire model of its own (wildfire: firenav.wildfire) has no expected-rate forecast
        # here: the seen fire and temperatures are held as they are (persistence) over the horizon
        own_model = isinstance(params, FireParams)
        self.seen = SeenFire(self.kind, ctx.camera_fov_deg, float(getattr(params, "ambient_c", 20.0)))
        self.forecaster = Forecaster(
            self.kind, ctx.building.cell_m, params if own_model else FireParams(), self.weights.horizon
        )
        self.forecaster.persistence = not own_model
        self.st = SpaceTimeSearch(self.graph, self.heuristic)
        self.dose_per_step = float(ctx.core.step_seconds) / 60.0
        cov = float(ctx.scenario.coverage)
        self.coverage_target = cov if (self.weights.gate_on_coverage and cov > 0.0) else 1.0
        self.last_plan = None

    def steps_taken(self) -> int:
        return int(self.ctx.core.t[self.ctx.env_index])

    def observe(self) -> np.ndarray:
        ctx = self.ctx
        burn = ctx.core.burn[ctx.env_index]
        return self.seen.observe(ctx.pose(), burn, ctx.temperature()).reshape(-1)

    def hypotheses(self, t: int) -> dict[str, Any]:
        return {}

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        blocked = np.ascontiguousarray(self.observe())
        t = self.steps_taken()
        left = max(1, int(self.ctx.max_steps) - t)
        fc_p, fc_t = self.forecaster.run(self.seen.state, self.seen.temp, self.coverage_target, left + 1)
        s = self.state()
        res = self.st.plan(
            s,
            self.goal_cell,
            fc_p,
            fc_t,
            self.weights,
            float(self.ctx.core.heat_dose[self.ctx.env_index]),  # its own dose (a suit sensor, as `vitals`)
            self.dose_per_step,
            left,
            **self.hypotheses(t),
        )
        self.last_plan = None if res is None else res[0]
        if res is not None and len(res[0]) > 0:
            return int(res[0].actions[0])
        plan = self.search.astar(s, self.goal_cell, blocked, self.heuristic)
        if plan is None or len(plan) == 0:
            return self.safe_wait(blocked)
        return int(plan.actions[0])


class BeliefReplanAgent(ForecastReplanAgent):
    """`forecast-replan` plus a belief over the fire it has not seen (tier 'observed').

    K fire hypotheses (`firenav.planners.belief.HypothesisBelief`) are whole episode fires drawn from the
    scenario's own prior with seeds of their own (from the start, target, heading and coverage: never the
    episode's seed), re-weighted every step on the cells seen burning and seen clear, and refuted cell by cell
    where they put fire the camera sees is not there. Each route step is charged the probability that its cell
    burns then under the forecast and the weighted hypotheses (QMDP-style: expected failure plus dose plus
    steps). Assumptions beyond D* Lite's knowledge: the simulator's fire model (spread rates, heat, burn-out)
    is the true one, and the scenario's ignition rule, coverage level and flare-up rule are known (the prior
    uses them).
    """

    def __init__(self, name: str, k: int = 8, weights: ForecastWeights | None = None) -> None:
        super().__init__(name, weights)
        self.k = int(k)

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        super().reset(ctx, obs, info)
        steps = min(int(ctx.max_steps), 4 * self.weights.horizon)
        b = ctx.building
        self.belief = HypothesisBelief(b.kind, b.cell_m, ctx.spec, ctx.scenario, self.k, steps)

    def hypotheses(self, t: int) -> dict[str, Any]:
        seen_now = self.seen.now.reshape(-1)
        burning_now = (self.seen.state.reshape(-1) == 1) & seen_now
        w = self.belief.update(t, seen_now, burning_now)
        return {"hyp": self.belief.burn, "hyp_t0": t, "hyp_w": w, "hyp_ok": self.belief.ok}


def _belief_factory(name: str) -> Agent:
    """`belief-replan` (K = 8) or `belief-replan:K`."""
    _, _, arg = name.partition(":")
    if not arg:
        return BeliefReplanAgent(name)
    try:
        k = int(arg)
    except ValueError:
        raise ValueError(f"agent {name!r}: the part after ':' must be the number of hypotheses, got {arg!r}") from None
    if k < 1:
        raise ValueError(f"agent {name!r}: K must be >= 1, got {k}")
    return BeliefReplanAgent(name, k)


def _register() -> None:
    one_shot = {
        "bfs": "bfs",
        "dfs": "dfs",
        "dijkstra": "dijkstra",
        "astar": "astar",
        "risk-astar-oneshot": "risk-astar",
    }
    register_agent("random-walk", RandomWalkAgent)
    for name, method in one_shot.items():
        register_agent(name, lambda n, m=method: OneShotAgent(n, m))
    register_agent("astar-replan", lambda n: ReplanAStarAgent(n, "full"))
    register_agent("astar-replan-observed", lambda n: ReplanAStarAgent(n, "observed"))
    register_agent("risk-astar", lambda n: ReplanAStarAgent(n, "full", risk=True))
    register_agent("dstar-lite", lambda n: DStarLiteAgent(n, "observed"))
    register_agent("dstar-lite-full", lambda n: DStarLiteAgent(n, "full"))
    register_agent("oracle", OracleAgent)
    register_agent("forecast-replan", ForecastReplanAgent)
    register_agent("belief-replan", _belief_factory, prefix=True)


_register()

#: the nine planners of the default sweep, in table order
DEFAULT_PLANNERS = (
    "random-walk",
    "bfs",
    "dfs",
    "dijkstra",
    "astar",
    "astar-replan",
    "dstar-lite",
    "risk-astar",
    "oracle",
)
