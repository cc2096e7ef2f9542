"""The PPO learner on the training core: exact resume (one vector env and double-buffered halves), the
double-buffered rollout against a sequential replay, and a short RL run on `tiny` that beats its own pretrained
(imitation) start on certified episodes."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from firenav.agents.dqn.checkpoint import CheckpointError
from firenav.agents.ppo import PPOAgent, load_policy
from firenav.training.config import preset
from firenav.training.ppo import PPOTrainer


def _rows(path: str) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in ("wall_s", "fps")} for r in csv.DictReader(f)]


@pytest.mark.parametrize("double_buffer", [False, True], ids=["one-env", "double-buffer"])
def test_resume_is_exact(tmp_path, double_buffer: bool) -> None:
    cfg = preset(
        "rl-tiny",
        num_envs=8,
        num_steps=16,
        minibatch_size=64,
        bc_frames=256,
        total_frames=512,
        save_every=256,
        log_every=128,
        eval_episodes=4,
        double_buffer=double_buffer,
    )
    a = PPOTrainer(cfg, str(tmp_path / "a"), quiet=True)
    a.run()
    b = PPOTrainer(cfg, str(tmp_path / "b"), quiet=True)
    b.run(stop_at=384)  # stops mid-RL, after a snapshot at 256 and one at its stop
    assert b.c["frames"] == 384
    with pytest.raises(FileExistsError):
        PPOTrainer(cfg, str(tmp_path / "b"), quiet=True)
    # the other sampling scheme is another random stream: it cannot resume this run
    with pytest.raises(CheckpointError, match="double_buffer"):
        PPOTrainer(cfg.replace(double_buffer=not double_buffer), str(tmp_path / "b"), resume=True, quiet=True)
    if not double_buffer:  # a snapshot made before the option existed (no double_buffer, no env_count) resumes
        path = tmp_path / "b" / "state" / "state.json"
        st = json.loads(path.read_text())
        del st["config"]["double_buffer"], st["env_count"]
        path.write_text(json.dumps(st))
    c = PPOTrainer(cfg, str(tmp_path / "b"), resume=True, quiet=True)
    c.run()
    for k, v in a.net.state_dict().items():
        assert torch.equal(v, c.net.state_dict()[k]), k
    assert a.c["updates"] == c.c["updates"] > 0
    assert _rows(str(tmp_path / "a" / "metrics.csv")) == _rows(str(tmp_path / "b" / "metrics.csv"))
    # the shipped-model path: the last checkpoint loads as a benchmark agent of the sensors' tier
    agent = PPOAgent(str(tmp_path / "b" / "checkpoints" / "last.safetensors"))
    assert agent.knowledge == "observed" and agent.required_sensors() == cfg.sensors
    net, meta = load_policy(str(tmp_path / "b" / "checkpoints" / "last.safetensors"))
    assert meta["rl_frames"] == 512 and meta["imitation_frames"] == 256 and meta["rl_updates"] == c.c["updates"]


def test_rl_beats_its_pretrained_start_on_tiny(tmp_path) -> None:
    # a short imitation start (weak on purpose: it turns left everywhere), then the RL phase of the recipe
    # (PPO plus the teacher's cross-entropy): the certified success of its end must beat its start's
    cfg = preset(
        "rl-tiny", bc_frames=512, total_frames=4096, bc_coef=1.0, lr=1e-3, update_epochs=4, eval_every=10**9, seed=1
    )
    tr = PPOTrainer(cfg, str(tmp_path / "run"), quiet=True)
    out = tr.run()
    _, pre = load_policy(str(tmp_path / "run" / "checkpoints" / "pretrained.safetensors"))
    start, end = pre["eval"]["success"], out["eval"]["success"]
    assert end >= start + 0.2, (start, end)
    assert out["rl_frames"] == 4096 and out["updates"] > 0


def test_teacher_cut_off_follow_and_evaluations_during_imitation(tmp_path) -> None:
    """teacher_cut_off='follow' labels a cut-off route with its fire-ignoring move ('idle': wait); with
    eval_during_imitation the imitation phase is evaluated every eval_every frames and at its end."""
    from firenav.agents.expert import IDLE, expert_actions
    from firenav.sensors.route import WAYPOINT_FIELDS

    cfg = preset("rl-tiny", bc_frames=768, total_frames=256, eval_every=512, eval_during_imitation=True, seed=2)
    follow = PPOTrainer(cfg.replace(teacher_cut_off="follow"), str(tmp_path / "f"), quiet=True)
    idle = PPOTrainer(cfg, str(tmp_path / "i"), quiet=True)
    sw = np.zeros((3, len(WAYPOINT_FIELDS) + 1), np.float32)
    sw[:, 0] = 1.0  # the route's next cell is ahead ...
    sw[:2, -1] = 1.0  # ... but envs 0 and 1 are cut off
    obs = {k: np.zeros((3, *v.shape[1:]), v.dtype) for k, v in follow.enc.items()}
    obs["seen_waypoint"] = sw
    assert follow._observe(obs)[1].tolist() == [0, 0, 0] == expert_actions(sw, None).tolist()
    assert idle._observe(obs)[1].tolist() == [IDLE, IDLE, 0]
    out = follow.run()
    with open(tmp_path / "f" / "metrics.csv", newline="") as f:
        evaluated = [int(r["frames"]) for r in csv.DictReader(f) if r["eval_success"]]
    # rl-tiny's batch is 256 frames: evaluations at 512 (imitating), 768 (the end of imitation), 1024 (the end)
    assert evaluated == [512, 768, 1024] and out["frames"] == 1024
    with pytest.raises(ValueError, match="teacher_cut_off"):
        preset("rl-tiny", teacher_cut_off="wait")


def test_route_rule_is_the_expert_rule() -> None:
    from firenav.agents.expert import expert_actions
    from firenav.agents.ppo import route_rule

    rng = np.random.default_rng(0)
    w = (rng.random((4000, 8)) < 0.3).astype(np.float32)
    np.testing.assert_array_equal(route_rule(torch.as_tensor(w)).numpy(), expert_actions(w))


def test_shipped_rl_models_are_observed_tier_with_full_metadata() -> None:
    import os

    from firenav.agents.base import make_agent, tier_of_sensors
    from firenav.agents.dqn.checkpoint import read_metadata
    from firenav.agents.dqn.config import OBSERVED_SENSORS
    from firenav.agents.ppo import MODELS_DIR, SHIPPED

    assert set(SHIPPED) == {"rl-residual", "rl-camera", "rl-residual:generated", "rl-camera:generated"}
    for name, fname in SHIPPED.items():
        meta = read_metadata(os.path.join(MODELS_DIR, fname))
        # a ':generated' variant was trained on a new generated building per episode, the others on the paper's
        assert meta["config"]["scenario"] == ("generated" if name.endswith(":generated") else "paper"), name
        assert meta["config"]["sensors"] == meta["sensors"], name
        sensors = set(meta["sensors"]) | set(meta["architecture"]["obs_shapes"])
        assert meta["tier"] == tier_of_sensors(sorted(sensors)) == "observed", name
        assert sensors <= OBSERVED_SENSORS and not sensors & {"fire_waypoint", "local_map", "semantic"}, name
        for key in ("frames", "imitation_frames", "rl_frames", "rl_updates", "wall_s", "command", "teacher", "eval"):
            assert meta.get(key) not in (None, ""), f"{name}: metadata lacks {key!r}"
        agent = make_agent(name)
        assert agent.knowledge == "observed" and set(agent.required_sensors()) == set(meta["sensors"])
    planner_out = {"seen_waypoint", "fire_waypoint"}
    for name in ("rl-camera", "rl-camera:generated"):
        assert not planner_out & set(read_metadata(os.path.join(MODELS_DIR, SHIPPED[name]))["sensors"]), name


def _fake_batch(B: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "thermal": torch.randint(0, 256, (B, 32, 32), dtype=torch.uint8, generator=g),
        "seen_fire": torch.randint(-127, 128, (B, 6, 15, 15), dtype=torch.int8, generator=g),
        "vitals": torch.rand(B, 2, generator=g),
        "seen_waypoint": (torch.rand(B, 8, generator=g) < 0.3).float(),
    }


def test_mlp_network_prepared_minibatches_match_the_full_forward() -> None:
    from firenav.agents.ppo import ActorCritic, architecture, route_rule

    shapes = {"thermal": (32, 32), "seen_fire": (6, 15, 15), "vitals": (2,), "seen_waypoint": (8,)}
    arch = architecture(tuple(shapes), shapes, 32, prior_scale=3.0, network="ppo-mlp")
    net = ActorCritic(arch)
    assert not any(isinstance(m, torch.nn.Conv2d) for m in net.modules())
    x = _fake_batch(64)
    with torch.no_grad():
        logits, value = net(x)
        p = net.prepare(x)
        # the trunk's input: 8 x 8 pooled thermal, 1,350 seen_fire values, 2 + 8 vector entries
        assert p["flat"].shape == (64, 64 + 1350 + 10) and p["flat"].dtype == torch.float32
        mb = torch.tensor([5, 0, 63, 17])
        l2, v2 = net.forward_prepared({k: t[mb] for k, t in p.items()})
    torch.testing.assert_close(l2, logits[mb])
    torch.testing.assert_close(v2, value[mb])
    # a residual start: the untrained greedy action is the route's (the head starts near 0)
    assert torch.equal(logits.argmax(1), route_rule(x["seen_waypoint"]))
    # pooled thermal, not the raw frame: a change inside one 4 x 4 block that keeps its mean changes nothing
    y = dict(x, thermal=x["thermal"].clone())
    y["thermal"][:, 0, 0], y["thermal"][:, 0, 1] = 100, 100
    x2 = dict(x, thermal=x["thermal"].clone())
    x2["thermal"][:, 0, 0], x2["thermal"][:, 0, 1] = 50, 150
    with torch.no_grad():
        torch.testing.assert_close(net(y)[0], net(x2)[0])
    with pytest.raises(ValueError, match="unknown PPO network"):
        architecture(tuple(shapes), shapes, 32, network="resnet")


def test_waypoint_prior_starts_as_the_fire_ignoring_route_rule() -> None:
    """rl-camera's residual prior reads `waypoint` (no planner output): the untrained greedy action is the
    fire-ignoring route's, whatever seen_waypoint says; a prior on a sensor the net lacks is refused."""
    from firenav.agents.expert import expert_actions
    from firenav.agents.ppo import ActorCritic, architecture

    shapes = {"seen_fire": (6, 15, 15), "vitals": (2,), "waypoint": (7,)}
    arch = architecture(tuple(shapes), shapes, 32, prior_scale=3.0, network="ppo-mlp", prior_sensor="waypoint")
    net = ActorCritic(arch)
    g = torch.Generator().manual_seed(1)
    x = {k: v for k, v in _fake_batch(256, seed=1).items() if k in shapes}
    x["waypoint"] = (torch.rand(256, 7, generator=g) < 0.3).float()
    with torch.no_grad():
        greedy = net(x)[0].argmax(1).numpy()
    assert np.array_equal(greedy, expert_actions(x["waypoint"].numpy()))
    assert len(set(greedy.tolist())) >= 3  # the batch covers several of the rule's actions
    # an old checkpoint's architecture (no prior_sensor field) keeps the seen_waypoint prior
    old = {k: v for k, v in architecture(("seen_waypoint",), {"seen_waypoint": (8,)}, 8, 3.0).items()}
    del old["prior_sensor"]
    assert ActorCritic(old).prior_sensor == "seen_waypoint"
    with pytest.raises(ValueError, match="needs the waypoint sensor"):
        architecture(("seen_fire",), shapes, 32, prior_scale=3.0, prior_sensor="waypoint")
    with pytest.raises(ValueError, match="prior_sensor"):
        preset("rl-camera", prior_scale=3.0, prior_sensor="fire_waypoint")
    with pytest.raises(ValueError, match="among the sensors"):
        preset("rl-camera", prior_scale=3.0, prior_sensor="seen_waypoint")


