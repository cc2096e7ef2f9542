"""Planners against independent references: networkx on a graph built from the plan, the env itself, fresh A*."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest

from firenav.agents.base import make_agent
from firenav.env.fire_env import FireEnv
from firenav.fire.kernels import BURNING
from firenav.fire.scenario import fire_rollout
from firenav.planners.dstar_lite import DStarLite
from firenav.planners.follower import PathFollower, path_actions
from firenav.planners.graph import state_graph
from firenav.planners.risk import risk_costs
from firenav.planners.searches import GraphSearch, position_heuristic
from firenav.planners.visibility import FireMemory
from firenav.world.building import Building
from firenav.world.cells import WALKABLE, CellKind
from firenav.world.generator import generate_building

K = CellKind
DR = (-1, 0, 1, 0)
DC = (0, 1, 0, -1)


# --- an independent reference graph, written from the env's documented action semantics -------------------


def reference_graph(kind: np.ndarray, burning: np.ndarray | None = None, cost: np.ndarray | None = None) -> nx.DiGraph:
    """Nodes (f, r, c, h) of walkable cells; an edge per action that moves or turns without touching fire."""
    nf, nh, nw = kind.shape
    burning = np.zeros(kind.shape, bool) if burning is None else burning
    walk = lambda f, r, c: 0 <= r < nh and 0 <= c < nw and bool(WALKABLE[kind[f, r, c]])  # noqa: E731
    G = nx.DiGraph()
    for f in range(nf):
        for r in range(nh):
            for c in range(nw):
                if not walk(f, r, c):
                    continue
                for h in range(4):
                    u = (f, r, c, h)
                    G.add_node(u)
                    targets = [(f, r, c, (h + 3) % 4, None), (f, r, c, (h + 1) % 4, None)]
                    for s in (1, -1):  # forward, back
                        r1, c1 = r + s * DR[h], c + s * DC[h]
                        if walk(f, r1, c1):
                            targets.append((f, r1, c1, h, None))
                    k = kind[f, r, c]
                    if k == K.STAIRS_UP and f + 1 < nf and kind[f + 1, r, c] == K.STAIRS_DOWN:
                        targets.append((f + 1, r, c, h, None))
                    elif k == K.STAIRS_DOWN and f >= 1 and kind[f - 1, r, c] == K.STAIRS_UP:
                        targets.append((f - 1, r, c, h, None))
                    else:
                        r1, c1, r2, c2 = r + DR[h], c + DC[h], r + 2 * DR[h], c + 2 * DC[h]
                        if 0 <= r1 < nh and 0 <= c1 < nw and kind[f, r1, c1] == K.FURNITURE and walk(f, r2, c2):
                            targets.append((f, r2, c2, h, (f, r1, c1)))
                    for f2, r2, c2, h2, jumped in targets:
                        if burning[f2, r2, c2] or (jumped is not None and burning[jumped]):
                            continue
                        w = 1.0 + (0.0 if cost is None else float(cost[f2, r2, c2]))
                        G.add_edge(u, (f2, r2, c2, h2), weight=w)
    return G


def nx_length(G: nx.DiGraph, src, goal_cell) -> float:
    """Weighted shortest length from src to any heading on goal_cell (a 0-weight edge to a virtual goal)."""
    goal = ("goal",)
    H = G.copy()
    for h in range(4):
        n = (*goal_cell, h)
        if n in H:
            H.add_edge(n, goal, weight=0.0)
    if src[:3] == tuple(goal_cell):
        return 0.0
    try:
        return float(nx.shortest_path_length(H, src, goal, weight="weight"))
    except nx.NetworkXNoPath:
        return math.inf


def random_plan(seed: int) -> Building:
    """A 2-floor grid of random floor / wall / furniture / door cells with a few stairs pairs."""
    rng = np.random.default_rng(seed)
    nf, nh, nw = 2, 7, 9
    kind = rng.choice([K.FLOOR, K.FLOOR, K.FLOOR, K.WALL, K.FURNITURE, K.DOOR], size=(nf, nh, nw)).astype(np.uint8)
    for _ in range(2):
        r, c = int(rng.integers(nh)), int(rng.integers(nw))
        kind[0, r, c], kind[1, r, c] = K.STAIRS_UP, K.STAIRS_DOWN
    walk = np.argwhere(WALKABLE[kind])
    return Building(kind, walk[:1], walk[-1:], name=f"random-{seed}")


def plans() -> list[Building]:
    out = [random_plan(s) for s in range(6)]
    out += [generate_building(seed=s, floors=2, height=9, width=13, furniture_density=0.25) for s in range(3)]
    return out


@pytest.mark.parametrize("building", plans(), ids=lambda b: b.name)
def test_searches_match_networkx(building: Building) -> None:
    rng = np.random.default_rng(len(building.name))
    gr = state_graph(building)
    S = GraphSearch(gr)
    walk = np.argwhere(building.walkable)
    for _ in range(4):
        burning = (rng.random(building.shape) < 0.12) & building.floor_area
        cost = rng.random(building.shape) * 3.0
        G = reference_graph(building.kind, burning)
        Gw = reference_graph(building.kind, burning, cost)
        for _ in range(6):
            f, r, c = (int(x) for x in walk[rng.integers(len(walk))])
            h = int(rng.integers(4))
            goal = tuple(int(x) for x in walk[rng.integers(len(walk))])
            s0, gc = gr.state(f, r, c, h), gr.cell(*goal)
            blocked = burning.reshape(-1)
            ref = nx_length(G, (f, r, c, h), goal)
            heur = position_heuristic(gr, goal)
            for name, plan in (
                ("bfs", S.bfs(s0, gc, blocked)),
                ("dijkstra", S.dijkstra(s0, gc, blocked)),
                ("astar", S.astar(s0, gc, blocked, heur)),
            ):
                got = math.inf if plan is None else len(plan)
                assert got == ref, (name, building.name, (f, r, c, h), goal)
                if plan is not None:
                    assert plan.cost == ref
                    assert all(
                        G.has_edge(gr.pose(a), gr.pose(b))
                        for a, b in zip(plan.states[:-1], plan.states[1:], strict=True)
                    )
            dfs = S.dfs(s0, gc, blocked)
            assert (dfs is None) == (ref == math.inf), ("dfs", building.name)
            if dfs is not None:
                assert gr.pose(dfs.states[-1])[:3] == goal
                assert all(
                    G.has_edge(gr.pose(a), gr.pose(b)) for a, b in zip(dfs.states[:-1], dfs.states[1:], strict=True)
                )
            # weighted (risk-style) costs: A* and Dijkstra equal networkx's weighted shortest path
            refw = nx_length(Gw, (f, r, c, h), goal)
            for plan in (
                S.dijkstra(s0, gc, blocked, cost.reshape(-1)),
                S.astar(s0, gc, blocked, heur, cost.reshape(-1)),
            ):
                got = math.inf if plan is None else plan.cost
                assert got == pytest.approx(refw, abs=1e-9)


def test_graph_steps_match_the_env(two_floor: Building) -> None:
    """Random actions in the env land where the state graph says (moves, turns, jumps, stairs, bumps)."""
    gr = state_graph(two_floor)
    env = FireEnv(plan=two_floor, fire_coverage=0.0, flareups=0, sensors=("pose",), max_steps=3000)
    rng = np.random.default_rng(0)
    env.reset(seed=0, options={"start": (0, 3, 1), "target": (1, 1, 1), "heading": 1})
    s = gr.state(0, 3, 1, 1)
    kinds = set()
    for _ in range(2000):
        a = int(rng.integers(5))
        s2 = gr.step(s, a)
        _, _, term, trunc, info = env.step(a)
        assert (*info["position"], info["heading"]) == gr.pose(s2)
        kinds.add(("floor", gr.pose(s2)[0] != gr.pose(s)[0]))
        s = s2
        if term:
            env.reset(seed=0, options={"start": (0, 3, 1), "target": (1, 1, 1), "heading": 1})
            s = gr.state(0, 3, 1, 1)
    assert ("floor", True) in kinds  # the walk did use the stairs


def test_follower_reproduces_the_planned_path(two_floor: Building) -> None:
    gr = state_graph(two_floor)
    S = GraphSearch(gr)
    env = FireEnv(plan=two_floor, fire_coverage=0.0, flareups=0, sensors=("pose",))
    for start, heading, target in (((0, 1, 1), 2, (1, 1, 1)), ((0, 1, 3), 1, (0, 1, 7)), ((0, 3, 2), 3, (1, 3, 7))):
        plan = S.astar(gr.state(*start, heading), gr.cell(*target), None, position_heuristic(gr, target))
        assert plan is not None
        assert np.array_equal(path_actions(gr, plan.states), plan.actions)
        fol = PathFollower(gr, plan.states)
        _, info = env.reset(seed=0, options={"start": start, "target": target, "heading": heading})
        visited = [gr.state(*info["position"], info["heading"])]
        while True:
            a = fol.action(visited[-1])
            assert a is not None
            _, _, term, trunc, info = env.step(a)
            visited.append(gr.state(*info["position"], info["heading"]))
            if term or trunc:
                break
        assert info["outcome"] == "success"
        assert visited == [int(s) for s in plan.states]
    # the (0,1,3) -> (0,1,7) route is shortest over the furniture at (0,1,4): a jump is in it
    plan = S.bfs(gr.state(0, 1, 3, 1), gr.cell(0, 1, 7))
    assert 4 in plan.actions.tolist()


def test_dstar_lite_equals_fresh_astar_after_every_fire_change() -> None:
    b = generate_building(seed=5, floors=2, height=15, width=25)
    gr = state_graph(b)
    S = GraphSearch(gr)
    from firenav.fire.scenario import EpisodeSpec, FireScenario

    target = tuple(int(x) for x in b.targets[len(b.targets) // 2])
    start = tuple(int(x) for x in b.starts[0])
    spec = EpisodeSpec(start=start, target=target, heading=0, seed=1, coverage=0.3)
    tl = fire_rollout(b.kind, b.cell_m, spec, FireScenario(coverage=0.3, flareups=2, flareup_on_route=False), 120)
    heur = position_heuristic(gr, target)
    s = gr.state(*start, 0)
    d = DStarLite(gr, target, s, tl.burn[0] == BURNING)
    checked = 0
    for t in range(1, tl.burn.shape[0]):
        blocked = (tl.burn[t] == BURNING).reshape(-1)
        d.set_start(s)
        d.update_blocked(blocked)
        ref = S.astar(s, gr.cell(*target), blocked, heur)
        assert d.cost == (math.inf if ref is None else ref.cost), t
        p = d.path()
        assert (p is None) == (ref is None)
        if p is not None:
            assert len(p) == ref.cost
            checked += 1
            if len(p) > 0 and not blocked[int(p.states[1]) >> 2]:
                s = int(p.states[1])  # walk along the repaired path
        # unblocking (cells burning out) must be handled too: every few steps drop random cells from the mask
        if t % 10 == 0:
            eased = blocked.copy()
            eased[np.flatnonzero(eased)[::3]] = False
            d.set_start(s)
            d.update_blocked(eased)
            ref = S.astar(s, gr.cell(*target), eased, heur)
            assert d.cost == (math.inf if ref is None else ref.cost)
    assert checked > 20


def test_risk_costs_grow_near_fire() -> None:
    kind = np.full((1, 3, 9), K.FLOOR, np.uint8)
    burning = np.zeros(kind.shape, bool)
    burning[0, 1, 0] = True
    temp = np.full(kind.shape, 20.0, np.float32)
    temp[0, 1, 1] = 400.0
    c = risk_costs(kind, burning, temp, 1 / 60).reshape(kind.shape)
    assert c[0, 1, 1] > c[0, 1, 2] > c[0, 1, 3] > 0 == pytest.approx(c[0, 1, 8], abs=1e-3)


def test_view_cone_and_walls() -> None:
    kind = np.full((1, 9, 9), K.FLOOR, np.uint8)
    kind[0, 2, 3:6] = K.WALL  # a wall segment north of the agent
    mem = FireMemory(kind, fov_deg=90.0, view_range=8, sense_radius=1)
    burning = np.ones(kind.shape, bool)
    belief = mem.observe((0, 6, 4, 0), burning)  # at (6, 4) facing north
    assert belief[0, 3, 4] and belief[0, 5, 4]  # ahead, before the wall
    assert not belief[0, 0, 4]  # behind the wall
    assert not belief[0, 8, 4]  # behind the agent, outside the sensing radius
    assert belief[0, 7, 4]  # right behind: sensed
    assert not belief[0, 6, 0]  # 90 degrees to the side: outside the cone


def test_every_harness_name_is_registered() -> None:
    from firenav.agents.base import KNOWLEDGE_TIERS

    for name in (
        "random-walk",
        "bfs",
        "dfs",
        "dijkstra",
        "astar",
        "astar-replan",
        "dstar-lite",
        "risk-astar",
        "oracle",
        "astar-replan-observed",
        "dstar-lite-full",
        "risk-astar-oneshot",
    ):
        a = make_agent(name)
        assert a.name == name and a.knowledge in KNOWLEDGE_TIERS
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("no-such-planner")


def test_oracle_succeeds_when_solvable_and_is_never_beaten() -> None:
    """On real burning episodes: the oracle wins exactly the solvable ones, in the optimal number of steps,
    and no other agent wins an episode the oracle lost or needs fewer steps."""
    from firenav.bench.harness import EpisodeRunner, Protocol, episode_specs, resolve

    # raw episodes (one fire seed per slot): certified ones are all solvable, and this needs both verdicts
    proto, b = resolve(Protocol(scenario="tiny", coverages=(0.15, 0.3, 0.5), episodes=8, max_steps=120, kind="raw"))
    runner = EpisodeRunner(proto, b)
    agents = ("astar", "astar-replan", "dstar-lite", "risk-astar", "random-walk", "bfs")
    n_solvable = n_unsolvable = 0
    for specs in episode_specs(b, proto):
        for i, spec in enumerate(specs):
            orc = runner.run("oracle", spec, i)
            assert orc["success"] == orc["solvable"]
            if orc["solvable"]:
                n_solvable += 1
                assert orc["steps"] == orc["optimal_length"]
            else:
                n_unsolvable += 1
            for a in agents:
                rec = runner.run(a, spec, i)
                if rec["success"]:
                    assert orc["success"] and orc["steps"] <= rec["steps"], (a, spec)
    assert n_solvable >= 3 and n_unsolvable >= 1


def test_dstar_lite_replan_is_the_three_calls_in_one(two_floor: Building) -> None:
    gr = state_graph(two_floor)
    target = (1, 1, 1)
    a, b = DStarLite(gr, target, gr.state(0, 1, 1, 2)), DStarLite(gr, target, gr.state(0, 1, 1, 2))
    rng = np.random.default_rng(2)
    s = gr.state(0, 1, 1, 2)
    for _ in range(15):
        mask = rng.random(gr.num_cells) < 0.1
        mask[gr.cell(*target)] = False
        act = a.replan(s, mask)
        b.set_start(s)
        b.update_blocked(mask)
        assert act == b.next_action() and a.cost == b.cost
        if act is None:
            break
        s2 = gr.step(s, act)
        s = s2 if not mask[s2 >> 2] else s


@pytest.mark.parametrize("building", plans()[:4], ids=lambda b: b.name)
def test_reachable_never_rules_out_a_real_path(building: Building) -> None:
    gr = state_graph(building)
    S = GraphSearch(gr)
    rng = np.random.default_rng(9)
    walk = np.argwhere(building.walkable)
    for _ in range(40):
        blocked = ((rng.random(building.shape) < 0.15) & building.floor_area).reshape(-1)
        f, r, c = (int(x) for x in walk[rng.integers(len(walk))])
        goal = gr.cell(*(int(x) for x in walk[rng.integers(len(walk))]))
        s0 = gr.state(f, r, c, 0)
        has_path = S.bfs(s0, goal, blocked) is not None
        assert S.reachable(s0, goal, blocked) or not has_path
