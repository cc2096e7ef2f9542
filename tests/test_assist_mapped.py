"""`--plan none`: the assistant guides from the helmet cameras' map and never reads the floor plan.

The leak test: the same recorded walk (frames, positions, headings) is answered by the assistant `evaluate`
builds for the true plan and for a plan whose walls and floors are swapped wherever the map has not seen;
with no plan the answers (cue, words, routes) must be identical, while the given-plan assistant's differ on the
same two plans (so the alteration is one a plan reader would notice).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from firenav.assist.assistant import HEADINGS, AssistConfig
from firenav.assist.evaluate import EvalConfig, assistant_update, make_assistant, map_env, run_episode
from firenav.world.building import Building
from firenav.world.cells import CellKind

PLANS = Path(__file__).resolve().parent / "plans"


@pytest.fixture(scope="module")
def walk():
    """The office plan, its first certified episode and the frames of the oracle's walk of it (true semantic
    labels stand in for the detections: the test is about what the assistant reads, not the segmenter)."""
    from firenav.env.fire_env import FireEnv
    from firenav.perceive.frames import certified_specs, episode_frames

    building, specs = certified_specs(str(PLANS / "office.plan"), 8, 0, (0.1,))
    # the longest way (most of the plan unseen at the end: room for the alteration)
    spec = max(specs, key=lambda s: sum(abs(a - b) for a, b in zip(s.start, s.target, strict=True)))
    fs = episode_frames(building, [spec], agents=("oracle",), depth=True, max_steps=120)
    env = FireEnv(plan=building, sensors=("pose", "depth"), camera_resolution=64)
    return building, spec, fs, env


def _answers(building: Building, spec, fs, env, cfg: EvalConfig) -> tuple[list[tuple], object]:
    """Guidance (cue, words, reason, route, exit route, time to exit) for each frame of the walk, from the
    assistant evaluate builds on `building`."""
    frames = {"depth": fs.depth[0], "detections": fs.semantic[0]}
    a = make_assistant(building, env, frames, spec, "observed", cfg, None)
    out = []
    a.into_walls = 0  # routes given through a cell the map showed solid at that moment
    for i in range(len(fs)):
        f, r, c, h = (int(x) for x in fs.pose[i])
        o = {"time_s": float(i), "position": {"floor": f, "row": r, "col": c}, "heading": HEADINGS[h], "fire": None}
        g = assistant_update(a, o, {"depth": fs.depth[i], "detections": fs.semantic[i]})
        route = tuple(tuple(x) for x in g.route)
        out.append((g.cue, g.spoken, g.reason, route, tuple(tuple(x) for x in g.exit_route), g.time_to_exit_s))
        if hasattr(a, "map"):
            solid = a.assistant.map_blocked.reshape(building.shape)
            a.into_walls += sum(bool(solid[x]) for x in route[1:])
    return out, a


def _altered(building: Building, seen: np.ndarray) -> Building:
    """`building` with every cell the map has not seen swapped: walls to floor, floor to walls (the outer border,
    exits, targets and starts kept)."""
    kind = np.array(building.kind)
    unseen = ~seen
    unseen[:, [0, -1], :] = False
    unseen[:, :, [0, -1]] = False
    for cells in (building.targets, building.starts):
        unseen[tuple(np.asarray(cells).T)] = False
    wall, floor = unseen & (kind == CellKind.WALL), unseen & (kind == CellKind.FLOOR)
    assert wall.sum() > 20 and floor.sum() > 20, "the walk saw nearly the whole plan: the test needs unseen cells"
    kind[wall], kind[floor] = CellKind.FLOOR, CellKind.WALL
    return Building(kind=kind, targets=building.targets, starts=building.starts, cell_m=building.cell_m, name="altered")


def test_no_plan_answers_ignore_unseen_walls(walk) -> None:
    building, spec, fs, env = walk
    cfg = EvalConfig(plan="none", assist=AssistConfig(), plans=("office",))
    first, a = _answers(building, spec, fs, env, cfg)
    seen = a.map.seen()
    # what blocks routes is what the map has seen (walls it built), never a cell it has not
    blocked = a.assistant.map_blocked.reshape(building.shape)
    assert blocked.any() and not (blocked & ~seen).any()
    other = _altered(building, seen)
    second, _ = _answers(other, spec, fs, env, cfg)
    assert second == first
    # control: the given-plan assistant reads those walls, so its answers change
    given = replace(cfg, plan="given")
    g1, _ = _answers(building, spec, fs, env, given)
    g2, _ = _answers(other, spec, fs, env, given)
    assert g1 != g2


def test_no_plan_routes_around_seen_walls(walk) -> None:
    """No route the map assistant gives crosses a wall or furniture its map shows at that moment."""
    building, spec, fs, env = walk
    cfg = EvalConfig(plan="none", assist=AssistConfig(), plans=("office",))
    answers, a = _answers(building, spec, fs, env, cfg)
    assert sum(bool(x[3]) for x in answers) > len(answers) // 2, "most answers should carry a route"
    assert a.into_walls == 0
    assert a.frames == len(fs)


def test_plan_mode_is_checked() -> None:
    with pytest.raises(ValueError, match="plan must be one of given, none"):
        EvalConfig(plan="map")


def test_no_plan_episode_end_to_end() -> None:
    """One assisted episode with the helmet cameras and the shipped segmenter, as `assist evaluate --plan none`."""
    from firenav.assist.evaluate import certified_specs, load_plan

    building = load_plan("office")
    cfg = EvalConfig(plans=("office",), person="unfamiliar", plan="none", max_steps=80, episodes=1, coverages=(0.1,))
    specs = certified_specs("office", building, cfg.coverages, 1, 0, 400)  # the evaluation's certified list
    _, spec, _ = specs[0]
    rec = run_episode(building, map_env(building, cfg.max_steps), spec, "assisted-observed", cfg)
    assert rec["plan"] == "none" and rec["map_cells_seen"] > 20
    assert rec["outcome"] in ("success", "burnt", "incapacitated", "timeout", "exited")


def test_a_stairs_cell_with_no_flight_is_dropped_after_two_tries() -> None:
    """The map shows `stairs` where there is no flight (the segmenter's weakest class): told twice to take it and
    walking off it on the same storey, the person has felt there is none; the assistant stops sending them there
    (traced on the apartments plan: "Back out 1 metre, then stairs up" / "Stairs up" for 330 s)."""
    from firenav.assist.mapped import MapAssistant
    from firenav.assist.schema import CueKind
    from firenav.perceive.mapping import CameraModel
    from firenav.sensors.semantic_classes import SEMANTIC_CLASSES

    a = MapAssistant((2, 5, 8), 1.0, (0, 2, 1), (1, 2, 6), CameraModel())
    a.classes[0, 1:4, 0:8] = SEMANTIC_CLASSES["floor"]
    a.classes[0, 2, 4] = SEMANTIC_CLASSES["stairs"]  # the only way up on the map, and a false one

    def at(t: float, c: int, h: str = "E"):
        return a.update({"time_s": t, "position": {"floor": 0, "row": 2, "col": c}, "heading": h})

    cues, off = [], []
    t = 0.0
    for _ in range(2):  # walk onto the "flight", get told to climb it, step off it (nothing to climb)
        at(t, 3)
        cues.append(at(t + 1, 4).cue)
        off.append(at(t + 2, 5))
        t += 3
    assert cues == [CueKind.STAIRS_UP, CueKind.STAIRS_UP]
    assert off[0].cue == CueKind.BACK_OUT  # once: perhaps a missed cue, sent back to it
    assert off[1].cue == CueKind.OWN_WAY and "No way to the target on my map" in off[1].spoken, off[1]
    assert at(t, 4).cue != CueKind.STAIRS_UP and (0, 2, 4) in a._no_flight


def test_a_person_left_to_their_own_way_is_told_why_not_a_fire_cut() -> None:
    """With no way to the target on the map yet (a wall the helmet saw closes the floor), the assistant leaves the
    person to their own search; the guidance's reason says so, not the route's "cut by fire"."""
    from firenav.assist.mapped import MapAssistant
    from firenav.assist.schema import CueKind
    from firenav.perceive.mapping import CameraModel
    from firenav.sensors.semantic_classes import SEMANTIC_CLASSES

    a = MapAssistant((1, 5, 8), 1.0, (0, 2, 1), (0, 2, 6), CameraModel())
    a.classes[0, :, :] = SEMANTIC_CLASSES["floor"]
    a.classes[0, :, 4] = SEMANTIC_CLASSES["wall"]  # seen from wall to wall: no way through on the map
    g = a.update({"time_s": 0.0, "position": {"floor": 0, "row": 2, "col": 1}, "heading": "E"})
    assert g.cue == CueKind.OWN_WAY and "carry on your own way" in g.spoken
    assert "no way to the target on my map" in g.reason and "fire" not in g.reason
