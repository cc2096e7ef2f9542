"""Wildfire scenario: fuel model rates, the automaton's fire against Behave's, env semantics, oracle soundness.

The full comparison with the Behave engine itself (pyrothermel) is tests/test_wildfire_behave.py."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import firenav  # noqa: F401  (registers the env ids)
from firenav.fire.kernels import BURNING
from firenav.fire.scenario import EpisodeSpec, fire_rollout
from firenav.wildfire.calibration import measure_point_fire, shape_errors, uniform_terrain
from firenav.wildfire.env import WildfireEnv
from firenav.wildfire.fuels import (
    BURNABLE_MODELS,
    FUEL_MODELS,
    MPH_TO_M_S,
    as_moisture,
    model_number,
    spread_rates,
)
from firenav.wildfire.generator import generate_terrain
from firenav.wildfire.scenario import WildfireParams, WildfireScenario, init_wildfire, wildfire_rollout

CH_PER_H_TO_M_S = 20.1168 / 3600.0


def test_all_standard_models_are_shipped_by_number_and_code():
    anderson = set(range(1, 14))
    scott_burgan = {*range(101, 110), *range(121, 125), *range(141, 150), *range(161, 166), *range(181, 190)}
    scott_burgan |= set(range(201, 205))
    assert set(BURNABLE_MODELS) == anderson | scott_burgan and len(scott_burgan) == 40
    for n in BURNABLE_MODELS:
        assert model_number(FUEL_MODELS[n].code) == n and model_number(FUEL_MODELS[n].code.lower()) == n
    assert model_number("GR2") == 102 and model_number("102") == 102 and model_number("SH5") == 145
    assert FUEL_MODELS[106].heat_dead == 9000  # GR6 (Scott & Burgan 2005)
    assert FUEL_MODELS[102].dynamic and not FUEL_MODELS[145].dynamic


def test_rothermel_matches_andersons_published_rates():
    # Anderson (1982) table 1: rate of spread at 8 % dead and 100 % live fuel moisture, 5 mi/h midflame wind, ch/h.
    # His 1982 figures for 5 (brush) and 7 (southern rough) came from older code: Behave (and this model, within
    # 0.3 % of it) gives 14.5 and 26 ch/h there
    published = {1: 78, 2: 35, 3: 104, 4: 75, 5: 18, 6: 32, 7: 20, 8: 1.6, 9: 7.5, 10: 7.9, 11: 6.0, 12: 13.0, 13: 13.5}
    m = {"d1": 0.08, "d10": 0.08, "d100": 0.08, "lh": 1.0, "lw": 1.0}
    for n, want in published.items():
        got = spread_rates(n, m, 5 * MPH_TO_M_S, 0.0).head / CH_PER_H_TO_M_S
        assert got == pytest.approx(want, rel=0.35 if n == 7 else 0.2), n
    assert spread_rates(0, m, 3.0, 0.0).head == 0.0


def test_spread_rates_inputs_and_errors():
    r = spread_rates("FM1", 0.06, np.array([0.0, 1.0, 3.0]), 0.0)
    assert r.head.shape == (3,) and np.all(np.diff(r.head) > 0) and r["flank"][0] == r["back"][0] == r.head[0]
    assert isinstance(spread_rates(1, 0.06, 3.0, 30.0).head, float)
    assert as_moisture(0.06) == as_moisture({"d1": 0.06, "d10": 0.06, "d100": 0.06, "lh": 0.6, "lw": 0.9})
    with pytest.raises(ValueError, match="unknown fuel model code 'XX9'"):
        spread_rates("XX9", 0.06, 1.0, 0.0)
    with pytest.raises(ValueError, match="unknown fuel model number 14"):
        spread_rates(14, 0.06, 1.0, 0.0)
    with pytest.raises(ValueError, match="missing lw"):
        spread_rates(1, {"d1": 0.06, "d10": 0.06, "d100": 0.06, "lh": 0.6}, 1.0, 0.0)
    with pytest.raises(ValueError, match=r"moisture\['d10'\] = 1.5: dead fuel moisture"):
        spread_rates(1, {"d1": 0.06, "d10": 1.5, "d100": 0.06, "lh": 0.6, "lw": 0.9}, 1.0, 0.0)
    with pytest.raises(ValueError, match="wind_m_s"):
        spread_rates(1, 0.06, -1.0, 0.0)
    with pytest.raises(ValueError, match="slope_pct"):
        spread_rates(1, 0.06, 1.0, float("nan"))
    with pytest.raises(TypeError, match="code string"):
        spread_rates(1.5, 0.06, 1.0, 0.0)


@pytest.mark.parametrize("fuel", ["FM1", "GR2", "SH5", "TL3"])
@pytest.mark.parametrize("wind", [1.0, 3.0])
def test_point_ignition_front_matches_behave(fuel, wind):
    """The automaton's fire from one burning cell on uniform fuel, flat and on a 30 % slope with the wind
    upslope: head, flank (90 degrees) and back (180 degrees) from the ignition point against Behave's rates."""
    for slope in (0.0, 30.0):
        row = measure_point_fire(fuel, wind, slope, height=15, width=36)
        for k in ("head", "flank", "back"):
            assert row[f"{k}_m_s"] == pytest.approx(row[f"behave_{k}_m_s"], rel=0.20), (fuel, wind, slope, k)
            # 16 directions put these three rays on grid directions, and arrival times are exact there
            assert row[f"{k}_m_s"] == pytest.approx(row[f"behave_{k}_m_s"], rel=1e-3), (fuel, wind, slope, k)
        assert row["head_m_s"] > 2 * row["back_m_s"]


