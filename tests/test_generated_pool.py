"""A certified training pool across generated buildings: `FireVectorEnv.set_episode_pool` with (building, episode)
pairs resets each env into its item's building, start, target and fire; draws are a function of the seed; the
state round-trips; bad items get clear errors; `bench.certify.generated_training_pool` certifies and caches one
list per building; PPO trains on it (`scenario='generated'`, `train_episodes='certified'`)."""

from __future__ import annotations

import numpy as np
import pytest

import firenav
from firenav.fire.scenario import EpisodeSpec
from firenav.world.generator import generate_building

SMALL = {"floors": 1, "height": 9, "width": 13}  # the generator's smallest building: fast


def _pool(n_buildings: int = 3, per: int = 2) -> list:
    out = []
    for j in range(n_buildings):
        b = generate_building(seed=100 + j, **SMALL)
        for k in range(per):
            st = tuple(int(x) for x in b.starts[k % len(b.starts)])
            tg = tuple(int(x) for x in b.targets[(j + k) % len(b.targets)])
            out.append((b, EpisodeSpec(start=st, target=tg, heading=k % 4, seed=1000 * j + k, coverage=0.2)))
    return out


def _env(n: int = 4, regenerate: bool = True, **kw):
    base = dict(sensors=("pose", "seen_fire"), max_steps=8)
    if regenerate:
        base.update(plan=None, regenerate_each_episode=True, generator={**SMALL, "seed": 0})
    else:
        base.update(plan=generate_building(seed=7, **SMALL))
    return firenav.make_vec("firenav/Building-v0", n, autoreset_mode="SameStep", **{**base, **kw})


def _match(env, pool) -> list[int]:
    """For every env, the index of the pool item it stands in (its building's layout, start, target, fire seed),
    asserting there is exactly one such item."""
    core = env.core
    found = []
    for b in range(env.num_envs):
        hits = [
            i
            for i, (bld, s) in enumerate(pool)
            if np.array_equal(core.kind[b], bld.kind)
            and core.buildings[b].to_text() == bld.to_text()
            and tuple(core.start[b]) == s.start
            and tuple(core.target[b]) == s.target
            and int(core.episode_seed[b]) == s.seed
        ]
        assert len(hits) == 1, (b, hits)
        found.append(hits[0])
    return found


@pytest.mark.parametrize("regenerate", [True, False])
def test_resets_lay_out_each_items_building_and_episode(regenerate: bool) -> None:
    pool = _pool()
    env = _env(regenerate=regenerate)
    env.set_episode_pool(pool)
    env.reset(seed=3)
    seen = set(_match(env, pool))
    # the fire is the item's: the same as a lone reset with the item's building and spec as options
    ref = _env(1, regenerate=regenerate)
    i0 = _match(env, pool)[0]
    bld, s = pool[i0]
    ref.reset(
        options={
            "building": bld,
            "start": s.start,
            "target": s.target,
            "heading": s.heading,
            "fire_seed": s.seed,
            "coverage": s.coverage,
        }
    )
    assert np.array_equal(ref.core.burn[0], env.core.burn[0]) and np.array_equal(ref.core.temp[0], env.core.temp[0])
    for _ in range(40):  # 8-step episodes: every env autoresets several times, always into a pool item
        _, _, term, trunc, _ = env.step(np.zeros(4, np.int64))
        seen.update(_match(env, pool))
    assert len({pool[i][0].name for i in seen}) == 3  # every building of the pool came up
    assert len(seen) >= 5


def test_draws_are_a_function_of_the_seed_and_state_round_trips() -> None:
    pool = _pool()
    a, b = _env(), _env()
    a.set_episode_pool(pool)
    b.set_episode_pool(pool)
    a.reset(seed=11)
    b.reset(seed=11)
    acts = np.random.default_rng(0).integers(0, 5, size=(30, 4))
    for t in range(15):
        a.step(acts[t])
        b.step(acts[t])
        assert _match(a, pool) == _match(b, pool)
    st = a.state_dict()
    assert len(st["episode_pool_buildings"]) == 3 and st["episode_pool_building"].tolist() == [0, 0, 1, 1, 2, 2]
    c = _env()  # a fresh env, no pool: the state brings pool and buildings
    c.load_state_dict(st)
    assert [x.to_text() for x, _ in c.episode_pool()] == [x.to_text() for x, _ in pool]
    assert [s for _, s in c.episode_pool()] == [s for _, s in pool]
    for t in range(15, 30):
        oa, ra, *_ = a.step(acts[t])
        oc, rc, *_ = c.step(acts[t])
        assert np.array_equal(ra, rc) and all(np.array_equal(oa[k], oc[k]) for k in oa)
        assert [x.to_text() for x in a.core.buildings] == [x.to_text() for x in c.core.buildings]
    other = _env()
    other.set_episode_pool(pool)
    other.reset(seed=12)
    runs = [_match(other, pool)]
    for t in range(15):
        other.step(acts[t])
        runs.append(_match(other, pool))
    a2 = _env()
    a2.set_episode_pool(pool)
    a2.reset(seed=11)
    first = [_match(a2, pool)]
    for t in range(15):
        a2.step(acts[t])
        first.append(_match(a2, pool))
    assert runs != first  # another seed draws other items


def test_single_building_pool_is_unchanged() -> None:
    env = _env(regenerate=False)
    bld = env.core.building
    specs = [s for _, s in _pool(1, 2)]
    specs = [
        EpisodeSpec(
            start=tuple(int(x) for x in bld.starts[k]),
            target=tuple(int(x) for x in bld.targets[k]),
            heading=0,
            seed=5 + k,
            coverage=0.2,
        )
        for k in range(2)
    ]
    env.set_episode_pool(specs)
    env.reset(seed=0)
    assert env.core.episode_pool_buildings == () and "episode_pool_buildings" not in env.state_dict()
    assert all(b is bld for b in env.core.buildings)
    assert {int(s) for s in env.core.episode_seed} <= {5, 6}


