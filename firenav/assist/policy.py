"""Route policies: who decides the way, on the assistant's belief of the fire.

The assistant needs a whole route (to say "forward 6 metres" and to see a hazard ahead), not just the next
action. The planners of `firenav.planners` give one directly; these wrappers run them on the assistant's
belief (its knowledge tier decides what that belief holds, not the policy):

| name          | search                                                                                   |
|---------------|------------------------------------------------------------------------------------------|
| dstar-lite    | `DStarLite`, repaired incrementally as believed-burning cells change (the registry's D* Lite) |
| risk-astar    | `GraphSearch.astar` with `risk_costs` from believed fire and temperatures                |
| astar-replan  | `GraphSearch.astar` from scratch on the believed fire                                    |
| forecast-replan | `st_astar` over a forecast of the believed fire (`firenav.planners.forecast`)          |
| belief-replan[:K] | the same plus K fire hypotheses from the incident's prior (`EpisodePrior`)           |

Any other name is taken from the agent registry (`firenav.agents.base.make_agent`, e.g. ``dqn-camera``): the
agent is driven on a belief world (a `BatchCore` whose fire arrays hold the assistant's belief, its sensors
rendered from it), its action is the first step and A* on the belief completes the route from there. Agents
that need the episode's future fire (the oracle) cannot guide a person and are refused.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from firenav.planners.dstar_lite import DStarLite
from firenav.planners.graph import StateGraph
from firenav.planners.risk import RiskWeights, risk_costs
from firenav.planners.searches import GraphSearch, Plan, position_heuristic


class RoutePolicy(ABC):
    """Plans routes to one goal cell on a changing belief (flat bool [cells] blocked, float32 [F, H, W] temp)."""

    name: str = "policy"

    def __init__(self, graph: StateGraph, search: GraphSearch, goal: tuple[int, int, int]) -> None:
        self.graph = graph
        self.search = search
        self.goal = tuple(int(x) for x in goal)
        self.goal_cell = graph.cell(*self.goal)
        self.heuristic = position_heuristic(graph, self.goal)

    @abstractmethod
    def route(self, state: int, blocked: np.ndarray, temp: np.ndarray, dose_min_per_step: float) -> Plan | None:
        """A route from `state` to the goal cell avoiding blocked cells, or None when there is none."""


class AStarRoute(RoutePolicy):
    """A* from scratch on the believed fire every update (`astar-replan`)."""

    name = "astar-replan"

    def route(self, state: int, blocked: np.ndarray, temp: np.ndarray, dose_min_per_step: float) -> Plan | None:
        return self.search.astar(state, self.goal_cell, blocked, self.heuristic)


class RiskAStarRoute(RoutePolicy):
    """A* with entry costs from heat dose and nearness to fire (`risk-astar`, `firenav.planners.risk`)."""

    name = "risk-astar"

    def __init__(
        self, graph: StateGraph, search: GraphSearch, goal: tuple[int, int, int], weights: RiskWeights = RiskWeights()
    ) -> None:
        super().__init__(graph, search, goal)
        self.weights = weights

    def route(self, state: int, blocked: np.ndarray, temp: np.ndarray, dose_min_per_step: float) -> Plan | None:
        kind = self.graph.building.kind
        cost = risk_costs(kind, blocked.reshape(kind.shape), temp, dose_min_per_step, self.weights)
        return self.search.astar(state, self.goal_cell, blocked, self.heuristic, cost)


class DStarLiteRoute(RoutePolicy):
    """D* Lite (Koenig and Likhachev 2002) repaired as the person moves and believed fire changes."""

    name = "dstar-lite"

    def __init__(self, graph: StateGraph, search: GraphSearch, goal: tuple[int, int, int]) -> None:
        super().__init__(graph, search, goal)
        self.dsl: DStarLite | None = None

    def route(self, state: int, blocked: np.ndarray, temp: np.ndarray, dose_min_per_step: float) -> Plan | None:
        if self.dsl is None:
            self.dsl = DStarLite(self.graph, self.goal, int(state), blocked)
        else:
            self.dsl.set_start(int(state))
            self.dsl.update_blocked(blocked)
        return self.dsl.path()


class AgentRoute(RoutePolicy):
    """Any registered agent, driven on the assistant's belief; A* on the belief completes its route."""

    sticky = False
    """The agent decides every step: never keep an old route over its choice."""

    def __init__(
        self,
        graph: StateGraph,
        search: GraphSearch,
        goal: tuple[int, int, int],
        agent_name: str,
        camera_fov_deg: float = 90.0,
    ) -> None:
        from firenav.agents.base import make_agent

        super().__init__(graph, search, goal)
        self.agent = make_agent(agent_name)
        self.name = agent_name
        if self.agent.knowledge == "future":
            raise ValueError(
                f"policy {agent_name!r} needs the episode's future fire (knowledge 'future'), which no "
                f"assistant has; use a planner (dstar-lite, risk-astar) or a learned agent"
            )
        self.camera_fov_deg = float(camera_fov_deg)
        self._core: Any = None

    def _world(self, state: int, blocked: np.ndarray, temp: np.ndarray) -> tuple[Any, dict, dict]:
        """The belief world: a BatchCore holding the belief, the agent's sensors and an info dict."""
        from firenav.env.config import EnvConfig
        from firenav.env.core import BatchCore
        from firenav.fire.kernels import BURNING
        from firenav.fire.scenario import EpisodeSpec
        from firenav.sensors import make_sensor

        f, r, c, h = self.graph.pose(state)
        building = self.graph.building
        fresh = self._core is None
        if fresh:
            kw: dict[str, Any] = {
                "plan": building,
                "fire_coverage": 0.0,
                "flareups": 0,
                "max_steps": 10**9,
                "sensors": tuple(self.agent.required_sensors() or ()) or ("pose",),
                "camera_fov_deg": self.camera_fov_deg,
            }
            kw.update({k: v for k, v in (self.agent.env_kwargs() or {}).items() if k not in kw})
            self._config = EnvConfig.from_kwargs(**kw)
            self._core = BatchCore(self._config, 1, building)
            self._spec = EpisodeSpec(start=(f, r, c), target=self.goal, heading=h, seed=0, coverage=0.0)
            self._core.reset_env(0, self._spec, dist=self._core.target_distance(building, self.goal))
            self._sensors = [make_sensor(n, self._config, building) for n in self._config.sensors]
            for s in self._sensors:
                s.on_reset(self._core, np.zeros(1, np.int64))
        core = self._core
        core.pos[0] = (f, r, c)
        core.heading[0] = h
        core.burn[0] = np.where(blocked.reshape(core.shape), BURNING, 0).astype(np.uint8)
        core.temp[0] = temp
        obs = {s.name: s.observe(core)[0] for s in self._sensors}
        d = int(core.dist[0, f, r, c])
        info = {
            "outcome": None,
            "position": (f, r, c),
            "heading": h,
            "target": self.goal,
            "heat_dose": 0.0,
            "distance_to_target": d if d < 2**30 else -1,
            "steps": int(core.t[0]),
            "fire_distance": 0.0,
        }
        if fresh:
            from firenav.agents.base import EpisodeContext
            from firenav.fire.scenario import FireScenario

            ctx = EpisodeContext(
                building=building,
                spec=self._spec,
                scenario=FireScenario(coverage=0.0, flareups=0),
                max_steps=10**9,
                core=core,
                env_index=0,
                camera_fov_deg=self.camera_fov_deg,
            )
            self.agent.reset(ctx, obs, info)
        return core, obs, info

    def route(self, state: int, blocked: np.ndarray, temp: np.ndarray, dose_min_per_step: float) -> Plan | None:
        _, obs, info = self._world(state, blocked, temp)
        a = int(self.agent.act(obs, info))
        nxt = self.graph.step(state, a)
        if (nxt >> 2) == self.goal_cell:
            return Plan(np.array([state, nxt], np.int64), np.array([a], np.int8), 1.0)
        rest = self.search.astar(nxt, self.goal_cell, blocked, self.heuristic)
        if rest is None or bool(blocked[nxt >> 2]):
            return None
        return Plan(
            np.concatenate([[state], rest.states]).astype(np.int64),
            np.concatenate([[a], rest.actions]).astype(np.int8),
            1.0 + rest.cost,
        )


