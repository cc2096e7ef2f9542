"""The navigation assistant's cues on small hand-made plans: turns, stairs, climbs, cut routes, off-route
corrections, low air, trapped, lifeline, suppression of repeats."""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np
import pytest

from firenav.assist import Assistant, AssistConfig
from firenav.assist.air import AirClock, AirModel
from firenav.assist.schema import CueKind, HazardKind, Mode, PositionStatus
from firenav.planners.graph import state_graph
from firenav.world.plan_format import parse_plan

HEAD = "firenav-plan 1\nname: {name}\ncell_m: 1.0\nfloor 0\n"

ELL = parse_plan(
    HEAD.format(name="ell")
    + "\n".join(
        [
            "#########",
            "#######T#",
            "#######.#",
            "#######.#",
            "EA......#",
            "#########",
        ]
    )
    + "\n",
    source="ell",
)

LOOP = parse_plan(
    HEAD.format(name="loop")
    + "\n".join(
        [
            "##########",
            "EA......T#",
            "#.######.#",
            "#........#",
            "##########",
        ]
    )
    + "\n",
    source="loop",
)

CLIMB = parse_plan(
    HEAD.format(name="climb")
    + "\n".join(
        [
            "#########",
            "EA..F..T#",
            "#########",
        ]
    )
    + "\n",
    source="climb",
)

STAIRS = parse_plan(
    "firenav-plan 1\nname: stairs\ncell_m: 1.0\nfloor 0\n"
    + "\n".join(
        [
            "#######",
            "EA...^#",
            "#######",
        ]
    )
    + "\nfloor 1\n"
    + "\n".join(
        [
            "#######",
            "#T...v#",
            "#######",
        ]
    )
    + "\n",
    source="stairs",
)

HEADINGS = "NESW"


def obs(t: float, f: int, r: int, c: int, h: int | str, **kw):
    d = {"time_s": t, "position": {"floor": f, "row": r, "col": c}, "heading": h if isinstance(h, str) else HEADINGS[h]}
    d.update(kw)
    return d


def follow(assistant: Assistant, start: tuple[int, int, int, int], steps: int = 60) -> list:
    """A perfect follower: takes the route's first action each second; returns every guidance."""
    g_all = []
    graph = assistant.graph
    f, r, c, h = start
    for t in range(steps):
        g = assistant.update(obs(t, f, r, c, h))
        g_all.append(g)
        if g.cue == CueKind.ARRIVED or g.mode == Mode.EXIT:
            break
        st = graph.state(f, r, c, h)
        plan = assistant.policy.route(st, assistant._flat_burning, assistant.temp, 1 / 60)
        nxt = graph.step(st, int(plan.actions[0]))
        f, r, c, h = graph.pose(nxt)
    return g_all


def said(gs: list) -> list:
    return [g for g in gs if g.new]


@pytest.mark.parametrize("policy", ["dstar-lite", "risk-astar", "astar-replan"])
def test_left_turn_sequence(policy: str) -> None:
    a = Assistant(ELL, policy=policy, knowledge="observed", target=(0, 1, 7))
    gs = follow(a, (0, 4, 1, 1))
    cues = said(gs)
    assert [g.step.kind for g in cues] == [CueKind.FORWARD, CueKind.FORWARD, CueKind.ARRIVED]
    assert cues[0].step.distance_m == 6.0 and cues[0].spoken == "Forward 6 metres, then turn left."
    approach = cues[1]
    assert approach.step.distance_m == 2.0
    assert [s.kind for s in approach.then] == [CueKind.TURN_LEFT, CueKind.FORWARD]
    assert approach.spoken == "In 2 metres, turn left, then forward 3 metres to the target."
    assert gs[-1].cue == CueKind.ARRIVED and gs[-1].spoken == "Arrived at the target."
    # in between nothing is said: the turn and the walk after it were announced
    assert sum(g.new for g in gs) == 3
    assert all(g.spoken == "" for g in gs if not g.new)


