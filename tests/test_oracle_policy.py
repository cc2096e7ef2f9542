"""The oracle's policy for every state (`firenav.planners.oracle_policy`), checked against the forward space-time
search (an independent reference) and against the env itself, and the trainer's oracle teacher built on it."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

import firenav
from firenav.agents.expert import IDLE, env_context, expert_actions
from firenav.bench.certify import training_pool
from firenav.planners.graph import state_graph
from firenav.planners.oracle import solve
from firenav.planners.oracle_policy import (
    UNREACHABLE,
    follow,
    option_value,
    policy_table,
    teacher_label,
    winning_set,
)

MAX_STEPS = 60


@functools.lru_cache(maxsize=1)
def _pool() -> list:
    return training_pool("tiny", (0.2, 0.5), 8, seed=0, max_steps=MAX_STEPS)


def _env(n: int = 1):
    return firenav.make_vec(
        "firenav/Building-v0", n, plan="tiny", max_steps=MAX_STEPS, autoreset_mode="SameStep", sensors=("vitals",)
    )


def _solve_both(env, b: int):
    ctx = env_context(env, b)
    g = state_graph(ctx.building)
    tl = ctx.future_fire()
    dose = float(env.core._dose_min_per_step)
    return g, ctx, tl, policy_table(g, ctx.spec, tl, MAX_STEPS, dose), solve(g, ctx.spec, tl, MAX_STEPS, dose)


def _reset_to(env, spec) -> None:
    opts = dict(start=spec.start, target=spec.target, heading=spec.heading, fire_seed=spec.seed, coverage=spec.coverage)
    env.reset(seed=0, options=opts)


def test_start_value_equals_the_forward_search_on_certified_episodes() -> None:
    env = _env()
    pool = _pool()
    assert len(pool) >= 30
    for spec in pool:
        _reset_to(env, spec)
        g, _, _, tab, ref = _solve_both(env, 0)
        assert ref.solvable  # certified
        # the program relaxes the dose limit: never longer than the forward search, equal when the dose fits
        assert tab.start_value() is not None and tab.start_value() <= ref.length
        if tab.start_dose < 1.0:
            assert tab.start_value() == ref.length, spec
        # its own actions from the start win in exactly V steps
        assert follow(g, tab, 0, tab.start) == (ref.length if tab.start_dose < 1.0 else tab.start_value(), True)


def test_unsolvable_episodes_and_states_are_flagged() -> None:
    env = _env(24)
    env.reset(seed=list(range(500, 524)))
    lost = 0
    for b in range(24):
        g, _, _, tab, ref = _solve_both(env, b)
        if tab.start_value() is None:  # a relaxation: nothing the program calls lost can be won forward
            assert not ref.solvable
        elif not ref.solvable:
            assert tab.start_dose >= 1.0  # only the dose separates them
        # every unreachable (t, state) has no action, and no action from it wins (sampled)
        t_idx, s_idx = np.nonzero(tab.value[:-1] == UNREACHABLE)
        assert np.all(tab.action[t_idx, s_idx] == -1)
        for i in np.random.default_rng(b).choice(len(t_idx), size=min(20, len(t_idx)), replace=False):
            t, s = int(t_idx[i]), int(s_idx[i])
            for a in range(5):
                v = option_value(
                    tab.value, tab.code, tab.goal_cell, g.indptr, g.dst, g.via, g.act, g.bump_action, t, s, a
                )
                assert v == UNREACHABLE
            label, flag = teacher_label(
                tab.value, tab.action, tab.code, tab.goal_cell, g.indptr, g.dst, g.via, g.act, g.bump_action,
                t, s, 3, 0,
            )  # fmt: skip
            assert (label, flag) == (3, 2)  # the fallback: the route's action, flagged
            lost += 1
    assert lost > 0


def test_following_the_table_from_random_reachable_states_wins_in_exactly_v_steps_in_the_env() -> None:
    """Random actions for t steps (the fire ignores the agent), then the table's actions: the env reports success
    after exactly V[t, state] more steps, without burning."""
    env = _env()
    rng = np.random.default_rng(0)
    core = env.core
    checked = 0
    for spec in _pool()[:24]:
        for _ in range(3):
            _reset_to(env, spec)
            g, _, _, tab, _ = _solve_both(env, 0)
            alive = True
            for _ in range(int(rng.integers(0, 12))):
                _, _, term, trunc, _ = env.step(np.array([rng.integers(5)]))
                if term[0] or trunc[0]:
                    alive = False
                    break
            if not alive:
                continue
            t = int(core.t[0])
            s = g.state(*core.pos[0], int(core.heading[0]))
            v = int(tab.value[t, s])
            if v == int(UNREACHABLE):
                continue
            steps = 0
            while True:
                a = int(tab.action[int(core.t[0]), g.state(*core.pos[0], int(core.heading[0]))])
                assert a >= 0
                _, _, term, trunc, info = env.step(np.array([a]))
                steps += 1
                if term[0] or trunc[0]:
                    break
            outcome = info["final_info"]["outcome"][0]
            if outcome == "incapacitated":  # the dose the program relaxes (module docstring); not on tiny
                continue
            assert (outcome, steps) == ("success", v), (spec, t, s)
            checked += 1
    assert checked >= 30


def test_deterministic_and_clear_errors() -> None:
    env = _env()
    _reset_to(env, _pool()[0])
    g, ctx, tl, tab, _ = _solve_both(env, 0)
    again = policy_table(g, ctx.spec, tl, MAX_STEPS, float(env.core._dose_min_per_step))
    assert np.array_equal(tab.value, again.value) and np.array_equal(tab.action, again.action)
    assert tab.start_dose == again.start_dose
    bad = dataclasses.replace(tl, burn=tl.burn[:, :, :-1], temp=tl.temp[:, :, :-1])
    with pytest.raises(ValueError, match="do not match the building"):
        policy_table(g, ctx.spec, bad, MAX_STEPS, 0.1)
    with pytest.raises(ValueError, match="start"):
        policy_table(g, dataclasses.replace(ctx.spec, start=(0, 99, 0)), tl, MAX_STEPS, 0.1)
    with pytest.raises(ValueError, match="max_steps"):
        policy_table(g, ctx.spec, tl, 0, 0.1)
    with pytest.raises(ValueError, match="dose_min_per_step"):
        policy_table(g, ctx.spec, tl, MAX_STEPS, float("nan"))


def test_teacher_keeps_the_route_where_it_wins_and_departs_where_it_loses() -> None:
    """teacher_label: the route's action when it still wins within V + slack, the table's action otherwise."""
    env = _env()
    _reset_to(env, _pool()[5])
    g, _, _, tab, _ = _solve_both(env, 0)
    args = (tab.value, tab.action, tab.code, tab.goal_cell, g.indptr, g.dst, g.via, g.act, g.bump_action)
    seen = {0: 0, 1: 0}
    for t in range(0, 20):
        for s in np.flatnonzero(tab.value[t] < UNREACHABLE)[:200]:
            if tab.action[t, s] < 0:
                continue
            v = int(tab.value[t, s])
            for route in range(5):
                vr = int(option_value(*args[:1], *args[2:], t, int(s), route))
                for slack in (0, 3, -1):
                    label, flag = teacher_label(*args, t, int(s), route, slack)
                    keep = vr != int(UNREACHABLE) and (slack < 0 or vr <= v + slack)
                    assert (label, flag) == ((route, 0) if keep else (int(tab.action[t, s]), 1))
                    seen[flag] += 1
                    if not keep:  # a departure's action is an optimal one
                        assert int(option_value(*args[:1], *args[2:], t, int(s), label)) == v
                    # the set label: every action that still wins within the slack, the optimal ones always in it
                    m = int(winning_set(*args[:1], *args[2:], t, int(s), slack))
                    va = [int(option_value(*args[:1], *args[2:], t, int(s), a)) for a in range(5)]
                    want = sum(1 << a for a in range(5) if va[a] != UNREACHABLE and (slack < 0 or va[a] <= v + slack))
                    assert m == want and m >> int(tab.action[t, s]) & 1
    assert seen[0] > 0 and seen[1] > 0


def test_dagger_from_the_oracle_teacher_reaches_high_agreement_on_tiny(tmp_path) -> None:
    """The trainer's teacher 'oracle' (one program per reset, labels by look-up): a student that reads no planner
    output learns to act like the oracle-corrected route on the certified tiny pool."""
    from firenav.training.config import preset
    from firenav.training.ppo import PPOTrainer

    cfg = preset(
        "rl-tiny", teacher="oracle", train_episodes="certified", bc_frames=8192, total_frames=0, lr=3e-3,
        update_epochs=4, eval_every=10**9, seed=0,
    )  # fmt: skip
    tr = PPOTrainer(cfg, str(tmp_path / "run"), quiet=True, episode_pool=_pool())
    # before training the student is near chance against the labels
    env, oracle = tr.env, tr.oracles[0]

    def greedy_agreement() -> float:
        obs, _ = env.reset(seed=list(range(100, 100 + env.num_envs)))
        oracle.reset()
        hit = n = 0
        for _ in range(120):
            a = tr.greedy(obs)
            lab, flag = oracle.labels(expert_actions(obs["seen_waypoint"], IDLE))
            live = flag != 2
            hit += int(((a == lab) & live).sum())
            n += int(live.sum())
            obs, _, term, trunc, _ = env.step(a)
            ended = np.flatnonzero(term | trunc)
            if ended.size:
                oracle.reset(ended)
        return hit / n

    before = greedy_agreement()
    env.reset(seed=[cfg.seed * 1000 + i for i in range(env.num_envs)])  # the run's own start again
    oracle.reset()
    out = tr.run(snapshot=False)
    after = greedy_agreement()
    stats = out["oracle"]
    assert stats["programs"] >= env.num_envs and stats["labels"] == stats["kept"] + stats["departed"] + stats["lost"]
    assert stats["departed"] > 0
    assert after >= 0.85 and after > before + 0.3, (before, after)
    with pytest.raises(ValueError, match="oracle_slack"):
        preset("rl-tiny", teacher="oracle", oracle_slack=-2)


def test_set_labels_carry_the_winning_set_through_the_trainer(tmp_path) -> None:
    """labels='set': each stored teacher value is an action and its winning set; the acting label is in the set
    (the route's action alone where nothing wins), and the loss is the policy's mass on the set."""
    from firenav.training.config import preset
    from firenav.training.oracle_teacher import split_labels
    from firenav.training.ppo import PPOTrainer

    cfg = preset(
        "rl-tiny", teacher="oracle", oracle_labels="set", oracle_slack=2, train_episodes="certified",
        sensors=("seen_fire", "pointgoal", "waypoint", "vitals", "seen_waypoint"), prior_scale=3.0,
        oracle_departure_weight=5.0, bc_frames=512, total_frames=0, eval_every=10**9, seed=1,
    )  # fmt: skip
    tr = PPOTrainer(cfg, str(tmp_path / "run"), quiet=True, episode_pool=_pool())
    tr.run(snapshot=False)
    act, mask = split_labels(tr.buf.teacher)
    assert act.min() >= 0 and act.max() <= 4 and mask.min() >= 1 and mask.max() <= 31
    assert np.all((mask >> act) & 1 == 1)
    assert tr.stats["imitation_loss"] >= 0.0
    with pytest.raises(ValueError, match="oracle_labels"):
        preset("rl-tiny", teacher="oracle", oracle_labels="many")
    with pytest.raises(ValueError, match="oracle_departure_weight"):
        preset("rl-tiny", teacher="oracle", oracle_departure_weight=3.0)  # no residual prior


def test_a_run_with_the_oracle_teacher_resumes_exactly(tmp_path) -> None:
    """The tables are derived data: a resumed run solves its envs' episodes again and continues bit for bit."""
    import torch

    from firenav.training.config import preset
    from firenav.training.ppo import PPOTrainer

    cfg = preset(
        "rl-tiny", teacher="oracle", oracle_labels="set", oracle_slack=0, oracle_cache=8, train_episodes="certified",
        num_envs=8, num_steps=16, minibatch_size=64, bc_frames=256, total_frames=256, save_every=256, log_every=128,
        eval_episodes=4,
    )  # fmt: skip
    a = PPOTrainer(cfg, str(tmp_path / "a"), quiet=True, episode_pool=_pool())
    a.run()
    b = PPOTrainer(cfg, str(tmp_path / "b"), quiet=True, episode_pool=_pool())
    b.run(stop_at=256)
    c = PPOTrainer(cfg, str(tmp_path / "b"), resume=True, quiet=True, episode_pool=_pool())
    c.run()
    for k, v in a.net.state_dict().items():
        assert torch.equal(v, c.net.state_dict()[k]), k
    assert a.c["frames"] == c.c["frames"] == 512