def test_fire_shape_follows_the_ellipse_off_the_grid_axes():
    """Every cell's arrival from a point ignition against the ellipse's, with the wind on and off the axes:
    16 directions keep it within 20 % (the fire between two grid directions runs along the chord)."""
    for wind_from in (270.0, 247.5, 225.0):
        e = shape_errors("FM1", 3.0, wind_from, size=41)
        assert -0.20 < e["min_error"] and e["max_error"] < 1e-4, e
        assert abs(e["median_error"]) < 0.10, e


def test_fire_runs_faster_upslope_than_downslope():
    up = measure_point_fire("FM1", 0.0, 36.4, height=15, width=36)  # 20 degrees
    assert up["head_m_s"] == pytest.approx(up["behave_head_m_s"], rel=1e-3)
    assert up["back_m_s"] == pytest.approx(up["behave_back_m_s"], rel=1e-3)
    assert up["head_m_s"] > 2 * up["back_m_s"]
    hill = uniform_terrain(15, slope_deg=20.0, uphill="east", width=36)
    from firenav.wildfire.calibration import _ray_rate, point_fire

    alex_params = WildfireParams(wind_m_s=0.0, heterogeneity=0.0, spread_model="alexandridis")
    alex = point_fire(hill, alex_params, (7, 12), stop_at=[(7, 9)])
    t = alex.state.t_ign
    assert _ray_rate(t, (7, 12), (0, 1), 5.0) > _ray_rate(t, (7, 12), (0, -1), 5.0)  # exp(a theta_s) slows downhill


@pytest.fixture(scope="module")
def terrain():
    return generate_terrain(0)


def _spec(terrain, seed=5, coverage=0.3, i=0):
    return EpisodeSpec(
        start=tuple(int(x) for x in terrain.building.starts[i]),
        target=tuple(int(x) for x in terrain.building.targets[i]),
        heading=1,
        seed=seed,
        coverage=coverage,
    )