def test_stairs_cue() -> None:
    a = Assistant(STAIRS, target=(1, 1, 1))
    cues = said(follow(a, (0, 1, 1, 1)))
    kinds = [g.step.kind for g in cues] + [s.kind for g in cues for s in g.then]
    assert CueKind.STAIRS_UP in kinds
    assert "stairs" in cues[0].spoken.lower()
    assert cues[-1].cue == CueKind.ARRIVED


def test_climb_over_cue() -> None:
    a = Assistant(CLIMB, target=(0, 1, 7))
    cues = said(follow(a, (0, 1, 1, 1)))
    kinds = [g.step.kind for g in cues] + [s.kind for g in cues for s in g.then]
    assert CueKind.CLIMB_OVER in kinds
    assert any("climb over" in g.spoken.lower() for g in cues)


def test_route_cut_by_fire_replans_with_warning() -> None:
    a = Assistant(LOOP, knowledge="observed", target=(0, 1, 8))
    g0 = a.update(obs(0, 0, 1, 1, "E"))
    assert g0.step.kind == CueKind.FORWARD and g0.step.distance_m == 7.0
    g1 = a.update(obs(1, 0, 1, 2, "E", fire={"burning": [[0, 1, 5]]}))
    cut = [h for h in g1.hazards if h.kind == HazardKind.ROUTE_CUT]
    assert cut and cut[0].new and cut[0].cell == (0, 1, 5)
    assert g1.new and g1.reason.startswith("route cut")
    assert (0, 1, 5) not in g1.route and g1.route[-1] == (0, 1, 8)
    assert g1.step.kind != CueKind.FORWARD or g1.step.distance_m != 6.0


def test_off_route_gets_a_correction() -> None:
    a = Assistant(LOOP, target=(0, 1, 8))
    a.update(obs(0, 0, 1, 1, "E"))
    g = a.update(obs(2, 0, 1, 1, "S"))  # turned right instead of walking on (after the 1 s settle window)
    assert g.new and g.reason.startswith("off route")
    assert g.route[0] == (0, 1, 1) and g.route[-1] == (0, 1, 8)


def test_repeats_are_suppressed_unless_asked() -> None:
    a = Assistant(ELL, target=(0, 1, 7))
    g0 = a.update(obs(0, 0, 4, 1, "E"))
    g1 = a.update(obs(1, 0, 4, 1, "E"))
    g2 = a.update(obs(2, 0, 4, 1, "E", request="repeat"))
    assert g0.new and not g1.new and g1.spoken == ""
    assert g2.new and g2.spoken == g0.spoken and g2.reason == "repeat requested"


def test_low_air_alarm_turns_back() -> None:
    a = Assistant(ELL, target=(0, 1, 7))
    g = a.update(obs(0, 0, 4, 3, "E", air_remaining=0.5))
    assert g.mode == Mode.TARGET and not g.alarm
    g = a.update(obs(1, 0, 4, 4, "E", air_remaining=0.33))
    assert g.alarm and g.cue == CueKind.TURN_BACK and g.mode == Mode.EXIT and g.new
    assert "33 percent" in g.reason and g.spoken.startswith("Turn back")
    assert g.route[-1] == (0, 4, 0)  # the exit
    assert any(h.kind == HazardKind.AIR_ALARM for h in g.hazards)
    g = a.update(obs(2, 0, 4, 4, "E", air_remaining=0.32, request="target"))
    assert g.mode == Mode.EXIT  # no going back in on the alarm


def test_air_short_for_the_way_out_turns_back_before_the_alarm() -> None:
    cfg = AssistConfig(air=AirModel(cylinder_l=30.0))  # 30 L: 3.9 s of air above the 33 % reserve at 100 L/min
    a = Assistant(ELL, target=(0, 1, 7), config=cfg)
    g = a.update(obs(0, 0, 4, 6, "E", air_remaining=0.4))
    assert not g.alarm and g.cue == CueKind.TURN_BACK and g.air_margin_s < 0
    assert "will not cover the way out" in g.reason


