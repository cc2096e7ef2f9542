"""The shipped `dqn-paper` (issue 12): Algorithm 1's network as the paper describes it, trained end to end."""

from __future__ import annotations

import os

import numpy as np

from firenav.agents.base import tier_of_sensors
from firenav.agents.dqn.checkpoint import file_sha256, read_metadata
from firenav.agents.dqn.policy import MODELS_DIR, SHIPPED, DQNAgent, resolve_checkpoint


def test_dqn_paper_is_the_papers_network_and_says_how_it_was_made():
    path = resolve_checkpoint("dqn-paper")
    assert path == os.path.join(MODELS_DIR, SHIPPED["dqn-paper"])
    assert os.path.getsize(path) <= 20 * 2**20  # the frozen backbone is shipped once, referred to by hash
    meta = read_metadata(path)
    arch = meta["architecture"]
    assert arch["network"] == "paper" and arch["frame_stack"] == 4 and arch["feature_keys"] == ["target_view"]
    assert arch["obs_shapes"]["thermal"] == [224, 224] and arch["obs_shapes"]["target_view"] == [224, 224]
    assert meta["sensors"] == ["thermal", "target_view"] and meta["tier"] == "observed"
    assert tier_of_sensors(meta["sensors"]) == "observed"
    cfg = meta["config"]
    assert (cfg["optimizer"], cfg["lr"], cfg["batch_size"], cfg["buffer_frames"]) == ("rmsprop", 1e-4, 32, 20_000)
    assert (cfg["eps_start"], cfg["eps_end"], cfg["eps_frames"]) == (1.0, 0.1, 5000)
    assert cfg["demo_expert"] == "seen_waypoint" and meta["pretrain_updates"] > 0
    assert meta["rl_frames"] >= 100_000 and meta["rl_updates"] > 0 and meta["command"]  # the paper's length
    assert meta["backbone_source"].endswith("backbone.safetensors")
    assert meta.get("stored_dtype") == "float16"
    ref = meta["backbone_ref"]
    assert ref["file"] == "backbone.safetensors"
    assert ref["sha256"] == file_sha256(os.path.join(MODELS_DIR, "backbone.safetensors"))


def test_dqn_paper_loads_and_acts_in_the_paper_building():
    agent = DQNAgent(resolve_checkpoint("dqn-paper"), name="dqn-paper")
    assert agent.knowledge == "observed"
    assert tuple(agent.required_sensors()) == ("thermal", "target_view")
    from firenav.env.fire_env import FireEnv

    env = FireEnv(plan="paper", sensors=agent.required_sensors(), fire_coverage=0.2, max_steps=12, **agent.env_kwargs())
    obs, info = env.reset(seed=3)
    from firenav.agents.base import EpisodeContext

    agent.reset(EpisodeContext.from_env(env), obs, info)
    acts = []
    for _ in range(12):
        a = int(agent.act(obs, info))
        assert 0 <= a < 5
        acts.append(a)
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    assert len(acts) >= 1 and np.isfinite(acts).all()
