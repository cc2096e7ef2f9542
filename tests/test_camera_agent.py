"""The camera agent (tier 'observed'): the tier rule on shipped models, the camera preset, learning on `tiny`
from camera inputs, and the shipped `dqn-camera` against the random walk on certified episodes."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from firenav.agents.dqn.checkpoint import read_metadata
from firenav.agents.dqn.config import OBSERVED_SENSORS, camera_config, preset, sensor_tier
from firenav.agents.dqn.policy import ALIASES, MODELS_DIR, SHIPPED, resolve_checkpoint

#: inputs that carry fire knowledge beyond what the agent has seen: never allowed in tier 'observed'
FORBIDDEN_OBSERVED = {"fire_waypoint", "local_map", "semantic"}


def test_tier_rule_helper():
    assert sensor_tier(("pointgoal", "waypoint")) == "plan"
    assert sensor_tier(("thermal", "pointgoal", "seen_fire", "seen_waypoint", "vitals")) == "observed"
    assert sensor_tier(("thermal", "fire_waypoint")) == "full"
    assert sensor_tier(("local_map", "pointgoal")) == "full"
    assert not FORBIDDEN_OBSERVED & OBSERVED_SENSORS
    assert sensor_tier(camera_config().sensors) == "observed"


def test_every_shipped_observed_model_reads_only_allowed_sensors():
    observed = []
    for name, fname in SHIPPED.items():
        meta = read_metadata(os.path.join(MODELS_DIR, fname))
        sensors = set(meta["sensors"]) | set(meta["architecture"]["obs_shapes"])
        tier = meta.get("tier") or sensor_tier(meta["sensors"])
        assert tier == sensor_tier(sorted(sensors)), f"{name}: declared tier {tier!r} does not match its sensors"
        if tier == "observed":
            observed.append(name)
            assert sensors <= OBSERVED_SENSORS, f"{name} reads {sorted(sensors - OBSERVED_SENSORS)}"
            assert not sensors & FORBIDDEN_OBSERVED
            for key in ("frames", "rl_updates", "command", "sensors"):
                assert meta.get(key) not in (None, ""), f"{name}: metadata lacks {key!r}"
    assert {"dqn-camera", "dqn-camera:generated", "dqn-camera:wildfire", "dqn-paper", "dqn-paper-plus"} <= set(observed)
    assert resolve_checkpoint("dqn") == resolve_checkpoint(ALIASES["dqn"])


#: shipped models whose card has no `firenav ablate` table yet (with why): keep this empty
NOT_ABLATED: dict[str, str] = {}


def test_every_shipped_model_card_carries_its_ablation():
    """Issue 24: each shipped learned model's metadata holds the `firenav ablate` table and the command that made
    it, the as-is condition first; dqn-camera's says it is the seen_waypoint rule and that it is the pretrained
    snapshot."""
    from firenav.agents import ppo

    for name, fname in [*SHIPPED.items(), *ppo.SHIPPED.items()]:
        meta = read_metadata(os.path.join(MODELS_DIR, fname))
        if name in NOT_ABLATED:
            assert "ablation" not in meta, f"{name} is ablated now: remove it from NOT_ABLATED"
            continue
        abl = meta.get("ablation")
        assert abl, f"{name}: no ablation in its metadata (firenav ablate + benchmarks/stamp_ablation.py)"
        assert abl["command"].startswith(f"firenav ablate --agent {name} ")
        conds = abl["conditions"]
        assert conds[0]["zeroed"] == [] and conds[0]["replaced"] == {} and len(conds) >= 2
        for c in conds:
            assert set(c["zeroed"]) <= set(meta["sensors"]) and c["episodes"] >= 1
            if c["agreement"] is not None:
                assert c["agreement"] == c["agreeing_steps"] / c["steps"]
    cam = read_metadata(resolve_checkpoint("dqn-camera"))
    assert "pretrained snapshot" in cam["ship_note"] and cam["rl_frames"] == 0
    base, others, route = cam["ablation"]["conditions"][:3]
    assert cam["ablation"]["reference"] == "seen_waypoint" and base["agreement"] == others["agreement"] == 1.0
    assert set(others["zeroed"]) == set(cam["sensors"]) - {"seen_waypoint"} and others["success"] == base["success"]
    assert route["zeroed"] == ["seen_waypoint"] and route["success"] < base["success"]


def test_camera_preset_replay_under_one_gigabyte():
    """Replay + demonstration memory at the camera settings, sized from the real observation spaces."""
    import firenav
    from firenav.training.dqn import env_kwargs, stored_specs
    from firenav.training.replay import ReplayMemory

    cfg = preset("camera")
    env_id, kw = env_kwargs(cfg, train=True)
    env = firenav.make_vec(env_id, 2, **kw)
    specs = stored_specs(cfg, env.single_observation_space)
    assert specs["thermal"][1] == "uint8" and specs["seen_fire"][1] == "int8"
    per_frame = sum(int(np.prod(s)) * np.dtype(c).itemsize for s, c in specs.values()) + 8
    total = (cfg.buffer_frames + cfg.demo_frames) * per_frame
    assert total <= 1e9, total
    small = ReplayMemory(cfg.num_envs * 8, cfg.num_envs, specs, cfg.frame_key, cfg.frame_stack, cfg.n_step)
    assert small.nbytes() <= cfg.num_envs * 8 * per_frame


def _tiny_camera_cfg(**kw):
    return camera_config(
        scenario="tiny",
        sensors=("thermal", "pointgoal", "waypoint", "seen_fire"),
        coverage=(0.0, 0.1),
        max_steps=80,
        num_envs=8,
        demo_frames=1200,  # issue 28: half of the demonstrations and updates, a quarter of the RL frames
        pretrain_updates=150,
        total_frames=400,
        learning_starts=200,
        batch_size=32,
        buffer_frames=1600,
        train_every=32,
        target_update_frames=800,
        eval_every=10**9,
        eval_episodes=8,
        eval_coverages=(0.02,),
        save_every=10**9,
        hidden=64,
        eps_frames=1000,
        **kw,
    )


def test_camera_training_on_tiny_beats_random_walk(tmp_path):
    """DQfD from the fire_waypoint teacher, the student reading thermal + pointgoal + plan waypoint + seen_fire; the
    harness then plays the same episodes for the student and the random walk."""
    from firenav.bench import harness as H
    from firenav.training.dqn import Trainer

    torch.set_num_threads(1)
    Trainer(_tiny_camera_cfg(), str(tmp_path / "t"), progress=False).run()
    proto, building = H.resolve(H.Protocol(scenario="tiny", coverages=(0.02,), episodes=16, seed=0, max_steps=80))
    runner = H.EpisodeRunner(proto, building)
    specs = H.episode_specs(building, proto)[0]
    succ = {}
    for name in ("random-walk", "dqn:" + str(tmp_path / "t")):
        succ[name] = float(np.mean([runner.run(name, s, i)["success"] for i, s in enumerate(specs)]))
    rw, dqn = succ["random-walk"], succ["dqn:" + str(tmp_path / "t")]
    agent = runner.agent("dqn:" + str(tmp_path / "t"))
    assert agent.knowledge == "observed" and "fire_waypoint" not in agent.required_sensors()
    assert dqn >= rw + 0.25, succ


@pytest.mark.parametrize("name", ["dqn-camera", "dqn-camera:generated"])
def test_shipped_camera_model_beats_random_walk_on_certified_episodes(name):
    from firenav.bench import harness as H

    proto, building = H.resolve(H.Protocol(scenario="paper", coverages=(0.1,), episodes=6, seed=0))
    runner = H.EpisodeRunner(proto, building)
    wins = {name: 0, "random-walk": 0}
    n = 0
    for i, spec in enumerate(H.episode_specs(building, proto)[0]):
        label = runner.label(spec)
        if not label.solvable:  # certified episodes only
            continue
        n += 1
        for a in wins:
            wins[a] += int(runner.run(a, spec, i, label=label)["success"])
    assert n >= 3
    assert wins[name] > wins["random-walk"], wins


def test_sb3_peer_env_and_certified_evaluation():
    """SB3 trains through the ordinary API on the native vector env; terminal observations carry the stack."""
    pytest.importorskip("stable_baselines3")
    from firenav.training import peers as P

    cfg = camera_config(
        scenario="tiny",
        sensors=("thermal", "pointgoal", "seen_fire"),
        max_steps=30,
        num_envs=2,
        learning_starts=32,
        batch_size=8,
        buffer_frames=256,
        train_every=2,
    )
    venv = P.make_sb3_vec_env(cfg, 2, seed=3)
    obs = venv.reset()
    assert obs["thermal"].shape == (2, 4, 64, 64) and obs["thermal"].dtype == np.uint8
    ended = 0
    for _ in range(40):
        venv.step_async(np.array([2, 3]))  # turning in place: every episode times out at 30 steps
        obs, rew, done, infos = venv.step_wait()
        for i in np.flatnonzero(done):
            ended += 1
            term = infos[i]["terminal_observation"]
            assert term["thermal"].shape == (4, 64, 64) and infos[i]["TimeLimit.truncated"]
            assert np.all(obs["thermal"][i] == obs["thermal"][i][-1])  # the new episode's stack restarts
    assert ended == 2
    model = P.make_sb3_model("dqn", venv, cfg, seed=0)
    # its epsilon follows ours over learn(LEARN_FOREVER): eps_start -> eps_end over eps_frames, then flat (a plain
    # exploration_fraction of 0.1 kept it near 1 for any minutes-long budget)
    at = [
        model.exploration_schedule(1.0 - f / P.LEARN_FOREVER) for f in (0, cfg.eps_frames // 2, cfg.eps_frames, 10**7)
    ]
    mid = (cfg.eps_start + cfg.eps_end) / 2
    assert at == pytest.approx([cfg.eps_start, mid, cfg.eps_end, cfg.eps_end], abs=1e-6), at
    model.learn(total_timesteps=64)
    specs = P.certified_specs("tiny", coverages=(0.05,), per_level=2)
    res = P.evaluate_specs(P.sb3_policy_fn(model, cfg), cfg, specs, epsilon=0.0, per_episode=True)
    assert res["episodes"] == 2 and res["success"] == np.mean(res["per_episode"])
    # greedy SB3 acting is deterministic: the same episodes give the same outcomes
    assert P.evaluate_specs(P.sb3_policy_fn(model, cfg), cfg, specs, epsilon=0.0, per_episode=True) == res
    # the evaluation counts only arrivals: turning in place wins none of the (solvable) episodes
    spin = P.evaluate_specs(lambda obs, first: np.full(len(first), 2), cfg, specs, epsilon=0.0)
    assert spin["success"] == 0.0 and spin["episodes"] == 2


PLANS = os.path.join(os.path.dirname(__file__), "plans")


@pytest.mark.parametrize("plan", ["office.plan", "warehouse.plan", "apartments.plan"])
def test_hand_drawn_plans_load_and_the_camera_agent_runs_on_them(plan):
    """Test plans unlike the generator's (an office floor, a warehouse, a four-storey block): they validate, and
    the camera agent's inputs do not depend on the building, so the shipped model acts on them."""
    from firenav import load_plan
    from firenav.agents.dqn.policy import DQNAgent
    from firenav.env.fire_env import FireEnv

    b = load_plan(os.path.join(PLANS, plan))
    assert len(b.targets) >= 4 and len(b.starts) >= 1
    if plan == "apartments.plan":
        assert b.shape[0] == 4
    agent = DQNAgent(resolve_checkpoint("dqn-camera"))
    env = FireEnv(
        plan=os.path.join(PLANS, plan), sensors=agent.required_sensors(), fire_coverage=0.1, **agent.env_kwargs()
    )
    obs, _ = env.reset(seed=1)
    from firenav.agents.expert import expert_actions

    for _ in range(5):
        q = agent.q_values(obs)
        # on a building it never saw, the greedy action is still its seen_waypoint input's (docs/CAMERA_AGENT.md)
        assert int(np.argmax(q)) == int(expert_actions(obs["seen_waypoint"])), (q, obs["seen_waypoint"])
        obs, *_ = env.step(int(np.argmax(q)))