class ForecastRoute(RoutePolicy):
    """`forecast-replan` (`firenav.planners.forecast`, branch i23) on the assistant's belief: the fire believed
    burning now is forecast with the fire model's expected rates (`Forecaster`, the simulator's own physics at
    default `FireParams`: an assumption, as in the agent), and the space-time A* `st_astar` plans over it (step
    cost 1 + dose + burn probability, forecast-refused cells avoided). Unlike the agent it does not know the
    scenario's coverage level, so the spread is not gated on it (`coverage_target` 1: a pessimistic forecast).
    With no route through the forecast it falls back to A* on the believed fire."""

    name = "forecast-replan"
    sticky = False
    """Forecast costs are not route lengths: never keep an old remainder over the new plan."""

    def __init__(self, graph: StateGraph, search: GraphSearch, goal: tuple[int, int, int]) -> None:
        from firenav.fire.params import FireParams
        from firenav.planners.forecast import Forecaster, ForecastWeights, SpaceTimeSearch

        super().__init__(graph, search, goal)
        self.weights = ForecastWeights()
        b = graph.building
        self.forecaster = Forecaster(b.kind, b.cell_m, FireParams(), self.weights.horizon)
        self.st = SpaceTimeSearch(graph, self.heuristic)
        self._state = np.zeros(b.kind.shape, np.uint8)
        self.coverage_target = 1.0
        self._memo: tuple[np.ndarray, np.ndarray, float] | None = None
        self._slices = self.weights.horizon + 1  # slices the next decision forecasts first
        self.forecast_stats = {"decisions": 0, "reused": 0, "extended": 0, "slices": 0}
        """How the forecasts were computed (`_forecast_plan`): reused unchanged, carried on to the horizon."""

    def route(self, state: int, blocked: np.ndarray, temp: np.ndarray, dose_min_per_step: float) -> Plan | None:
        res = self._forecast_plan(state, blocked, temp, dose_min_per_step)
        if res is not None:
            return res[0]
        return self.search.astar(state, self.goal_cell, blocked, self.heuristic)

    def _forecast_plan(
        self, state: int, blocked: np.ndarray, temp: np.ndarray, dose_min_per_step: float, **hyp: Any
    ) -> tuple[Plan, float] | None:
        """`st_astar` over the forecast of the believed fire, computing no more of the forecast than the search
        reads; the route is the one the whole forecast gives (issue 25: the latency goal, same decisions).

        - The forecast depends only on the belief (burning cells, temperatures) and the coverage target: when
          they are as at the last decision, the forecast still in the scratch is used again.
        - The search reads slice min(t, S - 1) at each step t it reaches (`SpaceTimeSearch.last_t_read`), so
          over a forecast of S slices it is the search over the whole horizon as long as it read no step past
          S - 1. The first S is the last decision's reach plus 8 steps; when the search reached past it, the
          forecast is carried on to the horizon (`Forecaster.extend`, bit-identical slices) and searched again.
        `tests/test_assist_timing.py` checks the routes against the whole forecast's."""
        from firenav.fire.kernels import BURNING, UNBURNT

        st = self._state
        st[:] = UNBURNT
        st.reshape(-1)[np.asarray(blocked, np.bool_).reshape(-1)] = BURNING
        fc, full, cov = self.forecaster, self.weights.horizon + 1, self.coverage_target
        memo = self._memo
        stats = self.forecast_stats
        stats["decisions"] += 1
        if (
            memo is not None
            and fc.done > 0
            and memo[2] == cov
            and np.array_equal(memo[0], st)
            and (np.array_equal(memo[1], temp))
        ):
            stats["reused"] += 1
            fc_p, fc_t = fc.extend(max(self._slices, fc.done))
        else:
            fc_p, fc_t = fc.start(st, temp, cov, self._slices)
            self._memo = (st.copy(), np.array(temp, dtype=np.float32, copy=True), cov)

        def search(fc_p: np.ndarray, fc_t: np.ndarray) -> tuple[Plan, float] | None:
            return self.st.plan(
                int(state), self.goal_cell, fc_p, fc_t, self.weights, 0.0, dose_min_per_step, self.weights.horizon,
                **hyp,
            )  # fmt: skip

        res = search(fc_p, fc_t)
        if self.st.last_t_read > fc_p.shape[0] - 1:
            stats["extended"] += 1
            fc_p, fc_t = fc.extend(full)
            res = search(fc_p, fc_t)
        stats["slices"] += fc_p.shape[0]
        self._slices = min(full, self.st.last_t_read + 9)
        return res


