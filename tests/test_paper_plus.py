"""`dqn-paper-plus` (issue 24, section 4): the paper's network and recipe (`paper` preset) with declared deviations
only; its inputs stay observed-tier (no planner output); the preset trains end to end; the shipped card says how."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
import torch

from firenav.agents.base import tier_of_sensors
from firenav.agents.dqn.config import (
    OBSERVED_SENSORS,
    PAPER_PLUS_DEVIATIONS,
    paper_config,
    paper_plus_config,
    preset,
)
from firenav.agents.dqn.networks import FEATURE_DIM
from firenav.training.dqn import Trainer

#: the fields `paper-plus` may change (each one is in PAPER_PLUS_DEVIATIONS); all others are the paper's
CHANGED = {
    "name",
    "sensors",
    "train_episodes",
    "train_pool_per_level",
    "num_envs",
    "demo_frames",
    "pretrain_updates",
    "eps_start",
    "eps_frames",
    "total_frames",
    "eval_every",
    "save_every",
    "log_every",
    "threads",
}
#: planner outputs over seen or current fire: a teacher may use them, the agent never reads them
PLANNER_OUTPUTS = {"seen_waypoint", "fire_waypoint", "local_map"}


def test_paper_plus_is_the_papers_recipe_but_for_its_declared_deviations():
    paper, plus = paper_config(), preset("paper-plus")
    differ = {f.name for f in dataclasses.fields(paper) if getattr(paper, f.name) != getattr(plus, f.name)}
    assert differ <= CHANGED, f"undeclared deviations: {sorted(differ - CHANGED)}"
    # the network, optimiser, loss, targets, replay, batch, reward and teacher are the paper's
    for k in ("network", "frame_key", "frame_stack", "lr", "optimizer", "batch_size", "loss", "n_step"):
        assert getattr(plus, k) == getattr(paper, k), k
    for k in ("buffer_frames", "gamma", "double_dqn", "target_update_frames", "train_every", "train_shaping"):
        assert getattr(plus, k) == getattr(paper, k), k
    assert plus.demo_expert == paper.demo_expert == "seen_waypoint" and plus.eps_end == paper.eps_end
    # the inputs: the paper's two, plus pointgoal and the plan's fire-ignoring waypoint; tier observed
    assert plus.sensors[:2] == paper.sensors and set(plus.sensors) - set(paper.sensors) == {"pointgoal", "waypoint"}
    assert set(plus.sensors) <= OBSERVED_SENSORS and not set(plus.sensors) & PLANNER_OUTPUTS
    assert tier_of_sensors(plus.sensors) == "observed"
    text = " ".join(PAPER_PLUS_DEVIATIONS)
    for word in ("pointgoal", "waypoint", "certified", "demonstrations", "epsilon", "envs"):
        assert word in text, word


def test_paper_plus_trains_end_to_end_and_reads_waypoint(tmp_path):
    """The preset's code path on `tiny` at 64 x 64: demonstrations, pretraining, RL; the target branch reads the
    4,096 target_view features plus pointgoal (4) and waypoint (7), and the waypoint moves the Q-values."""
    cfg = paper_plus_config(
        scenario="tiny",
        train_episodes="random",
        env_kwargs={"camera_resolution": 64},
        num_envs=2,
        total_frames=64,
        learning_starts=16,
        buffer_frames=200,
        eval_episodes=2,
        eval_coverages=(0.1,),
        max_steps=30,
        log_every=32,
        save_every=10**9,
        eval_every=10**9,
        demo_frames=64,
        pretrain_updates=4,
    )
    with pytest.warns(UserWarning, match="backbone"):
        tr = Trainer(cfg.replace(backbone_path=str(tmp_path / "none.safetensors")), str(tmp_path / "p"), progress=False)
    tr.run()
    assert tr.pretrained == 4 and tr.updates > 0 and tr.frames == 64
    assert tr.qnet.target[0].in_features == FEATURE_DIM + 4 + 7
    assert tr.replay.obs["thermal"].shape[2:] == (FEATURE_DIM,) and tr.replay.obs["waypoint"].shape[2:] == (7,)
    from firenav.agents.dqn.policy import DQNAgent

    agent = DQNAgent(str(tmp_path / "p" / "checkpoints" / "last.safetensors"))
    assert agent.required_sensors() == ("thermal", "target_view", "pointgoal", "waypoint")
    assert agent.knowledge == "observed"
    state = {
        "frames": np.zeros((2, 4, FEATURE_DIM), np.float32),
        "target_view": np.zeros((2, FEATURE_DIM), np.float32),
        "pointgoal": np.zeros((2, 4), np.float32),
        "waypoint": np.eye(7, dtype=np.float32)[[0, 3]],  # ahead / left
    }
    q = agent.policy.q_values(state)
    assert np.abs(q[0] - q[1]).max() > 0  # a trained weight reads the waypoint
    # benchmarks/export_run.py --checkpoint: one of the run's checkpoints as it is, with the preset's deviations
    import importlib.util

    from firenav.agents.dqn.checkpoint import load_checkpoint

    spec = importlib.util.spec_from_file_location(
        "export_run", os.path.join(os.path.dirname(__file__), "..", "benchmarks", "export_run.py")
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "m.safetensors"
    assert mod.main([str(tmp_path / "p"), "--out", str(out), "--checkpoint", "pretrained", "--note", "t"]) == 0
    shipped, meta = load_checkpoint(str(out))
    src, src_meta = load_checkpoint(str(tmp_path / "p" / "checkpoints" / "pretrained.safetensors"))
    assert meta["deviations"] == src_meta["deviations"] == list(PAPER_PLUS_DEVIATIONS)
    assert meta["shipped_checkpoint"] == "pretrained" and meta["ship_note"] == "t" and meta["rl_frames"] == 0
    assert set(shipped) == set(src) and all(torch.equal(shipped[k], src[k]) for k in src)


def test_shipped_dqn_paper_plus_card_declares_its_deviations():
    from firenav.agents.dqn.checkpoint import file_sha256, read_metadata
    from firenav.agents.dqn.policy import MODELS_DIR, SHIPPED, resolve_checkpoint

    path = resolve_checkpoint("dqn-paper-plus")
    assert path == os.path.join(MODELS_DIR, SHIPPED["dqn-paper-plus"])
    assert os.path.getsize(path) <= 20 * 2**20  # the head only: the backbone ships once, referred to by hash
    meta = read_metadata(path)
    assert meta["backbone_ref"]["sha256"] == file_sha256(os.path.join(MODELS_DIR, "backbone.safetensors"))
    assert meta["tier"] == "observed" == tier_of_sensors(meta["sensors"])
    assert meta["sensors"] == ["thermal", "target_view", "pointgoal", "waypoint"]
    assert not set(meta["sensors"]) & PLANNER_OUTPUTS
    assert meta["deviations"] == list(PAPER_PLUS_DEVIATIONS)
    arch = meta["architecture"]
    assert arch["network"] == "paper" and arch["frame_stack"] == 4 and arch["feature_keys"] == ["target_view"]
    cfg = meta["config"]
    assert (cfg["optimizer"], cfg["lr"], cfg["batch_size"], cfg["loss"]) == ("rmsprop", 1e-4, 32, "mse")
    for key in ("frames", "rl_frames", "rl_updates", "pretrain_updates", "wall_s", "command", "ablation"):
        assert meta.get(key) not in (None, ""), key
    assert meta["pretrain_updates"] == cfg["pretrain_updates"]
    assert meta["certified_bench"]["episodes"] == 40  # its record on dqn-paper's 40 certified episodes


def test_shipped_dqn_paper_plus_acts_the_same_batched_and_one_by_one():
    """The benchmark's batched actor (one backbone pass over all episodes) gives each episode the Q-values of the
    one-episode path: batching over envs keeps the network's function."""
    from firenav.agents.base import EpisodeContext, make_agent
    from firenav.env.fire_env import FireEnv

    agent = make_agent("dqn-paper-plus")
    agent.epsilon = 0.0
    envs = [
        FireEnv(plan="paper", sensors=agent.required_sensors(), fire_coverage=0.3, max_steps=4, **agent.env_kwargs())
        for _ in range(2)
    ]
    obs = [e.reset(seed=s)[0] for e, s in zip(envs, (5, 6), strict=True)]
    single = []
    for e, o in zip(envs, obs, strict=True):
        agent.reset(EpisodeContext.from_env(e), o, {})
        single.append(agent.q_values(o))
    batch = {k: np.stack([o[k] for o in obs]) for k in agent.required_sensors()}
    with torch.no_grad():
        agent.policy.stacker.buf = None
        q = agent.policy.q_values(agent.policy.observe(agent.policy.encode(batch), np.ones(2, np.bool_)))
    np.testing.assert_allclose(q, np.stack(single), rtol=1e-5, atol=1e-5)
