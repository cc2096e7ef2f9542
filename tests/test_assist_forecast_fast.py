"""The forecast policies' fast path (issue 25's latency goal): a forecast computed only as far as the search reads
it, carried on when the search reaches further, and reused while the belief is unchanged, must give the routes
the whole forecast gives, on every decision of real assisted episodes."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

from firenav.assist.evaluate import EvalConfig, certified_specs, load_plan, run_episode
from firenav.assist.policy import ForecastRoute
from firenav.env.kernels import TURN_LEFT
from firenav.fire.params import FireParams
from firenav.planners.forecast import Forecaster, SpaceTimeSearch


def _fire_state(building, coverage: float, steps: int, seed: int = 3):
    from firenav.env.fire_env import FireEnv

    env = FireEnv(plan=building, sensors=("pose",), max_steps=400, fire_coverage=coverage)
    env.reset(seed=seed)
    for _ in range(steps):
        env.step(TURN_LEFT)  # stand and turn: the fire grows
    return env.core.burn[0].copy(), env.core.temp[0].copy()


def test_started_and_extended_forecast_is_bit_identical_to_a_whole_run() -> None:
    b = load_plan("paper")
    burn, temp = _fire_state(b, 0.3, 25)
    assert (temp > 30).sum() > 10  # a fire to forecast
    ref = Forecaster(b.kind, b.cell_m, FireParams(), 64)
    fast = Forecaster(b.kind, b.cell_m, FireParams(), 64)
    p_all, t_all = (x.copy() for x in ref.run(burn, temp, 1.0))
    for first in (1, 5, 17, 65):
        p, t = fast.start(burn, temp, 1.0, first)
        assert p.shape[0] == first
        assert np.array_equal(p, p_all[:first]) and np.array_equal(t, t_all[:first])
        for more in (first + 3, 40, 65):
            p, t = fast.extend(more)
            assert p.shape[0] == min(more, 65)  # the slices asked for (all computed so far are kept)
            assert np.array_equal(p, p_all[: p.shape[0]]) and np.array_equal(t, t_all[: t.shape[0]])
    p_few, _ = ref.run(burn, temp, 0.2, 30)  # the coverage gate too
    p, _ = fast.start(burn, temp, 0.2, 10)
    p, _ = fast.extend(30)
    assert np.array_equal(p, p_few)
    ref.run(burn, temp, 1.0)
    with pytest.raises(RuntimeError, match="start first"):
        ref.extend(10)


@pytest.mark.parametrize("policy", ["forecast-replan", "belief-replan:4"])
def test_fast_forecast_routes_equal_the_whole_forecasts_routes(monkeypatch, policy: str) -> None:
    b = load_plan("paper")
    specs = certified_specs("paper", b, (0.3,), 2, 0, 400)
    assert specs
    from firenav.env.fire_env import FireEnv

    env = FireEnv(plan=b, sensors=("pose",), max_steps=400, fire_coverage=0.0)
    cfg = replace(EvalConfig(plans=("paper",), coverages=(0.3,), episodes=2, person="disoriented"), policy=policy)
    orig = ForecastRoute._forecast_plan
    seen = {"decisions": 0, "differ": 0}
    refs: dict[int, tuple[Forecaster, SpaceTimeSearch]] = {}
    stats: list[dict] = []

    def checked(self, state, blocked, temp, dose, **hyp):
        res = orig(self, state, blocked, temp, dose, **hyp)
        if id(self) not in refs:
            refs[id(self)] = (copy.deepcopy(self.forecaster), SpaceTimeSearch(self.graph, self.heuristic))
            stats.append(self.forecast_stats)
        fc, st = refs[id(self)]
        p, t = fc.run(self._state, temp, self.coverage_target)  # the whole horizon, as before the fast path
        want = st.plan(int(state), self.goal_cell, p, t, self.weights, 0.0, dose, self.weights.horizon, **hyp)
        seen["decisions"] += 1
        same = (res is None and want is None) or (
            res is not None
            and want is not None
            and np.array_equal(res[0].states, want[0].states)
            and np.array_equal(res[0].actions, want[0].actions)
            and res[0].cost == want[0].cost
            and res[1] == want[1]
        )
        seen["differ"] += int(not same)
        return res

    monkeypatch.setattr(ForecastRoute, "_forecast_plan", checked)
    for _, spec, _ in specs:
        for cond in ("assisted-observed", "assisted-full"):
            run_episode(b, env, spec, cond, cfg)
    assert seen["decisions"] > 50 and seen["differ"] == 0, seen
    total = {k: sum(s[k] for s in stats) for k in stats[0]}
    # the fast path did work: fewer slices than the whole horizon on average, some forecasts carried on
    assert total["slices"] < 0.9 * 65 * total["decisions"], total
    assert total["extended"] > 0 or total["reused"] > 0, total