@dataclass(frozen=True)
class EpisodePrior:
    """What an incident commander knows of an incident before the crew goes in, and all `belief-replan` may read
    beyond the assistant's own belief (`firenav.planners.belief`'s docstring): where the crew enters and which
    way it faces, the reported fire extent (the scenario's coverage level) and the fire model (the scenario's
    ignition, development and flare-up rules and physics). Never the episode's fire seed or its true fire."""

    start: tuple[int, int, int]
    heading: int
    coverage: float
    scenario: Any
    """`firenav.fire.scenario.FireScenario` (its coverage is replaced by `coverage`)."""


@dataclass(frozen=True)
class EntryPrior:
    """An `EpisodePrior` whose entry cell and heading are not known yet: a live stream (`firenav assist --policy
    belief-replan`) knows the reported fire extent and the fire model before the crew goes in, and takes the entry
    as where its first located observation stands, facing its heading (as `firenav assist evaluate` takes the
    episode's start). The `Assistant` makes its policy at that observation (`at`)."""

    coverage: float
    scenario: Any
    """`firenav.fire.scenario.FireScenario` (its coverage is replaced by `coverage`)."""

    def at(self, start: tuple[int, int, int], heading: int) -> EpisodePrior:
        return EpisodePrior(tuple(int(x) for x in start), int(heading), float(self.coverage), self.scenario)