def test_air_clock_figures() -> None:
    clock = AirClock(AirModel())
    clock.read(0.0, 1.0)
    # (1 - 0.33) * 1700 L at 100 L/min = 11.39 min above the reserve
    assert clock.seconds_above_reserve() == pytest.approx(0.67 * 1700 / 100 * 60)
    assert clock.margin_s(60.0) == pytest.approx(0.67 * 1700 / 100 * 60 - 60.0)
    clock.read(120.0, 1.0 - 400.0 / 1700)  # 400 L in 2 minutes: 200 L/min
    assert clock.rate_l_min == pytest.approx(200.0)
    assert not clock.alarm
    clock.read(121.0, 0.33)
    assert clock.alarm


def test_trapped_gives_mayday() -> None:
    a = Assistant(ELL, target=(0, 1, 7))
    g = a.update(obs(0, 0, 4, 4, "E", fire={"burning": [[0, 4, 3], [0, 4, 5]]}))
    assert g.cue == CueKind.MAYDAY and g.step.kind == CueKind.STOP and g.new
    assert "Mayday" in g.spoken and g.exit_route == [] and g.route == []
    assert any(h.kind == HazardKind.NO_EXIT for h in g.hazards)


def test_cut_target_holds_then_turns_back() -> None:
    a = Assistant(LOOP, target=(0, 1, 8))
    fire = {"burning": [[0, 1, 5], [0, 3, 5]]}
    g = a.update(obs(0, 0, 1, 2, "E", fire=fire))
    assert g.cue == CueKind.STOP and g.mode == Mode.TARGET and "hold" in g.reason
    g = a.update(obs(10, 0, 1, 2, "E"))
    assert g.cue == CueKind.STOP and not g.new
    g = a.update(obs(31, 0, 1, 2, "E"))
    assert g.cue == CueKind.TURN_BACK and g.mode == Mode.EXIT and g.route[-1] == (0, 1, 0)
    # the fire is seen out: back to the target
    g = a.update(obs(32, 0, 1, 2, "E", fire={"clear": [[0, 1, 5]]}))
    assert g.mode == Mode.TARGET and g.reason == "route to the target is open again"


def test_fire_ahead_and_hot_gas_warnings() -> None:
    a = Assistant(ELL, target=(0, 1, 7))
    g = a.update(obs(0, 0, 4, 1, "E", fire={"burning": [[0, 3, 5]], "temperatures": [[0, 4, 3, 180]]}))
    kinds = {h.kind: h for h in g.hazards}
    assert kinds[HazardKind.FIRE_AHEAD].distance_m == 4.0 and kinds[HazardKind.FIRE_AHEAD].new
    assert kinds[HazardKind.HOT_GAS].temperature_c == 180
    assert "Fire ahead at 4 metres" in g.spoken and "Hot gas ahead at 180 degrees" in g.spoken
    g = a.update(obs(1, 0, 4, 1, "E"))
    assert all(not h.new for h in g.hazards) and g.spoken == ""


def test_heat_dose_accumulates_from_reported_temperature() -> None:
    a = Assistant(ELL, target=(0, 1, 7))
    hot = {"temperatures": [[0, 4, 1, 150.0]]}
    for t in range(0, 61, 10):
        g = a.update(obs(t, 0, 4, 1, "E", fire=hot))
    # ISO 13571: t_conv = 4.1e8 T^-3.61 min; 60 s at 150 C
    assert g.heat_dose == pytest.approx(60 / 60 * 150.0**3.61 / 4.1e8, rel=1e-3)


