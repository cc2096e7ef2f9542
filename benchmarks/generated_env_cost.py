"""What a new generated building per episode costs the training env (prints JSON).

The env alone with a PPO preset's training sensors (`firenav.training.ppo.env_kwargs`), random actions, on the
paper building and on buildings regenerated at every reset (scenario 'generated'), in interleaved repeats:

    python benchmarks/generated_env_cost.py --config rl-camera:generated --envs 128 --steps 60 --repeats 2
"""

from __future__ import annotations

import argparse
import json
import os
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="rl-camera:generated", help="PPO preset whose training env is measured")
    ap.add_argument("--envs", type=int, default=128)
    ap.add_argument("--steps", type=int, default=60, help="timed vector steps per repeat (after 5 warm-up steps)")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args(argv)

    import numpy as np

    import firenav
    from firenav.training.config import preset
    from firenav.training.ppo import env_kwargs

    rows: dict[str, list[dict]] = {"paper": [], "generated": []}
    for _ in range(args.repeats):
        for scen in rows:  # interleaved: the machine's load falls on both alike
            cfg = preset(args.config, scenario=scen, train_episodes="random")
            env = firenav.make_vec("firenav/Building-v0", args.envs, autoreset_mode="SameStep", **env_kwargs(cfg, True))
            env.reset(seed=list(range(args.envs)))
            rng = np.random.default_rng(0)
            for _ in range(5):
                env.step(rng.integers(0, 4, args.envs))
            ended, t0 = 0, time.perf_counter()
            for _ in range(args.steps):
                _, _, term, trunc, _ = env.step(rng.integers(0, 4, args.envs))
                ended += int((term | trunc).sum())
            dt = time.perf_counter() - t0
            rows[scen].append({"frames_per_s": round(args.steps * args.envs / dt, 1), "episodes_ended": ended})
            env.close()
    out = {"config": args.config, "envs": args.envs, "steps": args.steps, "load_average": os.getloadavg()[0], **rows}
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
