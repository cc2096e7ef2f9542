"""DQN training end to end on tiny scenes: checkpoint round trip, bad checkpoints, exact resume, learning."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from firenav.agents.dqn.checkpoint import CheckpointError, read_metadata
from firenav.agents.dqn.config import fast_config, paper_config
from firenav.training.dqn import Trainer, env_kwargs

#: the plain DQN (no demonstrations, the floor-plan waypoint) these tests were written for; tests/test_dqfd.py
#: covers the demonstrations of the `fast` preset
NO_DEMOS = dict(
    sensors=("local_map", "pointgoal", "waypoint"),
    demo_expert="",
    demo_frames=0,
    pretrain_updates=0,
    eps_start=1.0,
    eps_end=0.05,
)


def tiny_cfg(**kw):
    base = dict(
        scenario="tiny",
        coverage=(0.1, 0.1),
        max_steps=60,
        num_envs=4,
        total_frames=800,
        learning_starts=200,
        train_every=8,
        batch_size=16,
        buffer_frames=2000,
        eps_frames=400,
        target_update_frames=160,
        eval_every=10**9,
        eval_episodes=4,
        eval_coverages=(0.1,),
        save_every=10**9,
        log_every=200,
        hidden=32,
        **NO_DEMOS,
    )
    base.update(kw)
    return fast_config(**base)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("run"))
    tr = Trainer(tiny_cfg(), out, progress=False)
    tr.run()
    return tr, out


def test_run_directory_layout(tiny_run):
    tr, out = tiny_run
    for f in (
        "config.json",
        "metrics.csv",
        "learning_curve.png",
        "checkpoints/best.safetensors",
        "checkpoints/best.json",
        "checkpoints/last.safetensors",
        "state/replay.npz",
        "state/state.json",
    ):
        assert os.path.exists(os.path.join(out, f)), f
    with open(os.path.join(out, "metrics.csv")) as fh:
        header = fh.readline().strip().split(",")
    assert header[:3] == ["frames", "updates", "episodes"] and "eval_success" in header
    meta = read_metadata(os.path.join(out, "checkpoints", "last.safetensors"))
    assert meta["sensors"] == ["local_map", "pointgoal", "waypoint"] and meta["frames"] == 800
    # TensorBoard is a dependency: every run writes its log, with the metrics.csv rows as scalars
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(os.path.join(out, "tb"))
    acc.Reload()
    assert {"loss", "train_success", "epsilon"} <= set(acc.Tags()["scalars"])
    assert acc.Scalars("epsilon")[-1].step == 800


def test_checkpoint_round_trip_gives_identical_q_values(tiny_run):
    from firenav.agents.base import make_agent

    tr, out = tiny_run
    tr.save_model(os.path.join(out, "rt.safetensors"))
    agent = make_agent("dqn:" + os.path.join(out, "rt.safetensors"))
    assert agent.knowledge == "full"  # it reads local_map, whose fire channels see through walls
    assert agent.required_sensors() == ("local_map", "pointgoal", "waypoint")
    import firenav

    _, kw = env_kwargs(tr.cfg, train=False)
    env = firenav.make_vec("firenav/Building-v0", 3, **kw)
    obs, _ = env.reset(seed=[7, 8, 9])
    for i in range(3):
        one = {k: v[i : i + 1] for k, v in obs.items()}
        tr.policy.stacker.buf = None
        q_train = tr.policy.q_values(tr.policy.observe(tr.policy.encode(one), np.ones(1, bool)))[0]
        agent._first = True
        q_agent = agent.q_values({k: v[0] for k, v in one.items()})
        np.testing.assert_array_equal(q_agent, q_train)
        assert agent.act({k: v[0] for k, v in one.items()}, {}) in range(5)
    # a run directory resolves to its best checkpoint
    assert make_agent("dqn:" + out).path.endswith(os.path.join("checkpoints", "best.safetensors"))


def test_bad_checkpoints_get_clear_errors(tiny_run, tmp_path):
    from firenav.agents.base import make_agent
    from firenav.agents.dqn.policy import DQNAgent

    tr, out = tiny_run
    with pytest.raises(CheckpointError, match="does not exist"):
        make_agent("dqn:" + str(tmp_path / "missing.safetensors"))
    good = os.path.join(out, "checkpoints", "last.safetensors")
    data = open(good, "rb").read()
    trunc = tmp_path / "trunc.safetensors"
    trunc.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated"):
        DQNAgent(str(trunc))
    (tmp_path / "junk.safetensors").write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError):
        DQNAgent(str(tmp_path / "junk.safetensors"))
    with pytest.raises(CheckpointError, match="no checkpoints"):
        make_agent("dqn:" + str(tmp_path))
    # sensors of another shape than the checkpoint's (a bigger local map)
    import firenav

    agent = DQNAgent(good)
    env = firenav.make_vec(
        "firenav/Building-v0", 1, plan="tiny", sensors=("local_map", "pointgoal", "waypoint"), local_map_radius=3
    )
    with pytest.raises(CheckpointError, match="local_map"):
        agent.check_env(env.single_observation_space)
    env2 = firenav.make_vec("firenav/Building-v0", 1, plan="tiny", sensors=("local_map", "pointgoal"))
    with pytest.raises(CheckpointError, match="waypoint"):
        agent.check_env(env2.single_observation_space)
    # weights of another architecture under the same metadata
    from firenav.agents.dqn.checkpoint import load_checkpoint, save_checkpoint

    tensors, meta = load_checkpoint(good)
    meta["architecture"] = dict(meta["architecture"], hidden=64)
    bad = str(tmp_path / "arch.safetensors")
    save_checkpoint(bad, tensors, meta)
    with pytest.raises(CheckpointError, match="architecture"):
        DQNAgent(bad)


def _weights(tr):
    return {k: v.clone() for k, v in tr.qnet.state_dict().items()}


def test_resumed_run_reproduces_uninterrupted_run(tmp_path):
    cfg = tiny_cfg(total_frames=640, learning_starts=160, save_every=10**9)
    full = Trainer(cfg, str(tmp_path / "a"), progress=False)
    full.run()
    part = Trainer(cfg, str(tmp_path / "b"), progress=False)
    part.run(stop_at=320)
    part.save_state()
    assert 0 < part.updates < full.updates
    resumed = Trainer(cfg, str(tmp_path / "b"), resume=True, progress=False)
    assert resumed.frames == 320 and resumed.replay.t == part.replay.t
    resumed.run()
    assert resumed.updates == full.updates
    wa, wb = _weights(full), _weights(resumed)
    for k in wa:
        assert torch.equal(wa[k], wb[k]), k
    with pytest.raises(CheckpointError, match="no resumable snapshot"):
        Trainer(cfg, str(tmp_path / "c"), resume=True, progress=False)
    with pytest.raises(FileExistsError):
        Trainer(cfg, str(tmp_path / "a"), progress=False)


_THREADS_SCRIPT = """
import hashlib, sys
sys.path.insert(0, {tests!r})
from test_dqn_train import tiny_cfg
from firenav.training.dqn import Trainer
cfg = tiny_cfg(total_frames=640, learning_starts=160, save_every=10**9)
if sys.argv[1] == "part":
    tr = Trainer(cfg, sys.argv[2], progress=False)
    tr.run(stop_at=320)
    tr.save_state()
