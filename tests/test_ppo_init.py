"""`firenav train --init` for PPO (round 5, docs/RL_AGENTS.md): the whole network, value and separate critic
included, starts from a checkpoint; the KL anchor is that network; a wrong architecture is refused; resume keeps
the init record; `checkpoint_every` keeps the network at each multiple of its frames."""

from __future__ import annotations

import json
import os

import pytest
import torch

from firenav.agents.dqn.checkpoint import CheckpointError, load_checkpoint
from firenav.training.config import preset
from firenav.training.ppo import PPOTrainer


def _cfg(**kw):
    base = dict(bc_frames=0, teacher="", network="ppo-mlp", critic="separate", total_frames=512, seed=6)
    base.update(kw)
    return preset("rl-tiny", **base)


def test_init_loads_policy_and_value_and_anchors_to_them(tmp_path) -> None:
    src = PPOTrainer(_cfg(), str(tmp_path / "src"), quiet=True)
    src.run(snapshot=False)
    ck = str(tmp_path / "src" / "checkpoints" / "last.safetensors")
    trained = {k: v.clone() for k, v in src.net.state_dict().items()}
    fresh = PPOTrainer(_cfg(seed=7), str(tmp_path / "fresh"), quiet=True)
    tr = PPOTrainer(_cfg(seed=7, init=ck, kl_coef=0.1), str(tmp_path / "ft"), quiet=True)
    # every tensor, value and critic trunk included, is the checkpoint's, not the seed's fresh init
    value_keys = [k for k in trained if k.startswith(("v.", "critic", "vf")) or ".v" in k or "value" in k]
    assert value_keys, sorted(trained)
    for k, v in trained.items():
        assert torch.equal(tr.net.state_dict()[k], v), k
    assert any(not torch.equal(fresh.net.state_dict()[k], trained[k]) for k in value_keys)
    assert tr.init_info["rl_frames"] == 512 and tr.init_info["rl_updates"] == src.c["updates"] > 0
    tr.run(stop_at=256, snapshot=True)
    # the anchor is the loaded network (copied at the first PPO update, which the first rollout made)
    for k, v in trained.items():
        assert torch.equal(tr.ref.state_dict()[k], v), k
    tr.save_model(str(tmp_path / "ft.safetensors"))
    meta = load_checkpoint(str(tmp_path / "ft.safetensors"))[1]
    assert meta["init"]["checkpoint"] == os.path.abspath(ck) and meta["init"]["rl_frames"] == 512
    assert json.load(open(tmp_path / "ft" / "config.json"))["init"] == ck
    # resumed, the run keeps its init record (its network comes from the snapshot, not from the file again)
    again = PPOTrainer(_cfg(seed=7, init=ck, kl_coef=0.1), str(tmp_path / "ft"), resume=True, quiet=True)
    assert again.init_info == tr.init_info
    for k, v in tr.net.state_dict().items():
        assert torch.equal(again.net.state_dict()[k], v), k


def test_init_refuses_another_architecture_and_a_missing_file(tmp_path) -> None:
    src = PPOTrainer(_cfg(critic="shared"), str(tmp_path / "src"), quiet=True)
    src.run(snapshot=False)
    ck = str(tmp_path / "src" / "checkpoints" / "last.safetensors")
    with pytest.raises(CheckpointError, match="critic"):
        PPOTrainer(_cfg(init=ck), str(tmp_path / "ft"), quiet=True)
    with pytest.raises(CheckpointError, match="--init"):
        PPOTrainer(_cfg(init=str(tmp_path / "nothing.safetensors")), str(tmp_path / "ft2"), quiet=True)
    with pytest.raises(ValueError, match="checkpoint_every"):
        _cfg(checkpoint_every=-1)


def test_checkpoint_every_keeps_the_network_at_each_multiple(tmp_path) -> None:
    cfg = _cfg(total_frames=1024, checkpoint_every=512)
    tr = PPOTrainer(cfg, str(tmp_path / "c"), quiet=True)
    tr.run(snapshot=False)
    ck = tmp_path / "c" / "checkpoints"
    kept = sorted(p for p in os.listdir(ck) if p.startswith("frames_") and p.endswith(".safetensors"))
    assert kept == ["frames_000000512.safetensors", "frames_000001024.safetensors"], kept
    t512, m512 = load_checkpoint(str(ck / kept[0]))
    t1024, m1024 = load_checkpoint(str(ck / kept[1]))
    assert m512["rl_frames"] == 512 and m1024["rl_frames"] == 1024
    last = {f"net.{k}": v for k, v in tr.net.state_dict().items()}
    assert all(torch.equal(t1024[k], v) for k, v in last.items())
    assert any(not torch.equal(t512[k], v) for k, v in last.items())
