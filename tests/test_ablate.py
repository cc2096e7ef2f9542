"""`firenav ablate`: an input an agent ignores changes nothing when zeroed; one it follows does; planners refused."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from firenav.agents.base import Agent, EpisodeContext, register_agent
from firenav.agents.expert import expert_actions
from firenav.bench.ablate import AblationError, Condition, action_vector, parse_replace, parse_zero, run_ablation
from firenav.bench.harness import Protocol


class RouteFollower(Agent):
    """A hand-made 'learned' agent: reads seen_waypoint and pointgoal, acts on seen_waypoint alone."""

    learned = True
    knowledge = "observed"

    def __init__(self, name: str) -> None:
        self.name = name
        self.epsilon = 0.5  # ablation must switch this off (else agreement would fall below 1)
        self.rng = np.random.default_rng(0)

    def required_sensors(self) -> tuple[str, ...]:
        return ("seen_waypoint", "pointgoal")

    def reset(self, ctx: EpisodeContext, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        assert set(obs) >= {"seen_waypoint", "pointgoal"}

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        if self.rng.random() < self.epsilon:
            return int(self.rng.integers(0, 5))
        return int(expert_actions(obs["seen_waypoint"]))


register_agent("test-route-follower", RouteFollower)

PROTO = Protocol(scenario="tiny", coverages=(0.2, 0.5), episodes=2, seed=0, max_steps=60)


@pytest.fixture(scope="module")
def result() -> tuple[dict[str, Any], list[dict[str, Any]]]:
    conds = [Condition(zeroed=("pointgoal",)), Condition(zeroed=("seen_waypoint",))]
    return run_ablation("test-route-follower", conds, PROTO, reference="seen_waypoint")


def test_ignored_input_changes_nothing(result) -> None:
    res, recs = result
    assert res["agent"] == "test-route-follower" and res["reference"] == "seen_waypoint"
    base, no_goal, no_route = res["conditions"]
    assert base["zeroed"] == [] and base["replaced"] == {}
    assert base["episodes"] == no_goal["episodes"] == 4
    assert base["agreement"] == 1.0  # greedy: the epsilon of 0.5 was switched off
    assert no_goal["agreement"] == 1.0 and no_goal["success"] == base["success"]
    # the same episodes, step for step
    by = {c: [(r["seed"], r["outcome"], r["steps"]) for r in recs if r["condition"] == c] for c in (0, 1)}
    assert by[0] == by[1]
    assert base["success"] > 0  # the route follower wins some tiny episodes (so "equal" is not 0 == 0)


def test_followed_input_matters(result) -> None:
    res, _ = result
    base, _, no_route = res["conditions"]
    assert no_route["zeroed"] == ["seen_waypoint"]
    assert no_route["agreement"] < 0.5  # zeros name no move: it idles while the route says go
    assert no_route["success"] < base["success"]


def test_agent_reference_and_replacement() -> None:
    conds = parse_replace(["seen_waypoint=dstar-lite"])
    res, _ = run_ablation("test-route-follower", conds, Protocol(**{**PROTO.to_json(), "episodes": 1}), "dstar-lite")
    base, rep = res["conditions"]
    assert rep["replaced"] == {"seen_waypoint": "dstar-lite"}
    # fed D* Lite's action as its route, the follower takes D* Lite's action at every step
    assert rep["agreement"] == 1.0
    assert 0.0 < base["agreement"] <= 1.0


def test_action_vector_round_trip() -> None:
    like = np.zeros(8, np.float32)
    like[6] = 0.4
    for a in range(5):
        v = action_vector(a, like)
        assert int(expert_actions(v)) == a and v[6] == np.float32(0.4)


def test_bad_input_is_refused() -> None:
    with pytest.raises(AblationError, match="planner"):
        run_ablation("dstar-lite", parse_zero(["seen_fire"]), PROTO)
    with pytest.raises(AblationError, match="does not read 'thermal'"):
        run_ablation("test-route-follower", parse_zero(["thermal"]), PROTO)
    with pytest.raises(AblationError, match="neither an agent nor"):
        run_ablation("test-route-follower", [], PROTO, reference="no-such-thing")
    with pytest.raises(AblationError, match="shape"):
        run_ablation("test-route-follower", parse_replace(["pointgoal=seen_waypoint"]), PROTO)
    with pytest.raises(AblationError, match="SENSOR=AGENT_OR_SENSOR"):
        parse_replace(["pointgoal"])


def test_cli_writes_the_schema(tmp_path) -> None:
    from firenav.cli import app

    out = tmp_path / "abl"
    args = ["ablate", "--agent", "test-route-follower", "--zero", "pointgoal", "--reference", "seen_waypoint"]
    args += ["--scenario", "tiny", "--coverage", "0.2", "--episodes", "1", "--max-steps", "60", "--out", str(out)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    data = json.loads((out / "ablation.json").read_text())
    assert set(data) == {"agent", "reference", "conditions"}
    assert [set(c) for c in data["conditions"]] == [{"zeroed", "replaced", "episodes", "success", "agreement"}] * 2
    assert data["conditions"][0]["zeroed"] == [] and data["conditions"][1]["zeroed"] == ["pointgoal"]
    md = (out / "summary.md").read_text()
    assert md.count("| pointgoal |") == 1 and "firenav ablate --agent test-route-follower" in md
    bad = CliRunner().invoke(app, ["ablate", "--agent", "astar", "--zero", "pose", "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "planner" in bad.output
