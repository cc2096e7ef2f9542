"""DQN building blocks with hand-computed values: epsilon, TD targets, double DQN, n-step, frame stacking."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from firenav.agents.dqn.config import DQNConfig, paper_config, preset
from firenav.agents.dqn.frames import FrameStacker
from firenav.training.dqn import epsilon_at, td_targets
from firenav.training.replay import ReplayMemory


def test_epsilon_schedule_paper_values():
    # paper: 1 -> 0.1 linearly over the first 5,000 frames, then 0.1
    assert epsilon_at(0, 1.0, 0.1, 5000) == pytest.approx(1.0)
    assert epsilon_at(2500, 1.0, 0.1, 5000) == pytest.approx(0.55)
    assert epsilon_at(4000, 1.0, 0.1, 5000) == pytest.approx(0.28)
    assert epsilon_at(5000, 1.0, 0.1, 5000) == pytest.approx(0.1)
    assert epsilon_at(90_000, 1.0, 0.1, 5000) == pytest.approx(0.1)


def test_td_targets_with_and_without_terminals():
    ret = torch.tensor([1.0, 10.0, -0.5])
    disc = torch.tensor([0.9, 0.0, 0.81])  # second transition is terminal
    q_t = torch.tensor([[0.0, 2.0, 1.0, 0.0, 0.0], [5.0, 5.0, 5.0, 5.0, 5.0], [-1.0, -3.0, -2.0, -4.0, -5.0]])
    y = td_targets(ret, disc, None, q_t, double=False)
    # r + gamma max Q: 1 + 0.9 * 2 = 2.8; terminal: r = 10; -0.5 + 0.81 * (-1) = -1.31
    assert torch.allclose(y, torch.tensor([2.8, 10.0, -1.31]))


def test_double_dqn_uses_online_argmax_and_target_value():
    ret = torch.tensor([0.0, 1.0])
    disc = torch.tensor([0.5, 0.5])
    q_online = torch.tensor([[9.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 3.0]])
    q_target = torch.tensor([[1.0, 7.0, 0.0, 0.0, 0.0], [4.0, 0.0, 0.0, 0.0, 2.0]])
    y = td_targets(ret, disc, q_online, q_target, double=True)
    # online picks action 0 / 4; target values them 1 / 2 (not its own max 7 / 4)
    assert torch.allclose(y, torch.tensor([0.5, 2.0]))
    y_plain = td_targets(ret, disc, q_online, q_target, double=False)
    assert torch.allclose(y_plain, torch.tensor([3.5, 3.0]))


def _memory(n_step=1, stack=1, gamma=0.5, cap=64, envs=1):
    specs = {"f": ((1,), "float32"), "v": ((1,), "float32")}
    return ReplayMemory(cap, envs, specs, "f", frame_stack=stack, n_step=n_step, gamma=gamma)


def _fill(mem, rewards, ended, terminal, first):
    for t, (r, e, term, fi) in enumerate(zip(rewards, ended, terminal, first, strict=True)):
        mem.add(
            {"f": np.array([[float(t)]]), "v": np.array([[100.0 + t]])},
            np.array([t % 5]),
            np.array([r]),
            np.array([term]),
            np.array([e]),
            np.array([fi]),
        )


def test_n_step_returns_stop_at_episode_end():
    mem = _memory(n_step=3, gamma=0.5)
    # episode A: t = 0, 1 (terminated after 1); episode B: t = 2..6
    rewards = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0]
    ended = [False, True, False, False, False, False, False]
    first = [True, False, True, False, False, False, False]
    _fill(mem, rewards, ended, ended, first)
    b = mem.gather(np.array([0, 1, 2, 3]), np.zeros(4, np.int64))
    # t=0: 1 + 0.5 * 2, stops at the terminal, no bootstrap
    # t=1: 2, terminal
    # t=2: 4 + 0.5 * 8 + 0.25 * 16 = 12, bootstrap gamma^3 = 0.125 from t=5
    # t=3: 8 + 0.5 * 16 + 0.25 * 32 = 24, bootstrap from t=6
    assert np.allclose(b.ret, [2.0, 2.0, 12.0, 24.0])
    assert np.allclose(b.discount, [0.0, 0.0, 0.125, 0.125])
    assert np.allclose(b.next_state["frames"][2:, -1, 0], [5.0, 6.0])
    assert np.allclose(b.next_state["v"][2:, 0], [105.0, 106.0])
    assert list(b.action) == [0, 1, 2, 3]
    # only t with all n later slots written can be sampled: 7 steps, n = 3 -> t < 4
    assert mem.valid_range() == (0, 4)


def test_truncated_transition_is_not_bootstrapped():
    mem = _memory(n_step=1, gamma=0.9)
    _fill(mem, [1.0, 1.0, 1.0], ended=[False, True, False], terminal=[False, False, False], first=[True, False, True])
    b = mem.gather(np.array([0, 1]), np.zeros(2, np.int64))
    assert np.allclose(b.discount, [0.9, 0.0])  # the timeout's final observation is not stored


def test_frame_stack_never_crosses_episode_start():
    mem = _memory(n_step=1, stack=4)
    # episodes: t = 0..2, then t = 3..7 (first at 3)
    first = [True, False, False, True, False, False, False, False]
    ended = [False, False, True, False, False, False, False, False]
    _fill(mem, [0.0] * 8, ended, ended, first)
    b = mem.gather(np.array([1, 3, 4, 6]), np.zeros(4, np.int64))
    f = b.state["frames"][:, :, 0]
    assert f[0].tolist() == [0.0, 0.0, 0.0, 1.0]  # repeats the episode's first frame
    assert f[1].tolist() == [3.0, 3.0, 3.0, 3.0]  # first frame of episode B: nothing from episode A
    assert f[2].tolist() == [3.0, 3.0, 3.0, 4.0]
    assert f[3].tolist() == [3.0, 4.0, 5.0, 6.0]
    assert b.next_state["frames"][0, :, 0].tolist() == [0.0, 0.0, 1.0, 2.0]


def test_frame_stacker_matches_replay_stacks():
    st = FrameStacker(3)
    frames = [np.array([[float(t)], [10.0 + t]]) for t in range(5)]
    firsts = [
        np.array([True, True]),
        np.array([False, False]),
        np.array([False, True]),
        np.array([False, False]),
        np.array([True, False]),
    ]
    out = [st.push(f, fi) for f, fi in zip(frames, firsts, strict=True)]
    assert out[1][:, :, 0].tolist() == [[0.0, 0.0, 1.0], [10.0, 10.0, 11.0]]
    assert out[2][1, :, 0].tolist() == [12.0, 12.0, 12.0]  # env 1 restarted
    assert out[4][0, :, 0].tolist() == [4.0, 4.0, 4.0]
    assert out[4][1, :, 0].tolist() == [12.0, 13.0, 14.0]


def test_replay_ring_wraps_and_sampling_stays_in_range():
    mem = _memory(n_step=2, stack=2, cap=10, envs=2)
    for t in range(12):
        mem.add(
            {"f": np.full((2, 1), float(t)), "v": np.zeros((2, 1))},
            np.zeros(2),
            np.ones(2),
            np.zeros(2, bool),
            np.zeros(2, bool),
            np.array([t == 0] * 2),
        )
    lo, hi = mem.valid_range()
    assert (lo, hi) == (7, 10)  # 5 time slots hold t = 7..11
    b = mem.sample(64, np.random.default_rng(0))
    assert b.state["frames"][:, -1, 0].min() >= 7 and b.state["frames"][:, 0, 0].min() >= 7  # never an overwritten slot
    assert b.state["frames"][:, -1, 0].max() <= 9
    assert np.all(b.next_state["frames"][:, -1, 0] == b.state["frames"][:, -1, 0] + 2)


def test_replay_memory_at_paper_settings_under_500_mb():
    cfg = paper_config()
    specs = {"thermal": ((4096,), "float16"), "target_view": ((4096,), "float16")}
    mem = ReplayMemory(cfg.buffer_frames, cfg.num_envs, specs, "thermal", cfg.frame_stack, cfg.n_step, cfg.gamma)
    demo = ReplayMemory(cfg.demo_frames, cfg.num_envs, specs, "thermal", cfg.frame_stack, cfg.n_step, cfg.gamma)
    assert mem.nbytes() + demo.nbytes() < 500 * 2**20
    assert mem.T * mem.N == cfg.buffer_frames == 20_000


def test_presets_and_config_errors():
    p = preset("paper")
    assert (p.lr, p.batch_size, p.buffer_frames, p.total_frames, p.eps_end, p.eps_frames) == (
        1e-4,
        32,
        20_000,
        100_000,
        0.1,
        5000,
    )
    assert p.optimizer == "rmsprop" and p.loss == "mse" and p.frame_stack == 4 and p.n_step == 1
    with pytest.raises(ValueError, match="unknown config"):
        preset("huge")
    with pytest.raises(ValueError, match="loss"):
        DQNConfig(loss="l1")
    with pytest.raises(ValueError, match="frame_key"):
        DQNConfig(frame_key="thermal")
    with pytest.raises(ValueError, match="unknown DQNConfig field"):
        DQNConfig.from_dict({"nope": 1})


def test_paper_network_shapes_on_random_frames():
    from firenav.agents.dqn.networks import FEATURE_DIM, VGGBackbone, build_qnet

    bb = VGGBackbone(224)
    x = torch.randint(0, 256, (2, 1, 224, 224), dtype=torch.uint8)
    feats = bb(x)
    assert feats.shape == (2, FEATURE_DIM)
    arch = {
        "network": "paper",
        "frame_key": "thermal",
        "frame_stack": 4,
        "vector_keys": ["pointgoal"],
        "hidden": 256,
        "dueling": False,
        "obs_shapes": {"thermal": [224, 224], "pointgoal": [4]},
    }
    head = build_qnet(arch)
    q = head({"frames": torch.stack([feats] * 4, dim=1), "pointgoal": torch.zeros(2, 4)})
    assert q.shape == (2, 5)
    assert head.embed[1].in_features == 4 * 4096 and head.embed[1].out_features == 512


def test_paper_policy_turns_target_view_into_backbone_features_and_caches_them():
    """The paper net reads the target observation through the frozen backbone; the once-per-episode target
    frame is recomputed only for envs whose frame changed, and the result equals a fresh computation."""
    from gymnasium import spaces

    from firenav.agents.dqn.inference import Policy, stored_specs
    from firenav.agents.dqn.networks import FEATURE_DIM, architecture

    cfg = paper_config(env_kwargs={"camera_resolution": 64})
    space = spaces.Dict(
        {"thermal": spaces.Box(0, 255, (64, 64), np.uint8), "target_view": spaces.Box(0, 255, (64, 64), np.uint8)}
    )
    specs = stored_specs(cfg, space)
    assert specs["target_view"] == ((FEATURE_DIM,), "float16") and specs["thermal"] == ((FEATURE_DIM,), "float16")
    arch = architecture(cfg, {k: space[k].shape for k in cfg.sensors})
    assert arch["feature_keys"] == ["target_view"]
    torch.manual_seed(0)
    pol = Policy(arch, specs, torch.device("cpu"))
    assert pol.qnet.target[0].in_features == FEATURE_DIM
    rng = np.random.default_rng(0)
    obs = {k: rng.integers(0, 255, (3, 64, 64), dtype=np.uint8) for k in ("thermal", "target_view")}
    a = pol.encode(obs)["target_view"]
    obs["target_view"][1] = rng.integers(0, 255, (64, 64), dtype=np.uint8)  # env 1 starts a new episode
    b = pol.encode(obs)["target_view"]
    with torch.no_grad():
        fresh = pol.backbone(torch.as_tensor(obs["target_view"])).numpy().astype(np.float16)
    np.testing.assert_array_equal(b, fresh)
    np.testing.assert_array_equal(a[[0, 2]], b[[0, 2]])
    assert not np.array_equal(a[1], b[1])


def test_shipped_backbone_loads_at_its_resolution_and_refuses_another():
    from gymnasium import spaces

    from firenav.agents.dqn.checkpoint import CheckpointError, read_metadata
    from firenav.agents.dqn.inference import Policy, default_backbone_path, load_backbone, stored_specs
    from firenav.agents.dqn.networks import architecture

    path = default_backbone_path()
    meta = read_metadata(path)
    assert meta["kind"] == "backbone" and meta["resolution"] == 224
    assert os.path.getsize(path) <= 20 * 2**20  # the cap on the shipped backbone
    assert meta["held_out_accuracy"] > meta["majority_baseline_accuracy"]

    def policy(res: int) -> Policy:
        cfg = paper_config(env_kwargs={"camera_resolution": res})
        box = spaces.Box(0, 255, (res, res), np.uint8)
        space = spaces.Dict({"thermal": box, "target_view": box})
        return Policy(
            architecture(cfg, {k: (res, res) for k in cfg.sensors}), stored_specs(cfg, space), torch.device("cpu")
        )

    p = policy(224)
    load_backbone(p, path)
    w = p.backbone.fc[1].weight
    assert w.dtype == torch.float32 and float(w.abs().sum()) > 0
    with pytest.raises(CheckpointError, match="trained on 224 x 224 frames, this network reads 64 x 64"):
        load_backbone(policy(64), path)