def stream_prior(policy: str, coverage: float | None) -> EntryPrior | None:
    """The prior of a live stream for `policy`: None unless the policy reads one (`belief-replan[:K]`); then the
    building fire model of the env's defaults (`firenav.env.config.FireConfig`, the model `firenav assist
    evaluate` runs its episodes with) at the reported `coverage`. ValueError when it is missing or out of [0, 1]."""
    if _belief_k(policy) is None:
        return None
    if coverage is None:
        raise ValueError(
            f"policy {policy!r} needs the reported fire extent: give --coverage C (the fraction of the building "
            "burning, 0-1, as the incident commander reports it)"
        )
    if not 0.0 <= float(coverage) <= 1.0:
        raise ValueError(f"--coverage must be in [0, 1], got {coverage!r}")
    from firenav.env.config import FireConfig

    return EntryPrior(float(coverage), FireConfig().scenario(float(coverage)))


class BeliefRoute(ForecastRoute):
    """`belief-replan` (branch i23's `BeliefReplanAgent`) on the assistant's belief: `forecast-replan` plus K
    fire hypotheses drawn from the scenario's prior (`firenav.planners.belief.HypothesisBelief`, seeded from the
    entry, target, heading and coverage only), re-weighted and refuted on what the feed shows each update
    (`observe`), each route step charged the probability that its cell burns then. Needs an `EpisodePrior`.
    The forecast is gated on the prior's coverage, as the agent's is."""

    name = "belief-replan"

    def __init__(
        self, graph: StateGraph, search: GraphSearch, goal: tuple[int, int, int], prior: EpisodePrior, k: int = 8
    ) -> None:
        from dataclasses import replace

        from firenav.fire.params import FireParams
        from firenav.fire.scenario import EpisodeSpec
        from firenav.planners.belief import HypothesisBelief

        super().__init__(graph, search, goal)
        scenario = replace(prior.scenario, coverage=float(prior.coverage))
        if isinstance(scenario.params, FireParams):
            from firenav.planners.forecast import Forecaster

            b = graph.building
            self.forecaster = Forecaster(b.kind, b.cell_m, scenario.params, self.weights.horizon)
        # the seed field is not read by the hypotheses (they draw seeds of their own from the other fields)
        spec = EpisodeSpec(tuple(prior.start), tuple(goal), int(prior.heading), 0, float(prior.coverage))
        b = graph.building
        self.belief = HypothesisBelief(b.kind, b.cell_m, spec, scenario, int(k), 4 * self.weights.horizon)
        self.coverage_target = float(prior.coverage) if prior.coverage > 0.0 else 1.0
        self.t = 0

    def observe(self, t: int, seen_now: np.ndarray, burning_now: np.ndarray) -> None:
        """Filter the hypotheses on the cells the feed showed at step t (flat bool masks)."""
        self.t = max(int(t), 0)
        self.belief.update(self.t, seen_now, burning_now)

    def route(self, state: int, blocked: np.ndarray, temp: np.ndarray, dose_min_per_step: float) -> Plan | None:
        bel = self.belief
        res = self._forecast_plan(
            state, blocked, temp, dose_min_per_step, hyp=bel.burn, hyp_t0=self.t, hyp_w=bel.weights, hyp_ok=bel.ok
        )
        if res is not None:
            return res[0]
        return self.search.astar(state, self.goal_cell, blocked, self.heuristic)


