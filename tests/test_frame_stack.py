"""FrameStack on the single env and on the vector env (both autoreset modes)."""

from __future__ import annotations

import numpy as np
import pytest

import firenav
from firenav.env import FireEnv, FireVectorEnv
from firenav.sensors.stack import FrameStack, FrameStackEnv, FrameStackVector

KW = dict(plan="tiny", sensors=("thermal", "pointgoal"), camera_resolution=8, fire_coverage=0.3)


def test_single_env_stacks_oldest_first_and_refills_on_reset() -> None:
    raw = FireEnv(**KW)
    env = FrameStack(FireEnv(**KW), num_stack=4, keys=("thermal", "pointgoal"))
    assert isinstance(env, FrameStackEnv)
    assert env.observation_space["thermal"].shape == (4, 8, 8)
    assert env.observation_space["pointgoal"].shape == (4, 4)
    o, _ = env.reset(seed=3)
    r, _ = raw.reset(seed=3)
    assert env.observation_space.contains(o)
    for k in ("thermal", "pointgoal"):
        assert all(np.array_equal(o[k][i], r[k]) for i in range(4))
    history = [r]
    for a in (3, 0, 2, 0, 3, 0):
        o, _, term, trunc, _ = env.step(a)
        r, *_ = raw.step(a)
        history.append(r)
        want = [history[max(len(history) - 4 + i, 0)]["thermal"] for i in range(4)]
        np.testing.assert_array_equal(o["thermal"], np.stack(want))
        if term or trunc:
            break
    o, _ = env.reset(seed=4)
    assert all(np.array_equal(o["thermal"][i], o["thermal"][-1]) for i in range(4))


def test_bad_arguments_are_named() -> None:
    with pytest.raises(ValueError, match="num_stack"):
        FrameStack(FireEnv(**KW), num_stack=0)
    with pytest.raises(ValueError, match="'rgb'"):
        FrameStack(FireEnv(**KW), keys=("rgb",))
    with pytest.raises(TypeError, match="env"):
        FrameStack(object())


def _raw_and_stacked(mode: str):
    kw = dict(KW, max_steps=3)
    raw = FireVectorEnv(3, autoreset_mode=mode, **kw)
    env = FrameStack(FireVectorEnv(3, autoreset_mode=mode, **kw), num_stack=3)
    return raw, env


def test_vector_next_step_resets_each_envs_stack() -> None:
    raw, env = _raw_and_stacked("NextStep")
    assert isinstance(env, FrameStackVector)
    assert env.single_observation_space["thermal"].shape == (3, 8, 8)
    assert env.observation_space["thermal"].shape == (3, 3, 8, 8)
    o, _ = env.reset(seed=0)
    r, _ = raw.reset(seed=0)
    np.testing.assert_array_equal(o["thermal"], np.repeat(r["thermal"][:, None], 3, axis=1))
    prev = o["thermal"]
    prev_done = np.zeros(3, bool)
    saw_reset = False
    rng = np.random.default_rng(0)
    for _ in range(8):
        acts = rng.integers(0, 5, 3)
        o, _, term, trunc, _ = env.step(acts)
        r, *_ = raw.step(acts)
        assert env.observation_space.contains(o)
        np.testing.assert_array_equal(o["thermal"][:, -1], r["thermal"])
        for b in range(3):
            if prev_done[b]:  # this step was env b's reset: its stack holds only the new first frame
                saw_reset = True
                assert all(np.array_equal(o["thermal"][b, i], r["thermal"][b]) for i in range(3))
            else:
                np.testing.assert_array_equal(o["thermal"][b, :-1], prev[b, 1:])
        prev, prev_done = o["thermal"], term | trunc
    assert saw_reset


def test_vector_same_step_stacks_final_obs() -> None:
    raw, env = _raw_and_stacked("SameStep")
    o, _ = env.reset(seed=1)
    raw.reset(seed=1)
    prev = o["thermal"]
    saw_done = False
    rng = np.random.default_rng(1)
    for _ in range(8):
        acts = rng.integers(0, 5, 3)
        o, _, term, trunc, info = env.step(acts)
        r, _, _, _, rinfo = raw.step(acts)
        np.testing.assert_array_equal(o["thermal"][:, -1], r["thermal"])
        done = term | trunc
        for b in range(3):
            if done[b]:
                saw_done = True
                assert all(np.array_equal(o["thermal"][b, i], r["thermal"][b]) for i in range(3))
                fin = info["final_obs"]["thermal"][b]
                np.testing.assert_array_equal(fin[:-1], prev[b, 1:])
                np.testing.assert_array_equal(fin[-1], rinfo["final_obs"]["thermal"][b])
            else:
                np.testing.assert_array_equal(o["thermal"][b, :-1], prev[b, 1:])
        prev = o["thermal"]
    assert saw_done


def test_works_on_make_vec() -> None:
    env = FrameStack(firenav.make_vec("firenav/Building-v0", 2, **KW), num_stack=4)
    o, _ = env.reset(seed=0)
    assert o["thermal"].shape == (2, 4, 8, 8) and o["pointgoal"].shape == (2, 4)
    o, *_ = env.step(np.array([0, 3]))
    assert o["thermal"].shape == (2, 4, 8, 8)
