"""The env's parts on their own: motion rules, reward stage, nested config, vector env state, atomic writes."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

import firenav
from firenav.env import kernels as AK
from firenav.env.config import (
    CAMERA_KEYS,
    FIRE_KEYS,
    FLAT_KEYS,
    REWARD_KEYS,
    CameraConfig,
    EnvConfig,
    FireConfig,
    RewardConfig,
    known_keys,
)
from firenav.env.reward import RewardParams, step_reward
from firenav.io import atomic_dir, atomic_open, atomic_path, atomic_write_json, atomic_write_text, read_atomic_dir
from firenav.world import motion
from firenav.world.builtin import paper_building


def test_motion_transition_is_what_the_env_and_the_planner_graph_do():
    from firenav.env import FireEnv
    from firenav.planners.graph import state_graph

    b = paper_building()
    g = state_graph(b)
    env = FireEnv(plan="paper", fire_coverage=0.0, flareups=0, sensors=("pose",))
    rng = np.random.default_rng(0)
    walk = np.argwhere(b.walkable)
    for i in rng.choice(len(walk), 60, replace=False):
        f, r, c = (int(x) for x in walk[i])
        h = int(rng.integers(4))
        for a in range(motion.NUM_ACTIONS):
            env.reset(seed=1, options={"start": (f, r, c), "heading": h, "target": tuple(b.targets[0])})
            obs, *_ = env.step(a)
            f2, r2, c2, h2, jr, jc, ok = motion.transition(b.kind, f, r, c, h, a)
            assert tuple(obs["pose"]) == (f2, r2, c2, h2)
            assert g.step(g.state(f, r, c, h), a) == g.state(f2, r2, c2, h2)
            assert ok == (g.state(f2, r2, c2, h2) != g.state(f, r, c, h))
            assert (jr >= 0) == (a == motion.JUMP and ok and f2 == f)


def test_motion_names_and_re_exports():
    assert motion.ACTION_NAMES[motion.JUMP] == "jump" and len(motion.ACTION_NAMES) == motion.NUM_ACTIONS
    assert AK.FORWARD == motion.FORWARD and AK.DR is motion.DR and AK.DC is motion.DC
    assert [(int(motion.DR[h]), int(motion.DC[h])) for h in range(4)] == [(-1, 0), (0, 1), (1, 0), (0, -1)]
    with pytest.raises(ValueError):
        motion.DR[0] = 5  # read-only: numba freezes globals, so a change would never reach the kernels


def test_step_reward_terms():
    rp = RewardParams(10.0, -10.0, -9.0, 0.01, 0.02, 0.5, 0.3, 2.0, 4.0)
    assert step_reward(rp, int(AK.SUCCESS), False, 0.0, 5.0, 4.0, 10.0) == pytest.approx(10.0 - 0.01 + 0.5)
    assert step_reward(rp, int(AK.BURNT), True, 0.0, 5.0, 5.0, 0.0) == pytest.approx(-10.0 - 0.03 - 0.3)
    r = step_reward(rp, int(AK.INCAPACITATED), False, 0.25, 3.0, 4.0, 1.0)
    assert r == pytest.approx(-9.0 - 0.01 - 4.0 * 0.25 - 0.5 - 0.3 * 0.5)
    assert step_reward(rp, int(AK.RUNNING), False, 0.0, -1.0, 4.0, 10.0) == pytest.approx(
        -0.01
    )  # unreachable: no progress


def test_reward_params_follow_reward_config_fields():
    assert RewardParams._fields == tuple(f.name for f in fields(RewardConfig))
    assert "heat_dose_coef" in REWARD_KEYS


def test_flat_and_nested_config_agree():
    flat = EnvConfig(
        fire_coverage=(0.2, 0.4),
        initial_fire_fraction=0.3,
        fire_params=firenav.fire.FireParams(),
        step_cost=0.02,
        heat_dose_coef=1.5,
        camera_fov_deg=60.0,
        camera_resolution=(24, 32),
    )
    nested = EnvConfig(
        fire=FireConfig(coverage=(0.2, 0.4), initial_fraction=0.3),
        reward={"step_cost": 0.02, "heat_dose_coef": 1.5},
        camera=CameraConfig(fov_deg=60.0, resolution=(24, 32)),
    )
    assert flat == nested
    assert flat.step_cost == 0.02 and flat.reward.step_cost == 0.02 and flat.camera_fov_deg == 60.0
    assert flat.initial_fire_fraction == 0.3 and flat.coverage_range == (0.2, 0.4)
    assert EnvConfig(**flat.flat()) == flat
    # a flat keyword overrides its field in a given section
    assert EnvConfig(reward=RewardConfig(step_cost=0.1), step_cost=0.3).step_cost == 0.3
    cfg = EnvConfig()
    cfg.bump_cost = 0.5
    assert cfg.reward.bump_cost == 0.5
    assert EnvConfig().reward is not EnvConfig().reward  # sections are never shared between configs


def test_key_lists_come_from_the_dataclasses():
    assert FIRE_KEYS == (
        "fire_coverage",
        "initial_fire_fraction",
        "ignitions",
        "flareups",
        "flareup_on_route",
        "flareup_window",
        "fire_steps_per_agent_step",
        "fire_params",
    )
    assert CAMERA_KEYS == ("camera_resolution", "camera_fov_deg", "thermal_netd_k", "thermal_gain")
    assert set(FLAT_KEYS) == set(FIRE_KEYS) | set(REWARD_KEYS) | set(CAMERA_KEYS)
    assert {"plan", "sensors", "max_steps", "heat_dose_coef", "fire"} <= set(known_keys())


def test_fire_section_builds_the_scenario():
    from firenav.fire.scenario import FireScenario

    sc = EnvConfig(fire_coverage=0.4, flareups=3, flareup_window=[2, 9], fire_steps_per_agent_step=2).fire.scenario()
    assert sc == FireScenario(coverage=0.4, flareups=3, flareup_window=(2, 9), fire_steps_per_agent_step=2)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"fire_coverag": 0.3}, "unknown environment argument"),
        ({"fire_coverage": 1.5}, "fire_coverage"),
        ({"near_fire_radius": 0.0}, "near_fire_radius"),
        ({"thermal_netd_k": -1.0}, "thermal_netd_k"),
        ({"thermal_gain": "agc"}, "thermal_gain"),
        ({"fire_steps_per_agent_step": 1.5}, "fire_steps_per_agent_step"),
        ({"reward": 3}, "RewardConfig"),
    ],
)
def test_bad_config_names_what_is_wrong(kwargs, match):
    with pytest.raises((TypeError, ValueError), match=match):
        EnvConfig.from_kwargs(**kwargs)


def test_config_survives_pickle():
    import pickle

    cfg = EnvConfig(step_cost=0.01, fire_coverage=0.2)
    assert pickle.loads(pickle.dumps(cfg)) == cfg


def test_vector_env_state_dict_resumes_exactly():
    kw = {"fire_coverage": (0.2, 0.6), "max_steps": 25, "sensors": ("pose", "pointgoal", "local_map", "waypoint")}
    rng = np.random.default_rng(3)
    actions = rng.integers(5, size=(80, 4))
    a = firenav.make_vec("firenav/PaperBuilding-v0", 4, **kw)
    a.reset(seed=11)
    for act in actions[:30]:
        a.step(act)
    state = a.state_dict()
    ref = [a.step(act) for act in actions[30:]]
    b = firenav.make_vec("firenav/PaperBuilding-v0", 4, **kw)
    b.load_state_dict(state)
    got = [b.step(act) for act in actions[30:]]
    assert any(r[2].any() or r[3].any() for r in ref)  # episodes ended (and autoreset) after the snapshot
    for (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) in zip(ref, got, strict=True):
        for k in o1:
            np.testing.assert_array_equal(o1[k], o2[k])
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(te1, te2)
        np.testing.assert_array_equal(tr1, tr2)
        np.testing.assert_array_equal(i1["episode_seed"], i2["episode_seed"])
    other = firenav.make_vec("firenav/Building-v0", 4, **kw)
    with pytest.raises(ValueError, match="other buildings"):
        other.load_state_dict(state)


def _continue_both(kw: dict, actions: np.ndarray, split: int, env_id: str = "firenav/Building-v0"):
    a = firenav.make_vec(env_id, actions.shape[1], **kw)
    a.reset(seed=5)
    for act in actions[:split]:
        a.step(act)
    state = a.state_dict()
    ref = [a.step(act) for act in actions[split:]]
    b = firenav.make_vec(env_id, actions.shape[1], **kw)
    b.load_state_dict(state)
    got = [b.step(act) for act in actions[split:]]
    for (o1, r1, *_), (o2, r2, *_) in zip(ref, got, strict=True):
        for k in o1:
            np.testing.assert_array_equal(o1[k], o2[k], err_msg=k)
        np.testing.assert_array_equal(r1, r2)
    return state, ref


def test_state_dict_keeps_stateful_sensors():
    """Thermal gain control, the seen-fire memory and the target view continue exactly (they restarted before:
    a resumed camera run drifted from the uninterrupted one)."""
    kw = {
        "plan": "paper",
        "fire_coverage": (0.5, 0.7),
        "max_steps": 40,
        "camera_resolution": 32,
        "sensors": ("thermal", "seen_fire", "seen_waypoint", "target_view"),
    }
    actions = np.random.default_rng(1).integers(5, size=(45, 3))
    state, ref = _continue_both(kw, actions, split=25)
    assert set(state["sensors"]["seen_fire"]) == {"belief", "heat", "seen"}
    assert state["sensors"]["seen_fire"]["seen"].any()
    assert set(state["sensors"]["thermal"]) == {"gain", "hot_fraction", "keys"}
    assert not any(k.startswith("_") for k in state["core"])  # kernel scratch is not state


def test_state_dict_carries_regenerated_buildings():
    kw = {
        "plan": None,
        "regenerate_each_episode": True,
        "generator": {"floors": 1, "height": 13, "width": 17, "seed": 0},
        "max_steps": 12,
        "sensors": ("pointgoal", "waypoint", "local_map"),
    }
    actions = np.random.default_rng(2).integers(5, size=(40, 3))
    state, ref = _continue_both(kw, actions, split=20)
    assert len(state["buildings"]) == 3 and len({t for t in state["buildings"]}) > 1
    assert any(r[2].any() or r[3].any() for r in ref)  # new buildings were drawn after the snapshot
    broken = dict(state, buildings=state["buildings"][:2])
    with pytest.raises(ValueError, match="2 saved buildings for 3 envs"):
        firenav.make_vec("firenav/Building-v0", 3, **kw).load_state_dict(broken)


def test_atomic_dir_swaps_whole_folders(tmp_path):
    d = tmp_path / "state"
    with atomic_dir(d) as tmp:
        (tmp / "a.txt").write_text("1")
    assert (d / "a.txt").read_text() == "1" and read_atomic_dir(d) == d
    with pytest.raises(RuntimeError), atomic_dir(d) as tmp:
        (tmp / "a.txt").write_text("half")
        raise RuntimeError("boom")
    assert (d / "a.txt").read_text() == "1" and not (tmp_path / "state.tmp").exists()
    d.rename(tmp_path / "state.old")  # a swap cut between its two renames
    assert read_atomic_dir(d) == tmp_path / "state.old"
    assert read_atomic_dir(tmp_path / "nothing") is None


def test_atomic_writes_keep_the_old_file_on_error(tmp_path):
    p = tmp_path / "sub" / "x.json"
    atomic_write_json(p, {"a": 1})
    assert p.read_text() == '{\n  "a": 1\n}\n'
    with pytest.raises(RuntimeError), atomic_open(p, "w") as fh:
        fh.write("half")
        raise RuntimeError("boom")
    assert p.read_text() == '{\n  "a": 1\n}\n'
    with atomic_path(tmp_path / "arr.npz") as tmp:
        assert tmp.suffix == ".npz"
        np.savez(tmp, x=np.arange(3))
    np.testing.assert_array_equal(np.load(tmp_path / "arr.npz")["x"], np.arange(3))
    atomic_write_text(tmp_path / "t.txt", "a\nb")
    assert sorted(q.name for q in tmp_path.iterdir()) == ["arr.npz", "sub", "t.txt"]  # no temp files left
    assert [q.name for q in (tmp_path / "sub").iterdir()] == ["x.json"]


def test_atomic_writes_get_ordinary_file_permissions(tmp_path) -> None:
    """A result written atomically is readable like one written with open() (mkstemp alone makes it 0600)."""
    import os

    from firenav.io import atomic_write_text

    mask = os.umask(0o022)
    try:
        p = atomic_write_text(tmp_path / "r.json", "{}\n")
        assert (os.stat(p).st_mode & 0o777) == 0o644
        # a writer that replaces the temporary file with a private one of its own (safetensors does)
        import torch

        from firenav.agents.dqn.checkpoint import save_checkpoint

        save_checkpoint(str(tmp_path / "m.safetensors"), {"w": torch.zeros(2)}, {})
        assert (os.stat(tmp_path / "m.safetensors").st_mode & 0o777) == 0o644
    finally:
        os.umask(mask)
