"""PPO on a new generated building per episode (scenario 'generated', the `:generated` presets): the buildings
change between episodes, a run is a function of its seed, a resumed run continues bit for bit, and the
periodic evaluation plays a fixed building's certified episodes."""

from __future__ import annotations

import csv

import pytest
import torch

from firenav.training.config import preset
from firenav.training.ppo import PPOTrainer, env_kwargs

SMALL = {"floors": 1, "height": 9, "width": 13}  # the generator's smallest building: a fast test


def _cfg(**over):
    base = dict(
        scenario="generated",
        generator=SMALL,
        eval_scenario="tiny",
        num_envs=8,
        num_steps=16,
        minibatch_size=64,
        bc_frames=256,
        total_frames=512,
        save_every=256,
        log_every=128,
        eval_every=384,
        eval_episodes=4,
        max_steps=30,
    )
    return preset("rl-tiny", **{**base, **over})


def _rows(path: str) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in ("wall_s", "fps")} for r in csv.DictReader(f)]


def _plans(tr: PPOTrainer) -> list[str]:
    return [b.to_text() for b in tr.env.core.buildings]


def test_generated_buildings_differ_between_episodes(tmp_path) -> None:
    tr = PPOTrainer(_cfg(), str(tmp_path / "r"), quiet=True)
    first = _plans(tr)
    assert len(set(first)) == len(first)  # every env its own building from the start
    tr.run(stop_at=256, snapshot=False)
    assert tr.c["episodes"] >= 8  # 256 frames of 30-step episodes: every env has reset at least once
    later = _plans(tr)
    changed = sum(a != b for a, b in zip(first, later, strict=True))
    assert changed >= 6, changed  # an env that reset stands in a new building
    # training envs regenerate; the evaluation env is the fixed building of eval_scenario
    kw_train, kw_eval = env_kwargs(tr.cfg, True), env_kwargs(tr.cfg, False)
    assert kw_train["plan"] is None and kw_train["regenerate_each_episode"] is True
    assert kw_train["generator"] == {**SMALL, "seed": 0}
    assert kw_eval["plan"] == "tiny" and "regenerate_each_episode" not in kw_eval


def test_generated_run_is_determined_by_its_seed_and_resumes_exactly(tmp_path) -> None:
    cfg = _cfg()
    a = PPOTrainer(cfg, str(tmp_path / "a"), quiet=True)
    a.run()
    b = PPOTrainer(cfg, str(tmp_path / "b"), quiet=True)
    b.run(stop_at=384)  # stops mid-RL after snapshots at 256 and 384: the envs stand in generated buildings
    c = PPOTrainer(cfg, str(tmp_path / "b"), resume=True, quiet=True)
    assert _plans(c) == _plans(b)  # the snapshot carries each env's current building
    c.run()
    for k, v in a.net.state_dict().items():
        assert torch.equal(v, c.net.state_dict()[k]), k
    assert a.c["updates"] == c.c["updates"] > 0 and a.c["episodes"] == c.c["episodes"]
    assert _rows(str(tmp_path / "a" / "metrics.csv")) == _rows(str(tmp_path / "b" / "metrics.csv"))
    assert any(r["eval_success"] for r in _rows(str(tmp_path / "a" / "metrics.csv")))  # evaluated on 'tiny'
    # another seed is another stream of buildings (and weights)
    d = PPOTrainer(cfg.replace(seed=1), str(tmp_path / "d"), quiet=True)
    assert _plans(d) != _plans(PPOTrainer(cfg, str(tmp_path / "e"), quiet=True))
    d.run(stop_at=256, snapshot=False)
    assert any(not torch.equal(v, d.net.state_dict()[k]) for k, v in a.net.state_dict().items())


def test_generated_presets_and_clear_errors() -> None:
    for name, base in (("rl-camera:generated", "rl-camera"), ("rl-residual:generated", "rl-residual")):
        g, p = preset(name), preset(base)
        assert g.scenario == "generated" and g.eval_building == "paper"
        # the recipe is its paper preset's: same inputs, prior, teacher and network
        for k in ("sensors", "prior_sensor", "prior_scale", "teacher", "teacher_cut_off", "network", "hidden", "lr"):
            assert getattr(g, k) == getattr(p, k), (name, k)
    # rl-camera:generated trains on the certified pool across 300 generated buildings (round 5); rl-residual's on
    # random generated episodes
    cam = preset("rl-camera:generated")
    assert cam.train_episodes == "certified" and cam.train_pool_buildings == 300 and cam.bc_frames == 1_000_000
    assert preset("rl-residual:generated").train_episodes == "random"
    # a certified pool on generated buildings is the pool across buildings (tests/test_generated_pool.py)
    assert preset("rl-camera", scenario="generated").train_pool_buildings >= 1
    with pytest.raises(ValueError, match="train_pool_focus needs a fixed building"):
        preset("rl-residual", scenario="generated", train_pool_focus=0.3)
    with pytest.raises(ValueError, match="eval_scenario"):
        preset("rl-tiny", eval_scenario="generated")
    with pytest.raises(ValueError, match="generator"):
        preset("rl-tiny", scenario="generated", generator={"rooms": 3})
    assert (
        preset("rl-tiny").eval_building == "tiny" and preset("rl-tiny", eval_scenario="paper").eval_building == "paper"
    )