def _gae_reference(rew, val, done, last, gamma, lam):
    """GAE one env at a time, in plain Python (the reference of RolloutStorage.gae)."""
    T, N = rew.shape
    adv = np.zeros((T, N))
    for i in range(N):
        a = 0.0
        for t in reversed(range(T)):
            nxt = last[i] if t == T - 1 else val[t + 1, i]
            nd = 0.0 if done[t, i] else 1.0
            a = rew[t, i] + gamma * nxt * nd - val[t, i] + gamma * lam * nd * a
            adv[t, i] = a
    return adv


def test_double_buffered_rollout_matches_a_sequential_replay(tmp_path) -> None:
    import firenav
    from firenav.agents.expert import expert_actions
    from firenav.agents.ppo import encode_obs, to_tensors
    from firenav.training.ppo import env_kwargs

    # 64 steps of 8 envs on tiny (60-step episodes): every env ends at least once inside the rollout
    cfg = preset("rl-tiny", num_envs=8, num_steps=64, minibatch_size=64, bc_frames=0, double_buffer=True, seed=3)
    a = PPOTrainer(cfg, str(tmp_path / "a"), quiet=True)
    b = PPOTrainer(cfg, str(tmp_path / "b"), quiet=True)
    b.threaded = False  # the same schedule inline: the sequential reference of the threaded path
    assert [e.num_envs for e in a.envs] == [4, 4]
    net0 = {k: v.clone() for k, v in a.net.state_dict().items()}
    torch.manual_seed(7)  # sampling draws from torch's global generator: the same stream for both
    a._collect(False, 0.0)
    torch.manual_seed(7)
    b._collect(False, 0.0)
    for name in ("actions", "logp", "values", "rewards", "dones", "teacher"):
        np.testing.assert_array_equal(getattr(a.buf, name), getattr(b.buf, name), err_msg=name)
    for k in a.buf.obs:
        np.testing.assert_array_equal(a.buf.obs[k], b.buf.obs[k], err_msg=k)
    assert a.recent == b.recent and a.c["episodes"] == b.c["episodes"] >= 8
    assert a.buf.dones.sum(0).min() >= 1  # every env's episode ended (and was reset) inside the rollout

    # an independent replay: ONE vector env of all 8 envs, the same seeds, fed the stored actions
    env = firenav.make_vec("firenav/Building-v0", 8, autoreset_mode="SameStep", **env_kwargs(cfg, True))
    obs, _ = env.reset(seed=[cfg.seed * 1000 + i for i in range(8)])
    net = type(a.net)(a.arch)
    net.load_state_dict(net0)
    for t in range(cfg.num_steps):
        enc = encode_obs(obs, a.sensors)
        for k in a.sensors:
            np.testing.assert_array_equal(a.buf.obs[k][t], enc[k], err_msg=f"{k} at step {t}")
        np.testing.assert_array_equal(a.buf.teacher[t], expert_actions(obs[cfg.teacher]))
        with torch.no_grad():  # acting ran on halves of 4: the same numbers up to float rounding
            logits, value = net(to_tensors(enc))
            logp = torch.log_softmax(logits, 1).gather(1, torch.as_tensor(a.buf.actions[t])[:, None]).squeeze(1)
        torch.testing.assert_close(torch.as_tensor(a.buf.values[t]), value)
        torch.testing.assert_close(torch.as_tensor(a.buf.logp[t]), logp)
        obs, reward, term, trunc, _ = env.step(a.buf.actions[t])
        np.testing.assert_array_equal(a.buf.rewards[t], reward.astype(np.float32), err_msg=f"reward at step {t}")
        np.testing.assert_array_equal(a.buf.dones[t], term | trunc, err_msg=f"done at step {t}")
    for k, v in encode_obs(obs, a.sensors).items():  # the observation the next rollout starts from
        np.testing.assert_array_equal(a.enc[k], v, err_msg=k)

    last = np.random.default_rng(0).normal(size=8).astype(np.float32)
    adv, ret = a.buf.gae(last, cfg.gamma, cfg.gae_lambda)
    ref = _gae_reference(a.buf.rewards, a.buf.values, a.buf.dones, last, cfg.gamma, cfg.gae_lambda)
    np.testing.assert_allclose(adv, ref, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(ret, ref + a.buf.values, rtol=1e-5, atol=1e-5)


def test_double_buffer_config_is_checked() -> None:
    with pytest.raises(ValueError, match="double_buffer must be true or false"):
        preset("rl-tiny", double_buffer="yes")
    with pytest.raises(ValueError, match="num_envs >= 2"):
        preset("rl-tiny", num_envs=1, minibatch_size=16, double_buffer=True)


def test_timeout_and_departure_costs_fire_exactly_where_they_should(tmp_path) -> None:
    # the same first rollout (same seed, no update yet) with and without the training-only costs: the rewards
    # differ by timeout_cost exactly on the steps the env truncated and by departure_cost exactly on the steps
    # whose action left the teacher's; with the defaults (0) the stored rewards are the env's own
    cfg = preset("rl-tiny", num_envs=8, num_steps=16, minibatch_size=64, max_steps=6, eval_episodes=4)
    assert cfg.timeout_cost == 0.0 and cfg.departure_cost == 0.0
    assert preset("rl-residual").timeout_cost == 0.0 and preset("rl-residual").departure_cost == 0.0
    runs = {}
    for name, kw in {"plain": {}, "costs": {"timeout_cost": 10.0, "departure_cost": 0.25}}.items():
        tr = PPOTrainer(cfg.replace(**kw), str(tmp_path / name), quiet=True)
        env_step, rec = tr.env.step, {"rew": [], "trunc": []}

        def step(action, env_step=env_step, rec=rec):
            out = env_step(action)
            rec["rew"].append(np.array(out[1], np.float32))
            rec["trunc"].append(out[3].copy())
            return out

        tr.env.step = step
        tr._collect(imitating=False, beta=0.0)
        runs[name] = (tr.buf, np.stack(rec["rew"]), np.stack(rec["trunc"]))
    plain, env_rew, trunc = runs["plain"]
    costs, env_rew2, trunc2 = runs["costs"]
    np.testing.assert_array_equal(plain.actions, costs.actions)  # the same rollout
    np.testing.assert_array_equal(env_rew, env_rew2)
    np.testing.assert_array_equal(trunc, trunc2)
    np.testing.assert_array_equal(plain.rewards, env_rew)  # defaults: the env's reward, untouched
    departed = costs.actions != costs.teacher
    assert trunc.any()  # timeouts happened (max_steps 6 < 16 steps)
    assert np.all(plain.dones[trunc])  # a truncation ends the episode (GAE does not bootstrap through it)
    assert departed.any() and (~departed).any()
    np.testing.assert_allclose(costs.rewards, env_rew - 10.0 * trunc - 0.25 * departed, rtol=0, atol=1e-5)
    with pytest.raises(ValueError, match="timeout_cost"):
        preset("rl-tiny", timeout_cost=-1.0)
    with pytest.raises(ValueError, match="departure_cost > 0 needs a teacher"):
        preset("rl-tiny", teacher="", bc_frames=0, departure_cost=0.1)
