"""The camera agent on terrain: `firenav train --scenario wildfire[:SEED]` trains on Wildfire-v0, and the shipped
`dqn-camera:wildfire` (dqn-camera fine-tuned on terrain) loads and beats the random walk on certified episodes."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from firenav.agents.dqn.config import camera_config, fast_config
from firenav.training.dqn import env_kwargs


def test_a_wildfire_scenario_trains_on_the_terrain_env():
    env_id, kw = env_kwargs(camera_config(scenario="wildfire:3"), train=True)
    assert env_id == "firenav/Wildfire-v0" and kw["plan"] == "wildfire:3"
    assert env_kwargs(camera_config(scenario="wildfire"), train=False)[0] == "firenav/Wildfire-v0"
    assert env_kwargs(fast_config(scenario="paper"), train=False)[0] == "firenav/Building-v0"


def test_firenav_train_runs_on_a_generated_terrain(tmp_path):
    from firenav.cli import app

    sets = {
        "demo_expert": '""',
        "demo_frames": "0",
        "pretrain_updates": "0",
        "max_steps": "40",
        "learning_starts": "32",
        "train_every": "8",
        "batch_size": "16",
        "buffer_frames": "512",
        "eval_every": "1000000000",
        "eval_episodes": "2",
        "save_every": "1000000000",
        "log_every": "64",
        "hidden": "32",
    }
    args = ["train", "--config", "fast", "--scenario", "wildfire:1", "--frames", "96", "--num-envs", "2"]
    for k, v in sets.items():
        args += ["--set", f"{k}={v}"]
    args += ["--out", str(tmp_path / "run"), "--no-progress"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    row = json.loads(res.output.strip().splitlines()[-1])
    assert row["frames"] >= 96 and row["updates"] > 0
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["scenario"] == "wildfire:1"
    assert (tmp_path / "run" / "checkpoints" / "last.safetensors").exists()


def test_finetuned_camera_agent_loads_and_beats_the_random_walk(tmp_path):
    from firenav.agents.base import make_agent
    from firenav.bench.harness import Protocol, run_bench

    agent = make_agent("dqn-camera:wildfire")
    assert agent.knowledge == "observed" and agent.meta["config"]["scenario"] == "wildfire"
    assert agent.path.endswith("dqn_camera_wildfire.safetensors")
    proto = Protocol(scenario="wildfire", coverages=(0.3,), episodes=6)  # the benchmark's first certified ones
    summary = run_bench(proto, ["random-walk", "dqn-camera:wildfire"], tmp_path / "run", progress=False)
    assert summary["complete"]
    rows = [json.loads(x) for x in (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()]
    wins = {a: sum(r["success"] for r in rows if r["agent"] == a) for a in ("random-walk", "dqn-camera:wildfire")}
    assert wins["dqn-camera:wildfire"] >= 3 and wins["dqn-camera:wildfire"] > wins["random-walk"]
