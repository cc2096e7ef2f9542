"""Learning from demonstrations (DQfD): the fire_waypoint expert, the large-margin loss, minibatch mixing,
training envs and exact resume with a demonstration memory."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

import firenav
from firenav.agents.dqn.config import DQNConfig, fast_config
from firenav.agents.expert import expert_actions
from firenav.sensors.route import WAYPOINT_FIELDS
from firenav.training.dqn import METRICS, Trainer, demo_count, env_kwargs, margin_loss
from firenav.training.replay import ReplayBatch, ReplayMemory


def _fw(*names, cut_off=False, distance=0.5):
    v = np.zeros(len(WAYPOINT_FIELDS) + 1, np.float32)
    for n in names:
        v[WAYPOINT_FIELDS.index(n)] = 1.0
    v[WAYPOINT_FIELDS.index("distance")] = distance
    v[-1] = float(cut_off)
    return v


# --- the expert ------------------------------------------------------------------------------------------
def test_expert_actions_on_hand_made_vectors():
    cases = [
        (_fw("ahead"), 0),  # forward
        (_fw("behind"), 1),  # step back
        (_fw("left"), 2),  # turn left
        (_fw("right"), 3),  # turn right
        (_fw("stairs"), 4),  # jump to the paired stairs cell
        (_fw("ahead", "furniture_jump"), 4),  # jump over the furniture ahead
        (_fw("right", "furniture_jump"), 3),  # turn towards the furniture first
        (_fw("left", "furniture_jump"), 2),
        (_fw("behind", "furniture_jump"), 2),  # jumps go forward only: turn (left, fixed)
        (_fw(distance=0.0), 2),  # on the target: nothing named -> idle (turn left)
        (_fw(distance=1.0), 2),  # unreachable even ignoring fire -> idle
        (_fw("ahead", cut_off=True), 2),  # cut off by fire: wait (default)
        (_fw("stairs", cut_off=True), 2),
    ]
    batch = np.stack([c[0] for c in cases])
    want = [c[1] for c in cases]
    got = expert_actions(batch)
    assert got.dtype == np.int64 and got.tolist() == want
    # one vector at a time gives the same answers
    assert [int(expert_actions(v)) for v, _ in cases] == want
    # cut_off_action=None keeps following the fire-ignoring route
    follow = expert_actions(batch, cut_off_action=None)
    assert follow[-2:].tolist() == [0, 4] and follow[:-2].tolist() == want[:-2]
    # plain waypoint vectors (no cut_off entry) work too
    assert expert_actions(batch[:, :-1]).tolist()[:-2] == want[:-2]


@pytest.mark.parametrize(
    "env_id, kw, n", [("firenav/PaperBuilding-v0", {}, 16), ("firenav/Building-v0", {"plan": "tiny"}, 8)]
)
def test_following_the_expert_reaches_the_target_without_fire(env_id, kw, n):
    env = firenav.make_vec(env_id, n, sensors=("fire_waypoint",), fire_coverage=0.0, flareups=0, **kw)
    obs, _ = env.reset(seed=list(range(n)))
    done = np.zeros(n, bool)
    ok = np.zeros(n, bool)
    for _ in range(400):
        obs, _, term, trunc, info = env.step(expert_actions(obs["fire_waypoint"]))
        new = (term | trunc) & ~done
        ok[new] = info["outcome"][new] == "success"
        done |= term | trunc
        if done.all():
            break
    assert done.all() and ok.all()


def test_expert_is_a_benchmark_agent():
    from firenav.agents.base import agent_names, make_agent

    assert {"fire-waypoint", "fire-waypoint-follow"} <= set(agent_names())
    a = make_agent("fire-waypoint")
    assert a.knowledge == "full" and a.required_sensors() == ("fire_waypoint",)
    assert a.act({"fire_waypoint": _fw("right")}, {}) == 3


# --- losses and batches ----------------------------------------------------------------------------------
def test_margin_loss_hand_computed():
    q = torch.tensor(
        [
            [1.0, 2.0, 0.0, 0.0, 0.0],  # expert 0: max(1, 2.8, 0.8, 0.8, 0.8) - 1 = 1.8
            [1.0, 2.0, 0.0, 0.0, 0.0],  # expert 1 already best by 1 > 0.8: max(1.8, 2, 0.8, 0.8, 0.8) - 2 = 0
            [0.5, 0.0, 0.0, 0.0, 0.0],  # expert 0 best by only 0.5 < 0.8: max(0.5, 0.8, ...) - 0.5 = 0.3
            [3.0, 1.0, 0.0, 0.0, 2.0],  # expert 0 best by 1 > 0.8: max(3, 1.8, 0.8, 0.8, 2.8) - 3 = 0
            [0.0, 0.0, 0.0, 0.0, -1.0],  # expert 4: max(0.8, 0.8, 0.8, 0.8, -1) + 1 = 1.8
        ]
    )
    a = torch.tensor([0, 1, 0, 0, 4])
    je = margin_loss(q, a, 0.8)
    assert torch.allclose(je, torch.tensor([1.8, 0.0, 0.3, 0.0, 1.8]), atol=1e-6)
    # without a margin J_E is the gap to the greedy action: zero exactly where the expert's action is greedy
    assert torch.allclose(margin_loss(q, a, 0.0), torch.tensor([1.0, 0.0, 0.0, 0.0, 1.0]), atol=1e-6)
    # gradient flows to Q(s, a_E) (down) and to the best competitor (up) only
    qq = q[:1].clone().requires_grad_(True)
    margin_loss(qq, a[:1], 0.8).sum().backward()
    assert qq.grad.tolist() == [[-1.0, 1.0, 0.0, 0.0, 0.0]]


def test_demo_count_and_minibatch_mixing():
    assert demo_count(128, 0.25) == 32
    assert demo_count(128, 0.0) == 0
    assert demo_count(4, 0.01) == 1  # a positive fraction draws at least one
    assert demo_count(4, 0.99) == 3  # and leaves at least one replay sample
    specs = {"f": ((1,), "float32"), "v": ((2,), "float32")}
    demo = ReplayMemory(40, 1, specs, "f", n_step=1, gamma=0.5)
    own = ReplayMemory(40, 1, specs, "f", n_step=1, gamma=0.5)
    for t in range(10):
        for mem, base, act in ((demo, 1000.0, 4), (own, 0.0, 1)):
            mem.add(
                {"f": np.array([[base + t]]), "v": np.array([[base, t]])},
                np.array([act]),
                np.array([1.0]),
                np.array([False]),
                np.array([False]),
                np.array([t == 0]),
            )
    rng = np.random.default_rng(0)
    b = ReplayBatch.mix(demo.sample(3, rng), own.sample(5, rng))
    assert b.is_demo.tolist() == [True] * 3 + [False] * 5
    assert (b.state["frames"][:3, -1, 0] >= 1000).all() and (b.state["frames"][3:, -1, 0] < 1000).all()
    assert b.action.tolist() == [4] * 3 + [1] * 5
    assert b.next_state["v"][:3, 0].tolist() == [1000.0] * 3 and b.next_state["v"][3:, 0].tolist() == [0.0] * 5
    assert np.allclose(b.ret, 1.0) and np.allclose(b.discount, 0.5)
    assert set(b.state) == set(demo.sample(1, rng).state) == set(b.next_state) == {"frames", "v"}
    assert len(b) == 8 and not demo.sample(2, rng).is_demo.any()


def test_demo_config_fields_and_errors():
    cfg = fast_config()
    assert cfg.demo_expert == "fire_waypoint" and "fire_waypoint" in cfg.sensors
    assert cfg.demo_frames > 0 and 0 < cfg.demo_fraction < 1 and cfg.margin == 0.8
    off = DQNConfig()
    assert off.demo_expert == "" and off.pretrain_updates == 0
    with pytest.raises(ValueError, match="demo_expert"):
        DQNConfig(demo_expert="astar")
    with pytest.raises(ValueError, match="demo_frames"):
        DQNConfig(demo_expert="fire_waypoint", demo_frames=10)
    with pytest.raises(ValueError, match="pretrain_updates"):
        DQNConfig(pretrain_updates=10)
    with pytest.raises(ValueError, match="demo_fraction"):
        DQNConfig(demo_fraction=1.0)
    assert "margin_loss" in METRICS and "demo_accuracy" in METRICS


def test_training_envs_get_the_expert_sensor():
    cfg = DQNConfig(sensors=("local_map", "pointgoal", "waypoint"), demo_expert="fire_waypoint", demo_frames=10_000)
    _, train_kw = env_kwargs(cfg, train=True)
    _, eval_kw = env_kwargs(cfg, train=False)
    assert train_kw["sensors"] == ("local_map", "pointgoal", "waypoint", "fire_waypoint")
    assert eval_kw["sensors"] == ("local_map", "pointgoal", "waypoint")
    _, kw = env_kwargs(cfg.replace(sensors=("local_map", "pointgoal", "fire_waypoint")), train=True)
    assert kw["sensors"] == ("local_map", "pointgoal", "fire_waypoint")


# --- training with demonstrations on the tiny plan -------------------------------------------------------
def demo_cfg(**kw):
    base = dict(
        scenario="tiny",
        coverage=(0.1, 0.1),
        max_steps=60,
        num_envs=4,
        total_frames=640,
        learning_starts=160,
        train_every=8,
        batch_size=16,
        buffer_frames=2000,
        eps_start=0.1,
        eps_frames=400,
        target_update_frames=160,
        eval_every=10**9,
        eval_episodes=4,
        eval_coverages=(0.1,),
        save_every=10**9,
        log_every=200,
        hidden=32,
        sensors=("local_map", "pointgoal", "fire_waypoint"),
        demo_expert="fire_waypoint",
        demo_frames=400,
        demo_fraction=0.25,
        pretrain_updates=40,
    )
    base.update(kw)
    return fast_config(**base)


def _weights(tr):
    return {k: v.clone() for k, v in tr.qnet.state_dict().items()}


def _assert_same(a, b):
    wa, wb = _weights(a), _weights(b)
    for k in wa:
        assert torch.equal(wa[k], wb[k]), k


def test_resume_with_demonstrations_is_exact(tmp_path):
    cfg = demo_cfg()
    full = Trainer(cfg, str(tmp_path / "a"), progress=False)
    assert full.demo is not None and full.demo.frames == 400 and full.demo_stats["episodes"] > 0
    # the demonstration memory holds the expert's action for every stored observation (the expert is a pure
    # function of the fire_waypoint vector, so recomputing it checks every row)
    t = full.demo.t
    stored = full.demo.action[:t].astype(np.int64)
    fw = full.demo.obs["fire_waypoint"][:t]  # [T, envs, 8], batch-first per time step
    assert np.array_equal(stored.reshape(-1), expert_actions(fw.reshape(-1, fw.shape[-1])))
    assert len(np.unique(stored)) >= 3  # not a constant policy
    assert os.path.isfile(tmp_path / "a" / "state" / "demo.npz")  # snapshot right after collection
    full.run()
    assert full.pretrained == 40 and full.updates > 0
    # interrupted during RL, resumed
    part = Trainer(cfg, str(tmp_path / "b"), progress=False)
    part.run(stop_at=320)
    part.save_state()
    resumed = Trainer(cfg, str(tmp_path / "b"), resume=True, progress=False)
    assert resumed.frames == 320 and resumed.pretrained == 40
    for name in ("action", "reward", "ended", "first"):
        assert np.array_equal(getattr(resumed.demo, name), getattr(part.demo, name))
    assert np.array_equal(resumed.demo.obs["local_map"], part.demo.obs["local_map"])
    resumed.run()
    assert resumed.updates == full.updates
    _assert_same(full, resumed)
    # interrupted after the collection, before pretraining: the first snapshot resumes exactly too
    first = Trainer(cfg, str(tmp_path / "c"), progress=False)
    b, n = first._batch(demo_only=True)  # (draws from this object's rng only, after its snapshot)
    assert n == 16 and len(b) == 16 and not b.is_demo.any()
    again = Trainer(cfg, str(tmp_path / "c"), resume=True, progress=False)
    assert again.pretrained == 0 and again.demo.frames == 400
    again.run()
    _assert_same(full, again)
    b, n = again._batch(demo_only=False)  # an RL minibatch: demo_fraction of it from the demonstrations
    assert n == demo_count(16, 0.25) == 4 and b.is_demo.tolist() == [True] * 4 + [False] * 12
    # a snapshot that lost its demonstration memory is refused
    os.remove(tmp_path / "c" / "state" / "demo.npz")
    from firenav.agents.dqn.checkpoint import CheckpointError

    with pytest.raises(CheckpointError, match="demonstration"):
        Trainer(cfg, str(tmp_path / "c"), resume=True, progress=False)
    # metrics.csv records the margin loss
    import csv

    with open(tmp_path / "a" / "metrics.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0]["frames"] == "0" and rows[0]["pretrain_updates"] == "40" and float(rows[0]["margin_loss"]) >= 0
    assert rows[0]["eval_success"] != ""  # evaluated after pretraining
