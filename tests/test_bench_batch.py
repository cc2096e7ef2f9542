"""`firenav bench --batch N`: a learned agent on many episodes at once (one vector env, one batched forward per
step) writes the records the episode-by-episode run writes, timing fields aside."""

from __future__ import annotations

from pathlib import Path

import pytest

from firenav.agents.dqn.policy import DQNAgent, resolve_checkpoint
from firenav.bench import harness as H


def _strip(recs: list[dict]) -> list[dict]:
    """Records without their timing fields, in key order."""
    return sorted(({k: v for k, v in r.items() if not k.endswith("_ms")} for r in recs), key=H.record_key)


def test_batched_episodes_equal_the_per_episode_ones_with_exploration() -> None:
    # epsilon 0.3: exploration draws on most steps, so a per-episode generator drawn out of order would show
    proto, building = H.resolve(H.Protocol(scenario="tiny", coverages=(0.1, 0.5), episodes=5, kind="raw", max_steps=40))
    runner = H.EpisodeRunner(proto, building)
    runner._agents["dqn-full"] = DQNAgent(resolve_checkpoint("dqn-full"), name="dqn-full", epsilon=0.3)
    eps = [(i, s, None) for lvl in H.episode_specs(building, proto) for i, s in enumerate(lvl)]
    one = [runner.run_task((0, i, s, ("dqn-full",), None))[0] for i, s, _ in eps]
    many = runner.run_batch("dqn-full", eps)
    assert _strip(many) == _strip(one)
    assert len({r["outcome"] for r in one}) >= 2  # the case tells outcomes apart (not all timeouts)
    assert all(len(r["decision_ms"]) == r["steps"] for r in many)
    with pytest.raises(ValueError, match="cannot act in batches"):
        runner.run_batch("astar", eps)


def test_bench_batch_writes_the_per_episode_records(tmp_path: Path) -> None:
    proto = H.Protocol(scenario="tiny", coverages=(0.2, 0.5), episodes=3, kind="raw", max_steps=40)
    agents = ["dqn-full", "astar"]
    H.run_bench(proto, agents, tmp_path / "a", progress=False)
    # 6 episodes in batches of 4: two vector envs of different sizes; astar still runs episode by episode
    s = H.run_bench(proto, agents, tmp_path / "b", progress=False, batch=4)
    a = H.read_episodes(tmp_path / "a" / H.EPISODES_FILE)
    b = H.read_episodes(tmp_path / "b" / H.EPISODES_FILE)
    assert len(b) == 12 and s["complete"]
    assert _strip(a) == _strip(b)
    with pytest.raises(H.BenchError, match="batch must be"):
        H.run_bench(proto, agents, tmp_path / "c", progress=False, batch=-1)


def test_cli_batch_option(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from firenav.cli import app

    args = ["bench", "--scenario", "tiny", "--protocol", "raw", "--agents", "dqn-full", "--coverage", "0.3"]
    args += ["--episodes", "2", "--max-steps", "30", "--no-progress", "--out"]
    res = CliRunner().invoke(app, [*args, str(tmp_path / "a"), "--batch", "2"])
    assert res.exit_code == 0, res.output
    assert "| dqn-full |" in res.output and len(H.read_episodes(tmp_path / "a" / H.EPISODES_FILE)) == 2
    res = CliRunner().invoke(app, [*args, str(tmp_path / "b"), "--batch", "-1"])
    assert res.exit_code == 2 and "batch must be an int >= 0" in res.output
