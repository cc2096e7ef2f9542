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

    env = FireEnv(plan="paper", sensors=agent.required_sensors(), fire_coverage=0.2, max_steps=6, **agent.env_kwargs())
    from firenav.agents.base import EpisodeContext

    def play() -> tuple[list[int], list[np.ndarray]]:
        obs, info = env.reset(seed=3)
        agent.reset(EpisodeContext.from_env(env), obs, info)
        acts, qs = [], []
        for _ in range(6):
            qs.append(agent.q_values(obs))
            acts.append(int(np.argmax(qs[-1])))
            obs, _, term, trunc, info = env.step(acts[-1])
            if term or trunc:
                break
        return acts, qs

    acts, qs = play()
    again, qs2 = play()
    # reset restarts the frame stack: the same episode gives the same Q-values, step for step
    assert acts == again and all(np.array_equal(a, b) for a, b in zip(qs, qs2, strict=True))
    # the Q-values follow the camera: a black thermal frame changes them (the backbone and head are loaded)
    obs, info = env.reset(seed=3)
    agent.reset(EpisodeContext.from_env(env), obs, info)
    dark = agent.q_values({**obs, "thermal": np.zeros_like(obs["thermal"])})
    assert np.abs(dark - qs[0]).max() > 1e-3, (dark, qs[0])
