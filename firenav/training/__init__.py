"""The training core (issue 28, "One training core"): the parts every learner shares, on top of which each
algorithm is one file that reads top to bottom (CleanRL's habit; Stable-Baselines3's `common/` is the model).

- `rollout`:    batch-first on-policy storage over the native vector env, with GAE;
- `evaluate`:   periodic evaluation on oracle-certified episodes (seeds below the benchmark's);
- `checkpoint`: run snapshots through each part's own state_dict (network, optimizer, vector env, generators),
                safetensors + .npz + JSON, never pickle; exact resume;
- `logger`:     metrics.csv with fixed columns, TensorBoard when it imports;
- `ppo`:        the PPO learner (`firenav train --config rl-residual | rl-camera`).

Layer: above `bench` (certified evaluation needs the oracle's certification), below `sweep` and the commands.
"""