def test_positions_off_map_in_wall_snapped_and_metres() -> None:
    a = Assistant(ELL, target=(0, 1, 7))
    g = a.update(obs(0, 0, 4, 2, "E"))
    g = a.update({"time_s": 1, "position": {"floor": 0, "row": 40, "col": 2}, "heading": "E"})
    assert g.position.status == PositionStatus.OFF_MAP and g.confidence == "lost" and g.cue == CueKind.STOP
    assert g.position.cell == (0, 4, 2)  # last good fix kept
    g = a.update({"time_s": 2, "position": {"floor": 0, "row": 2, "col": 2}, "heading": "E"})
    assert g.position.status == PositionStatus.IN_WALL
    g = a.update({"time_s": 3, "position": {"floor": 0, "row": 3, "col": 3, "uncertainty_m": 1.5}, "heading": "E"})
    assert g.position.status == PositionStatus.SNAPPED and g.position.cell == (0, 4, 3) and g.confidence == "low"
    assert g.new  # after a lost fix the cue is said again
    g = a.update({"time_s": 4, "position": {"floor": 0, "x_m": 4.5, "y_m": 4.2}, "heading": 92.0})
    assert g.position.status == PositionStatus.OK and g.position.cell == (0, 4, 4) and g.position.heading == "E"
    g = a.update({"time_s": 5, "position": {"floor": 0, "row": 4, "col": 4, "uncertainty_m": 5.0}, "heading": "E"})
    assert g.confidence == "low" and any(h.kind == HazardKind.POSITION for h in g.hazards)


def test_view_cone_clears_and_full_feed_replaces() -> None:
    a = Assistant(LOOP, knowledge="observed", target=(0, 1, 8))
    a.update(obs(0, 0, 1, 1, "E", fire={"burning": [[0, 1, 6]]}))
    assert a.burning[0, 1, 6]
    a.update(obs(1, 0, 1, 1, "E", fire={"view": {"fov_deg": 90, "range_m": 20}}))
    assert not a.burning[0, 1, 6]  # in the camera's cone and not reported burning: seen clear
    a.update(obs(2, 0, 1, 1, "E", fire={"burning": [[0, 3, 3]], "complete": True}))
    assert a.burning[0, 3, 3]  # observed knowledge merges cells; complete snapshots are not used as such
    full = Assistant(LOOP, knowledge="full", target=(0, 1, 8))
    full.update(obs(0, 0, 1, 1, "E", fire={"burning": [[0, 3, 3]], "complete": True}))
    full.update(obs(1, 0, 1, 1, "E", fire={"burning": [[0, 3, 4]], "complete": True}))
    assert not full.burning[0, 3, 3] and full.burning[0, 3, 4]
    plan_only = Assistant(LOOP, knowledge="plan", target=(0, 1, 8))
    plan_only.update(obs(0, 0, 1, 1, "E", fire={"burning": [[0, 1, 5]]}))
    assert not plan_only.burning.any()


def test_lifeline_retraces_then_detours() -> None:
    a = Assistant(LOOP, target=(0, 1, 8))
    path = [(0, 1, 1, "S"), (0, 2, 1, "S"), (0, 3, 1, "S"), (0, 3, 2, "E"), (0, 3, 3, "E"), (0, 3, 4, "E")]
    for t, (f, r, c, h) in enumerate(path):
        g = a.update(obs(t, f, r, c, h))
    assert g.exit_route_kind == "retrace"
    assert g.exit_route == [(0, 3, 4), (0, 3, 3), (0, 3, 2), (0, 3, 1), (0, 2, 1), (0, 1, 1), (0, 1, 0)]
    g = a.update(obs(len(path), 0, 3, 4, "E", fire={"burning": [[0, 3, 2]]}))
    # the way in is cut: still to the entry's exit (the only one), detouring round the fire
    assert (0, 3, 2) not in g.exit_route and g.exit_route[-1] == (0, 1, 0)
    assert g.exit_route == [
        (0, 3, 4),
        (0, 3, 5),
        (0, 3, 6),
        (0, 3, 7),
        (0, 3, 8),
        (0, 2, 8),
        (0, 1, 8),
        (0, 1, 7),
        (0, 1, 6),
        (0, 1, 5),
        (0, 1, 4),
        (0, 1, 3),
        (0, 1, 2),
        (0, 1, 1),
        (0, 1, 0),
    ]
    # loops are erased from the trail
    a.lifeline.record(a.graph.cell(0, 3, 3))
    assert a.lifeline.trail[-1] == a.graph.cell(0, 3, 3)
    assert a.graph.cell(0, 3, 4) not in a.lifeline.trail


