#!/bin/bash
# round 5 held-out bench: the run's last, best and every-2M checkpoints, D* Lite / shipped / start reused
cd /work/wt/i30long
export PYTHONPATH=$PWD
CK=runs/rl_residual_r5/checkpoints
AG="dstar-lite,rl-residual,ppo:out/models/rl_residual_start.safetensors,ppo:$CK/last.safetensors,ppo:$CK/best.safetensors"
for f in $CK/frames_00{2,4,6,8}*.safetensors; do [ -e "$f" ] && AG="$AG,ppo:$f"; done
echo "$AG"
exec nice -n 10 /work/main/.venv/bin/python -m firenav.cli bench --agents "$AG" --episodes 100 --workers 2 \
  --reuse results/certified_sweep --out runs/bench_r5
