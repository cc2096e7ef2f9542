#!/bin/bash
# round 5: fine-tune the shipped rl-residual (round 4's last checkpoint) with round 4's recipe, 70 minutes
cd /work/wt/i30long
export PYTHONPATH=$PWD
exec nice -n 10 /work/main/.venv/bin/python -m firenav.cli train --config rl-residual \
  --init firenav/agents/models/rl_residual.safetensors --out runs/rl_residual_r5 \
  --set train_pool_per_level=128 --set gamma=0.999 --set timeout_cost=10 --set lr=0.001 \
  --set critic='"separate"' --set kl_coef=0.1 --set train_pool_focus=0.5 \
  --set eval_every=262144 --set log_every=65536 --set save_every=1048576 --set checkpoint_every=1048576 \
  --set time_limit_s=4200
