"""Fire, heat and smoke: physical invariants, coverage control, determinism and agent independence."""

from __future__ import annotations

import numpy as np
import pytest

import firenav
from firenav.env import FireEnv
from firenav.fire import BURNING, BURNT_OUT, UNBURNT, EpisodeSpec, FireParams, FireScenario, fire_rollout, init_fire
from firenav.world.builtin import paper_building
from firenav.world.cells import FLOOR_AREA, CellKind


def paper_timeline(coverage: float, seed: int = 11, steps: int = 120, **kw):
    b = paper_building()
    spec = EpisodeSpec(
        start=tuple(b.starts[0]), target=tuple(b.targets[len(b.targets) // 2]), heading=0, seed=seed, coverage=coverage
    )
    return b, fire_rollout(b.kind, b.cell_m, spec, FireScenario(coverage=coverage, **kw), steps)


@pytest.mark.parametrize("coverage", [0.1, 0.3, 0.5, 0.8])
def test_invariants_over_an_episode(coverage):
    b, tl = paper_timeline(coverage)
    p = FireParams()
    walls = (b.kind == CellKind.WALL) | (b.kind == CellKind.WINDOW)
    assert not (tl.burn[:, walls] == BURNING).any(), "walls and windows never burn"
    assert (tl.temp >= p.ambient_c - 1e-3).all() and (tl.temp <= p.flame_c + 1e-3).all()
    assert (tl.smoke >= 0).all() and (tl.smoke <= p.smoke_max + 1e-6).all()
    # burn states only move forward: unburnt -> burning -> burnt out, never back
    assert (np.diff(tl.burn.astype(np.int8), axis=0) >= 0).all()
    burning = tl.burn == BURNING
    assert tl.temp[burning].mean() > 500, "flames sit at several hundred deg C"


def test_fuel_never_increases_and_burnt_out_cells_stay_out():
    b = firenav.parse_plan("firenav-plan 1\nname: strip\nfloor 0\n#######\n#A...T#\n#######\n", "strip.plan")
    spec = EpisodeSpec(start=(0, 1, 1), target=(0, 1, 5), heading=1, seed=0, coverage=1.0)
    init = init_fire(b.kind, 1.0, spec, FireScenario(coverage=1.0, flareups=0, ignitions=0))
    init.burn[0, 1, 3] = BURNING
    from firenav.fire import kernels as K

    fuel_prev = init.fuel.copy()
    sb, st, ss = np.empty_like(init.burn), np.empty_like(init.temp), np.empty_like(init.smoke)
    p = FireParams().as_array()
    cov = K.burning_fraction(b.kind, init.burn)
    seen_out = np.zeros_like(init.burn, dtype=bool)
    for t in range(1000):  # a floor cell holds 180 MJ: 720 s at 0.25 MW
        t, cov = K.advance_one(
            b.kind,
            K.neighbour_masks(b.kind),
            init.fuel,
            init.burn,
            init.temp,
            init.smoke,
            sb,
            st,
            ss,
            init.key,
            t,
            1,
            1.0,
            1.0,
            p,
            init.flareups,
            0,
            cov,
        )
        assert (init.fuel <= fuel_prev + 1e-6).all()
        assert not (seen_out & (init.burn != BURNT_OUT)).any()
        seen_out |= init.burn == BURNT_OUT
        fuel_prev = init.fuel.copy()
    assert seen_out[0, 1, 3] and init.fuel[0, 1, 3] == 0.0


@pytest.mark.parametrize("coverage", [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8])
def test_coverage_tracks_requested(coverage):
    """At the start half the request burns; once developed (150 steps, no flare-ups) the mean over seeds is
    within 3 points of it up to 0.6 and every seed above 3/4 of it (3/5 above 0.6) (a fire walled into a few
    rooms can stall: corridors carry little fuel). Above 0.6 the corridors must burn too and their light fuel
    burns out within 160 s, so coverage settles lower (benchmarks/fire_coverage.py measures it)."""
    devs = []
    for seed in (11, 12, 13, 14, 15, 16):
        b, tl = paper_timeline(coverage, seed=seed, steps=200, flareups=0)
        cov = (tl.burn[:, b.floor_area] == BURNING).mean(axis=1)
        assert coverage * 0.5 - 0.01 <= cov[0] <= coverage * 0.5 + 0.03
        developed = cov[150:]
        floor = 0.75 if coverage <= 0.6 else 0.6
        assert np.all(developed <= coverage + 0.02) and np.all(developed >= floor * coverage)
        devs.append(developed.mean())
    below = 0.03 if coverage <= 0.6 else 0.15
    assert np.mean(devs) >= coverage - below


def test_zero_coverage_means_no_fire():
    b, tl = paper_timeline(0.0)
    assert not (tl.burn == BURNING).any()
    assert np.allclose(tl.temp, FireParams().ambient_c) and not tl.smoke.any()


def test_fire_keeps_changing_and_flares_up_on_route():
    from firenav.world.geodesic import UNREACHABLE, distance_field, shortest_cell_path

    b, tl = paper_timeline(0.4, steps=80)
    changes = [(tl.burn[i] != tl.burn[i - 1]).sum() for i in range(1, 81)]
    assert sum(c > 0 for c in changes) >= 10
    on_route = 0
    for seed in range(11, 21):
        spec = EpisodeSpec(
            start=tuple(b.starts[0]), target=tuple(b.targets[seed * 13]), heading=0, seed=seed, coverage=0.4
        )
        sc = FireScenario(coverage=0.4)
        init = init_fire(b.kind, b.cell_m, spec, sc)
        tl = fire_rollout(b.kind, b.cell_m, spec, sc, 70)
        assert init.n_flareups == 2
        start, target = np.array(spec.start), np.array(spec.target)
        route = shortest_cell_path(b.kind, start, target, blocked=tl.burn[0] == BURNING)
        cells = {tuple(int(x) for x in c) for c in route} if route is not None else set()
        for step, f, r, c, radius in init.flareups[:2]:
            i = step - init.t0  # agent steps after the start (one fire step per agent step)
            assert 3 <= i <= 60 and tl.burn[i + 1, f, r, c] != 0, "a flare-up ignites at its scheduled step"
            assert max(abs(r - spec.start[1]), abs(c - spec.start[2])) > 2 or f != spec.start[0]
            if (f, r, c) in cells:
                on_route += 1
                blocked = tl.burn[0] == BURNING
                blocked[f, max(r - radius, 0) : r + radius + 1, max(c - radius, 0) : c + radius + 1] = True
                assert distance_field(b.kind, target[None], blocked)[tuple(start)] < UNREACHABLE, "a detour remains"
    assert on_route >= 5


def test_fire_is_reproducible_and_seed_dependent():
    _, a = paper_timeline(0.5, seed=5, steps=40)
    _, b = paper_timeline(0.5, seed=5, steps=40)
    _, c = paper_timeline(0.5, seed=6, steps=40)
    assert np.array_equal(a.burn, b.burn) and np.array_equal(a.temp, b.temp) and np.array_equal(a.smoke, b.smoke)
    assert not np.array_equal(a.burn, c.burn)


def test_env_fire_equals_rollout_and_ignores_the_agent():
    """The oracle's replay matches the env step for step, whatever the agent does."""
    kw = dict(plan="paper", fire_coverage=0.5, max_steps=60)
    opts = {"start": (0, 9, 1), "target": (2, 2, 3), "heading": 1, "fire_seed": 42}
    b = paper_building()
    spec = EpisodeSpec(start=opts["start"], target=opts["target"], heading=1, seed=42, coverage=0.5)
    tl = fire_rollout(b.kind, b.cell_m, spec, FireScenario(coverage=0.5), 60)
    for policy in (lambda i: 2, lambda i: 3 if i % 2 else 2):  # two agents that never leave the start cell
        env = FireEnv(**kw)
        env.reset(seed=0, options=opts)
        for i in range(60):
            _, _, term, trunc, _ = env.step(policy(i))
            if term or trunc:
                break
            np.testing.assert_array_equal(env.core.burn[0], tl.burn[i + 1])
            np.testing.assert_array_equal(env.core.temp[0], tl.temp[i + 1])


def test_heat_never_crosses_walls():
    # two sealed rooms (no door): not a valid plan for navigation, but the right scene for heat transfer
    from firenav.world.cells import SYMBOL_TO_KIND

    rows = ["#########", "#...#...#", "#...#...#", "#########"]
    kind = np.array([[[SYMBOL_TO_KIND[ch] for ch in row] for row in rows]], dtype=np.uint8)
    b = firenav.Building(kind, targets=[(0, 1, 7)], starts=[(0, 1, 1)], name="two-rooms")
    spec = EpisodeSpec(start=(0, 1, 1), target=(0, 1, 7), heading=1, seed=1, coverage=1.0)
    init = init_fire(b.kind, 1.0, spec, FireScenario(coverage=1.0, ignitions=0, flareups=0))
    init.burn[0, 1:3, 1:4] = BURNING
    from firenav.fire import kernels as K

    sb, st, ss = np.empty_like(init.burn), np.empty_like(init.temp), np.empty_like(init.smoke)
    cov = K.burning_fraction(b.kind, init.burn)
    t = 0
    for _ in range(120):  # unfurnished rooms hold 40 MJ/m^2: flames for 160 s
        t, cov = K.advance_one(
            b.kind,
            K.neighbour_masks(b.kind),
            init.fuel,
            init.burn,
            init.temp,
            init.smoke,
            sb,
            st,
            ss,
            init.key,
            t,
            1,
            1.0,
            1.0,
            FireParams().as_array(),
            init.flareups,
            0,
            cov,
        )
    assert init.temp[0, 1:3, 1:4].min() > 500
    assert init.temp[0, 1:3, 4].max() > 100, "the separating wall warms up on the fire side"
    np.testing.assert_allclose(init.temp[0, 1:3, 5:8], 20.0)
    assert not init.smoke[0, 1:3, 5:8].any() and not (init.burn[0, 1:3, 5:8] == BURNING).any()


def test_hot_gas_and_smoke_near_fire_and_up_stairs():
    plan = (
        "firenav-plan 1\nname: stairwell\nfloor 0\n#######\n#A.^..#\n#.....#\n#######\n"
        "floor 1\n#######\n#..v.TW\n#.....#\n#######\n"
    )
    b = firenav.parse_plan(plan, "stairwell.plan")
    spec = EpisodeSpec(start=(0, 1, 1), target=(1, 1, 5), heading=1, seed=3, coverage=1.0)
    init = init_fire(b.kind, 1.0, spec, FireScenario(coverage=1.0, ignitions=0, flareups=0))
    init.burn[0, 1, 3] = BURNING
    from firenav.fire import kernels as K

    sb, st, ss = np.empty_like(init.burn), np.empty_like(init.temp), np.empty_like(init.smoke)
    cov = K.burning_fraction(b.kind, init.burn)
    t = 0
    ignited_above = False
    for _ in range(60):
        t, cov = K.advance_one(
            b.kind,
            K.neighbour_masks(b.kind),
            init.fuel,
            init.burn,
            init.temp,
            init.smoke,
            sb,
            st,
            ss,
            init.key,
            t,
            1,
            1.0,
            1.0,
            FireParams().as_array(),
            init.flareups,
            0,
            cov,
        )
        ignited_above |= init.burn[1, 1, 3] != UNBURNT
    assert ignited_above, "fire climbs the stairwell"
    assert init.smoke[1].sum() > 0 and init.temp[1, 1, 3] > 100
    # the window at (1, 1, 6) vents: the cell beside it holds less smoke than the stair landing
    assert init.smoke[1, 1, 5] < init.smoke[1, 1, 3]


def test_scenario_rejects_bad_values():
    with pytest.raises(ValueError, match="fire_coverage"):
        FireScenario(coverage=1.2)
    with pytest.raises(ValueError, match="fire_steps_per_agent_step"):
        FireScenario(fire_steps_per_agent_step=0)
    with pytest.raises(ValueError, match="heat weights"):
        FireParams(heat_diffusion=0.3)


def test_floor_area_definition():
    assert not FLOOR_AREA[CellKind.WALL] and not FLOOR_AREA[CellKind.WINDOW] and FLOOR_AREA[CellKind.FURNITURE]


def test_init_fires_batched_equals_init_fire_one_by_one():
    """The batched warm-up (threads over episodes) gives each episode exactly its own init_fire."""
    from firenav.fire.scenario import init_fires

    b = paper_building()
    jobs = []
    for s in range(10):  # >= 2 jobs with fire: the threaded build; coverage 0 is no fire at all
        cov = (0.0, 0.1, 0.5, 0.8, 0.3)[s % 5]
        spec = EpisodeSpec(
            start=tuple(b.starts[s % len(b.starts)]),
            target=tuple(b.targets[(37 * s) % len(b.targets)]),
            heading=0,
            seed=s,
            coverage=cov,
        )
        jobs.append((b.kind, b.cell_m, spec, FireScenario(coverage=cov)))
    for one, many in zip((init_fire(*j) for j in jobs), init_fires(jobs), strict=True):
        assert one.t0 == many.t0 and one.key == many.key and one.n_flareups == many.n_flareups
        np.testing.assert_array_equal(one.flareups, many.flareups)
        for name in ("fuel", "burn", "temp", "smoke"):
            np.testing.assert_array_equal(getattr(one, name), getattr(many, name), err_msg=name)
