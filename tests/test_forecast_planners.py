"""The forecast planners (`forecast-replan`, `belief-replan`): the forecast is the fire kernel at expected rates,
the belief never reads the true fire, seen fire is refused; both run as bench agents, assistant policies and
demonstration teachers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from firenav.agents.base import EpisodeContext, make_agent
from firenav.env.fire_env import FireEnv
from firenav.fire import kernels as FK
from firenav.fire.params import FireParams
from firenav.planners import belief as belief_mod
from firenav.planners.forecast import Forecaster, ignitability_map
from firenav.world.builtin import resolve_scenario
from firenav.world.plan_format import parse_plan

HEAD = "firenav-plan 1\nname: {name}\ncell_m: 1.0\nfloor 0\n"


def _plan(name: str, rows: list[str]):
    return parse_plan(HEAD.format(name=name) + "\n".join(rows) + "\n", source=name)


# one furnished room: no doors, stairs, exits or circulation cells, so with spread_prob = heat_ignition_prob = 1
# every draw of the kernel is certain (ignitability >= 1) and its rollout is deterministic
ROOM = _plan("room", ["#########", "#A..F..T#", "#...F...#", "#T.....A#", "#########"])
LOOP = _plan("loop", ["##########", "EA......T#", "#.######.#", "#........#", "##########"])
ELL = _plan("ell", ["#########", "#######T#", "#######.#", "#######.#", "EA......#", "#########"])


def _kernel_rollout(kind, p, burn, temp, steps, coverage=1.0):
    """The env's own kernel (`advance_one`, one fire step per slice): burn and temperature per step."""
    kind = np.ascontiguousarray(kind, np.uint8)
    nbr = FK.neighbour_masks(kind)
    fuel = FK.fuel_map(kind, 1.0, nbr)
    burn, temp = burn.copy(), temp.copy()
    smoke = np.zeros_like(temp)
    sb, st, ss = np.empty_like(burn), np.empty_like(temp), np.empty_like(smoke)
    flare = np.full((1, 5), -1, np.int64)
    bs, ts = [burn.copy()], [temp.copy()]
    cov = FK.burning_fraction(kind, burn)
    t = 0
    for _ in range(steps):
        t, cov = FK.advance_one(
            kind, nbr, fuel, burn, temp, smoke, sb, st, ss, np.uint64(7), t, 1, coverage, 1.0, p, flare, 0, cov
        )
        bs.append(burn.copy())
        ts.append(temp.copy())
    return np.stack(bs), np.stack(ts)


def test_forecast_is_the_kernel_when_its_draws_are_certain() -> None:
    kind = ROOM.kind
    nbr = FK.neighbour_masks(kind)
    open_ = (nbr & FK.M_SELF_OPEN) != 0
    assert not ((nbr & FK.M_CIRCULATION) != 0)[open_].any()  # the premise: no circulation (ignitability < 1)
    params = FireParams(spread_prob=1.0, heat_ignition_prob=1.0)
    burn = np.zeros(kind.shape, np.uint8)
    burn[0, 2, 2] = FK.BURNING
    temp = np.full(kind.shape, params.ambient_c, np.float32)
    steps = 12
    kb, kt = _kernel_rollout(kind, params.as_array(), burn, temp, steps)
    assert (kb == FK.BURNING).sum(axis=(1, 2, 3))[-1] > 5  # the fire did spread
    fc = Forecaster(kind, 1.0, params, steps)
    fp, ft = fc.run(burn, temp, 1.0)
    np.testing.assert_array_equal(fp, (kb == FK.BURNING).reshape(steps + 1, -1).astype(np.float32))
    np.testing.assert_allclose(ft, kt.reshape(steps + 1, -1), rtol=0, atol=1e-3)


