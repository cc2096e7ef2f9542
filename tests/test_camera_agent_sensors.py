"""The `seen_fire` / `seen_waypoint` sensors: D* Lite's visibility rule (FireMemory), egocentric crop, resets."""

from __future__ import annotations

import numpy as np
import pytest

import firenav
from firenav.env.fire_env import FireEnv
from firenav.fire.kernels import BURNING
from firenav.planners.visibility import FireMemory
from firenav.sensors.route import _fire_distance, _waypoint
from firenav.sensors.seen_fire import SEEN_FIRE_CHANNELS, SEEN_FIRE_RADIUS


def _crop_of(world: np.ndarray, pos, heading: int, radius: int) -> np.ndarray:
    """Egocentric crop of one [F, H, W] map by plain indexing (independent of the kernel): row 0 ahead."""
    dr, dc = [-1, 0, 1, 0], [0, 1, 0, -1]
    f, r0, c0 = pos
    s = 2 * radius + 1
    out = np.zeros((s, s), world.dtype)
    for i in range(s):
        for j in range(s):
            ahead, right = radius - i, j - radius
            r = r0 + ahead * dr[heading] + right * dr[(heading + 1) % 4]
            c = c0 + ahead * dc[heading] + right * dc[(heading + 1) % 4]
            if 0 <= r < world.shape[1] and 0 <= c < world.shape[2]:
                out[i, j] = world[f, r, c]
    return out


@pytest.mark.parametrize("fov", [90.0, 60.0])
def test_seen_fire_matches_fire_memory(fov: float) -> None:
    n = 3
    env = firenav.make_vec(
        "firenav/PaperBuilding-v0",
        n,
        sensors=("seen_fire", "seen_waypoint"),
        fire_coverage=0.5,
        camera_fov_deg=fov,
        autoreset_mode="SameStep",
    )
    obs, _ = env.reset(seed=[11, 12, 13])
    core = env.core
    mems = [FireMemory(core.kind[b], fov) for b in range(n)]
    rng = np.random.default_rng(0)
    checked_fire = 0
    for step in range(60):
        burning = core.burn == BURNING
        for b in range(n):
            f, r, c = core.pos[b]
            belief = mems[b].observe((int(f), int(r), int(c), int(core.heading[b])), burning[b])
            crop = obs["seen_fire"][b]
            ch = SEEN_FIRE_CHANNELS.index
            want = _crop_of(belief.astype(np.float32), (f, r, c), int(core.heading[b]), SEEN_FIRE_RADIUS)
            np.testing.assert_array_equal(crop[ch("seen_burning")], want, err_msg=f"env {b} step {step}")
            seen = _crop_of(mems[b].seen.astype(np.float32), (f, r, c), int(core.heading[b]), SEEN_FIRE_RADIUS)
            np.testing.assert_array_equal(crop[ch("seen")], seen)
            assert np.all(crop[ch("seen_heat")][seen == 0] == 0)
            checked_fire += int(want.sum())
            # seen_waypoint = fire_waypoint's rule on the believed fire (independent BFS + waypoint kernels)
            field = np.empty_like(core.dist[b : b + 1])
            _fire_distance(
                1,
                core.kind[b : b + 1],
                belief[None].astype(np.uint8),
                core.target[b : b + 1],
                core.pos[b : b + 1],
                firenav.sensors.route._WALK,
                field,
                np.zeros(1, np.int64),
            )
            wp = np.empty((1, 7), np.float32)
            reach = field[0, f, r, c] < firenav.sensors.route._UNREACHABLE
            _waypoint(
                core.kind[b : b + 1],
                field if reach else core.dist[b : b + 1],
                core.pos[b : b + 1],
                core.heading[b : b + 1],
                wp,
            )
            np.testing.assert_array_equal(obs["seen_waypoint"][b, :7], wp[0])
            assert obs["seen_waypoint"][b, 7] == float(not reach)
        obs, _, term, trunc, _ = env.step(rng.integers(0, 5, n))
        ended = np.flatnonzero(term | trunc)
        for b in ended:  # a new episode: fresh memory on both sides
            mems[b] = FireMemory(core.kind[b], fov)
    assert checked_fire > 0, "no seen fire in the crops: the test would not catch a broken memory"


def test_seen_fire_plan_channels_and_reset() -> None:
    env = FireEnv(
        plan="paper", sensors=("seen_fire", "local_map"), fire_coverage=0.3, local_map_radius=SEEN_FIRE_RADIUS
    )
    obs, _ = env.reset(seed=5)
    # plan channels equal local_map's wall and stairs channels (same crop and rotation)
    np.testing.assert_array_equal(obs["seen_fire"][0], obs["local_map"][0])
    np.testing.assert_array_equal(obs["seen_fire"][2], obs["local_map"][2])
    assert obs["seen_fire"][5].sum() > 0  # it sees something at step 0
    first = obs["seen_fire"].copy()
    for _ in range(4):  # a full turn in place: the camera sweeps all round, back to the first heading
        obs, *_ = env.step(2)
    assert obs["seen_fire"][5].sum() > first[5].sum()  # the memory grew while turning
    obs2, _ = env.reset(seed=5)
    np.testing.assert_array_equal(obs2["seen_fire"], first)  # reset cleared it: what step 0 saw, nothing more
    assert env.observation_space["seen_fire"].contains(obs2["seen_fire"])


def test_seen_fire_rejects_bad_fov() -> None:
    with pytest.raises(ValueError, match="camera_fov_deg"):
        env = FireEnv(plan="paper", sensors=("seen_fire",), camera_fov_deg=400.0)
        env.reset(seed=0)
