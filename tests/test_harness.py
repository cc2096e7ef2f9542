"""The benchmark harness: protocol specs, resume, independent recomputation of the summary, bad input, CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from firenav.bench import harness as H
from firenav.bench.metrics import wilson_interval
from firenav.cli import app

AGENTS = ["random-walk", "bfs", "astar-replan", "dstar-lite", "oracle"]


def tiny_protocol(**kw) -> H.Protocol:
    base = dict(scenario="tiny", coverages=(0.2, 0.5), episodes=4, seed=0, max_steps=80)
    base.update(kw)
    return H.Protocol(**base)


def test_raw_episode_specs_follow_the_protocol() -> None:
    proto, b = H.resolve(H.Protocol(episodes=100, kind="raw"))
    specs = H.episode_specs(b, proto)
    assert len(specs) == 8 and all(len(s) == 100 for s in specs)
    seeds = [s.seed for level in specs for s in level]
    assert len(set(seeds)) == len(seeds) and min(seeds) >= H.HARNESS_SEED_BASE
    targets = [s.target for s in specs[0]]
    assert len(set(targets)) == 100  # one episode per target
    floors = np.bincount([t[0] for t in targets], minlength=3)
    assert floors.min() >= 33  # spread over all floors
    starts = {tuple(x) for x in b.starts.tolist()}
    assert all(s.start in starts for s in specs[0])
    for level in specs[1:]:  # the same placements at every coverage level, only the fire differs
        assert [(s.start, s.target, s.heading) for s in level] == [(s.start, s.target, s.heading) for s in specs[0]]
    # the first N episodes do not depend on N
    proto10, _ = H.resolve(H.Protocol(episodes=10, kind="raw"))
    assert H.episode_specs(b, proto10)[3] == specs[3][:10]
    assert H.slot_spec(b, proto, 3, 7) == specs[3][7]


def test_wilson_interval_known_values() -> None:
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def _summary(path: Path) -> dict:
    s = json.loads((path / "summary.json").read_text())
    return {k: s[k] for k in ("agents", "coverages", "rows", "overall", "complete")}


def test_resume_after_interruption_equals_an_uninterrupted_run(tmp_path: Path) -> None:
    proto = tiny_protocol()
    full = H.run_bench(proto, AGENTS, tmp_path / "full", progress=False)
    assert full["complete"]
    part = tmp_path / "part"
    H.run_bench(proto, AGENTS, part, progress=False, stop_after=7)
    assert not json.loads((part / "summary.json").read_text())["complete"]
    with open(part / H.EPISODES_FILE, "a") as fh:  # a write torn by the interruption
        fh.write('{"agent": "bfs", "cover')
    H.run_bench(proto, AGENTS, part, progress=False, resume=True)
    assert _summary(part) == _summary(tmp_path / "full")
    recs = H.read_episodes(part / H.EPISODES_FILE)
    assert len(recs) == len({H.record_key(r) for r in recs}) == len(AGENTS) * 2 * 4
    assert (part / "summary.md").read_text() == (tmp_path / "full" / "summary.md").read_text()
    assert (part / "success_vs_coverage.png").stat().st_size > 1000


def test_summary_recomputed_independently_from_episodes_jsonl(tmp_path: Path) -> None:
    out = tmp_path / "run"
    H.run_bench(tiny_protocol(coverages=(0.1, 0.4)), ["astar", "risk-astar", "oracle"], out, progress=False)
    summary = json.loads((out / "summary.json").read_text())
    recs = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(summary["rows"]) == 6
    for row in summary["rows"]:
        rs = [r for r in recs if r["agent"] == row["agent"] and abs(r["coverage"] - row["coverage"]) < 1e-9]
        n = len(rs)
        k = sum(r["outcome"] == "success" for r in rs)
        assert row["episodes"] == n and row["successes"] == k
        assert row["success_rate"] == pytest.approx(k / n)
        p, z = k / n, 1.959963984540054
        c = (p + z * z / (2 * n)) / (1 + z * z / n)
        h = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        assert row["success_ci95"] == pytest.approx([max(0, c - h), min(1, c + h)])
        for o in ("burnt", "incapacitated", "timeout"):
            assert row[f"{o}_rate"] == pytest.approx(sum(r["outcome"] == o for r in rs) / n)
        solv = [r for r in rs if r["solvable"]]
        if solv:
            assert row["success_rate_solvable"] == pytest.approx(sum(r["success"] for r in solv) / len(solv))
        spl = sum(r["optimal_length"] / max(r["steps"], r["optimal_length"]) for r in rs if r["success"]) / n
        assert row["spl"] == pytest.approx(spl)
        assert row["mean_steps"] == pytest.approx(np.mean([r["steps"] for r in rs]))
        assert row["mean_heat_dose"] == pytest.approx(np.mean([r["heat_dose"] for r in rs]))
    for r in recs:
        assert set(r) >= {
            "agent",
            "coverage",
            "seed",
            "target",
            "outcome",
            "steps",
            "path_length",
            "optimal_length",
            "fire_contacts",
            "min_fire_distance_m",
            "heat_dose",
            "solvable",
        }
        if r["agent"] == "oracle":
            assert r["success"] == r["solvable"]
    md = (out / "summary.md").read_text()
    assert "| risk-astar |" in md and "Wilson" in md


def test_workers_give_the_same_records(tmp_path: Path) -> None:
    proto = tiny_protocol(coverages=(0.3,), episodes=3)
    H.run_bench(proto, ["bfs", "dstar-lite"], tmp_path / "one", progress=False)
    H.run_bench(proto, ["bfs", "dstar-lite"], tmp_path / "two", progress=False, workers=2)

    def strip(path: Path) -> list:
        recs = H.read_episodes(path / H.EPISODES_FILE)
        return sorted(({k: v for k, v in r.items() if not k.endswith("_ms")} for r in recs), key=H.record_key)

    assert strip(tmp_path / "one") == strip(tmp_path / "two")


@pytest.mark.parametrize(
    "kwargs, agents, match",
    [
        ({}, ["bfs", "no-such-agent"], "unknown agent 'no-such-agent'"),
        ({"coverages": (0.2, 1.5)}, ["bfs"], "coverage must be in \\[0, 1\\]"),
        ({"scenario": "/nonexistent/plan.txt"}, ["bfs"], "^/nonexistent/plan.txt: unknown scenario: no such plan file"),
        ({"episodes": 0}, ["bfs"], "episodes must be"),
    ],
)
def test_bad_input_fails_before_any_work(tmp_path: Path, kwargs, agents, match) -> None:
    out = tmp_path / "out"
    with pytest.raises(H.BenchError, match=match):
        H.run_bench(tiny_protocol(**kwargs), agents, out, progress=False)
    assert not (out / H.EPISODES_FILE).exists()


def test_unreadable_plan_and_foreign_out_dir(tmp_path: Path) -> None:
    bad = tmp_path / "bad.plan"
    bad.write_text("firenav-plan 1\nfloor 0\n#?#\n")
    with pytest.raises(H.BenchError, match="bad.plan"):
        H.run_bench(tiny_protocol(scenario=str(bad)), ["bfs"], tmp_path / "o", progress=False)
    out = tmp_path / "run"
    H.run_bench(tiny_protocol(episodes=1, coverages=(0.2,)), ["bfs"], out, progress=False)
    with pytest.raises(H.BenchError, match="another run's results.*episodes"):
        H.run_bench(tiny_protocol(episodes=2, coverages=(0.2,)), ["bfs"], out, progress=False, resume=True)
    with pytest.raises(H.BenchError, match="--resume"):
        H.run_bench(tiny_protocol(episodes=1, coverages=(0.2,)), ["bfs"], out, progress=False)
    # the same protocol may gain agents on --resume (how a learned agent joins a finished sweep)
    s = H.run_bench(tiny_protocol(episodes=1, coverages=(0.2,)), ["astar"], out, progress=False, resume=True)
    assert s["agents"] == ["bfs", "astar"] and s["complete"]


def test_cli_bench_and_episode_video(tmp_path: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(
        app,
        [
            "bench",
            "--scenario",
            "tiny",
            "--agents",
            "bfs,oracle",
            "--coverage",
            "0.3",
            "--episodes",
            "2",
            "--max-steps",
            "60",
            "--out",
            str(tmp_path / "b"),
            "--no-progress",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "| oracle |" in res.output
    res = runner.invoke(
        app, ["bench", "--scenario", "tiny", "--agents", "bfs", "--coverage", "0.3,2", "--out", str(tmp_path / "c")]
    )
    assert res.exit_code != 0 and "coverage must be in [0, 1]" in res.output
    res = runner.invoke(app, ["bench", "--agents", "bogus", "--out", str(tmp_path / "d")])
    assert res.exit_code == 2 and "unknown agent 'bogus'" in res.output
    gif = tmp_path / "ep.gif"
    res = runner.invoke(
        app,
        [
            "episode",
            "--scenario",
            "tiny",
            "--agent",
            "astar-replan",
            "--coverage",
            "0.2",
            "--seed",
            "0",
            "--episode",
            "1",
            "--max-steps",
            "40",
            "--out",
            str(gif),
        ],
    )
    assert res.exit_code == 0, res.output
    import imageio.v3 as iio

    frames = iio.imread(gif, index=None)
    assert frames.shape[0] >= 2 and frames.shape[-1] in (3, 4)
    assert "astar-replan:" in res.output


def test_protocol_flareups_reach_the_env_and_the_oracle(tmp_path: Path) -> None:
    proto, b = H.resolve(tiny_protocol(flareups=0, episodes=2))
    runner = H.EpisodeRunner(proto, b)
    agent = runner.agent("bfs")
    assert runner.env_for(agent).config.flareups == 0
    assert runner._label_env.config.flareups == 0
    assert H.Protocol.from_json(proto.to_json()) == proto
    assert H.Protocol.from_json({k: v for k, v in proto.to_json().items() if k != "flareups"}).flareups is None
    # the effective fire settings are fingerprinted: the env default (2) and an explicit 2 agree, 0 does not
    default, _ = H.resolve(tiny_protocol())
    two, _ = H.resolve(tiny_protocol(flareups=2))
    assert default.fire_sha256 == two.fire_sha256 != proto.fire_sha256


def test_agent_env_settings_are_checked_up_front(tmp_path: Path) -> None:
    from firenav.agents.base import register_agent
    from firenav.agents.planners import OneShotAgent

    class Greedy(OneShotAgent):
        def __init__(self, name: str, sensors=(), extra=None) -> None:
            super().__init__(name, "astar")
            self._sensors, self._extra = sensors, extra or {}

        def required_sensors(self):
            return self._sensors

        def env_kwargs(self):
            return self._extra

    register_agent("test-bad-sensor", lambda n: Greedy(n, sensors=("no-such-sensor",)))
    register_agent("test-sets-fire", lambda n: Greedy(n, extra={"flareups": 0}))
    register_agent("test-local-map", lambda n: Greedy(n, sensors=("pose", "local_map"), extra={"local_map_radius": 3}))
    with pytest.raises(H.BenchError, match="no-such-sensor"):
        H.run_bench(tiny_protocol(), ["test-bad-sensor"], tmp_path / "a", progress=False)
    with pytest.raises(H.BenchError, match="may not change protocol argument.*flareups"):
        H.run_bench(tiny_protocol(), ["test-sets-fire"], tmp_path / "b", progress=False)
    s = H.run_bench(
        tiny_protocol(episodes=2, coverages=(0.2,)), ["test-local-map", "astar"], tmp_path / "c", progress=False
    )
    rows = {r["agent"]: r for r in s["rows"]}
    assert rows["test-local-map"]["successes"] == rows["astar"]["successes"]  # same episodes, same fires


def test_one_scenario_interface_serves_buildings_and_terrains():
    """The harness and certifier reach every kind of world through `scenario_for`: a terrain name gets the
    wildfire kind (a WildfireEnv), any other name the building kind (a FireEnv)."""
    from firenav.bench.scenarios import BuildingScenario, Scenario, scenario_for
    from firenav.env.fire_env import FireEnv
    from firenav.env.vector import FireVectorEnv
    from firenav.wildfire.bench import TerrainScenario
    from firenav.wildfire.env import WildfireEnv, WildfireVectorEnv

    assert isinstance(scenario_for("wildfire:3"), TerrainScenario)
    assert isinstance(scenario_for("tiny"), BuildingScenario)
    for name, env_type, vec_type in (("tiny", FireEnv, FireVectorEnv), ("wildfire:3", WildfireEnv, WildfireVectorEnv)):
        kind = scenario_for(name)
        assert isinstance(kind, Scenario)
        building = kind.load(name)
        assert kind.fingerprint(name, building) == kind.fingerprint(name, kind.load(name))
        env = kind.make_env(name, plan=building, sensors=("pose",))
        assert isinstance(env, env_type)
        env.close()
        vec = kind.make_vec_env(name, 3, plan=building, sensors=("pose",))  # the env of `firenav bench --batch`
        assert isinstance(vec, vec_type) and vec.num_envs == 3
        vec.close()
    assert scenario_for("wildfire:3").fingerprint("wildfire:3", None) != scenario_for("wildfire:4").fingerprint(
        "wildfire:4", None
    )


def test_reuse_takes_another_runs_records_of_the_same_episodes(tmp_path: Path) -> None:
    """`--reuse`: an unchanged agent's records come from another run of the same episodes (plain or gzipped), a
    new agent runs, and the summary equals that of running everything here."""
    import gzip

    proto = tiny_protocol(episodes=3)
    H.run_bench(proto, ["bfs", "dstar-lite"], tmp_path / "full", progress=False)
    src = tmp_path / "published"
    src.mkdir()
    (src / "run.json").write_text((tmp_path / "full" / "run.json").read_text())
    with gzip.open(src / "episodes.jsonl.gz", "wt", encoding="utf-8") as fh:
        fh.write((tmp_path / "full" / H.EPISODES_FILE).read_text())
    out = tmp_path / "reused"
    s = H.run_bench(tiny_protocol(episodes=3), ["bfs", "dstar-lite"], out, progress=False, reuse=src)
    recs = H.read_episodes(out / H.EPISODES_FILE)
    assert {r["agent"] for r in recs if "reused_from" in r} == {"bfs", "dstar-lite"}
    assert s["_written"] == 0  # everything came from the published run
    assert _summary(out) == _summary(tmp_path / "full")
    # a run with more slots reuses the shared slots and runs the rest
    out2 = tmp_path / "more"
    s2 = H.run_bench(tiny_protocol(episodes=4), ["bfs", "dstar-lite"], out2, progress=False, reuse=tmp_path / "full")
    assert s2["_written"] == 2 * 2  # slot 3 at both levels, both agents
    # another scenario is refused by name
    with pytest.raises(H.BenchError, match="another scenario or fire settings"):
        H.run_bench(tiny_protocol(max_steps=50), ["bfs"], tmp_path / "x", progress=False, reuse=src)
    with pytest.raises(H.BenchError, match="file not found"):
        H.run_bench(proto, ["bfs"], tmp_path / "y", progress=False, reuse=tmp_path / "nope.jsonl")