else:
    tr = Trainer(cfg, sys.argv[2], resume=True, progress=False)
    tr.run()
h = hashlib.sha256()
for k, v in sorted(tr.qnet.state_dict().items()):
    h.update(v.numpy().tobytes())
print(tr.frames, tr.updates, h.hexdigest())
"""


def test_resume_under_another_numba_thread_count(tmp_path):
    """A snapshot saved under 2 numba threads resumes exactly under 1: kernel scratch (one array per thread
    chunk) is not part of the saved state."""
    import subprocess
    import sys

    code = _THREADS_SCRIPT.format(tests=os.path.dirname(__file__))

    def run(threads: int, *args: str) -> str:
        env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
        out = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr[-3000:]
        return out.stdout.split()

    run(2, "part", str(tmp_path / "a"))
    resumed = run(1, "resume", str(tmp_path / "a"))
    full = Trainer(
        tiny_cfg(total_frames=640, learning_starts=160, save_every=10**9), str(tmp_path / "b"), progress=False
    )
    full.run()
    import hashlib

    h = hashlib.sha256()
    for _, v in sorted(full.qnet.state_dict().items()):
        h.update(v.numpy().tobytes())
    assert resumed == [str(full.frames), str(full.updates), h.hexdigest()]


def test_paper_config_runs_end_to_end_at_low_resolution(tmp_path):
    cfg = paper_config(
        scenario="tiny",
        env_kwargs={"camera_resolution": 64},
        num_envs=2,
        total_frames=96,
        learning_starts=32,
        batch_size=8,
        buffer_frames=200,
        eval_episodes=2,
        eval_coverages=(0.1,),
        max_steps=30,
        log_every=32,
        demo_frames=64,
        pretrain_updates=4,
    )
    with pytest.warns(UserWarning, match="backbone"):
        tr = Trainer(cfg.replace(backbone_path=str(tmp_path / "none.safetensors")), str(tmp_path / "p"), progress=False)
    tr.run()
    assert tr.replay.obs["thermal"].shape[2:] == (4096,) and tr.replay.obs["thermal"].dtype == np.float16
    # the paper's target observation goes through the same frozen backbone
    assert tr.replay.obs["target_view"].shape[2:] == (4096,) and tr.replay.obs["target_view"].dtype == np.float16
    assert tr.updates > 0
    from firenav.agents.dqn.policy import DQNAgent

    agent = DQNAgent(str(tmp_path / "p" / "checkpoints" / "last.safetensors"))
    assert agent.required_sensors() == ("thermal", "target_view") and agent.env_kwargs()["camera_resolution"] == 64


def test_tiny_plan_training_beats_random_walk_in_the_harness(tmp_path):
    """A short run on the tiny plan with low fire; the harness then plays the same episodes for both agents."""
    from firenav.bench import harness as H

    proto, building = H.resolve(H.Protocol(scenario="tiny", coverages=(0.02,), episodes=24, seed=0, max_steps=80))
    cfg = fast_config(
        scenario="tiny",
        coverage=(0.0, 0.1),
        max_steps=80,
        num_envs=16,
        total_frames=8_000,  # 24,000 until issue 28; 8,000 wins 62.5 % (seed 0) and 95.8 % (seed 1) here, random 4.2 %
        learning_starts=1000,
        eps_frames=2_666,
        train_every=8,
        batch_size=64,
        buffer_frames=24_000,
        target_update_frames=2000,
        eval_every=10**9,  # the last checkpoint is played (no periodic evaluation to pick a best one)
        eval_episodes=16,
        eval_coverages=(0.02,),
        save_every=10**9,
        lr=5e-4,
        hidden=128,
        eval_epsilon=0.05,
        gamma=0.95,
        **NO_DEMOS,
    )
    Trainer(cfg, str(tmp_path / "t"), progress=False).run()
    runner = H.EpisodeRunner(proto, building)
    specs = H.episode_specs(building, proto)[0]
    succ = {}
    for name in ("random-walk", "dqn:" + str(tmp_path / "t")):
        succ[name] = float(np.mean([runner.run(name, s, i)["success"] for i, s in enumerate(specs)]))
    rw, dqn = succ["random-walk"], succ["dqn:" + str(tmp_path / "t")]
    assert dqn >= rw + 0.25, succ


def test_init_fine_tunes_a_checkpoint_and_resumes_exactly(tiny_run, tmp_path):
    """--init: a new run starts from another run's weights (not a random init), is recorded as such, and an
    interrupted fine-tuning run resumed from its snapshot ends bit for bit where the uninterrupted one does."""
    src, src_dir = tiny_run
    last = os.path.join(src_dir, "checkpoints", "last.safetensors")  # the source's final weights
    cfg = tiny_cfg(total_frames=480, learning_starts=160, seed=3)
    start = Trainer(cfg, str(tmp_path / "s"), progress=False, init=last)
    for k, v in _weights(src).items():
        assert torch.equal(start.qnet.state_dict()[k], v), k  # the source's weights, not seed 3's init
        assert torch.equal(start.target.state_dict()[k], v), k
    assert start.init["init"] == last and start.model_meta()["init"]["checkpoint"].endswith(".safetensors")
    full = Trainer(cfg, str(tmp_path / "a"), progress=False, init=last)
    full.run()
    part = Trainer(cfg, str(tmp_path / "b"), progress=False, init=last)
    part.run(stop_at=240)
    part.save_state()
    resumed = Trainer(cfg, str(tmp_path / "b"), resume=True, progress=False)
    assert resumed.init == part.init  # still recorded after --resume
    resumed.run()
    assert resumed.frames == full.frames and resumed.updates == full.updates > 0
    wa, wb = _weights(full), _weights(resumed)
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert any(not torch.equal(wa[k], v) for k, v in _weights(src).items())  # and it did learn from there
    with pytest.raises(CheckpointError, match="another network"):
        Trainer(tiny_cfg(hidden=16), str(tmp_path / "c"), progress=False, init=last)


def test_periodic_evaluation_plays_certified_episodes(tmp_path):
    """firenav train hands the trainer oracle-certified evaluation episodes (bench.certify.certified_eval_for):
    the evaluation plays exactly those (start, target, fire seed), and a resumed run keeps them."""
    from firenav.bench import harness as H
    from firenav.bench.certify import EVAL_SEED_BASE, certified_eval_for

    cfg = tiny_cfg(total_frames=80, learning_starts=40, eval_episodes=4, eval_coverages=(0.1, 0.4))
    specs = certified_eval_for(cfg)
    assert 1 <= len(specs) <= 4 and all(EVAL_SEED_BASE <= s.seed < H.HARNESS_SEED_BASE for s in specs)
    assert certified_eval_for(cfg) == specs  # deterministic (cached)
    proto, b = H.resolve(H.Protocol(scenario="tiny", coverages=(0.1, 0.4), episodes=1, max_steps=60))
    runner = H.EpisodeRunner(proto, b)
    assert all(runner.run("oracle", s, 0)["success"] for s in specs)  # winnable, played in the env
    tr = Trainer(cfg, str(tmp_path / "r"), progress=False, eval_specs=specs)
    tr._evaluate()
    ev = tr.last_eval
    assert ev["episodes"] == "certified" and sum(ev["outcomes"].values()) == len(specs)
    assert set(ev["success_by_coverage"]) == {f"{s.coverage:g}" for s in specs}
    tr.save_state()
    assert Trainer(cfg, str(tmp_path / "r"), resume=True, progress=False).eval_specs == specs
    raw = Trainer(cfg, str(tmp_path / "raw"), progress=False)
    raw._evaluate()
    assert raw.last_eval["episodes"] == "raw" and sum(raw.last_eval["outcomes"].values()) == 4
    assert certified_eval_for(tiny_cfg(scenario="generated")) == []
