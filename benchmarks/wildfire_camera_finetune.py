"""Fine-tune the shipped building camera agent (`dqn-camera`) on terrain: a `firenav train` run whose Q-network
starts from the shipped weights instead of a random init (issue 17).

    python benchmarks/wildfire_camera_finetune.py --out runs/wf-camera [--scenario wildfire] [--set k=v ...]
    firenav train --resume runs/wf-camera            # continue it (the snapshot holds the fine-tuned weights)

The run is the `camera` preset (`firenav train --config camera`) on the terrain: the `fire_waypoint` expert plays
the training envs while the student's own observations are recorded (DQfD demonstration memory), the network
is pretrained on them with the margin loss, then double DQN on the shaped reward. The only difference from
`firenav train --config camera --scenario wildfire` is the starting point: after the demonstrations are
collected (which do not depend on the weights) the shipped model's Q-network is loaded into the online and
target networks, and the snapshot is rewritten, so `--resume` goes on from the fine-tuned weights. Prints the
run's last metrics row as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import torch

DEFAULTS = {
    "demo_frames": 24_000,
    "buffer_frames": 40_000,
    "pretrain_updates": 2_000,
    "total_frames": 100_000,
    "eps_start": 0.05,
    "eps_frames": 50_000,
    "eval_every": 50_000,
    "eval_episodes": 48,
    "save_every": 25_000,
    "log_every": 10_000,
    "threads": 1,
}
"""Sized to train in about 10 minutes on a shared 2-core CPU (the building run used 1.2 M frames)."""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="new run directory")
    ap.add_argument("--scenario", default="wildfire", help="wildfire | wildfire:SEED | wildfire:PATH")
    ap.add_argument("--init", default="dqn-camera", help="agent name or checkpoint to start from")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="NAME=JSON_VALUE config override")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)

    from firenav.agents.dqn.checkpoint import load_checkpoint, load_state_into
    from firenav.agents.dqn.config import preset
    from firenav.agents.dqn.learner import Trainer
    from firenav.agents.dqn.policy import resolve_checkpoint

    over = dict(DEFAULTS)
    for item in args.sets:
        k, v = item.split("=", 1)
        try:
            over[k] = json.loads(v)
        except json.JSONDecodeError:
            over[k] = v
    cfg = preset("camera", scenario=args.scenario, **over)
    path = resolve_checkpoint(args.init)
    tensors, meta = load_checkpoint(path)
    t0 = time.perf_counter()
    from firenav.bench.certify import training_pool_for

    pool = training_pool_for(cfg) or None  # train_episodes='certified': oracle-certified training episodes
    trainer = Trainer(cfg, args.out, resume=False, progress=not args.no_progress, episode_pool=pool)
    if meta["architecture"] != trainer.arch:  # same network and input shapes, or the weights mean nothing here
        print(f"error: {path} has another architecture than this run", file=sys.stderr)
        return 2
    load_state_into(trainer.qnet, tensors, "qnet.", path)
    if trainer.target is not None:
        trainer.target.load_state_dict(trainer.qnet.state_dict())
    trainer.save_state()
    with open(os.path.join(args.out, "init.json"), "w") as f:
        json.dump({"init": args.init, "checkpoint": path, "init_s": round(time.perf_counter() - t0, 1)}, f)
    torch.set_num_threads(int(cfg.threads))
    row = trainer.run()
    print(json.dumps({"run_dir": args.out, **row}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
