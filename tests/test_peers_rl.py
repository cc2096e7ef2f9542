"""The SB3 peers of the PPO agents (firenav/training/peers_rl.py): same observations, same network, same
evaluation, and the time-to-threshold arithmetic."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from firenav.agents.ppo import encode_obs, route_rule, to_tensors
from firenav.training import peers_rl as P
from firenav.training.config import tiny_config
from firenav.training.ppo import PPOTrainer

pytest.importorskip("stable_baselines3")

SENSORS = ("thermal", "seen_fire", "pointgoal", "waypoint", "vitals", "seen_waypoint")


def _cfg(**kw):
    # the rl-residual observation set (thermal 32^2 included) on the tiny building, a residual prior and the
    # timeout cost, so every part of the wrapper's shaping is exercised
    base = dict(sensors=SENSORS, prior_scale=3.0, timeout_cost=10.0, max_steps=12, num_envs=4, num_steps=8)
    base.update(kw, minibatch_size=16, network="ppo-mlp", seed=2)
    return tiny_config(**base)


def test_peer_env_gives_our_trainers_observations(tmp_path):
    """Same seed: the SB3 wrapper's observations, rewards (timeout cost included) and dones are our trainer's env's,
    and a finished episode's terminal observation is the env's final one."""
    cfg = _cfg()
    tr = PPOTrainer(cfg, str(tmp_path / "run"), quiet=True)
    venv = P.make_vec_env(cfg, None)
    obs = venv.reset()
    assert set(obs) == set(SENSORS) and obs["thermal"].dtype == np.uint8 and obs["thermal"].shape == (4, 32, 32)
    enc = encode_obs(obs, SENSORS)
    for k in SENSORS:
        np.testing.assert_array_equal(enc[k], tr.enc[k], err_msg=k)
    env = tr.envs[0]
    rng = np.random.default_rng(0)
    truncations = ended = 0
    for _ in range(30):
        a = rng.integers(0, 5, 4)
        venv.step_async(a)
        got, rew, done, infos = venv.step_wait()
        ref, r, term, trunc, info = env.step(a)
        for k in SENSORS:
            np.testing.assert_array_equal(got[k], ref[k], err_msg=k)
        np.testing.assert_allclose(rew, (r - 10.0 * trunc).astype(np.float32))
        np.testing.assert_array_equal(done, term | trunc)
        for i in np.flatnonzero(done):
            ended += 1
            truncations += int(infos[i]["TimeLimit.truncated"])
            for k in SENSORS:
                np.testing.assert_array_equal(infos[i]["terminal_observation"][k], info["final_obs"][k][i])
    assert ended >= 4 and truncations >= 1  # 30 steps of 12-step episodes: resets and timeouts both checked


def test_sb3_policies_are_our_network(tmp_path):
    """Our weights copied into SB3's PPO policy give our log-probabilities and values, and into SB3's DQN
    Q-network our logits (head + residual prior); the untrained SB3 PPO's greedy action is the route rule."""
    cfg = _cfg()
    tr = PPOTrainer(cfg, str(tmp_path / "run"), quiet=True)
    venv = P.make_vec_env(cfg, None)
    obs = venv.reset()
    for _ in range(5):  # some seen fire and dose
        venv.step_async(np.full(4, 0))
        obs = venv.step_wait()[0]
    with torch.no_grad():
        logits, value = tr.net(to_tensors(encode_obs(obs, SENSORS)))
    ppo = P.make_model("ppo", venv, cfg)
    pol = ppo.policy
    obs_t = pol.obs_to_tensor(obs)[0]
    with torch.no_grad():  # the untrained peer: near-uniform head plus the prior -> the route's action
        greedy = pol.get_distribution(obs_t).distribution.probs.argmax(1)
    np.testing.assert_array_equal(greedy.numpy(), route_rule(torch.as_tensor(obs["seen_waypoint"])).numpy())
    pol.features_extractor.net.load_state_dict(tr.net.state_dict())
    pol.action_net.load_state_dict(tr.net.pi.state_dict())
    pol.value_net.load_state_dict(tr.net.v.state_dict())
    with torch.no_grad():
        dist = pol.get_distribution(obs_t).distribution
        np.testing.assert_allclose(dist.logits.numpy(), F.log_softmax(logits, 1).numpy(), rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(pol.predict_values(obs_t).squeeze(1).numpy(), value.numpy(), rtol=1e-5, atol=1e-5)
    dqn = P.make_model("dqn", venv, cfg)
    q = dqn.q_net
    q.features_extractor.net.load_state_dict(tr.net.state_dict())
    q.q_net[0].load_state_dict(tr.net.pi.state_dict())
    with torch.no_grad():
        np.testing.assert_allclose(q(obs_t).numpy(), logits.numpy(), rtol=1e-5, atol=1e-5)


def test_thresholds_on_a_hand_made_curve():
    curve = [
        {"train_s": 0.0, "frames": 0, "success": 0.50, "departure": 0.0},
        {"train_s": 60.0, "frames": 100, "success": 0.70, "departure": 0.1},
        {"train_s": 120.0, "frames": 250, "success": 0.65, "departure": 0.1},
        {"train_s": 180.0, "frames": 400, "success": 0.80, "departure": 0.2},
    ]
    t = P.thresholds(curve, {"dstar-lite": 0.70, "high": 0.8, "never": 0.9, "start": 0.5})
    assert t["dstar-lite"] == {"level": 0.70, "time_s": 60.0, "frames": 100, "at_start": False}
    assert t["high"]["time_s"] == 180.0 and t["high"]["frames"] == 400
    assert t["never"]["time_s"] is None and t["never"]["frames"] is None
    assert t["start"]["at_start"] and t["start"]["time_s"] == 0.0
    s = P.curve_summary(curve)
    assert (s["start_success"], s["final_success"], s["best_success"], s["final_frames"]) == (0.5, 0.8, 0.8, 400)


def test_budgeted_runs_and_certified_evaluation(tmp_path):
    """A few seconds of each learner: evaluated at the start and the end on the same episodes, frames grow, the
    training clock stops near the budget (evaluation excluded), and a policy that never moves wins nothing."""
    from firenav.training.evaluate import certified_specs

    cfg = _cfg(max_steps=60, timeout_cost=0.0, bc_frames=256)
    specs = certified_specs(cfg.scenario, [0.2, 0.2, 0.5, 0.5], cfg.max_steps)
    assert len(specs) >= 2
    idle = P.evaluate(lambda obs: np.full(len(obs["pointgoal"]), 2), cfg, specs)  # turning left in place
    assert idle["success"] == 0.0 and idle["episodes"] == len(specs)
    for algo in ("ours", "ppo", "dqn"):
        if algo == "ours":
            r = P.train_ours(cfg, str(tmp_path / "ours"), None, specs, seconds=2.0, eval_every_s=1.0)
            # rl-tiny imitates first: the trainer's own evaluation at the end of imitation must not run in the budget
            assert r["imitation_frames"] == cfg.bc_frames and r["timing_s"]["eval"] == 0.0
        else:
            r = P.train_sb3(algo, cfg, None, specs, seconds=2.0, eval_every_s=1.0)
        c = r["curve"]
        assert len(c) >= 2 and c[0]["frames"] == 0 and c[-1]["frames"] > 0, (algo, c)
        assert all(a["frames"] < b["frames"] for a, b in zip(c, c[1:], strict=False)), (algo, c)  # no repeats
        assert 2.0 <= r["train_s"] < 8.0, (algo, r["train_s"])
