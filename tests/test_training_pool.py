"""Certified training episodes (issue 12): the env's episode pool, the oracle-certified training pool, the
trainer's `train_episodes='certified'` option, and the fading demonstration anchor (`demo_anneal_frames`)."""

from __future__ import annotations

import numpy as np
import pytest

import firenav
from firenav.agents.dqn.config import DQNConfig, fast_config
from firenav.bench.certify import TRAIN_PROTOCOL_SEED_BASE, training_pool
from firenav.fire.scenario import EpisodeSpec, episode_key


def _pool_rows(core, b):
    return (tuple(map(int, core.start[b])), tuple(map(int, core.target[b])), float(core.coverage[b]), core.keys[b])


def test_vector_env_draws_every_episode_from_its_pool_and_saves_it():
    pool = [
        EpisodeSpec(start=(0, 1, 1), target=(0, 5, 9), heading=1, seed=11, coverage=0.1),
        EpisodeSpec(start=(0, 1, 1), target=(0, 5, 9), heading=2, seed=12, coverage=0.3),
        EpisodeSpec(start=(0, 5, 1), target=(0, 1, 9), heading=0, seed=13, coverage=0.2),
    ]
    allowed = {(s.start, s.target, s.coverage, episode_key(s.seed)) for s in pool}
    env = firenav.make_vec("firenav/Building-v0", 3, plan="tiny", sensors=("pointgoal",), max_steps=12)
    env.set_episode_pool(pool)
    env.reset(seed=[0, 1, 2])
    rng = np.random.default_rng(0)
    seen = set()
    for step in range(60):
        for b in range(3):
            row = _pool_rows(env.core, b)
            assert row in allowed, f"env {b} at step {step} plays an episode outside the pool: {row}"
            seen.add(row)
        if step == 30:  # resume from a saved state mid-run: the copy continues exactly
            state = env.state_dict()
            assert state["episode_pool"].shape == (3, 9)
            twin = firenav.make_vec("firenav/Building-v0", 3, plan="tiny", sensors=("pointgoal",), max_steps=12)
            twin.reset(seed=[7, 8, 9])
            twin.load_state_dict(state)
            assert twin.core.episode_pool == tuple(pool)
            acts = rng.integers(0, 5, (30, 3))
        if step >= 30:
            a = acts[step - 30]
            o1, r1, *_ = env.step(a)
            o2, r2, *_ = twin.step(a)
            np.testing.assert_array_equal(o1["pointgoal"], o2["pointgoal"])
            np.testing.assert_array_equal(r1, r2)
        else:
            env.step(rng.integers(0, 5, 3))
    assert len(seen) >= 2  # episodes are drawn from the pool, not one repeated
    env.set_episode_pool([])
    assert env.core.episode_pool == ()


def test_episode_pool_rejects_bad_items_and_regenerated_buildings():
    env = firenav.make_vec("firenav/Building-v0", 2, plan="tiny", sensors=("pointgoal",))
    with pytest.raises(ValueError, match="item 0 is dict"):
        env.set_episode_pool([{"start": (0, 1, 1)}])
    with pytest.raises(ValueError, match="item 0's target .* outside"):
        env.set_episode_pool([EpisodeSpec((0, 1, 1), (0, 99, 1), 0, 1, 0.1)])
    gen = firenav.make_vec(
        "firenav/Building-v0",
        1,
        plan=None,
        regenerate_each_episode=True,
        generator={"seed": 1, "floors": 1, "height": 11, "width": 21},
        sensors=("pointgoal",),
    )
    with pytest.raises(ValueError, match="fixed building"):
        gen.set_episode_pool([EpisodeSpec((0, 1, 1), (0, 5, 5), 0, 1, 0.1)])


