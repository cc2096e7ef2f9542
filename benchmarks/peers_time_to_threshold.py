"""Time-to-threshold: our camera DQN against Stable-Baselines3's DQN and PPO (or A2C) on the same observations,
runs of equal training wall-clock, one at a time, each evaluated every --eval-every seconds on the same
oracle-solvable harness episodes (protocol seed 1, never trained on); the threshold is D* Lite's success on
those episodes (same tier). Prints JSON and writes it to --out.

    .venv/bin/python benchmarks/peers_time_to_threshold.py --minutes 3 --seeds 0,1 --algos ours,dqn,ppo \\
        --out results/camera/peers.json
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=3.0, help="training wall-clock of every run")
    ap.add_argument("--eval-every", type=float, default=45.0, help="seconds of training between evaluations")
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--algos", default="ours,dqn,ppo", help="ours, dqn, ppo, a2c")
    ap.add_argument("--per-level", type=int, default=3, help="solvable episodes per coverage level")
    ap.add_argument("--sb3-envs", type=int, default=8)
    ap.add_argument("--recipe", choices=("shipped", "short"), default="shipped", help="our training recipe")
    ap.add_argument("--threads", type=int, default=2, help="torch threads of every run (runs go one at a time)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    import torch

    from firenav.agents.dqn.config import camera_config
    from firenav.bench import harness as H
    from firenav.training import peers as P

    torch.set_num_threads(args.threads)
    cache = os.path.splitext(args.out)[0] + "_specs.json"
    specs = P.certified_specs("paper", per_level=args.per_level, seed=1, cache=cache)
    proto, building = H.resolve(H.Protocol(scenario="paper", episodes=1, seed=1))
    runner = H.EpisodeRunner(proto, building)
    levels = {}
    for name in ("dstar-lite", "astar-replan"):
        levels[name] = sum(runner.run(name, s, i)["success"] for i, s in enumerate(specs)) / len(specs)
    if args.recipe == "shipped":
        # the recipe of the shipped dqn-camera (docs/CAMERA_AGENT.md): same-tier teacher, 40,000 demonstration
        # frames, 2,000 pretraining updates, then RL for whatever is left of the budget
        ours = camera_config(demo_expert="seen_waypoint", demo_frames=40_000, pretrain_updates=2_000)
    else:
        # the earlier short-budget variant: privileged teacher, demonstrations and pretraining scaled down
        ours = camera_config(demo_frames=16_384, pretrain_updates=600, buffer_frames=40_000, eps_frames=40_000)
    ours = ours.replace(threads=args.threads)
    out = {
        "episodes": len(specs),
        "levels": levels,
        "minutes": args.minutes,
        "eval_every_s": args.eval_every,
        "recipe": args.recipe,
        "threads": args.threads,
        "load_avg_before": os.getloadavg(),
        "runs": [],
    }
    for seed in [int(s) for s in args.seeds.split(",")]:
        for algo in args.algos.split(","):
            t0 = time.perf_counter()
            load_before = os.getloadavg()
            if algo == "ours":
                with tempfile.TemporaryDirectory() as d:
                    r = P.train_ours(
                        ours.replace(seed=seed), os.path.join(d, "run"), specs, 60 * args.minutes, args.eval_every
                    )
            else:
                r = P.train_sb3(
                    algo,
                    ours.replace(seed=seed),
                    specs,
                    60 * args.minutes,
                    args.eval_every,
                    seed=seed,
                    num_envs=args.sb3_envs,
                )
            r["wall_s_with_evals"] = round(time.perf_counter() - t0, 1)
            r["load_avg_before"], r["load_avg_after"] = load_before, os.getloadavg()
            r["time_to_dstar_lite_s"] = P.time_to(r["curve"], levels["dstar-lite"])
            r["final_success"] = r["curve"][-1]["success"]
            out["runs"].append(r)
            print(json.dumps({k: v for k, v in r.items() if k != "curve"}), flush=True)
            tmp = args.out + ".tmp"
            with open(tmp, "w", encoding="utf-8") as f:
                json.dump(out, f, indent=2)
            os.replace(tmp, args.out)
    out["load_avg_after"] = os.getloadavg()
    with open(args.out + ".tmp", "w", encoding="utf-8") as f:
        json.dump(out, f, indent=2)
    os.replace(args.out + ".tmp", args.out)
    plot(out, os.path.splitext(args.out)[0] + ".png")
    print(json.dumps({"levels": levels, "episodes": len(specs)}))


def plot(out: dict, path: str) -> None:
    """Certified success against frames and against training wall-clock, D* Lite and astar-replan as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from firenav.io import atomic_open

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    colors = {"firenav-dqn-camera": "C0", "sb3-dqn": "C1", "sb3-ppo": "C2", "sb3-a2c": "C3"}
    for r in out["runs"]:
        c = colors.get(r["algo"], "C4")
        lab = f"{r['algo']} seed {r['seed']}"
        succ = [p["success"] for p in r["curve"]]
        ax[0].plot([p["frames"] for p in r["curve"]], succ, marker="o", color=c, label=lab)
        ax[1].plot([p["train_s"] / 60 for p in r["curve"]], [p["success"] for p in r["curve"]], marker="o", color=c)
    for a in ax:
        for name, ls in (("dstar-lite", "--"), ("astar-replan", ":")):
            a.axhline(out["levels"][name], color="k", ls=ls, label=f"{name} ({out['levels'][name]:.2f})")
        a.set_ylim(0, 1.03)  # astar-replan's line can sit at 1.0
        a.set_ylabel(f"success on {out['episodes']} solvable episodes")
    ax[0].set_xlabel("training frames")
    ax[0].set_xscale("symlog", linthresh=1000)
    ax[0].set_xlim(left=0)  # RL frames; our pretraining updates come at 0 frames
    ax[1].set_xlabel("training wall-clock, min (2-core shared machine, evaluations excluded)")
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    main()