#: policies implemented directly over the planners (any other name goes through the agent registry)
ROUTE_POLICIES = {
    "dstar-lite": DStarLiteRoute,
    "risk-astar": RiskAStarRoute,
    "astar-replan": AStarRoute,
    "forecast-replan": ForecastRoute,
    "belief-replan": BeliefRoute,
}


def _belief_k(name: str) -> int | None:
    """K of 'belief-replan' (8) or 'belief-replan:K'; None for any other name; ValueError for a bad K."""
    base, _, arg = name.partition(":")
    if base != "belief-replan":
        return None
    if not arg:
        return 8
    try:
        k = int(arg)
    except ValueError:
        raise ValueError(f"policy {name!r}: the part after ':' must be the number of hypotheses") from None
    if k < 1:
        raise ValueError(f"policy {name!r}: K must be >= 1, got {k}")
    return k


def make_route_policy(
    name: str,
    graph: StateGraph,
    search: GraphSearch,
    goal: tuple[int, int, int],
    camera_fov_deg: float = 90.0,
    prior: EpisodePrior | None = None,
) -> RoutePolicy:
    """The route policy `name` for goal cell `goal`; ValueError naming the policy if unknown or unusable."""
    k = _belief_k(name)
    if k is not None:
        if prior is None:
            raise ValueError(
                f"policy {name!r} needs the incident's prior (entry, heading, reported fire coverage, fire model): "
                "give Assistant(prior=EpisodePrior(...)); `firenav assist evaluate` gives it from each episode"
            )
        return BeliefRoute(graph, search, goal, prior, k)
    if name in ROUTE_POLICIES:
        return ROUTE_POLICIES[name](graph, search, goal)
    return AgentRoute(graph, search, goal, name, camera_fov_deg)


def check_policy_name(name: str) -> None:
    """ValueError (listing the known names) if `name` is neither a route policy nor a registered agent."""
    if name in ROUTE_POLICIES or _belief_k(name) is not None:
        return
    from firenav.agents.base import agent_names, make_agent

    try:
        agent = make_agent(name)
    except ValueError:
        raise ValueError(
            f"unknown policy {name!r}; route policies: {', '.join(ROUTE_POLICIES)}; registered agents: "
            f"{', '.join(agent_names())}"
        ) from None
    if agent.knowledge == "future":
        raise ValueError(
            f"policy {name!r} needs the episode's future fire (knowledge 'future'), which no assistant has"
        )