def test_fire_is_reproducible_bounded_and_reaches_the_coverage(terrain):
    sc = WildfireScenario(terrain, coverage=0.3)
    spec = _spec(terrain)
    a = wildfire_rollout(terrain, spec, sc, 150)
    b = fire_rollout(terrain.building.kind, terrain.cell_m, spec, sc, 150)  # through the building fire's hook
    assert np.array_equal(a.burn, b.burn) and np.array_equal(a.temp, b.temp) and np.array_equal(a.smoke, b.smoke)
    c = wildfire_rollout(terrain, replace(spec, seed=6), sc, 150)
    assert not np.array_equal(a.burn, c.burn)
    p = sc.params
    assert a.temp.min() >= p.ambient_c - 1e-3 and a.temp.max() <= p.flame_c + 1e-3
    assert a.smoke.min() >= 0.0 and a.smoke.max() <= p.smoke_max
    burnable = terrain.burnable
    reached = (a.burn[:, 0] != 0).reshape(a.burn.shape[0], -1)[:, burnable.reshape(-1)].mean(axis=1)
    assert reached[0] == pytest.approx(0.15, abs=0.02)  # half the request at the start
    assert 0.29 <= reached[-1] <= 0.32
    assert np.all(np.diff(reached) >= 0)
    assert not (a.burn[:, 0][:, ~burnable] == BURNING).any()


@pytest.mark.parametrize("wind_from, drow, dcol", [(270.0, 0, 1), (90.0, 0, -1), (0.0, 1, 0), (225.0, -1, 1)])
def test_smoke_drifts_downwind_at_the_wind_speed(wind_from, drow, dcol):
    from firenav.wildfire import kernels as WK

    params = WildfireParams(wind_m_s=2.0, wind_from_deg=wind_from)
    q = params.kernel_array(5.0)
    h = w = 60
    burn = np.zeros((h, w), np.uint8)
    temp = np.full((h, w), params.ambient_c, np.float32)
    smoke = np.zeros((h, w), np.float32)
    smoke[28:32, 28:32] = 1.0  # a puff, no source: the scheme moves its centroid with the wind
    st, ss = np.empty((h + 2, w + 2), np.float32), np.empty((h + 2, w + 2), np.float32)
    soot = np.zeros((h, w), np.float32)
    rr, cc = np.mgrid[0:h, 0:w]

    def centroid():
        m = smoke.astype(np.float64)
        return (m * rr).sum() / m.sum(), (m * cc).sum() / m.sum()

    r0, c0 = centroid()
    for _ in range(30):
        WK.transport_step(burn, temp, smoke, st, ss, soot, q)
    r1, c1 = centroid()
    n = np.hypot(drow, dcol)
    shift = 2.0 * 30 / 5.0  # cells: V t / cell_m
    assert r1 - r0 == pytest.approx(shift * drow / n, abs=0.05 * shift)
    assert c1 - c0 == pytest.approx(shift * dcol / n, abs=0.05 * shift)
    assert smoke.max() < 1.0 and smoke.min() >= 0.0


def test_env_matches_rollout_step_for_step(terrain):
    env = WildfireEnv(plan=terrain, fire_coverage=0.4)
    obs, info = env.reset(seed=11)
    spec = env.spec_episode
    tl = wildfire_rollout(terrain, spec, env.core.scenario.with_coverage(spec.coverage), 400)
    rng = np.random.default_rng(0)
    t = 0
    while True:
        assert np.array_equal(env.core.burn[0], tl.burn[t]) and np.array_equal(env.core.smoke[0], tl.smoke[t])
        obs, r, term, trunc, info = env.step(int(rng.integers(5)))
        t += 1
        if term or trunc:
            break
    keys = {
        "outcome",
        "fire_coverage",
        "heat_dose",
        "distance_to_target",
        "position",
        "target",
        "steps",
        "moves",
        "bumps",
        "fire_distance",
        "episode_seed",
        "requested_coverage",
    }
    assert keys <= set(info)
    assert info["outcome"] in ("success", "burnt", "incapacitated", "timeout")
    env2 = WildfireEnv(plan=terrain, fire_coverage=0.4)
    env2.reset(seed=11)
    assert env2.spec_episode == spec


def test_env_checkers_pass():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(gym.make("firenav/Wildfire-v0", plan="wildfire:1").unwrapped, skip_render_check=True)
    sb3_check_env(gym.make("firenav/Wildfire-v0", plan="wildfire:1").unwrapped, warn=False)


def test_bad_arguments_are_named():
    with pytest.raises(TypeError, match="fire_params"):
        WildfireEnv(fire_params=None)
    with pytest.raises(ValueError, match="spread_model"):
        WildfireEnv(spread_model="huygens")
    with pytest.raises(ValueError, match="agent_step_s"):
        WildfireParams(agent_step_s=2.5)
    with pytest.raises(TypeError, match="unknown environment argument"):
        WildfireEnv(wind=3)


