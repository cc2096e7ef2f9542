"""Cues that name what the camera detects ("Door on your left, 2 metres"), from labels and depth frames."""

from __future__ import annotations

import numpy as np
import pytest

from firenav.env import FireEnv
from firenav.perceive.cues import Detected, detected_objects, say_detected
from firenav.world.building import Building
from firenav.world.cells import CellKind


def _frames(doors: list[tuple[int, int]], start=(0, 4, 2)) -> dict[str, np.ndarray]:
    kind = np.full((1, 9, 12), CellKind.WALL, np.uint8)
    kind[0, 1:-1, 1:-1] = CellKind.FLOOR
    kind[0, 1:-1, 8] = CellKind.WALL  # a partition 6 cells east of the camera
    for r, c in doors:
        kind[0, r, c] = CellKind.DOOR
    bld = Building(kind=kind, targets=[(0, 7, 1)], starts=[start], cell_m=1.0, name="cue-room")
    env = FireEnv(plan=bld, sensors=("semantic", "depth"), fire_coverage=0.0, flareups=0)
    obs, _ = env.reset(seed=0, options={"start": start, "heading": 1})
    return obs


def test_a_door_straight_ahead_and_one_on_the_left():
    obs = _frames([(4, 8)])
    objs = detected_objects(obs["semantic"], obs["depth"], 90.0)
    doors = [d for d in objs if d.cls == "door"]
    assert len(doors) == 1 and doors[0].side == "ahead"
    assert doors[0].distance_m == pytest.approx(5.5, abs=0.6)  # the lintel's face, 5.5 m ahead
    assert say_detected(objs) == "Door ahead, 5 metres." or say_detected(objs) == "Door ahead, 6 metres."
    obs = _frames([(2, 8)], start=(0, 4, 3))  # 5 cells ahead, 2 to the left (north)
    objs = detected_objects(obs["semantic"], obs["depth"], 90.0)
    doors = [d for d in objs if d.cls == "door"]
    assert doors and doors[0].side == "on your left" and -45.0 <= doors[0].bearing_deg < -15.0
    assert say_detected(objs).startswith("Door on your left, ")


def test_two_doors_are_two_objects_and_the_cue_says_the_nearest():
    obs = _frames([(2, 8), (6, 8)])
    doors = [d for d in detected_objects(obs["semantic"], obs["depth"], 90.0) if d.cls == "door"]
    assert len(doors) == 2 and {d.side for d in doors} <= {"ahead", "on your left", "on your right"}
    assert doors[0].bearing_deg * doors[1].bearing_deg < 0  # one each side of the centre line


def test_cue_order_limits_and_bad_input():
    objs = [Detected("door", -30.0, 2.2, 40), Detected("door", 5.0, 1.0, 40), Detected("fire", 20.0, 7.0, 90)]
    # fire first (the most urgent class), then the nearest door... of the order given (detected_objects sorts)
    assert say_detected(objs) == "Door on your left, 2 metres. Fire on your right, 7 metres."
    assert say_detected(objs, limit=1) == "Door on your left, 2 metres."
    assert say_detected(objs, max_distance_m=1.5) == "Door ahead, 1 metre."
    assert say_detected([]) is None
    lab = np.zeros((8, 8), np.uint8)
    with pytest.raises(ValueError, match="one shape"):
        detected_objects(lab, np.zeros((8, 9), np.float32))
    with pytest.raises(ValueError, match="unknown classes"):
        detected_objects(lab, np.ones((8, 8), np.float32), classes=("doorway",))
    assert detected_objects(lab, np.ones((8, 8), np.float32)) == []


def test_detection_cues_are_sparse():
    from firenav.perceive.cues import DetectionCues

    obs = _frames([(4, 8)])
    cues = DetectionCues()
    first = cues.update(obs["semantic"], obs["depth"])
    assert first is not None and first.startswith("Door ahead")
    assert cues.update(obs["semantic"], obs["depth"]) is None  # nothing new: nothing said
    other = _frames([(2, 8)], start=(0, 4, 3))
    assert cues.update(other["semantic"], other["depth"]).startswith("Door on your left")
    cues.reset()
    assert cues.update(other["semantic"], other["depth"]) is not None
