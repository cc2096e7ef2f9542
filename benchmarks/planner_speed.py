"""Planner speed: prints JSON.

- median ms per plan of A*, Dijkstra and BFS on the paper building and on a generated 128 x 128 floor (random
  start cell / target pairs, the fire of a coverage-0.3 episode at step 0 as obstacles);
- D* Lite's mean ms per replanning step against A* from scratch over a burning episode on the 128 x 128 floor
  (the agent walks the D* Lite path while the fire grows; both costs are checked equal at every step). "A* from
  scratch" reuses nothing between steps except its fire-free geodesic heuristic field (built once per target,
  as the agents do); `astar_with_heuristic_rebuilt` rebuilds that field every step too. Each method's best of 3
  passes over the same episode (other processes share the 2 cores);
  `_route_cut`: the same with coverage 0.4 and flare-ups on the route (the env default), which cut it, so A*
  searches the whole reachable part every step while D* Lite only repairs;
- networkx's A* (same state graph, same heuristic) on the paper building as a reference ratio.

Usage: .venv/bin/python benchmarks/planner_speed.py [--pairs 200] [--steps 150]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def _median_ms(fn, args_list) -> float:
    ts = []
    for args in args_list:
        t = time.perf_counter()
        fn(*args)
        ts.append(time.perf_counter() - t)
    return float(np.median(ts) * 1e3)


def plan_times(building, pairs: int, seed: int = 0) -> dict:
    from firenav.fire.kernels import BURNING
    from firenav.fire.scenario import EpisodeSpec, FireScenario, init_fire
    from firenav.planners.graph import state_graph
    from firenav.planners.searches import GraphSearch, position_heuristic

    gr = state_graph(building)
    S = GraphSearch(gr)
    rng = np.random.default_rng(seed)
    walk = np.argwhere(building.walkable)
    cases = []
    heur = {}
    spec = EpisodeSpec(
        start=tuple(int(x) for x in building.starts[0]),
        target=tuple(int(x) for x in building.targets[0]),
        heading=0,
        seed=seed,
        coverage=0.3,
    )
    fire = init_fire(building.kind, building.cell_m, spec, FireScenario(coverage=0.3, flareups=0))
    blocked = (fire.burn == BURNING).reshape(-1)  # one fire at step 0 for every pair
    for _ in range(pairs):
        s = tuple(int(x) for x in walk[rng.integers(len(walk))])
        t = tuple(int(x) for x in building.targets[rng.integers(len(building.targets))])
        if t not in heur:
            heur[t] = position_heuristic(gr, t)
        cases.append((gr.state(*s, int(rng.integers(4))), gr.cell(*t), blocked, heur[t]))
    for c in cases[:5]:  # warm up the jit
        S.astar(c[0], c[1], c[2], c[3])
        S.dijkstra(c[0], c[1], c[2])
        S.bfs(c[0], c[1], c[2])
    found = sum(S.astar(c[0], c[1], c[2], c[3]) is not None for c in cases)
    return {
        "cells": int(np.prod(building.shape)),
        "states": gr.num_states,
        "edges": gr.num_edges,
        "pairs": len(cases),
        "pairs_with_path": int(found),
        "astar_median_ms": _median_ms(lambda s, g, b, h: S.astar(s, g, b, h), cases),
        "dijkstra_median_ms": _median_ms(lambda s, g, b, h: S.dijkstra(s, g, b), cases),
        "bfs_median_ms": _median_ms(lambda s, g, b, h: S.bfs(s, g, b), cases),
    }, (gr, S, cases)


def networkx_ratio(gr, S, cases, n: int = 20) -> dict:
    import networkx as nx

    G = nx.DiGraph()
    blocked = cases[0][2]  # every case shares this fire mask
    for e in range(gr.num_edges):
        d = int(gr.dst[e])
        v = int(gr.via[e])
        if blocked[d >> 2] or (v >= 0 and blocked[v]):
            continue
        G.add_edge(int(gr.src[e]), d)
    sub = cases[:n]
    ours, theirs, agree = [], [], 0
    for s, g, b, h in sub:
        goal = ("goal", g)
        H = G
        for k in range(4):  # a virtual goal behind the 4 headings of the goal cell
            H.add_edge(g * 4 + k, goal)
        heur = lambda u, _v, h=h: 0.0 if isinstance(u, tuple) else float(h[u >> 2])  # noqa: E731
        t = time.perf_counter()
        try:
            L = nx.astar_path_length(H, s, goal, heuristic=heur) - 1
        except (nx.NetworkXNoPath, nx.NodeNotFound):
            L = None
        theirs.append(time.perf_counter() - t)
        for k in range(4):
            H.remove_edge(g * 4 + k, goal)
        t = time.perf_counter()
        p = S.astar(s, g, b, h)
        ours.append(time.perf_counter() - t)
        agree += (p is None and L is None) or (p is not None and L is not None and len(p) == L)
    return {
        "queries": len(sub),
        "lengths_agree": int(agree),
        "networkx_astar_median_ms": float(np.median(theirs) * 1e3),
        "firenav_astar_median_ms": float(np.median(ours) * 1e3),
        "networkx_over_firenav": float(np.median(theirs) / max(np.median(ours), 1e-12)),
    }


def _ratio(a_ms: list, d_ms: list, mask: list, want: bool) -> float | None:
    a = [x for x, m in zip(a_ms, mask, strict=True) if m == want]
    d = [x for x, m in zip(d_ms, mask, strict=True) if m == want]
    return float(np.mean(a) / max(np.mean(d), 1e-12)) if a else None


def dstar_vs_astar(
    building, steps: int, seed: int = 3, repeats: int = 3, coverage: float = 0.3, on_route: bool = False
) -> dict:
    from firenav.fire.kernels import BURNING
    from firenav.fire.scenario import EpisodeSpec, FireScenario, fire_rollout, init_fire
    from firenav.planners.dstar_lite import DStarLite
    from firenav.planners.graph import state_graph
    from firenav.planners.searches import GraphSearch, position_heuristic

    gr = state_graph(building)
    S = GraphSearch(gr)
    rng = np.random.default_rng(seed)
    # the farthest of some start/target pairs whose route exists at step 0, with a burning episode around it
    best = None
    for _ in range(60):
        s = tuple(int(x) for x in building.starts[rng.integers(len(building.starts))])
        t = tuple(int(x) for x in building.targets[rng.integers(len(building.targets))])
        spec = EpisodeSpec(start=s, target=t, heading=0, seed=int(rng.integers(1 << 30)), coverage=coverage)
        scen = FireScenario(coverage=coverage, flareups=2, flareup_on_route=on_route)
        fire0 = init_fire(building.kind, building.cell_m, spec, scen)
        p = S.astar(gr.state(*s, 0), gr.cell(*t), (fire0.burn == BURNING).reshape(-1), position_heuristic(gr, t))
        if p is not None and (best is None or len(p) > best[0]):
            best = (len(p), spec, scen)
    _, spec, scen = best
    s, t = spec.start, spec.target
    tl = fire_rollout(building.kind, building.cell_m, spec, scen, steps)
    # warm the jit on a throwaway instance so no compile time lands in the timings
    warm = DStarLite(gr, t, gr.state(*s, 0), (tl.burn[0] == BURNING).reshape(-1))
    warm.replan(gr.state(*s, 0), (tl.burn[1] == BURNING).reshape(-1))
    masks = [(tl.burn[k] == BURNING).reshape(-1).copy() for k in range(steps + 1)]
    goal = gr.cell(*t)
    passes = []
    for _ in range(repeats):  # the same episode several times: the best pass is the least disturbed by other load
        heur = position_heuristic(gr, t)
        state = gr.state(*s, 0)
        t0 = time.perf_counter()
        dsl = DStarLite(gr, t, state, masks[0])
        init_ms = (time.perf_counter() - t0) * 1e3
        d_ms, a_ms, f_ms, changed, equal, has_path = [], [], [], [], 0, []
        for k in range(1, steps + 1):
            blocked = masks[k]
            t0 = time.perf_counter()
            a = dsl.replan(state, blocked)  # what the dstar-lite agent calls once per step
            d_ms.append(time.perf_counter() - t0)
            changed.append(int(np.count_nonzero(blocked != masks[k - 1])))
            t0 = time.perf_counter()
            ref = S.astar(state, goal, blocked, heur)
            a_ms.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            S.astar(state, goal, blocked, position_heuristic(gr, t))  # nothing reused: heuristic field rebuilt
            f_ms.append(time.perf_counter() - t0)
            equal += dsl.cost == (np.inf if ref is None else ref.cost)
            has_path.append(ref is not None)
            if a is None:
                if gr.pose(state)[:3] == t:
                    break
                continue  # no path now: wait for the fire to change
            nxt = gr.step(state, a)
            if not blocked[nxt >> 2]:
                state = nxt
            if gr.pose(state)[:3] == t:
                break
        passes.append((d_ms, a_ms, f_ms, changed, equal, has_path, init_ms, state))
    # every pass replays the same episode (same path, same repairs): per method, keep its least disturbed pass
    d_ms = min((p[0] for p in passes), key=np.mean)
    a_ms = min((p[1] for p in passes), key=np.mean)
    f_ms = min((p[2] for p in passes), key=np.mean)
    _, _, _, changed, equal, has_path, init_ms, state = passes[-1]
    return {
        "route_length_at_step_0": int(best[0]),
        "replanning_steps": len(d_ms),
        "costs_equal_steps": int(equal),
        "steps_with_a_path": int(sum(has_path)),
        "mean_cells_changed_per_step": float(np.mean(changed)),
        "dstar_lite_init_ms": init_ms,
        "dstar_lite_mean_ms_per_step": float(np.mean(d_ms) * 1e3),
        "dstar_lite_median_ms_per_step": float(np.median(d_ms) * 1e3),
        "astar_from_scratch_mean_ms_per_step": float(np.mean(a_ms) * 1e3),
        "astar_from_scratch_median_ms_per_step": float(np.median(a_ms) * 1e3),
        "astar_with_heuristic_rebuilt_mean_ms_per_step": float(np.mean(f_ms) * 1e3),
        "speedup": float(np.mean(a_ms) / max(np.mean(d_ms), 1e-12)),
        "speedup_median": float(np.median(a_ms) / max(np.median(d_ms), 1e-12)),
        "speedup_vs_heuristic_rebuilt": float(np.mean(f_ms) / max(np.mean(d_ms), 1e-12)),
        "speedup_on_steps_with_a_path": _ratio(a_ms, d_ms, has_path, True),
        "speedup_on_steps_without_a_path": _ratio(a_ms, d_ms, has_path, False),
        "reached_target": bool(gr.pose(state)[:3] == t),
        "passes": repeats,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=200)
    ap.add_argument("--steps", type=int, default=150)
    args = ap.parse_args()
    from firenav.world.builtin import paper_building
    from firenav.world.generator import generate_building

    paper = paper_building()
    big = generate_building(seed=0, floors=1, height=128, width=128)
    p, (gr, S, cases) = plan_times(paper, args.pairs)
    g, _ = plan_times(big, max(args.pairs // 4, 20))
    out = {
        "paper": p,
        "generated_128x128": g,
        "dstar_lite_vs_astar_128x128": dstar_vs_astar(big, args.steps),
        "dstar_lite_vs_astar_128x128_route_cut": dstar_vs_astar(big, args.steps, coverage=0.4, on_route=True),
        "networkx_reference_paper": networkx_ratio(gr, S, cases),
    }
    out["goals"] = {
        "astar_paper_under_1ms": out["paper"]["astar_median_ms"] < 1.0,
        "dstar_lite_5x_faster_128x128": out["dstar_lite_vs_astar_128x128"]["speedup"] >= 5.0,
        "dstar_lite_5x_faster_128x128_route_cut": out["dstar_lite_vs_astar_128x128_route_cut"]["speedup"] >= 5.0,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
