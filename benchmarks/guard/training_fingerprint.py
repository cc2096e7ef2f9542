"""sha256 of what short training runs produce, for bit-identity checks across a trainer refactor.

Three runs on the tiny plan, each also stopped half-way, snapshotted and resumed (the resumed run must equal the
uninterrupted one): `fast` without demonstrations, `fast` with the expert's demonstrations (DQfD pretraining and
mixed minibatches), the `camera` preset (thermal frames, seen_fire, demonstrations) and `fast` on a new
generated building per episode. Printed:
the digest of every run's final weights, counters and metrics.csv (wall-clock columns left out). Run it from
each worktree's root with PYTHONPATH set to that root:

    PYTHONPATH=. python benchmarks/guard/training_fingerprint.py --out FILE.json
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import sys
import tempfile

import torch

from firenav.agents.dqn.config import camera_config, fast_config
from firenav.training.dqn import Trainer

COMMON = dict(
    scenario="tiny",
    coverage=(0.1, 0.4),
    max_steps=60,
    num_envs=4,
    total_frames=960,
    learning_starts=200,
    train_every=8,
    batch_size=16,
    buffer_frames=2000,
    eps_frames=400,
    target_update_frames=160,
    eval_every=480,
    eval_episodes=4,
    eval_coverages=(0.1, 0.3),
    save_every=10**9,
    log_every=160,
    hidden=32,
    seed=3,
)
RUNS = {
    "fast_no_demos": lambda: fast_config(
        **COMMON,
        sensors=("local_map", "pointgoal", "waypoint"),
        demo_expert="",
        demo_frames=0,
        pretrain_updates=0,
        eps_start=1.0,
        eps_end=0.05,
    ),
    "fast_demos": lambda: fast_config(**COMMON, demo_frames=400, pretrain_updates=40),
    "camera": lambda: camera_config(
        **COMMON, env_kwargs={"camera_resolution": 64}, demo_frames=400, pretrain_updates=40
    ),
    "fast_generated": lambda: fast_config(
        **{**COMMON, "scenario": "generated", "max_steps": 40},
        generator={"floors": 2, "height": 13, "width": 17},
        demo_frames=400,
        pretrain_updates=40,
    ),
}
WALL = {"wall_s", "fps"}


def digest(tr: Trainer) -> str:
    h = hashlib.sha256()
    for k, v in sorted(tr.qnet.state_dict().items()):
        h.update(k.encode())
        h.update(v.detach().cpu().numpy().tobytes())
    h.update(json.dumps([tr.frames, tr.updates, tr.episodes, tr.pretrained, round(tr.best, 9)]).encode())
    with open(os.path.join(tr.out, "metrics.csv"), newline="") as f:
        for row in csv.DictReader(f):
            h.update(json.dumps({k: v for k, v in row.items() if k not in WALL}, sort_keys=True).encode())
    return h.hexdigest()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    torch.set_num_threads(1)
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in RUNS.items():
            cfg = make()
            full = Trainer(cfg, os.path.join(tmp, name + "_full"), progress=False)
            full.run()
            part = Trainer(cfg, os.path.join(tmp, name + "_part"), progress=False)
            part.run(stop_at=480)
            part.save_state()
            resumed = Trainer(cfg, os.path.join(tmp, name + "_part"), resume=True, progress=False)
            resumed.run()
            res[name] = {"full": digest(full), "resumed": digest(resumed)}
            res[name]["resume_exact"] = res[name]["full"] == res[name]["resumed"]
            print(name, res[name], file=sys.stderr)
    text = json.dumps(res, indent=2, sort_keys=True)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
