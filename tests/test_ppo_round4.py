"""Round 4's PPO options on `tiny` (docs/RL_AGENTS.md): the KL anchor to the start policy, the value warm-up
(policy frozen), focus sampling from the episodes the route rule loses, and exact resume with all of them."""

from __future__ import annotations

import copy
import csv

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from firenav.agents.expert import expert_actions
from firenav.agents.ppo import to_tensors
from firenav.bench.certify import training_pool
from firenav.training.config import preset
from firenav.training.evaluate import evaluate_certified
from firenav.training.focus import focus_list, mix_pool, route_rule_outcomes
from firenav.training.ppo import PPOTrainer, anchor_kl, env_kwargs


def _pool() -> list:
    return training_pool("tiny", (0.1, 0.4), episodes_per_level=3, levels=4, seed=5, max_steps=60)


def _policy_state(net) -> dict[str, torch.Tensor]:
    own = {id(p) for p in net.value_parameters()}
    return {k: p.detach().clone() for k, p in net.named_parameters() if id(p) not in own}


def _batch_logp(tr: PPOTrainer, net) -> torch.Tensor:
    with torch.no_grad():
        return F.log_softmax(net(to_tensors(tr.buf.flat()))[0], 1)


def test_kl_anchor_is_zero_at_its_reference_positive_away_and_holds_the_policy(tmp_path) -> None:
    cfg = preset("rl-tiny", bc_frames=0, teacher="", total_frames=1024, lr=3e-3, update_epochs=4, seed=3)
    tr = PPOTrainer(cfg.replace(kl_coef=1.0), str(tmp_path / "a"), quiet=True)
    assert tr.ref is not None
    tr._collect(imitating=False, beta=0.0)
    lp = _batch_logp(tr, tr.net)
    assert float(anchor_kl(lp, _batch_logp(tr, tr.ref))) == 0.0  # the policy is its reference
    other = copy.deepcopy(tr.net)
    with torch.no_grad():
        other.pi.weight.add_(0.5 * torch.randn_like(other.pi.weight))
    assert float(anchor_kl(_batch_logp(tr, other), lp)) > 1e-4
    # trained as far with and without the anchor (same seed, same first rollout): the anchored end stays nearer
    # its start, and the reference itself never moves
    start = copy.deepcopy(tr.ref.state_dict())
    tr.run(snapshot=False)
    free = PPOTrainer(cfg, str(tmp_path / "b"), quiet=True)
    free.run(snapshot=False)
    for k, v in tr.ref.state_dict().items():
        assert torch.equal(v, start[k]), k
    ref_lp = _batch_logp(tr, tr.ref)
    kl_anchored = float(anchor_kl(_batch_logp(tr, tr.net), ref_lp))
    kl_free = float(anchor_kl(_batch_logp(tr, free.net), ref_lp))
    assert 0.0 < kl_anchored < kl_free, (kl_anchored, kl_free)
    assert tr.stats["ref_kl"] > 0.0
    with pytest.raises(ValueError, match="kl_coef"):
        preset("rl-tiny", kl_coef=-0.1)


@pytest.mark.parametrize("critic", ["shared", "separate"])
def test_value_warmup_leaves_the_policy_bit_identical(tmp_path, critic: str) -> None:
    cfg = preset("rl-tiny", bc_frames=0, teacher="", network="ppo-mlp", critic=critic, value_warmup_frames=512, seed=4)
    tr = PPOTrainer(cfg.replace(total_frames=512), str(tmp_path / "w"), quiet=True)
    before = _policy_state(tr.net)
    value_before = [p.detach().clone() for p in tr.net.value_parameters()]
    out = tr.run(snapshot=False)
    assert out["rl_frames"] == 512 and out["updates"] == 0  # warm-up frames are RL frames, not PPO updates
    after = _policy_state(tr.net)
    assert before.keys() == after.keys() and len(before) >= 6
    for k, v in before.items():
        assert torch.equal(v, after[k]), k  # bit for bit
    assert any(not torch.equal(a, b) for a, b in zip(value_before, tr.net.value_parameters(), strict=True))
    # past the warm-up PPO updates the policy as usual
    go = PPOTrainer(cfg.replace(total_frames=768, log_every=256), str(tmp_path / "p"), quiet=True)
    go.run(snapshot=False)
    assert go.c["updates"] > 0
    assert any(not torch.equal(v, _policy_state(go.net)[k]) for k, v in before.items())
    with open(tmp_path / "p" / "metrics.csv", newline="") as f:
        phases = [r["phase"] for r in csv.DictReader(f)]
    assert "warmup" in phases and phases[-1] == "rl"
    with pytest.raises(ValueError, match="separate"):
        preset("rl-tiny", critic="separate")  # ppo-small has no separate critic


