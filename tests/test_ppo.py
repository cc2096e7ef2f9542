"""The PPO learner on the training core: exact resume, and a short RL run on `tiny` that beats its own
pretrained (imitation) start on certified episodes."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import torch

from firenav.agents.ppo import PPOAgent, load_policy
from firenav.training.config import preset
from firenav.training.ppo import PPOTrainer


def _rows(path: str) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in ("wall_s", "fps")} for r in csv.DictReader(f)]


def test_resume_is_exact(tmp_path) -> None:
    cfg = preset(
        "rl-tiny",
        num_envs=8,
        num_steps=16,
        minibatch_size=64,
        bc_frames=256,
        total_frames=512,
        save_every=256,
        log_every=128,
        eval_episodes=4,
    )
    a = PPOTrainer(cfg, str(tmp_path / "a"), quiet=True)
    a.run()
    b = PPOTrainer(cfg, str(tmp_path / "b"), quiet=True)
    b.run(stop_at=384)  # stops mid-RL, after a snapshot at 256 and one at its stop
    assert b.c["frames"] == 384
    with pytest.raises(FileExistsError):
        PPOTrainer(cfg, str(tmp_path / "b"), quiet=True)
    c = PPOTrainer(cfg, str(tmp_path / "b"), resume=True, quiet=True)
    c.run()
    for k, v in a.net.state_dict().items():
        assert torch.equal(v, c.net.state_dict()[k]), k
    assert a.c["updates"] == c.c["updates"] > 0
    assert _rows(str(tmp_path / "a" / "metrics.csv")) == _rows(str(tmp_path / "b" / "metrics.csv"))
    # the shipped-model path: the last checkpoint loads as a benchmark agent of the sensors' tier
    agent = PPOAgent(str(tmp_path / "b" / "checkpoints" / "last.safetensors"))
    assert agent.knowledge == "observed" and agent.required_sensors() == cfg.sensors
    net, meta = load_policy(str(tmp_path / "b" / "checkpoints" / "last.safetensors"))
    assert meta["rl_frames"] == 512 and meta["imitation_frames"] == 256 and meta["rl_updates"] == c.c["updates"]


def test_rl_beats_its_pretrained_start_on_tiny(tmp_path) -> None:
    # a short imitation start (weak on purpose: it turns left everywhere), then the RL phase of the recipe
    # (PPO plus the teacher's cross-entropy): the certified success of its end must beat its start's
    cfg = preset(
        "rl-tiny", bc_frames=512, total_frames=4096, bc_coef=1.0, lr=1e-3, update_epochs=4, eval_every=10**9, seed=1
    )
    tr = PPOTrainer(cfg, str(tmp_path / "run"), quiet=True)
    out = tr.run()
    _, pre = load_policy(str(tmp_path / "run" / "checkpoints" / "pretrained.safetensors"))
    start, end = pre["eval"]["success"], out["eval"]["success"]
    assert end >= start + 0.2, (start, end)
    assert out["rl_frames"] == 4096 and out["updates"] > 0


def test_route_rule_is_the_expert_rule() -> None:
    from firenav.agents.expert import expert_actions
    from firenav.agents.ppo import route_rule

    rng = np.random.default_rng(0)
    w = (rng.random((4000, 8)) < 0.3).astype(np.float32)
    np.testing.assert_array_equal(route_rule(torch.as_tensor(w)).numpy(), expert_actions(w))


def test_shipped_rl_models_are_observed_tier_with_full_metadata() -> None:
    import os

    from firenav.agents.base import make_agent, tier_of_sensors
    from firenav.agents.dqn.checkpoint import read_metadata
    from firenav.agents.dqn.config import OBSERVED_SENSORS
    from firenav.agents.ppo import MODELS_DIR, SHIPPED

    assert set(SHIPPED) == {"rl-residual", "rl-camera"}
    for name, fname in SHIPPED.items():
        meta = read_metadata(os.path.join(MODELS_DIR, fname))
        sensors = set(meta["sensors"]) | set(meta["architecture"]["obs_shapes"])
        assert meta["tier"] == tier_of_sensors(sorted(sensors)) == "observed", name
        assert sensors <= OBSERVED_SENSORS and not sensors & {"fire_waypoint", "local_map", "semantic"}, name
        for key in ("frames", "rl_frames", "rl_updates", "wall_s", "command", "teacher", "eval"):
            assert meta.get(key) not in (None, ""), f"{name}: metadata lacks {key!r}"
        agent = make_agent(name)
        assert agent.knowledge == "observed" and set(agent.required_sensors()) == set(meta["sensors"])
    planner_out = {"seen_waypoint", "fire_waypoint"}
    assert not planner_out & set(read_metadata(os.path.join(MODELS_DIR, SHIPPED["rl-camera"]))["sensors"])


def _fake_batch(B: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "thermal": torch.randint(0, 256, (B, 32, 32), dtype=torch.uint8, generator=g),
        "seen_fire": torch.randint(-127, 128, (B, 6, 15, 15), dtype=torch.int8, generator=g),
        "vitals": torch.rand(B, 2, generator=g),
        "seen_waypoint": (torch.rand(B, 8, generator=g) < 0.3).float(),
    }


def test_mlp_network_prepared_minibatches_match_the_full_forward() -> None:
    from firenav.agents.ppo import ActorCritic, architecture, route_rule

    shapes = {"thermal": (32, 32), "seen_fire": (6, 15, 15), "vitals": (2,), "seen_waypoint": (8,)}
    arch = architecture(tuple(shapes), shapes, 32, prior_scale=3.0, network="ppo-mlp")
    net = ActorCritic(arch)
    assert not any(isinstance(m, torch.nn.Conv2d) for m in net.modules())
    x = _fake_batch(64)
    with torch.no_grad():
        logits, value = net(x)
        p = net.prepare(x)
        # the trunk's input: 8 x 8 pooled thermal, 1,350 seen_fire values, 2 + 8 vector entries
        assert p["flat"].shape == (64, 64 + 1350 + 10) and p["flat"].dtype == torch.float32
        mb = torch.tensor([5, 0, 63, 17])
        l2, v2 = net.forward_prepared({k: t[mb] for k, t in p.items()})
    torch.testing.assert_close(l2, logits[mb])
    torch.testing.assert_close(v2, value[mb])
    # a residual start: the untrained greedy action is the route's (the head starts near 0)
    assert torch.equal(logits.argmax(1), route_rule(x["seen_waypoint"]))
    # pooled thermal, not the raw frame: a change inside one 4 x 4 block that keeps its mean changes nothing
    y = dict(x, thermal=x["thermal"].clone())
    y["thermal"][:, 0, 0], y["thermal"][:, 0, 1] = 100, 100
    x2 = dict(x, thermal=x["thermal"].clone())
    x2["thermal"][:, 0, 0], x2["thermal"][:, 0, 1] = 50, 150
    with torch.no_grad():
        torch.testing.assert_close(net(y)[0], net(x2)[0])
    with pytest.raises(ValueError, match="unknown PPO network"):
        architecture(tuple(shapes), shapes, 32, network="resnet")