def test_exit_route_is_shortest_against_networkx() -> None:
    """With no trail to retrace, the lifeline is a fewest-moves way out (networkx on the cell graph)."""
    from firenav.world.builtin import paper_building

    b = paper_building()
    a = Assistant(b, target=None)
    g = a.update(obs(0, 1, 5, 12, "E"))
    kind = b.kind
    G = nx.Graph()
    F, H, W = b.shape
    walk = b.walkable
    for f in range(F):
        for r in range(H):
            for c in range(W):
                if not walk[f, r, c]:
                    continue
                for dr, dc in ((0, 1), (1, 0)):
                    if r + dr < H and c + dc < W and walk[f, r + dr, c + dc]:
                        G.add_edge((f, r, c), (f, r + dr, c + dc))
                    r2, c2 = r + 2 * dr, c + 2 * dc
                    if r2 < H and c2 < W and kind[f, r + dr, c + dc] == 3 and walk[f, r2, c2]:
                        G.add_edge((f, r, c), (f, r + 2 * dr, c + 2 * dc))
                if kind[f, r, c] == 4 and f + 1 < F and kind[f + 1, r, c] == 5:
                    G.add_edge((f, r, c), (f + 1, r, c))
    exits = [tuple(int(x) for x in e) for e in np.argwhere(kind == 6)]
    best = min(nx.shortest_path_length(G, (1, 5, 12), e) for e in exits if nx.has_path(G, (1, 5, 12), e))
    assert g.exit_route[-1] in exits
    assert len(g.exit_route) - 1 == best
    assert g.mode == Mode.EXIT and g.time_to_exit_s is not None


def test_registry_agent_as_policy_and_oracle_refused() -> None:
    a = Assistant(LOOP, policy="astar-replan-observed", target=(0, 1, 8))
    g = a.update(obs(0, 0, 1, 1, "E"))
    assert g.step.kind == CueKind.FORWARD and g.route[-1] == (0, 1, 8) and len(g.route) == 8
    g = a.update(obs(1, 0, 1, 2, "E", fire={"burning": [[0, 1, 5]]}))
    assert (0, 1, 5) not in g.route and g.route[-1] == (0, 1, 8)
    with pytest.raises(ValueError, match="future"):
        Assistant(LOOP, policy="oracle", target=(0, 1, 8))
    with pytest.raises(ValueError, match="unknown policy"):
        Assistant(LOOP, policy="no-such-policy", target=None)
    with pytest.raises(ValueError, match="knowledge"):
        Assistant(LOOP, knowledge="future", target=(0, 1, 8))
    with pytest.raises(ValueError, match="not a walkable cell"):
        Assistant(LOOP, target=(0, 0, 0))


def test_guidance_is_deterministic() -> None:
    def run() -> list[str]:
        a = Assistant(LOOP, target=(0, 1, 8))
        return [g.model_dump_json() for g in follow(a, (0, 1, 1, 1))]

    assert run() == run()


def test_state_graph_matches_route_cells() -> None:
    """Every consecutive pair of route cells is one env move apart (the route is walkable as given)."""
    a = Assistant(CLIMB, target=(0, 1, 7))
    g = a.update(obs(0, 0, 1, 1, "E"))
    graph = state_graph(CLIMB)
    assert graph is a.graph
    for (f0, r0, c0), (f1, r1, c1) in itertools.pairwise(g.route):
        assert f0 == f1 and (abs(r1 - r0) + abs(c1 - c0)) in (1, 2)


