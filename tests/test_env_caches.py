"""The seen_waypoint route cache is exact: the vector equals a fresh search on every step (resets included)."""

from __future__ import annotations

import numpy as np

import firenav
from firenav.sensors.route import _UNREACHABLE, _WALK, WAYPOINT_FIELDS, _waypoint
from firenav.sensors.seen_fire import _belief_distance


def _fresh(sensor, core) -> np.ndarray:
    """seen_waypoint recomputed from scratch (the uncached rule)."""
    field = np.empty_like(core.dist)
    _belief_distance(core.kind, sensor.belief, core.target, _WALK, field)
    out = np.empty((core.num_envs, len(WAYPOINT_FIELDS) + 1), np.float32)
    _waypoint(core.kind, field, core.pos, core.heading, out[:, :-1])
    b = np.arange(core.num_envs)
    reach = field[b, core.pos[:, 0], core.pos[:, 1], core.pos[:, 2]] < _UNREACHABLE
    out[:, -1] = ~reach
    for i in np.flatnonzero(~reach):
        tmp = np.empty((1, len(WAYPOINT_FIELDS)), np.float32)
        _waypoint(core.kind[i : i + 1], core.dist[i : i + 1], core.pos[i : i + 1], core.heading[i : i + 1], tmp)
        out[i, :-1] = tmp[0]
    return out


def test_cached_route_equals_fresh_search() -> None:
    vec = firenav.make_vec(
        "firenav/Building-v0", 6, plan="tiny", sensors=("seen_waypoint",), fire_coverage=(0.3, 0.8), max_steps=60
    )
    obs, _ = vec.reset(seed=3)
    sensor = vec.sensors[0]
    rng = np.random.default_rng(0)
    resets = 0
    changed = 0
    prev = obs["seen_waypoint"].copy()
    for _ in range(200):
        obs, _, term, trunc, _ = vec.step(rng.integers(0, 5, 6))
        resets += int((term | trunc).sum())
        np.testing.assert_array_equal(obs["seen_waypoint"], _fresh(sensor, vec.core))
        changed += int((obs["seen_waypoint"] != prev).any(axis=1).sum())
        prev = obs["seen_waypoint"].copy()
    assert resets > 0 and changed > 0  # the check covered episode starts and routes that moved
    # a restored state rebuilds the cache: same vector as the env it came from
    twin = firenav.make_vec(
        "firenav/Building-v0", 6, plan="tiny", sensors=("seen_waypoint",), fire_coverage=(0.3, 0.8), max_steps=60
    )
    twin.reset(seed=99)
    twin.step(np.zeros(6, np.int64))
    twin.load_state_dict(vec.state_dict())
    a = rng.integers(0, 5, 6)
    np.testing.assert_array_equal(vec.step(a)[0]["seen_waypoint"], twin.step(a)[0]["seen_waypoint"])


class _NoCache(dict):
    """A fire cache that never keeps anything (every episode's fire is developed afresh)."""

    def __setitem__(self, key, value) -> None:
        pass


def test_pool_fire_cache_changes_nothing() -> None:
    probe = firenav.make_vec("firenav/Building-v0", 1, plan="tiny", sensors=("pose",), fire_coverage=(0.2, 0.6))
    pool = [probe.core.draw_episode(0, np.random.default_rng(s))[0] for s in (11, 12)]

    def make(cache: bool):
        env = firenav.make_vec(
            "firenav/Building-v0", 4, plan="tiny", sensors=("pose",), autoreset_mode="SameStep", max_steps=25
        )
        env.set_episode_pool(pool)
        if not cache:
            env._fire_cache = _NoCache()
        env.reset(seed=5)
        return env

    a, b = make(True), make(False)
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(120):
        act = rng.integers(0, 5, 4)
        ra, rb = a.step(act), b.step(act)
        ends += int((ra[2] | ra[3]).sum())
        np.testing.assert_array_equal(a.core.burn, b.core.burn)
        np.testing.assert_array_equal(a.core.temp, b.core.temp)
        np.testing.assert_array_equal(ra[1], rb[1])
    assert ends > 4 and len(a._fire_cache) == 2  # episodes restarted from the cache, and it holds the pool
