"""The env's fast paths are exact: the seen-fire visibility table, the memory shared by seen_fire and
seen_waypoint, and SAME_STEP autoreset re-observing only the reset envs (docs/PERFORMANCE.md)."""

from __future__ import annotations

import numpy as np

import firenav
from firenav.env.fire_env import FireEnv
from firenav.sensors.base import observe_all
from firenav.sensors.seen_fire import SENSE_RADIUS, VIEW_RANGE, visibility_table
from firenav.world.visibility import mark_visible

OBSERVED = ("thermal", "seen_fire", "vitals", "pointgoal", "waypoint", "seen_waypoint", "fire_waypoint")


def test_visibility_table_is_mark_visible() -> None:
    env = FireEnv(plan="paper", sensors=("seen_fire",))
    kind = env.core.kind[0]
    cos_half = env.sensors[0].cos_half
    start, rows, cols = visibility_table(kind, cos_half, VIEW_RANGE, SENSE_RADIUS)
    nf, nh, nw = kind.shape
    rng = np.random.default_rng(0)
    now = np.zeros(kind.shape, np.bool_)
    walls_seen = 0
    for f, r, c, h in zip(
        rng.integers(nf, size=300),
        rng.integers(nh, size=300),
        rng.integers(nw, size=300),
        rng.integers(4, size=300),
        strict=True,
    ):
        now[:] = False
        mark_visible(kind, int(f), int(r), int(c), int(h), cos_half, VIEW_RANGE, SENSE_RADIUS, now)
        p = ((f * nh + r) * nw + c) * 4 + h
        got = np.zeros(kind.shape, np.bool_)
        got[f, rows[start[p] : start[p + 1]], cols[start[p] : start[p + 1]]] = True
        np.testing.assert_array_equal(got, now, err_msg=f"pose {(f, r, c, h)}")
        walls_seen += int(now.sum())
    assert walls_seen > 300  # poses saw cells: the comparison was not between empty sets


def _run(mode: str, sensors, num_envs: int = 5, steps: int = 90, **kw):
    v = firenav.make_vec(
        "firenav/PaperBuilding-v0",
        num_envs,
        autoreset_mode=mode,
        sensors=sensors,
        camera_resolution=16,
        max_steps=40,
        fire_coverage=(0.5, 0.9),
        **kw,
    )
    obs, _ = v.reset(seed=21)
    rng = np.random.default_rng(5)
    out, resets = [obs], 0
    for _ in range(steps):
        obs, _, te, tr, info = v.step(rng.integers(0, 5, num_envs))
        if mode == "SameStep" and 0 < (te | tr).sum() < num_envs:
            resets += 1
            # the rows path (only the reset envs re-observed) equals observing every env afresh
            full = observe_all(v.sensors, v.core)
            for k in obs:
                np.testing.assert_array_equal(obs[k], full[k], err_msg=k)
            for k in obs:
                assert not np.shares_memory(obs[k], info["final_obs"][k])
        out.append(obs)
    return out, resets


def test_same_step_rows_equal_a_full_observation() -> None:
    _, resets = _run("SameStep", OBSERVED)
    assert resets >= 3  # steps on which some envs, not all, were reset


def test_shared_memory_equals_separate_sensors() -> None:
    both, _ = _run("SameStep", ("seen_fire", "seen_waypoint"))
    alone_fire, _ = _run("SameStep", ("seen_fire",))
    alone_wp, _ = _run("SameStep", ("seen_waypoint",))
    for a, f, w in zip(both, alone_fire, alone_wp, strict=True):
        np.testing.assert_array_equal(a["seen_fire"], f["seen_fire"])
        np.testing.assert_array_equal(a["seen_waypoint"], w["seen_waypoint"])


def test_regenerated_buildings_skip_the_table_and_agree() -> None:
    """Buildings regenerated per episode read mark_visible directly; same memory as a table-built env would."""
    v = firenav.make_vec(
        "firenav/Building-v0", 3, plan=None, sensors=("seen_fire",), regenerate_each_episode=True, max_steps=20
    )
    v.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(30):
        v.step(rng.integers(0, 5, 3))
    st = v.sensors[0]._store
    assert st.table is None and not st.use_table.any()
    seen = st.seen.copy()
    # the same poses through a table made from each env's plan give the same cells
    for b in range(3):
        kind = v.core.kind[b]
        start, rows, cols = visibility_table(kind, v.sensors[0].cos_half, VIEW_RANGE, SENSE_RADIUS)
        f, r, c = v.core.pos[b]
        p = ((f * kind.shape[1] + r) * kind.shape[2] + c) * 4 + v.core.heading[b]
        assert seen[b, f, rows[start[p] : start[p + 1]], cols[start[p] : start[p + 1]]].all()


def test_fire_waypoint_search_stopped_at_the_agent_equals_the_whole_field() -> None:
    """fire_waypoint's search stops at the agent's layer; the vector equals the one read off the whole field."""
    from firenav.fire.kernels import BURNING
    from firenav.sensors.route import cut_off_waypoint
    from firenav.world.geodesic import distance_field

    v = firenav.make_vec(
        "firenav/PaperBuilding-v0", 4, sensors=("fire_waypoint",), fire_coverage=(0.4, 0.8), max_steps=30
    )
    obs, _ = v.reset(seed=8)
    rng = np.random.default_rng(2)
    cut = 0
    for _ in range(60):
        core = v.core
        field = np.stack(
            [distance_field(core.kind[b], core.target[b : b + 1], core.burn[b] == BURNING) for b in range(4)]
        )
        want = cut_off_waypoint(core, field, np.arange(4))
        np.testing.assert_array_equal(obs["fire_waypoint"], want)
        cut += int(want[:, -1].sum())
        obs, *_ = v.step(rng.integers(0, 5, 4))
    assert cut > 0  # some steps were cut off by the fire: both paths of the vector were compared