def test_forward_facing_routes_turn_round_instead_of_backing_out() -> None:
    """walk_backwards=False plans on the state graph without BACK edges: facing away from the target in a
    corridor, the first cue turns round rather than 'Back out 6 metres'."""
    from firenav.env.kernels import BACK
    from firenav.planners.graph import without_actions

    g = state_graph(CLIMB)
    fwd = without_actions(g, (BACK,))
    assert not np.any(fwd.act == BACK) and fwd.num_edges == g.num_edges - int(np.count_nonzero(g.act == BACK))
    keep = g.act != BACK
    kept = set(zip(g.src[keep].tolist(), g.dst[keep].tolist(), strict=True))
    assert kept == set(zip(fwd.src.tolist(), fwd.dst.tolist(), strict=True))
    # CSR and reverse CSR agree with the edge list
    for s in range(fwd.num_states):
        lo, hi = int(fwd.indptr[s]), int(fwd.indptr[s + 1])
        assert np.all(fwd.src[lo:hi] == s)
        rlo, rhi = int(fwd.rindptr[s]), int(fwd.rindptr[s + 1])
        assert np.all(fwd.dst[fwd.redge[rlo:rhi]] == s)
    # shortest route lengths on it equal networkx's on the same edges
    G = nx.DiGraph()
    G.add_edges_from(zip(fwd.src.tolist(), fwd.dst.tolist(), strict=True))
    start = g.state(0, 1, 2, 3)  # facing west, the target east
    goals = [g.state(0, 1, 7, h) for h in range(4)]
    ref = min(nx.shortest_path_length(G, start, t) for t in goals if t in G)
    back = Assistant(CLIMB, target=(0, 1, 7))
    first = back.update(obs(0, 0, 1, 2, 3))
    assert first.step.kind == CueKind.BACK_OUT
    ahead = Assistant(CLIMB, target=(0, 1, 7), config=AssistConfig(walk_backwards=False))
    first = ahead.update(obs(0, 0, 1, 2, 3))
    assert first.step.kind == CueKind.TURN_AROUND, first.spoken
    gs = follow(ahead, (0, 1, 2, 3))
    assert all(g.step.kind != CueKind.BACK_OUT for g in gs) and gs[-1].cue == CueKind.ARRIVED
    assert len(gs) - 1 == ref  # the follower took a shortest forward-facing route


def test_evaluate_cli_assist_overrides_and_bad_input() -> None:
    from firenav.assist.cli import _assist_config

    cfg = _assist_config("walk_backwards=false, anticipate_moves=3")
    assert cfg.walk_backwards is False and cfg.anticipate_moves == 3
    with pytest.raises(ValueError, match="expected true or false"):
        _assist_config("walk_backwards=maybe")
    with pytest.raises(ValueError, match="NAME in .*walk_backwards"):
        _assist_config("walk_forwards=1")
    with pytest.raises(ValueError, match="expected a number"):
        _assist_config("hot_gas_c=hot")


def test_unaided_self_reaction_is_validated() -> None:
    from firenav.assist.person import HumanLimits

    with pytest.raises(ValueError, match="self_reaction_s"):
        HumanLimits(self_reaction_s=-1)


def _unaided_walk(limits, burning: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Poses of an unaided person walking LOOP from (0, 1, 2) facing east to T, one second per step."""
    from firenav.assist.person import UnaidedFirefighter

    g = state_graph(LOOP)
    person = UnaidedFirefighter(g, limits, 0, (0, 1, 8), g.state(0, 1, 2, 1), 1.0)
    st, poses = g.state(0, 1, 2, 1), []
    for t in range(40):
        st = g.step(st, person.act(st, burning, float(t)))
        poses.append(g.pose(st))
        if poses[-1][1:3] == (1, 8):
            break
    return poses


def test_unaided_self_reaction_holds_the_person_when_felt_fire_changes_the_plan() -> None:
    """self_reaction_s = 3: on feeling the fire that blocks the top corridor, the person stands 3 s, then takes
    the same detour as the instant one; with no fire it never waits."""
    from dataclasses import replace

    from firenav.assist.person import PERFECT

    fire = np.zeros(LOOP.shape, bool)
    fire[0, 1, 5] = True  # on the short route: felt only from (0, 1, 4)
    instant = _unaided_walk(PERFECT, fire)
    slow = _unaided_walk(replace(PERFECT, self_reaction_s=3.0), fire)
    felt = instant.index((0, 1, 4, 1))
    assert instant[-1][1:3] == slow[-1][1:3] == (1, 8)
    assert slow == instant[: felt + 1] + [instant[felt]] * 3 + instant[felt + 1 :]
    none = np.zeros(LOOP.shape, bool)
    assert _unaided_walk(replace(PERFECT, self_reaction_s=3.0), none) == _unaided_walk(PERFECT, none)