def test_jump_crosses_a_fire_break_and_contact_burns():
    from firenav.wildfire.terrain import terrain_from_grids

    layout = np.array([list("A.X.P....")], dtype="<U1")
    t = terrain_from_grids(layout, np.zeros((1, 9), np.float32), None, cell_m=5.0, name="line")
    env = WildfireEnv(plan=t, fire_coverage=0.0)
    env.reset(seed=0, options={"start": (0, 0, 0), "target": (0, 0, 4), "heading": 1})
    env.step(0)
    _, _, _, _, info = env.step(0)
    assert info["position"] == (0, 0, 1) and info["bumps"] == 1  # the fire break blocks walking
    _, reward, term, _, info = env.step(4)
    assert info["position"] == (0, 0, 3)
    _, reward, term, _, info = env.step(0)
    assert term and info["outcome"] == "success" and reward == 10.0


def test_oracle_plan_executes_to_success_and_planners_run(terrain):
    from firenav.bench.harness import EpisodeRunner, Protocol
    from firenav.planners.oracle import solve_episode
    from firenav.wildfire.bench import is_wildfire, load_building

    assert is_wildfire("wildfire") and is_wildfire("wildfire:3") and not is_wildfire("paper")
    proto = Protocol(scenario="wildfire", coverages=(0.3,), episodes=2)
    runner = EpisodeRunner(proto, load_building("wildfire"))
    assert isinstance(runner._label_env, WildfireEnv)
    solved = 0
    for seed in range(6):
        spec = _spec(terrain, seed=1000 + seed, coverage=0.3, i=seed % 4)
        env = runner._label_env
        env.reset(
            options={
                "start": spec.start,
                "target": spec.target,
                "heading": spec.heading,
                "fire_seed": spec.seed,
                "coverage": spec.coverage,
            }
        )
        res = solve_episode(
            runner.building, spec, env.core.scenario.with_coverage(0.3), 400, env.core.step_seconds / 60
        )
        if not res.solvable:
            continue
        solved += 1
        for a in res.actions:
            _, _, term, trunc, info = env.step(int(a))
        assert term and info["outcome"] == "success" and info["steps"] == res.length
        rec = runner.run("oracle", spec, 0)
        assert rec["success"] and rec["steps"] == res.length
        assert runner.run("astar", spec, 0)["outcome"] in ("success", "burnt", "incapacitated", "timeout")
    assert solved >= 3


def test_cameras_see_the_terrain(terrain):
    env = WildfireEnv(
        plan=terrain, fire_coverage=0.3, sensors=("pose", "thermal", "rgb", "depth"), camera_resolution=32
    )
    obs, _ = env.reset(seed=2)
    for k in ("thermal", "rgb", "depth"):
        assert np.isfinite(obs[k].astype(np.float64)).all()
    assert obs["thermal"].shape[-2:] == (32, 32)
    frames = [obs["thermal"].copy()]
    for _ in range(5):
        obs, *_ = env.step(2)
        frames.append(obs["thermal"].copy())
    assert any(not np.array_equal(frames[0], f) for f in frames[1:])  # turning changes the view


def test_warmup_protects_start_and_target(terrain):
    sc = WildfireScenario(terrain, coverage=0.6)
    for seed in range(4):
        spec = _spec(terrain, seed=seed, coverage=0.6, i=seed)
        init = init_wildfire(terrain, spec, sc)
        for _f, r, c in (spec.start, spec.target):
            assert init.burn[r, c] == 0