def _reference(kind, nbr, ign, p0, b0, f0, t0, params: FireParams, cov_target: float, steps: int):
    """A plain numpy version of the expected-rate rollout (no stairwells): the kernel's update with every
    burning indicator replaced by its probability (firenav.planners.forecast's docstring)."""
    f32 = np.float32
    nf, nh, nw = kind.shape
    n = kind.size
    m = nbr.reshape(-1).astype(np.int64)
    idx = np.arange(n)
    nb = [np.maximum(idx - nw, 0), np.minimum(idx + 1, n - 1), np.minimum(idx + nw, n - 1), np.maximum(idx - 1, 0)]
    opn = [(m & b) != 0 for b in (1, 2, 4, 8)]
    is_open = (m & FK.M_SELF_OPEN) != 0
    dt = params.dt_s
    d_t = f32(params.heat_diffusion)
    loss = f32(1.0 - (1.0 - params.heat_loss) ** dt)
    wall = f32(params.wall_heating)
    fw = f32(1.0 - (1.0 - params.flame_heating) ** dt)
    flame, amb = f32(params.flame_c), f32(params.ambient_c)
    lam, qh = f32(params.spread_prob), f32(1.0 - params.heat_ignition_prob)
    bm = f32(params.hrr_mw_per_m2 * dt)
    P, B, F, T = p0.copy(), b0.copy(), f0.copy(), t0.copy()
    outp, outt = [P.copy()], [T.copy()]
    for _ in range(steps):
        spread = P[is_open].sum(dtype=np.float32) / max(int(is_open.sum()), 1) < cov_target
        n_open = sum(o.astype(np.float32) for o in opn)
        ex = np.zeros(n, np.float32)
        for o, j in zip(opn, nb, strict=True):
            ex = ex + np.where(o, T[j], f32(0))
        ex = ex - n_open * T
        t_new = np.where(is_open, T + (d_t * ex + P * (fw * (flame - T))), T + wall * ex)
        t_new = np.clip(t_new - loss * (t_new - amb), amb, flame).astype(np.float32)
        q = np.ones(n, np.float32)
        for o, j in zip(opn, nb, strict=True):
            q = q * (f32(1) - lam * np.where(o, P[j], f32(0)))
        q = np.where(T > params.ignition_c, q * qh, q)
        u = f32(1) - P - B
        ok = spread & is_open & (F > 0) & (u > 0)
        hz = np.where(ok, np.minimum(f32(1), (f32(1) - q) * ign) * u, f32(0))
        burning = is_open & (P > 0)
        left = F - P * bm
        out = burning & (left <= 0)
        F = np.where(out, f32(0), np.where(burning, left, F)).astype(np.float32)
        B = np.where(out, B + P, B).astype(np.float32)
        pn = (np.where(out, f32(0), P) + hz).astype(np.float32)
        P = np.where(pn >= f32(1e-6), pn, f32(0)).astype(np.float32)
        T = t_new
        outp.append(P.copy())
        outt.append(T.copy())
    return np.stack(outp), np.stack(outt)


def test_forecast_equals_expected_rate_rollout_on_tiny_plan() -> None:
    b = resolve_scenario("tiny")
    kind = np.ascontiguousarray(b.kind, np.uint8)
    nbr = FK.neighbour_masks(kind)
    params = FireParams()
    # what the agent has seen: two burning cells (one of them furniture) and hot gas beside them
    state = np.zeros(kind.shape, np.uint8)
    state[0, 1, 7] = FK.BURNING
    state[0, 3, 9] = FK.BURNING
    temp = np.full(kind.shape, params.ambient_c, np.float32)
    temp[0, 1, 6] = 420.0
    temp[0, 2, 9] = 350.0
    steps = 40
    fc = Forecaster(kind, b.cell_m, params, steps)
    fp, ft = fc.run(state, temp, 1.0)
    ign = ignitability_map(nbr, kind)
    p0 = (state.reshape(-1) == FK.BURNING).astype(np.float32)
    rp, rt = _reference(kind, nbr, ign, p0, np.zeros_like(p0), fc.fuel0.copy(), temp.reshape(-1), params, 1.0, steps)
    assert rp[-1].sum() > p0.sum() + 1.0  # it spreads
    np.testing.assert_allclose(fp, rp, rtol=0, atol=2e-5)
    np.testing.assert_allclose(ft, rt, rtol=0, atol=2e-3)
    # deterministic: the same seen cells give the same forecast
    fp2, _ = fc.run(state, temp, 1.0)
    np.testing.assert_array_equal(fp2, fp)
    # the coverage gate stops spread as the kernel's does
    gp, _ = fc.run(state, temp, 0.0)
    np.testing.assert_array_equal(gp[-1] > 0, gp[0] > 0)


def _episode(agent_name: str, env: FireEnv, ctx: EpisodeContext, obs, info, limit: int = 400) -> tuple:
    """(actions, the belief's hypotheses, its weights after every step)."""
    agent = make_agent(agent_name)
    agent.reset(ctx, obs, info)
    actions, weights = [], []
    for _ in range(limit):
        a = int(agent.act(obs, info))
        actions.append(a)
        weights.append(agent.belief.weights.copy())
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
    return actions, agent.belief.burn.copy(), np.stack(weights)


def test_belief_never_reads_the_true_fire(monkeypatch: pytest.MonkeyPatch) -> None:
    env = FireEnv(plan="tiny", fire_coverage=0.4, max_steps=40)
    spec0 = None
    runs = []
    for altered in (False, True):
        obs, info = env.reset(seed=11, options={"fire_seed": 4242, "coverage": 0.4, "start": (0, 3, 1)})
        ctx = EpisodeContext.from_env(env)
        spec0 = ctx.spec
        if altered:
            ctx = dataclasses.replace(ctx, spec=dataclasses.replace(ctx.spec, seed=ctx.spec.seed + 987_654))
            true_seed = spec0.seed
            real = belief_mod.fire_rollout

            def guarded(kind, cell_m, spec, scenario, steps, true_seed=true_seed, real=real):
                if spec.seed in (true_seed, true_seed + 987_654):
                    raise AssertionError("belief-replan read the episode's true fire")
                return real(kind, cell_m, spec, scenario, steps)

            def no_future(self, agent_steps=None):
                raise AssertionError("belief-replan asked for the future fire")

            monkeypatch.setattr(belief_mod, "fire_rollout", guarded)
            monkeypatch.setattr(EpisodeContext, "future_fire", no_future)
        runs.append(_episode("belief-replan:4", env, ctx, obs, info))
    (a0, h0, w0), (a1, h1, w1) = runs
    assert len(a0) > 3 and h0.any()  # it walked, and its hypotheses hold fire
    assert a0 == a1
    np.testing.assert_array_equal(h0, h1)  # the hypotheses do not depend on the seed it was handed
    np.testing.assert_array_equal(w0, w1)