def test_training_pool_is_certified_and_disjoint_from_benchmark_episodes(tmp_path, monkeypatch):
    from firenav.bench import harness as H
    from firenav.bench.certify import SlotCertifier
    from firenav.planners.oracle import solve_episode

    pool = training_pool("tiny", (0.1, 0.4), episodes_per_level=3, levels=4, seed=5, max_steps=60)
    assert 6 <= len(pool) <= 12
    assert sorted({s.coverage for s in pool}) == [0.1, 0.2, 0.3, 0.4]
    proto, building = H.resolve(H.Protocol(scenario="tiny", coverages=(0.1,), episodes=1, max_steps=60))
    judge = SlotCertifier(proto, building)  # the env's own fire rules and dose per step
    for s in pool:  # every pool episode is one the oracle wins, re-solved here from its spec alone
        scen = judge.scenario.with_coverage(s.coverage)
        assert solve_episode(building, s, scen, 60, judge.dose_min_per_step).solvable
    # deterministic: certified again from nothing (an empty cache, so not the cached list) it is the same pool
    monkeypatch.setenv("FIRENAV_CERTIFIED_CACHE", str(tmp_path / "fresh"))
    again = training_pool("tiny", (0.1, 0.4), episodes_per_level=3, levels=4, seed=5, max_steps=60)
    assert len(list((tmp_path / "fresh").glob("*.json"))) == 1  # it was computed (and cached) here
    assert again == pool
    assert training_pool("tiny", (0.1, 0.4), episodes_per_level=3, levels=4, seed=6, max_steps=60) != pool
    from firenav.bench.certify import load_or_certify

    proto0, b0 = H.resolve(H.Protocol(scenario="tiny", coverages=(0.1, 0.2, 0.3, 0.4), episodes=3, max_steps=60))
    bench_seeds = {e.spec.seed for level in load_or_certify(proto0, b0).levels for e in level}
    assert not bench_seeds & {s.seed for s in pool}
    assert TRAIN_PROTOCOL_SEED_BASE >= 1_000_000


def test_config_checks_train_episodes_and_anneal():
    with pytest.raises(ValueError, match="train_episodes must be"):
        DQNConfig(train_episodes="oracle")
    with pytest.raises(ValueError, match="fixed building"):
        DQNConfig(train_episodes="certified", scenario="generated")
    with pytest.raises(ValueError, match="demo_anneal_frames"):
        DQNConfig(demo_anneal_frames=-1)


def test_trainer_draws_certified_episodes_and_fades_the_anchor(tmp_path):
    from firenav.training.dqn import Trainer

    cfg = fast_config(
        scenario="tiny",
        coverage=(0.1, 0.3),
        train_episodes="certified",
        train_pool_per_level=2,
        num_envs=4,
        max_steps=40,
        total_frames=256,
        learning_starts=64,
        batch_size=16,
        buffer_frames=512,
        demo_frames=128,
        pretrain_updates=4,
        demo_anneal_frames=128,
        eval_episodes=2,
        eval_coverages=(0.1,),
        log_every=128,
        save_every=10_000,
        eval_every=10_000,
    )
    with pytest.raises(ValueError, match="needs its episode pool"):
        Trainer(cfg, str(tmp_path / "nopool"), progress=False)
    from firenav.bench.certify import training_pool_for

    tr = Trainer(cfg, str(tmp_path / "run"), progress=False, episode_pool=training_pool_for(cfg))
    pool = tr.env.core.episode_pool
    assert 4 <= len(pool) <= 16
    allowed = {(s.start, s.target, s.coverage) for s in pool}
    core = tr.env.core
    for b in range(4):
        assert (tuple(map(int, core.start[b])), tuple(map(int, core.target[b])), float(core.coverage[b])) in allowed
    assert tr._anchor() == 1.0
    tr.run()
    assert tr._anchor() == 0.0  # 256 RL frames > 128: the anchor is gone
    from firenav.training.dqn import demo_count

    assert demo_count(cfg.batch_size, cfg.demo_fraction * tr._anchor()) == 0
    meta = tr.model_meta()
    assert meta["train_episodes"] == "certified" and meta["train_pool"] == len(pool)
    resumed = Trainer(cfg, str(tmp_path / "run"), resume=True, progress=False)  # the pool comes from the snapshot
    assert resumed.env.core.episode_pool == pool