def test_bench_harness_runs_wildfire_scenarios(tmp_path):
    from firenav.bench.harness import BenchError, Protocol, load_building, resolve, run_bench

    proto = Protocol(scenario="wildfire:2", coverages=(0.5,), episodes=2)  # certified (the default protocol)
    summary = run_bench(proto, ["astar", "oracle"], tmp_path / "run", progress=False)
    assert summary["complete"]
    lines = (tmp_path / "run" / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 4
    import json

    for r in map(json.loads, lines):
        if r["agent"] == "oracle" and r["solvable"]:
            assert r["success"] and r["steps"] == r["optimal_length"]
    p1, _ = resolve(proto)
    p2, _ = resolve(Protocol(scenario="wildfire:3", coverages=(0.3,), episodes=2))
    assert p1.plan_sha256 != p2.plan_sha256  # the terrain (elevation and fuel included) fingerprints the run
    assert load_building("wildfire:2").num_floors == 1
    with pytest.raises(BenchError, match="terrain seed"):
        load_building("wildfire:-4")


def test_vector_env_equals_single_envs(terrain):
    n, max_steps = 3, 25
    vec = gym.make_vec(
        "firenav/Wildfire-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        plan=terrain,
        fire_coverage=0.4,
        max_steps=max_steps,
    )
    obs, _ = vec.reset(seed=7)
    singles = [WildfireEnv(plan=terrain, fire_coverage=0.4, max_steps=max_steps) for _ in range(n)]
    sobs = [e.reset(seed=7 + i)[0] for i, e in enumerate(singles)]
    done = [False] * n
    rng = np.random.default_rng(3)
    for _ in range(2 * max_steps + 5):
        for i in range(n):
            assert np.array_equal(obs["pose"][i], sobs[i]["pose"]), i
            assert np.array_equal(vec.unwrapped.core.burn[i], singles[i].core.burn[0]), i
        acts = rng.integers(0, 5, n)
        obs, rew, term, trunc, _ = vec.step(acts)
        for i, e in enumerate(singles):
            if done[i]:  # NEXT_STEP autoreset: this step resets the env, its action ignored
                sobs[i], _ = e.reset()
                done[i] = False
                assert rew[i] == 0.0
            else:
                sobs[i], r, te, tr, _ = e.step(int(acts[i]))
                assert rew[i] == r and term[i] == te and trunc[i] == tr
                done[i] = te or tr


def test_env_takes_any_fuel_map_and_five_class_moisture(terrain):
    m = {"d1": 0.04, "d10": 0.05, "d100": 0.06, "lh": 0.5, "lw": 0.8}
    env = WildfireEnv(plan=terrain, fuel_map="GR2", moisture=m, fire_coverage=0.2)
    t = env.terrain
    assert set(np.unique(t.fuel[t.burnable])) == {102}  # every vegetated cell: GR2
    assert np.array_equal(t.burnable, terrain.burnable)  # water, rock, breaks and safety zones stay bare
    assert env.wf_params.moisture == as_moisture(m)
    env.reset(seed=3)
    for _ in range(5):
        env.step(0)
    codes = np.where(np.arange(terrain.shape[1]) % 2 == 0, "SH5", "TL3")[None].repeat(terrain.shape[0], 0)
    mixed = WildfireEnv(plan=terrain, fuel_map=codes, moisture=0.08)
    assert set(np.unique(mixed.terrain.fuel[mixed.terrain.burnable])) == {145, 183}
    assert mixed.wf_params.moisture.lh == 0.6 and mixed.wf_params.moisture.d100 == 0.08  # the shorthand
    with pytest.raises(ValueError, match=r"fuel_map at row 0, column 0: unknown fuel model code 'XX1'"):
        WildfireEnv(plan=terrain, fuel_map=np.full(terrain.shape, "XX1"))
    with pytest.raises(ValueError, match=r"fuel_map must be one model or an array of shape"):
        WildfireEnv(plan=terrain, fuel_map=np.ones((3, 3), int))
    with pytest.raises(ValueError, match=r"WildfireParams.moisture\['lh'\]"):
        WildfireEnv(plan=terrain, moisture={**m, "lh": 0.0})
    # a wetter bed spreads slower: fewer cells reached after the same steps
    from firenav.wildfire.scenario import travel_times

    dry, wet = WildfireParams(moisture=0.04), WildfireParams(moisture=0.12)
    assert np.nanmedian(travel_times(t, wet)[0][t.burnable]) > np.nanmedian(travel_times(t, dry)[0][t.burnable])
