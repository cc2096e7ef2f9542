"""The Gymnasium shells: API conformance, action semantics, rewards, termination, determinism, vector env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import firenav
from firenav.env import ENV_IDS, FireEnv, make_vec
from firenav.env import kernels as AK
from firenav.fire.kernels import BURNING

FWD, BACK, LEFT, RIGHT, JUMP = range(5)
N, E, S, W = range(4)


def quiet_env(building, **kw) -> FireEnv:
    """No fire unless a test sets it: contact and motion tests on a known scene."""
    kw.setdefault("fire_coverage", 0.0)
    kw.setdefault("flareups", 0)
    return FireEnv(plan=building, **kw)


def place(env: FireEnv, start, heading, target=(0, 1, 7)):
    return env.reset(seed=0, options={"start": start, "target": target, "heading": heading})


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_env_checkers_pass(env_id):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, fire_coverage=0.3).unwrapped
    check_env(env, skip_render_check=False)
    sb3_check_env(env, warn=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_registered_env_runs_an_episode(env_id):
    env = gym.make(env_id, fire_coverage=0.4, max_steps=50)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    for _ in range(50):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        if term or trunc:
            break
    assert info["outcome"] in ("success", "burnt", "incapacitated", "timeout")


def test_forward_back_turns_and_bumps(two_floor):
    env = quiet_env(two_floor)
    place(env, (0, 2, 2), E)
    _, _, _, _, info = env.step(FWD)
    assert info["position"] == (0, 2, 3) and info["heading"] == E
    _, _, _, _, info = env.step(BACK)
    assert info["position"] == (0, 2, 2) and info["heading"] == E
    _, _, _, _, info = env.step(LEFT)
    assert info["heading"] == N
    _, _, _, _, info = env.step(FWD)
    assert info["position"] == (0, 1, 2)
    _, _, _, _, info = env.step(FWD)  # wall ahead: bump, stay
    assert info["position"] == (0, 1, 2) and info["bumps"] == 1
    _, _, _, _, info = env.step(RIGHT)
    _, _, _, _, info = env.step(RIGHT)
    assert info["heading"] == S


def test_jump_over_furniture_and_blocked_jump(two_floor):
    env = quiet_env(two_floor)
    place(env, (0, 1, 3), E)  # furniture at (0, 1, 4), floor at (0, 1, 5)
    _, _, _, _, info = env.step(FWD)  # furniture blocks walking
    assert info["position"] == (0, 1, 3) and info["bumps"] == 1
    _, _, _, _, info = env.step(JUMP)
    assert info["position"] == (0, 1, 5)
    _, _, _, _, info = env.step(LEFT)  # facing N: wall, nothing to jump
    _, _, _, _, info = env.step(JUMP)
    assert info["position"] == (0, 1, 5) and info["bumps"] == 2


def test_jump_on_stairs_changes_floor_both_ways(two_floor):
    env = quiet_env(two_floor)
    place(env, (0, 3, 1), N)
    _, _, _, _, info = env.step(JUMP)
    assert info["position"] == (1, 3, 1)
    _, _, _, _, info = env.step(JUMP)
    assert info["position"] == (0, 3, 1)


def test_reaching_target_gives_plus_ten_and_terminates(two_floor):
    env = quiet_env(two_floor)
    place(env, (0, 1, 6), E, target=(0, 1, 7))
    _, r, term, trunc, info = env.step(FWD)
    assert r == 10.0 and term and not trunc and info["outcome"] == "success"
    with pytest.raises(RuntimeError, match="reset"):
        env.step(FWD)


def test_stepping_into_fire_burns(two_floor):
    env = quiet_env(two_floor)
    place(env, (0, 2, 2), E)
    env.core.burn[0, 0, 2, 3] = BURNING
    _, r, term, _, info = env.step(FWD)
    assert r == -10.0 and term and info["outcome"] == "burnt"


def test_jumping_over_burning_furniture_burns(two_floor):
    env = quiet_env(two_floor)
    place(env, (0, 1, 3), E)
    env.core.burn[0, 0, 1, 4] = BURNING
    _, r, term, _, info = env.step(JUMP)
    assert info["position"] == (0, 1, 5) and term and r == -10.0 and info["outcome"] == "burnt"


def test_fire_spreading_onto_agent_burns(two_floor):
    env = quiet_env(two_floor, fire_coverage=1.0, initial_fire_fraction=0.0, ignitions=0)
    place(env, (0, 2, 2), E)
    env.core.burn[0, 0, 1:4, 1:4] = BURNING  # surround the agent's cell
    env.core.burn[0, 0, 2, 2] = 0
    env.core.coverage_now[0] = 0.0
    outcome = None
    for _ in range(200):
        _, r, term, _, info = env.step(LEFT)  # turning in place: only the fire can end this
        if term:
            outcome = info["outcome"]
            break
    assert outcome == "burnt" and r == -10.0


def test_heat_dose_incapacitates(two_floor):
    env = quiet_env(two_floor, max_steps=10_000)
    place(env, (0, 2, 2), E)
    steps = 0
    term = False
    while not term and steps < 1000:
        env.core.temp[0, 0] = 200.0  # hot gas over the whole floor, no flame
        _, r, term, _, info = env.step(LEFT)
        steps += 1
    # ISO 13571: t_conv = 4.1e8 * T^-3.61 min: 121 one-second steps at 200 C; the gas loses 1.5 % of its
    # excess over ambient within each step before the dose is taken, so T is between 195 and 200 C
    fastest = 4.1e8 * 200.0**-3.61 * 60.0
    slowest = 4.1e8 * 195.0**-3.61 * 60.0
    assert info["outcome"] == "incapacitated" and r == -10.0
    assert fastest - 1 <= steps <= slowest + 1


def test_timeout_truncates(two_floor):
    env = quiet_env(two_floor, max_steps=5)
    place(env, (0, 2, 2), E)
    for _ in range(5):
        _, _, term, trunc, info = env.step(LEFT)
    assert trunc and not term and info["outcome"] == "timeout" and info["steps"] == 5


def test_shaping_terms(two_floor):
    env = quiet_env(two_floor, step_cost=0.01, bump_cost=0.1, progress_coef=0.5)
    place(env, (0, 2, 5), E, target=(0, 1, 7))
    _, r, _, _, info = env.step(FWD)  # one move closer
    assert r == pytest.approx(-0.01 + 0.5)
    _, r, _, _, _ = env.step(LEFT)
    assert r == pytest.approx(-0.01)
    _, r, _, _, _ = env.step(FWD)  # to (0,1,6): closer
    _, r, _, _, _ = env.step(FWD)  # wall: bump
    assert r == pytest.approx(-0.01 - 0.1)


def test_info_keys_and_types():
    env = gym.make("firenav/PaperBuilding-v0", fire_coverage=0.3)
    _, info = env.reset(seed=1)
    for key in ("outcome", "fire_coverage", "heat_dose", "distance_to_target", "position", "target"):
        assert key in info
    assert info["outcome"] is None and info["distance_to_target"] > 0
    assert 0.0 < info["fire_coverage"] <= 0.3 + 0.02


def test_same_seed_same_episode_different_seed_differs():
    def roll(seed):
        env = gym.make("firenav/PaperBuilding-v0", fire_coverage=0.5)
        obs, info = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = [info["start"], info["target"]]
        for _ in range(40):
            obs, r, term, trunc, info = env.step(int(rng.integers(5)))
            out.append((info["position"], r, round(info["fire_coverage"], 6), obs["local_map"].sum()))
            if term or trunc:
                break
        return out, env.unwrapped.core.burn.copy()

    a, burn_a = roll(7)
    b, burn_b = roll(7)
    c, burn_c = roll(8)
    assert a == b and np.array_equal(burn_a, burn_b)
    assert a != c


@pytest.mark.parametrize("n", [4, 12])  # 12 >= PARALLEL_MIN_BATCH: the threaded kernel with per-thread scratch
def test_vector_env_equals_single_envs_across_autoresets(n):
    kw = dict(fire_coverage=0.5, max_steps=30)
    vec = make_vec("firenav/PaperBuilding-v0", n, **kw)
    singles = [gym.make("firenav/PaperBuilding-v0", **kw) for _ in range(n)]
    vobs, _ = vec.reset(seed=100)
    sobs = [e.reset(seed=100 + i)[0] for i, e in enumerate(singles)]
    for i, o in enumerate(sobs):
        for k in o:
            np.testing.assert_array_equal(vobs[k][i], o[k], err_msg=f"reset env {i} key {k}")
    rng = np.random.default_rng(1)
    need_reset = [False] * n
    for step in range(80):  # several episodes per env (max_steps=30)
        acts = rng.integers(0, 5, n)
        vobs, vr, vterm, vtrunc, vinfo = vec.step(acts)
        for i, e in enumerate(singles):
            if need_reset[i]:  # NEXT_STEP autoreset: this step resets env i
                o, _ = e.reset()
                r, term, trunc = 0.0, False, False
            else:
                o, r, term, trunc, _ = e.step(int(acts[i]))
            need_reset[i] = term or trunc
            for k in o:
                np.testing.assert_array_equal(vobs[k][i], o[k], err_msg=f"step {step} env {i} key {k}")
            assert vr[i] == pytest.approx(r) and vterm[i] == term and vtrunc[i] == trunc
            core = e.unwrapped.core
            np.testing.assert_array_equal(vec.core.temp[i], core.temp[0], err_msg=f"step {step} env {i} temp")
            np.testing.assert_array_equal(vec.core.smoke[i], core.smoke[0], err_msg=f"step {step} env {i} smoke")
    assert vec.observation_space.contains(vobs)


def test_vector_env_with_buildings_regenerated_per_episode_equals_single_envs():
    """Prefetched episodes carry their own (regenerated) building: the vector env still matches single envs."""
    n = 3
    kw = dict(
        plan=None,
        regenerate_each_episode=True,
        generator={"seed": 0, "floors": 2, "height": 15, "width": 25},
        fire_coverage=0.4,
        max_steps=15,
    )
    vec = make_vec("firenav/Building-v0", n, **kw)
    singles = [FireEnv(**kw) for _ in range(n)]
    vobs, _ = vec.reset(seed=11)
    for i, e in enumerate(singles):
        e.reset(seed=11 + i)
    rng = np.random.default_rng(2)
    need_reset = [False] * n
    for step in range(50):  # three episodes or more per env
        acts = rng.integers(0, 5, n)
        vobs, vr, vterm, vtrunc, _ = vec.step(acts)
        for i, e in enumerate(singles):
            if need_reset[i]:
                o, _ = e.reset()
                term = trunc = False
            else:
                o, _, term, trunc, _ = e.step(int(acts[i]))
            need_reset[i] = term or trunc
            np.testing.assert_array_equal(vec.core.kind[i], e.core.kind[0], err_msg=f"step {step} env {i} building")
            for k in o:
                np.testing.assert_array_equal(vobs[k][i], o[k], err_msg=f"step {step} env {i} key {k}")


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_vector_prefetch_is_invisible_to_explicit_resets_and_checkpoints(mode):
    """Autoresets draw each env's next episode ahead of time (and develop its fire); the generator states a
    checkpoint saves, and an explicit reset with options in mid-run, must be as if nothing had been drawn."""
    n = 3
    kw = dict(fire_coverage=0.5, max_steps=25)
    vec = make_vec("firenav/PaperBuilding-v0", n, autoreset_mode=mode, **kw)
    singles = [FireEnv(plan="paper", **kw) for _ in range(n)]
    vec.reset(seed=7)
    for i, e in enumerate(singles):
        e.reset(seed=7 + i)
    rng = np.random.default_rng(3)
    need_reset = [False] * n
    for _ in range(200):  # until an env holds a prefetched episode (when another env's reset drew it)
        if any(nxt is not None for nxt in vec._next):
            break
        acts = rng.integers(0, 5, n)
        vec.step(acts)
        for i, e in enumerate(singles):
            if mode == "NextStep" and need_reset[i]:
                e.reset()
                need_reset[i] = False
                continue
            _, _, term, trunc, _ = e.step(int(acts[i]))
            if mode == "SameStep" and (term or trunc):
                e.reset()
            need_reset[i] = term or trunc
    assert any(nxt is not None for nxt in vec._next), "no episode was prefetched: the test tests nothing"
    for i, (state, e) in enumerate(zip(vec.rng_states(), singles, strict=True)):
        assert state == e.np_random.bit_generator.state, f"env {i}: checkpointed generator state is ahead"
    target = tuple(int(x) for x in vec.core.building.targets[5])
    opts = [{"coverage": 0.6}, {"target": target}, None]
    vobs, vinfo = vec.reset(options=opts)
    for i, e in enumerate(singles):
        o, info = e.reset(options=opts[i])
        for k in o:
            np.testing.assert_array_equal(vobs[k][i], o[k], err_msg=f"env {i} key {k}")
        assert vinfo["episode_seed"][i] == info["episode_seed"] and tuple(vinfo["target"][i]) == tuple(info["target"])
        np.testing.assert_array_equal(vec.core.burn[i], e.core.burn[0], err_msg=f"env {i} fire")
    assert all(nxt is None for nxt in vec._next)


def test_vector_same_step_autoreset_gives_final_obs(two_floor):
    vec = make_vec(
        "firenav/Building-v0", 2, plan=two_floor, fire_coverage=0.0, flareups=0, max_steps=3, autoreset_mode="SameStep"
    )
    vec.reset(seed=0)
    for _ in range(2):
        _, _, _, trunc, info = vec.step(np.array([2, 2]))
        assert not trunc.any()
    obs, _, _, trunc, info = vec.step(np.array([2, 2]))
    assert trunc.all() and info["_final_obs"].all()
    assert (info["final_info"]["outcome"] == "timeout").all()
    assert (info["steps"] == 0).all()  # already reset


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"fire_coverage": 1.5}, "fire_coverage"),
        ({"fire_coverage": -0.1}, "fire_coverage"),
        ({"sensors": ("pose", "sonar")}, "unknown sensor 'sonar'"),
        ({"max_steps": 0}, "max_steps"),
        ({"fire_steps_per_agent_step": 0}, "fire_steps_per_agent_step"),
        ({"render_mode": "ascii"}, "render_mode"),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FireEnv(plan="tiny", **kwargs)


def test_unknown_kwarg_is_named():
    with pytest.raises(TypeError, match="fire_covrage"):
        FireEnv(plan="tiny", fire_covrage=0.2)


@pytest.mark.parametrize("action", [5, -1, 1.5, "forward", None])
def test_bad_action_is_named(action):
    env = FireEnv(plan="tiny")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_vector_bad_action_names_index():
    vec = make_vec("firenav/Building-v0", 3, plan="tiny")
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions\[1\]"):
        vec.step(np.array([0, 7, 0]))


def test_plan_without_targets_is_rejected(two_floor):
    no_targets = firenav.Building(two_floor.kind, targets=np.zeros((0, 3)), starts=two_floor.starts, name="empty")
    with pytest.raises(ValueError, match="no target"):
        FireEnv(plan=no_targets)


def test_bad_reset_options(two_floor):
    env = quiet_env(two_floor)
    with pytest.raises(ValueError, match="target"):
        env.reset(options={"target": (0, 0, 0)})  # a wall
    with pytest.raises(ValueError, match="heading"):
        env.reset(options={"heading": 7})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"goal": (0, 1, 7)})


def test_rgb_render_shows_all_floors(two_floor):
    env = quiet_env(two_floor, render_mode="rgb_array", render_scale=4)
    place(env, (0, 2, 2), E)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    # top-down part: 2 floors of 9 columns + 1 gap column, 4 px per cell
    assert frame.shape[1] >= (2 * 9 + 1) * 4 and frame.shape[0] >= 5 * 4


def test_regenerated_buildings_per_episode():
    env = FireEnv(
        plan=None, regenerate_each_episode=True, generator={"seed": 0, "floors": 2, "height": 15, "width": 25}
    )
    env.reset(seed=0)
    k0 = env.core.kind[0].copy()
    env.reset()
    assert not np.array_equal(k0, env.core.kind[0])


def test_outcome_names_cover_codes():
    assert AK.OUTCOME_NAMES[AK.SUCCESS] == "success" and AK.OUTCOME_NAMES[AK.TIMEOUT] == "timeout"


def test_human_render_opens_a_window_offscreen(two_floor):
    env = quiet_env(two_floor, render_mode="human")  # SDL_VIDEODRIVER=dummy (conftest): no screen needed
    place(env, (0, 2, 2), E)
    env.step(FWD)
    assert env._window is not None and env._window.screen.get_size()[0] > 0
    env.close()
    assert env._window is None


def test_local_map_is_egocentric(two_floor):
    env = quiet_env(two_floor, local_map_radius=5)
    obs, _ = place(env, (0, 2, 2), E, target=(0, 1, 7))
    m = obs["local_map"]
    R = 5
    # facing east: 'ahead' is +col, 'right' is +row (south)
    assert m[1, R - 2, R - 1] == 1.0  # furniture at (0, 1, 4): 2 ahead, 1 to the left
    assert m[6, R - 5, R - 1] == 1.0 and m[6].sum() == 1.0  # target at (0, 1, 7)
    assert m[0, R, R + 2] == 1.0 and m[0, R, R + 1] == 0.0  # outer wall 2 to the right (row 4), floor at row 3
    assert m[2, R, R - 1] == 0.0 and m[2, R + 1, R + 1] == 1.0  # stairs up at (0, 3, 1): 1 behind, 1 right
    env.core.burn[0, 0, 2, 3] = 1
    env.step(LEFT)
    env.step(RIGHT)
    m = env._obs()["local_map"]
    assert m[3, R - 1, R] == 1.0 and m[3].sum() == 1.0


def test_heat_dose_shaping_and_vitals(two_floor):
    env = quiet_env(two_floor, heat_dose_coef=10.0, sensors=("pose", "vitals"))
    place(env, (0, 2, 2), E)
    env.core.temp[0, 0] = 200.0
    obs, r, _, _, info = env.step(LEFT)
    assert r == pytest.approx(-10.0 * info["heat_dose"], rel=1e-6) and r < 0
    assert obs["vitals"][0] == pytest.approx(info["heat_dose"], rel=1e-5)
    assert 0.2 < obs["vitals"][1] < 0.25  # ~197 C of a 20..850 C span
