"""Certified episodes: soundness (the oracle's plan wins in the real env; a brute-force search agrees with the
oracle's verdict), determinism and reuse, the shipped list, coverage tracking, and tier labels in summaries."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from firenav.bench import harness as H
from firenav.bench.certify import CertifiedSet, certify, find_stored
from firenav.cli import app
from firenav.env.fire_env import FireEnv
from firenav.fire.scenario import EpisodeSpec
from firenav.planners.oracle import solve_episode
from firenav.world.cells import CellKind


def tiny_certified(**kw) -> H.Protocol:
    base = dict(scenario="tiny", coverages=(0.2, 0.4), episodes=3, seed=0, max_steps=60)
    base.update(kw)
    return H.Protocol(**base)


def _strip(cs: CertifiedSet) -> dict:
    d = cs.to_json()
    d.pop("seconds")
    return d


def test_certification_is_deterministic_and_independent_of_workers() -> None:
    proto, b = H.resolve(tiny_certified())
    one = certify(proto, b)
    two = certify(proto, b, workers=2)  # other processes, other order of work: the same list
    assert _strip(one) == _strip(two)
    # every slot is certified on its own: a subset of slots gives the same episodes
    part = certify(proto, b, slots=range(1, 2))
    assert [e.to_json() for lvl in part.levels for e in lvl] == [
        e.to_json() for lvl in one.levels for e in lvl if e.slot == 1
    ]
    runner = H.EpisodeRunner(proto, b)
    for lvl in one.levels:
        assert [e.slot for e in lvl] == sorted(e.slot for e in lvl)
        for e in lvl:
            assert e.draws >= 1 and e.spec.seed >= H.HARNESS_SEED_BASE
            # not the certifier's solver again: the oracle's plan, played action by action in the real env, wins
            # in exactly the certified optimal length
            r = runner.run("oracle", e.spec, e.slot)
            assert r["success"] and r["steps"] == e.optimal_length, (e.to_json(), r["outcome"], r["steps"])
    # the raw protocol's episode is kept when the oracle solves it (draw 0 is the raw seed)
    raw = H.raw_episode_specs(b, proto)
    for ci, lvl in enumerate(one.levels):
        for e in lvl:
            if e.draws == 1 and e.replaced == 0:
                assert e.spec == raw[ci][e.slot]
            else:
                assert e.spec.seed != raw[ci][e.slot].seed


def _env(proto: H.Protocol, b) -> FireEnv:
    return FireEnv(plan=b, sensors=("pose",), **proto.env_kwargs())


def _scenario(proto: H.Protocol, b, spec: EpisodeSpec):
    return _env(proto, b).core.scenario.with_coverage(spec.coverage)


def _dose(proto: H.Protocol, b) -> float:
    return _env(proto, b).core.step_seconds / 60.0


def test_the_oracle_plan_wins_every_certified_episode_on_a_multi_floor_plan(tmp_path: Path) -> None:
    """Executed action by action in the real env (via the harness's oracle agent) on a generated two-floor
    building with stairs and furniture, the oracle reaches the target in every certified episode."""
    from firenav.world.generator import generate_building

    b = generate_building(7, floors=2, height=11, width=17)
    assert all((b.kind == k).any() for k in (CellKind.STAIRS_UP, CellKind.STAIRS_DOWN, CellKind.FURNITURE))
    plan = tmp_path / "two.plan"
    plan.write_text(b.to_text())
    proto = H.Protocol(scenario=str(plan), coverages=(0.3, 0.6), episodes=6, max_steps=120)
    s = H.run_bench(proto, ["oracle", "astar"], tmp_path / "run", progress=False)
    recs = H.read_episodes(tmp_path / "run" / H.EPISODES_FILE)
    oracle = [r for r in recs if r["agent"] == "oracle"]
    assert len(oracle) == sum(lvl["episodes"] for lvl in s["certification"]["levels"]) >= 10
    assert all(r["success"] and r["steps"] == r["optimal_length"] for r in oracle)
    assert any(r["start"][0] != r["target"][0] for r in oracle)  # some routes take the stairs
    assert all(r["tier"] == "future" for r in oracle)


def _brute_force_solvable(env: FireEnv, depth: int) -> bool:
    """Does any action sequence of at most `depth` steps reach the target? Every sequence is tried in the real
    env (copied at each branch), one step at a time; no knowledge of the fire or of the oracle is used. Sequences
    that leave the agent in the same state (position, heading, heat dose) after the same number of steps are
    followed once: the fire does not depend on the agent, so their futures are the same (issue 28: 780 env copies
    per episode became a few dozen)."""
    frontier = [env]
    for _ in range(depth):
        reached: dict = {}
        for parent in frontier:
            for a in range(5):
                e = copy.deepcopy(parent)
                _, _, term, trunc, info = e.step(a)
                if info["outcome"] == "success":
                    return True
                if not (term or trunc):
                    reached.setdefault((info["position"], info["heading"], info["heat_dose"]), e)
        frontier = list(reached.values())
    return False


def test_brute_force_agrees_with_the_oracle_verdict_at_a_short_horizon() -> None:
    from firenav.world.builtin import resolve_scenario

    b = resolve_scenario("tiny")
    horizon = 4
    env = FireEnv(plan=b, sensors=("pose",), max_steps=horizon, fire_coverage=0.6)
    scen = env.core.scenario
    dose = env.core.step_seconds / 60.0
    verdicts = []
    cases = [((0, 2, 3), (0, 1, 5), 1), ((0, 2, 3), (0, 3, 6), 1), ((0, 2, 2), (0, 1, 5), 0)]
    for start, target, heading in cases:
        for seed in range(40, 50):
            spec = EpisodeSpec(start=start, target=target, heading=heading, seed=seed, coverage=0.6)
            env.reset(
                seed=seed,
                options={"start": start, "target": target, "heading": heading, "fire_seed": seed, "coverage": 0.6},
            )
            brute = _brute_force_solvable(env, horizon)
            oracle = solve_episode(b, spec, scen.with_coverage(0.6), horizon, dose).solvable
            assert brute == oracle, (start, target, heading, seed)
            verdicts.append(oracle)
    assert any(verdicts) and not all(verdicts)  # both verdicts occur, so the check can fail either way


def test_shipped_default_list_matches_certification_and_tracks_coverage() -> None:
    proto, b = H.resolve(H.Protocol())
    hit = find_stored(proto)
    assert hit is not None and "protocols" in hit[1], "the default paper protocol's certified list must ship"
    cs = hit[0]
    assert [len(lvl) for lvl in cs.levels] == [100] * 8
    # recompute two slots at every level: the same episodes as shipped
    part = certify(proto, b, slots=range(2))
    assert [e.to_json() for lvl in part.levels for e in lvl] == [
        e.to_json() for lvl in cs.levels for e in lvl if e.slot < 2
    ]
    for st in cs.level_stats():
        c = st["coverage"]
        cert, raw = st["mean_coverage_developed_certified"], st["mean_coverage_developed_all_draws"]
        # the tolerances of tests/test_fire.py: certification does not select mild fires beyond them
        below = 0.03 if c <= 0.6 else 0.15
        for x in (cert, raw):
            assert c - below <= x <= c + 0.02, st
        assert abs(cert - raw) <= 0.04, st
    seeds = [e.spec.seed for lvl in cs.levels for e in lvl]
    assert len(set(seeds)) == len(seeds) and min(seeds) >= H.HARNESS_SEED_BASE


def test_runs_reuse_the_certified_list_and_added_agents_meet_the_same_episodes(tmp_path: Path) -> None:
    proto = tiny_certified()
    first = tmp_path / "first"
    s1 = H.run_bench(proto, ["bfs"], first, progress=False)
    assert (first / H.CERTIFIED_FILE).exists() and s1["complete"]
    # an agent added to the finished run meets exactly the same episodes
    s2 = H.run_bench(proto, ["dstar-lite"], first, progress=False, resume=True)
    assert s2["complete"] and s2["timing"]["certification_s"] == 0.0
    recs = H.read_episodes(first / H.EPISODES_FILE)
    by_agent = {
        a: sorted(
            (r["coverage"], r["episode"], r["seed"], tuple(r["start"]), tuple(r["target"]))
            for r in recs
            if r["agent"] == a
        )
        for a in ("bfs", "dstar-lite")
    }
    assert by_agent["bfs"] == by_agent["dstar-lite"] and len(by_agent["bfs"]) == 6
    assert all(r["protocol"] == "certified" and r["solvable"] and r["draws"] >= 1 for r in recs)
    # another run takes the list from --protocol-file and meets the same episodes
    other = tmp_path / "other"
    s3 = H.run_bench(proto, ["bfs"], other, progress=False, protocol_file=first / H.CERTIFIED_FILE)
    assert s3["timing"]["certification_s"] == 0.0
    assert (other / H.CERTIFIED_FILE).read_text() == (first / H.CERTIFIED_FILE).read_text()
    strip = [{k: v for k, v in r.items() if not k.endswith("_ms")} for r in recs if r["agent"] == "bfs"]
    again = [{k: v for k, v in r.items() if not k.endswith("_ms")} for r in H.read_episodes(other / H.EPISODES_FILE)]
    assert sorted(strip, key=H.record_key) == sorted(again, key=H.record_key)
    # a list certified for another protocol is refused, naming the difference
    with pytest.raises(H.BenchError, match="another protocol.*episodes"):
        H.run_bench(
            tiny_certified(episodes=2), ["bfs"], tmp_path / "x", progress=False, protocol_file=first / H.CERTIFIED_FILE
        )
    damaged = tmp_path / "damaged.json"
    damaged.write_text((first / H.CERTIFIED_FILE).read_text()[:100])
    with pytest.raises(H.BenchError, match="damaged.json.*not valid JSON"):
        H.run_bench(proto, ["bfs"], tmp_path / "y", progress=False, protocol_file=damaged)


def test_summaries_group_agents_by_tier(tmp_path: Path) -> None:
    out = tmp_path / "run"
    agents = ["random-walk", "astar", "dstar-lite", "astar-replan", "oracle"]
    s = H.run_bench(tiny_certified(coverages=(0.2,), episodes=2), agents, out, progress=False)
    want = {
        "random-walk": "plan",
        "astar": "initial",
        "dstar-lite": "observed",
        "astar-replan": "full",
        "oracle": "future",
    }
    assert s["tiers"] == want
    saved = json.loads((out / "summary.json").read_text())
    assert saved["tiers"] == want and saved["certification"]["levels"][0]["episodes"] == 2
    assert all(r["tier"] == want[r["agent"]] for r in H.read_episodes(out / H.EPISODES_FILE))
    md = (out / "summary.md").read_text()
    for a, t in want.items():
        assert f"| {t} | {a} |" in md
    assert md.index("| plan | random-walk |") < md.index("| initial | astar |") < md.index("| future | oracle |")
    assert "## Certification" in md and "Success among solvable" not in md
    # the raw protocol keeps its solvable table
    raw = H.run_bench(
        tiny_certified(coverages=(0.2,), episodes=2, kind="raw"), ["bfs"], tmp_path / "raw", progress=False
    )
    assert "Success among solvable" in (tmp_path / "raw" / "summary.md").read_text() and "certification" not in raw


def test_learned_agents_take_the_tier_of_their_sensors() -> None:
    from firenav.agents.base import SENSOR_TIERS, make_agent, tier_of_sensors
    from firenav.sensors import available_sensors

    assert set(available_sensors()) <= set(SENSOR_TIERS), "every sensor declares its tier"
    assert tier_of_sensors(("pointgoal", "waypoint")) == "plan"
    assert tier_of_sensors(("thermal", "pointgoal", "waypoint")) == "observed"
    assert tier_of_sensors(("thermal", "fire_waypoint")) == "full"
    assert tier_of_sensors(("local_map",)) == "full"
    with pytest.raises(ValueError, match="no-such-sensor"):
        tier_of_sensors(("no-such-sensor",))
    for name in ("dqn-full", "dqn-full:generated"):
        agent = make_agent(name)
        assert agent.knowledge == "full" and "fire_waypoint" in agent.required_sensors()
        assert agent.meta["frames"] == 0 and agent.meta["updates"] == 0  # pretrained only, as documented


def test_cli_protocol_options(tmp_path: Path) -> None:
    runner = CliRunner()
    out = tmp_path / "b"
    res = runner.invoke(
        app,
        [
            "bench",
            "--scenario",
            "tiny",
            "--agents",
            "bfs",
            "--coverage",
            "0.2",
            "--episodes",
            "2",
            "--max-steps",
            "60",
            "--out",
            str(out),
            "--no-progress",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "certified" in res.output and "| initial | bfs |" in res.output
    cert = out / H.CERTIFIED_FILE
    res = runner.invoke(
        app, ["bench", "--protocol-file", str(cert), "--agents", "astar", "--out", str(tmp_path / "c"), "--no-progress"]
    )
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["bench", "--protocol-file", str(cert), "--episodes", "3", "--out", str(tmp_path / "d")])
    assert res.exit_code == 2 and "drop --episodes" in res.output
    res = runner.invoke(app, ["bench", "--protocol", "bogus", "--scenario", "tiny", "--out", str(tmp_path / "e")])
    assert res.exit_code == 2 and "protocol must be one of certified, raw" in res.output
    lst = tmp_path / "list.json"
    res = runner.invoke(
        app,
        [
            "certify",
            "--scenario",
            "tiny",
            "--coverage",
            "0.2",
            "--episodes",
            "2",
            "--max-steps",
            "60",
            "--out",
            str(lst),
        ],
    )
    assert res.exit_code == 0, res.output
    assert CertifiedSet.load(lst).to_json()["levels"] == CertifiedSet.load(cert).to_json()["levels"]
    assert np.isfinite(CertifiedSet.load(lst).seconds)


def test_a_smaller_protocol_is_a_slice_of_the_shipped_list() -> None:
    """Fewer levels and episodes reuse the shipped list, and the slice equals certifying them from scratch."""
    proto, b = H.resolve(H.Protocol(coverages=(0.3, 0.7), episodes=3))
    hit = find_stored(proto)
    assert hit is not None and "slice" in hit[1]
    fresh = certify(proto, b)
    assert _strip(hit[0]) == _strip(fresh)
    assert H.episode_specs(b, proto) == fresh.specs()


def test_certified_evaluation_episodes_stay_below_the_benchmark_seeds() -> None:
    from firenav.bench.certify import EVAL_SEED_BASE, certified_eval_specs
    from firenav.world.builtin import resolve_scenario

    b = resolve_scenario("tiny")
    covs = [0.1, 0.3, 0.5]
    specs = certified_eval_specs(b, covs, max_steps=60)
    assert specs and all(EVAL_SEED_BASE <= s.seed < H.HARNESS_SEED_BASE for s in specs)
    env = FireEnv(plan=b, sensors=("pose",), max_steps=60, fire_coverage=0.0)
    for s in specs:
        assert solve_episode(b, s, env.core.scenario.with_coverage(s.coverage), 60, env.core.step_seconds / 60).solvable
    assert certified_eval_specs(b, covs, max_steps=60) == specs  # deterministic