def test_bad_pool_items_get_clear_errors() -> None:
    pool = _pool()
    env = _env()
    bld, spec = pool[0]
    with pytest.raises(ValueError, match="mixes forms"):
        env.set_episode_pool([pool[0], spec])
    with pytest.raises(ValueError, match="needs one fixed building"):
        env.set_episode_pool([spec])  # bare specs while buildings are regenerated
    with pytest.raises(ValueError, match="not a Building"):
        env.set_episode_pool([("paper", spec)])
    with pytest.raises(ValueError, match="not an EpisodeSpec"):
        env.set_episode_pool([(bld, "spec")])
    with pytest.raises(ValueError, match=r"not \(Building, EpisodeSpec\)"):
        env.set_episode_pool([(bld, spec, 3)])
    big = generate_building(seed=1, floors=1, height=9, width=15)
    with pytest.raises(ValueError, match="has shape"):
        env.set_episode_pool([(big, spec)])
    wall = next((0, r, c) for r in range(9) for c in range(13) if not bld.is_walkable(0, r, c))
    bad = EpisodeSpec(start=wall, target=spec.target, heading=0, seed=1, coverage=0.2)
    with pytest.raises(ValueError, match="item 0's start .* not a walkable cell"):
        env.set_episode_pool([(bld, bad)])
    env.set_episode_pool(pool)  # the good pool is still accepted after the errors
    env.reset(seed=0)
    _match(env, pool)


def test_generated_training_pool_certifies_caches_and_is_deterministic(tmp_path, monkeypatch) -> None:
    from firenav.bench import certify as C
    from firenav.planners.graph import state_graph
    from firenav.planners.oracle import solve

    monkeypatch.setenv("FIRENAV_CERTIFIED_CACHE", str(tmp_path / "cache"))
    kw = dict(buildings=2, episodes_per_building=2, levels=2, max_steps=40, generator=SMALL)
    pool = C.generated_training_pool((0.2, 0.4), **kw)
    assert 1 <= len(pool) <= 4
    names = [b.name for b, _ in pool]
    assert set(names) <= {f"generated-s{C.GEN_POOL_BUILDING_SEED_BASE + i}-1x9x13" for i in range(2)}
    for b, s in pool:  # building i takes level i % 2; every episode is one the oracle wins
        i = int(b.name.split("-s")[1].split("-")[0]) - C.GEN_POOL_BUILDING_SEED_BASE
        assert s.coverage == (0.2, 0.4)[i % 2]
        proto = C.generated_pool_protocol(b, i, (0.2, 0.4), 2, max_steps=40)
        cert = C.SlotCertifier(proto, b)
        from firenav.fire.scenario import fire_rollout

        tl = fire_rollout(b.kind, b.cell_m, s, cert.scenario.with_coverage(s.coverage), 40)
        assert solve(state_graph(b), s, tl, 40, cert.dose_min_per_step).solvable
    assert len(list((tmp_path / "cache" / "generated").glob("*.json"))) == 2
    # a second call reads the cache: certifying again would fail here
    monkeypatch.setattr(C, "certify", lambda *a, **k: (_ for _ in ()).throw(AssertionError("certified again")))
    again = C.generated_training_pool((0.2, 0.4), **kw)
    assert [(b.to_text(), s) for b, s in again] == [(b.to_text(), s) for b, s in pool]
    with pytest.raises(ValueError, match="buildings must be an int >= 1"):
        C.generated_training_pool((0.2, 0.4), buildings=0)
    with pytest.raises(ValueError, match="generator's seed"):
        C.generated_training_pool((0.2, 0.4), generator={**SMALL, "seed": 3})


def test_ppo_trains_on_a_pool_across_buildings(tmp_path) -> None:
    from firenav.training.config import preset
    from firenav.training.ppo import PPOTrainer

    pool = _pool(3, 2)
    cfg = preset(
        "rl-tiny",
        scenario="generated",
        generator=SMALL,
        eval_scenario="tiny",
        train_episodes="certified",
        train_pool_buildings=3,
        train_pool_per_building=2,
        num_envs=8,
        num_steps=16,
        minibatch_size=64,
        bc_frames=128,
        total_frames=256,
        save_every=128,
        log_every=128,
        eval_every=10**9,
        eval_episodes=2,
        max_steps=20,
    )
    a = PPOTrainer(cfg, str(tmp_path / "a"), episode_pool=pool, quiet=True)
    _match(a.env, pool)
    a.run()
    _match(a.env, pool)  # after 384 frames of 20-step episodes, still every env in a pool item
    b = PPOTrainer(cfg, str(tmp_path / "b"), episode_pool=pool, quiet=True)
    b.run(stop_at=256)
    c = PPOTrainer(cfg, str(tmp_path / "b"), resume=True, quiet=True)  # the snapshot carries the pool
    assert [s for _, s in c.env.episode_pool()] == [s for _, s in pool]
    c.run()
    import torch

    for k, v in a.net.state_dict().items():
        assert torch.equal(v, c.net.state_dict()[k]), k
    with pytest.raises(ValueError, match="needs its episode pool"):
        PPOTrainer(cfg, str(tmp_path / "d"), quiet=True)
    with pytest.raises(ValueError, match="train_pool_focus needs a fixed building"):
        cfg.replace(train_pool_focus=0.5)
    with pytest.raises(ValueError, match="train_pool_buildings must be >= 1"):
        cfg.replace(train_pool_buildings=0)