def test_focus_list_is_what_the_route_rule_loses_and_is_cached(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("FIRENAV_CERTIFIED_CACHE", str(tmp_path / "cache"))
    pool = _pool()
    cfg = preset("rl-tiny", train_episodes="certified")
    kw = env_kwargs(cfg, False)
    focus = focus_list(pool, kw)
    assert len(list((tmp_path / "cache").glob("focus-*.json"))) == 1
    lost = set(map(id, focus))
    rest = [s for s in pool if id(s) not in lost]

    def rule(obs: dict) -> np.ndarray:
        return expert_actions(obs["seen_waypoint"])

    # checked against the trainer's evaluation loop (another implementation): it wins none of them, all the rest
    if focus:
        assert evaluate_certified(rule, focus, kw, ("seen_waypoint",))["success"] == 0.0
    assert evaluate_certified(rule, rest, kw, ("seen_waypoint",))["success"] == 1.0

    def boom(*a, **k):
        raise AssertionError("played again: the cache missed")

    import firenav.training.focus as focus_mod

    monkeypatch.setattr(focus_mod, "route_rule_outcomes", boom)
    assert focus_list(pool, kw) == focus  # a cache hit
    # and the outcomes it cached are the route rule's own
    assert [s for s, won in zip(pool, route_rule_outcomes(pool, kw), strict=True) if not won] == focus


def test_focus_sampling_draws_the_configured_share_from_the_focus_list(tmp_path) -> None:
    pool = _pool()[:4]
    focus = pool[1:2]
    mixed, share = mix_pool(pool, focus, 0.5)
    assert share == 0.5 and len(mixed) == 8  # one copy of the pool, four of the focus list
    mixed, share = mix_pool(pool, focus, 0.3)
    assert abs(share - 0.3) < 0.01
    assert mix_pool(pool, focus, 0.0) == (pool, 0.0)
    with pytest.raises(ValueError, match="non-empty"):
        mix_pool(pool, [], 0.5)
    cfg = preset("rl-tiny", train_episodes="certified", train_pool_focus=0.5)
    with pytest.raises(ValueError, match="focus list"):
        PPOTrainer(cfg, str(tmp_path / "none"), episode_pool=pool, quiet=True)
    tr = PPOTrainer(cfg, str(tmp_path / "f"), episode_pool=pool, focus_pool=focus, quiet=True)
    assert tr.focus_share == 0.5
    # the env's own draws: the focus episode comes from the focus list half the time, and 1/4 of the rest
    core, rng = tr.env.core, np.random.default_rng(0)
    n = 4000
    hits = sum(core.draw_episode(0, rng)[0] == focus[0] for _ in range(n))
    assert abs(hits / n - (0.5 + 0.5 / 4)) < 0.03, hits / n
    with pytest.raises(ValueError, match="train_pool_focus"):
        preset("rl-tiny", train_pool_focus=0.5)  # random episodes have no pool
    with pytest.raises(ValueError, match="train_pool_focus"):
        preset("rl-tiny", train_episodes="certified", train_pool_focus=1.0)


def test_resume_is_exact_with_the_round4_options(tmp_path) -> None:
    pool = _pool()
    cfg = preset(
        "rl-tiny",
        train_episodes="certified",
        network="ppo-mlp",
        critic="separate",
        bc_frames=0,
        prior_scale=3.0,
        sensors=("seen_fire", "pointgoal", "waypoint", "vitals", "seen_waypoint"),
        num_envs=8,
        num_steps=16,
        minibatch_size=64,
        total_frames=768,
        save_every=256,
        log_every=128,
        eval_episodes=4,
        value_warmup_frames=256,
        kl_coef=0.5,
        target_kl=1e-5,
        update_epochs=4,
        lr=3e-3,
        train_pool_focus=0.5,
    )
    focus = pool[:2]
    a = PPOTrainer(cfg, str(tmp_path / "a"), episode_pool=pool, focus_pool=focus, quiet=True)
    a.run()
    b = PPOTrainer(cfg, str(tmp_path / "b"), episode_pool=pool, focus_pool=focus, quiet=True)
    b.run(stop_at=512)
    c = PPOTrainer(cfg, str(tmp_path / "b"), resume=True, quiet=True)  # the mixed pool comes from the snapshot
    c.run()
    for k, v in a.net.state_dict().items():
        assert torch.equal(v, c.net.state_dict()[k]), k
    for k, v in a.ref.state_dict().items():
        assert torch.equal(v, c.ref.state_dict()[k]), k
    assert a.c["updates"] == c.c["updates"] > 0
    rows = lambda p: [  # noqa: E731
        {k: v for k, v in r.items() if k not in ("wall_s", "fps")} for r in csv.DictReader(open(p, newline=""))
    ]
    ra, rc = rows(tmp_path / "a" / "metrics.csv"), rows(tmp_path / "b" / "metrics.csv")
    assert ra == rc and "ref_kl" in ra[0] and "epochs" in ra[0]
    assert any(r["epochs"] and float(r["epochs"]) < cfg.update_epochs for r in ra if r["phase"] == "rl")
    assert len(c.env.core.episode_pool) == len(a.env.core.episode_pool) > len(pool)
