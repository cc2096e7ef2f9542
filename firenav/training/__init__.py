"""The training core (issue 28, "One training core"): the parts every learner shares, on top of which each
algorithm is one file that reads top to bottom (CleanRL's habit; Stable-Baselines3's `common/` is the model).

- `rollout`:        batch-first on-policy storage over the native vector env, with GAE;
- `replay`:         off-policy replay (single-frame ring buffers, stacks and n-step returns at sampling time);
- `demonstrations`: DQfD's demonstration memory, from recorded datasets or an expert in the training envs;
- `evaluate`:       periodic evaluation on oracle-certified episodes (seeds below the benchmark's);
- `checkpoint`:     run snapshots through each part's own state_dict (network, optimizer, vector env,
                    generators), safetensors + .npz + JSON, never pickle; exact resume;
- `logger`:         metrics.csv with fixed columns, TensorBoard events, the learning curve;
- `config`:         the PPO config (`agents.run_config.RunConfig` holds what it shares with `DQNConfig`);
- `dqn`:            the DQN/DQfD learner (`firenav train --config fast | camera | paper`);
- `ppo`:            the PPO learner (`firenav train --config rl-residual | rl-camera`);
- `peers`:          Stable-Baselines3's DQN, PPO and A2C on the same observations (comparisons).

Layer: above `bench` (certified evaluation needs the oracle's certification), below `sweep` and the commands.
What an agent needs at play time (networks, inference, checkpoint files) stays in `agents`.
"""
