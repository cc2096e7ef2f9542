"""The `waypoint` sensor on the tiny plan, with hand-checked answers."""

from __future__ import annotations

import numpy as np
import pytest

from firenav.env.fire_env import FireEnv
from firenav.sensors.route import WAYPOINT_FIELDS


def _wp(start, target, heading):
    env = FireEnv(plan="tiny", sensors=("waypoint",), fire_coverage=0.0, flareups=0)
    obs, _ = env.reset(seed=0, options={"start": start, "target": target, "heading": heading})
    return dict(zip(WAYPOINT_FIELDS, obs["waypoint"].tolist(), strict=True))


@pytest.mark.parametrize("heading, direction", [(1, "ahead"), (0, "right"), (3, "behind"), (2, "left")])
def test_direction_is_relative_to_heading(heading, direction):
    w = _wp((0, 2, 1), (0, 2, 3), heading)  # target two cells east along the hall row
    for d in ("ahead", "right", "behind", "left"):
        assert w[d] == (1.0 if d == direction else 0.0)
    assert w["stairs"] == 0.0 and w["furniture_jump"] == 0.0
    assert w["distance"] == pytest.approx(2 / 22)


def test_furniture_jump_and_target_cell():
    w = _wp((0, 2, 7), (0, 2, 9), 1)  # furniture at (0, 2, 8) between agent and target
    assert w["ahead"] == 1.0 and w["furniture_jump"] == 1.0 and w["distance"] == pytest.approx(1 / 21)
    env = FireEnv(plan="tiny", sensors=("waypoint",), fire_coverage=0.0, flareups=0)
    obs, _ = env.reset(seed=0, options={"start": (0, 2, 7), "target": (0, 2, 9), "heading": 1})
    obs, r, term, _, info = env.step(4)  # following it: jump -> success
    assert term and info["outcome"] == "success"


def test_following_the_waypoint_reaches_the_target_without_fire():
    import firenav

    env = firenav.make_vec("firenav/PaperBuilding-v0", 16, sensors=("waypoint",), fire_coverage=0.0, flareups=0)
    obs, _ = env.reset(seed=list(range(16)))
    done = np.zeros(16, bool)
    ok = np.zeros(16, bool)
    for _ in range(400):
        w = obs["waypoint"]
        a = np.full(16, 2)
        a[w[:, 0] == 1] = 0
        a[w[:, 2] == 1] = 1
        a[w[:, 1] == 1] = 3
        a[w[:, 3] == 1] = 2
        a[((w[:, 5] == 1) & (w[:, 0] == 1)) | (w[:, 4] == 1)] = 4
        obs, _, term, trunc, info = env.step(a.astype(np.int64))
        new = (term | trunc) & ~done
        ok[new] = info["outcome"][new] == "success"
        done |= term | trunc
        if done.all():
            break
    assert ok.all()


def test_fire_waypoint_detours_around_burning_cells(two_floor):
    from firenav.env import FireEnv
    from firenav.sensors.route import WAYPOINT_FIELDS

    env = FireEnv(plan=two_floor, fire_coverage=0.0, flareups=0, sensors=("waypoint", "fire_waypoint"))
    obs, _ = env.reset(seed=0, options={"start": (0, 2, 2), "target": (0, 1, 7), "heading": 1})
    ahead, left = WAYPOINT_FIELDS.index("ahead"), WAYPOINT_FIELDS.index("left")
    assert obs["waypoint"][ahead] == 1.0 and obs["fire_waypoint"][ahead] == 1.0 and obs["fire_waypoint"][-1] == 0.0
    env.core.burn[0, 0, 2, 3] = 1  # fire right ahead
    obs = env._obs()
    assert obs["waypoint"][ahead] == 1.0, "the floor-plan waypoint ignores fire"
    assert obs["fire_waypoint"][ahead] == 0.0 and obs["fire_waypoint"][left] == 1.0
    env.core.burn[0, 0, 1:4, 1:4] = 1  # surrounded: cut off, falls back to the fire-ignoring direction
    env.core.burn[0, 0, 2, 2] = 0
    obs = env._obs()
    assert obs["fire_waypoint"][-1] == 1.0 and obs["fire_waypoint"][ahead] == 1.0