def test_export_run_ships_a_half_precision_checkpoint_of_the_latest_snapshot(tmp_path):
    """benchmarks/export_run.py: the snapshot's weights as a float16 checkpoint that loads and acts like them."""
    import importlib.util
    import os

    import torch

    from firenav.agents.dqn.checkpoint import load_checkpoint, read_metadata
    from firenav.training.dqn import Trainer

    cfg = fast_config(
        scenario="tiny", num_envs=4, max_steps=30, total_frames=128, learning_starts=32, batch_size=8,
        buffer_frames=256, demo_frames=64, pretrain_updates=2, eval_episodes=2, eval_coverages=(0.1,),
    )  # fmt: skip
    run = tmp_path / "run"
    Trainer(cfg, str(run), progress=False).run()
    path = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "export_run.py")
    spec = importlib.util.spec_from_file_location("export_run", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "m.safetensors"
    assert mod.main([str(run), "--out", str(out), "--half", "--note", "test"]) == 0
    half, meta = load_checkpoint(str(out))
    full, _ = load_checkpoint(str(run / "checkpoints" / "last.safetensors"))
    assert meta["stored_dtype"] == "float16" and meta["ship_note"] == "test" and meta["frames"] == 128
    last = read_metadata(str(run / "checkpoints" / "last.safetensors"))
    assert meta["command"] == last["command"] and meta["eval"] == last["eval"] is not None
    assert all(v.dtype == torch.float16 for k, v in half.items() if full[k].dtype == torch.float32)
    for k, v in full.items():  # the last checkpoint was written at the same frame as the snapshot
        torch.testing.assert_close(half[k].float(), v.float(), atol=2e-3, rtol=2e-3)


def test_a_stripped_checkpoint_loads_its_backbone_by_reference_and_checks_the_hash(tmp_path):
    """strip_backbone: the frozen backbone is left out and named with its SHA-256; loading restores exactly the
    same tensors, and refuses a backbone file that was changed or is missing."""
    import shutil

    import pytest
    import torch

    from firenav.agents.dqn.checkpoint import CheckpointError, load_checkpoint, save_checkpoint, strip_backbone

    g = torch.Generator().manual_seed(0)
    backbone = {"backbone.conv.weight": torch.randn(4, 3, generator=g).half()}
    full = {"qnet.fc.weight": torch.randn(5, 4, generator=g)} | backbone
    save_checkpoint(str(tmp_path / "full.safetensors"), full, {"frames": 7})
    ref_dir = tmp_path / "ship"
    ref_dir.mkdir()
    save_checkpoint(str(ref_dir / "bb.safetensors"), backbone, {"resolution": 224})
    out = ref_dir / "model.safetensors"
    meta = strip_backbone(str(tmp_path / "full.safetensors"), str(out), str(ref_dir / "bb.safetensors"))
    assert meta["backbone_ref"]["file"] == "bb.safetensors" and meta["frames"] == 7
    from safetensors.torch import load_file

    assert set(load_file(str(out))) == {"qnet.fc.weight"}  # no copy inside
    tensors, _ = load_checkpoint(str(out))
    assert set(tensors) == set(full) and all(torch.equal(tensors[k], full[k]) for k in full)

    other = {"backbone.conv.weight": backbone["backbone.conv.weight"] + 1}
    with pytest.raises(CheckpointError, match="differs from"):
        save_checkpoint(str(tmp_path / "other.safetensors"), other, {})
        strip_backbone(
            str(tmp_path / "full.safetensors"), str(tmp_path / "x.safetensors"), str(tmp_path / "other.safetensors")
        )
    save_checkpoint(str(ref_dir / "bb.safetensors"), other, {"resolution": 224})  # retrained since the export
    with pytest.raises(CheckpointError, match="SHA-256"):
        load_checkpoint(str(out))
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    shutil.move(str(out), moved / "model.safetensors")
    with pytest.raises(CheckpointError, match="needs its frozen backbone bb.safetensors"):
        load_checkpoint(str(moved / "model.safetensors"))
