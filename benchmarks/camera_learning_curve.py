"""The learning curve of a DQN run against the planners of its tier and the tier above (prints JSON, writes a PNG).

The learner evaluates on fixed episodes (seeds 500,000+, the run's eval_coverages, the paper's sparse reward).
This script runs reference agents (default: D* Lite, tier observed; astar-replan, tier full) on exactly those
episodes, then plots the run's evaluation success against RL frames and against training wall-clock with the
reference levels as horizontal lines. The oracle labels each episode solvable or not, so the JSON also has the
references' success on the solvable (certified) ones.

    python benchmarks/camera_learning_curve.py runs/camera_seen --out results/camera/learning_curve.png
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def reference(cfg: Any, agent_name: str) -> dict[str, Any]:
    """One agent on the learner's evaluation episodes, each labelled solvable or not by the oracle."""
    from firenav.agents.base import EpisodeContext, make_agent
    from firenav.bench.harness import EpisodeRunner, Protocol, agent_env_kwargs, resolve
    from firenav.env.fire_env import FireEnv
    from firenav.training.dqn import eval_plan

    seeds, covs = eval_plan(cfg)
    protocol, building = resolve(Protocol(scenario=str(cfg.scenario), max_steps=int(cfg.max_steps)))
    agent = make_agent(agent_name)
    env = FireEnv(**agent_env_kwargs(agent, protocol, building))
    runner = EpisodeRunner(protocol, building)
    wins, solvable = [], []
    for s, c in zip(seeds, covs, strict=True):
        obs, info = env.reset(seed=int(s), options={"coverage": float(c)})
        agent.reset(EpisodeContext.from_env(env), obs, info)
        term = trunc = False
        while not (term or trunc):
            obs, _, term, trunc, info = env.step(int(agent.act(obs, info)))
        wins.append(info["outcome"] == "success")
        solvable.append(bool(runner.label(env.spec_episode).solvable))
    w, sv = np.array(wins), np.array(solvable)
    return {
        "agent": agent_name,
        "tier": agent.knowledge,
        "success": float(w.mean()),
        "solvable": int(sv.sum()),
        "success_on_solvable": float(w[sv].mean()) if sv.any() else 0.0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="a training run directory (config.json, metrics.csv)")
    ap.add_argument("--agents", default="dstar-lite,astar-replan")
    ap.add_argument("--out", default="", help="PNG to write (atomically)")
    args = ap.parse_args()
    from firenav.io import atomic_path
    from firenav.training.dqn import load_run_config

    cfg = load_run_config(args.run)
    with open(os.path.join(args.run, "metrics.csv"), newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["eval_success"] not in ("", None)]
    curve = [
        {
            "frames": int(r["frames"]),
            "wall_s": float(r["wall_s"]),
            "eval_success": float(r["eval_success"]),
            "pretrain_updates": int(r["pretrain_updates"] or 0),
        }
        for r in rows
    ]
    refs = [reference(cfg, name.strip()) for name in args.agents.split(",") if name.strip()]
    res = {"run": args.run, "eval_episodes": int(cfg.eval_episodes), "curve": curve, "references": refs}
    if args.out and curve:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
        for a, key, label in ((ax[0], "frames", "RL frames"), (ax[1], "wall_s", "training wall-clock (s)")):
            a.plot([p[key] for p in curve], [p["eval_success"] for p in curve], marker="o", label=cfg.name)
            for ref, style in zip(refs, ("--", ":", "-."), strict=False):
                a.axhline(ref["success"], ls=style, color="grey", label=f"{ref['agent']} ({ref['tier']})")
            a.set_xlabel(label)
            a.set_ylim(0, 1)
        ax[0].set_ylabel(f"success, {cfg.eval_episodes} fixed evaluation episodes")
        ax[1].legend(loc="lower right", fontsize=8)
        fig.suptitle(f"{args.run}: evaluation success (the first point is the pretrained-only network)")
        fig.tight_layout()
        with atomic_path(args.out) as tmp:
            fig.savefig(tmp, dpi=90)
        plt.close(fig)
        res["figure"] = args.out
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