def _static_fire_env(building, cells, pose):
    env = FireEnv(plan=building, fire_coverage=0.0, flareups=0, max_steps=60)
    f, r, c, h = pose
    obs, info = env.reset(seed=0, options={"start": (f, r, c), "heading": h, "target": tuple(building.targets[0])})
    for cell in cells:
        env.core.burn[0][cell] = FK.BURNING
        env.core.temp[0][cell] = 800.0
    return env, obs, info


@pytest.mark.parametrize("name", ["forecast-replan", "belief-replan:2"])
def test_refuses_a_route_through_seen_fire(name: str) -> None:
    # the loop: the short way along the top row is on fire (seen from the start), the long way round is clear
    fire = (0, 1, 5)
    env, obs, info = _static_fire_env(LOOP, [fire], (0, 1, 1, 1))
    ctx = EpisodeContext.from_env(env)
    agent = make_agent(name)
    agent.reset(ctx, obs, info)
    visited = []
    for _ in range(60):
        a = int(agent.act(obs, info))
        if agent.last_plan is not None:
            cells = {(s >> 2) for s in agent.last_plan.states.tolist()}
            assert agent.graph.cell(*fire) not in cells
        obs, _, term, trunc, info = env.step(a)
        visited.append(tuple(int(x) for x in info["position"]))
        if term or trunc:
            break
    assert info["outcome"] == "success"
    assert fire not in visited
    # the corridor: the only way is through the fire, so it never goes (it waits instead of burning)
    env, obs, info = _static_fire_env(ELL, [(0, 4, 4)], (0, 4, 1, 1))
    agent.reset(EpisodeContext.from_env(env), obs, info)
    for _ in range(15):
        obs, _, term, trunc, info = env.step(int(agent.act(obs, info)))
        assert info["outcome"] != "burnt"
        assert tuple(int(x) for x in info["position"]) != (0, 4, 4)


def test_registered_observed_and_as_assistant_policy() -> None:
    from firenav.assist.assistant import Assistant

    for name in ("forecast-replan", "belief-replan", "belief-replan:3"):
        assert make_agent(name).knowledge == "observed"
    with pytest.raises(ValueError, match="number of hypotheses"):
        make_agent("belief-replan:x")
    from firenav.assist.policy import EpisodePrior
    from firenav.fire.scenario import FireScenario

    with pytest.raises(ValueError, match="needs the incident's prior"):  # belief-replan reads the prior, no more
        Assistant(LOOP, policy="belief-replan:2", target=(0, 1, 8))
    prior = EpisodePrior((0, 1, 1), 1, 0.3, FireScenario())  # entering at the west end, facing east
    for name, kw in (("forecast-replan", {}), ("belief-replan:2", {"prior": prior})):
        a = Assistant(LOOP, policy=name, target=(0, 1, 8), **kw)
        g = a.update({"time_s": 0, "position": {"floor": 0, "row": 1, "col": 1}, "heading": "E"})
        assert g.route[-1] == (0, 1, 8) and len(g.route) == 8
        g = a.update(
            {
                "time_s": 1,
                "position": {"floor": 0, "row": 1, "col": 2},
                "heading": "E",
                "fire": {"burning": [[0, 1, 5]]},
            }
        )
        assert (0, 1, 5) not in g.route and g.route[-1] == (0, 1, 8)


def test_teacher_agents_fill_the_demonstration_memory(tmp_path) -> None:
    from firenav.agents.dqn.config import DQNConfig, fast_config
    from firenav.training.dqn import Trainer

    with pytest.raises(ValueError, match="teacher agent"):
        DQNConfig(demo_expert="astar")
    with pytest.raises(ValueError, match="number of hypotheses"):
        DQNConfig(demo_expert="belief-replan:x", demo_frames=10_000)
    cfg = fast_config(
        scenario="tiny",
        coverage=(0.2, 0.2),
        max_steps=40,
        num_envs=2,
        total_frames=160,
        learning_starts=10**9,
        eval_every=10**9,
        save_every=10**9,
        log_every=10**9,
        hidden=16,
        buffer_frames=400,
        sensors=("local_map", "pointgoal"),
        frame_key="local_map",
        demo_expert="forecast-replan",
        demo_frames=160,
    )
    tr = Trainer(cfg, str(tmp_path / "run"), progress=False)
    st = tr.demo_stats
    assert st["frames"] == 160 and st["episodes"] >= 2
    assert st["success"] > 0.5  # the planner's play, not random actions (tiny plan, low coverage)
