"""The learning curve of a PPO run (firenav train --config rl-*) against planners, on two x-axes (prints JSON,
writes a PNG).

The trainer evaluates greedily on its certified evaluation episodes (fire seeds 500,000+, saved in the run's
eval_specs.json). This script runs reference agents (default: dstar-lite and astar-replan-observed, tier observed;
astar-replan, tier full) on exactly those episodes, then plots the run's certified success against env frames and
against training wall-clock (evaluation included), with each reference's level as a horizontal line.

    python benchmarks/ppo_learning_curve.py runs/rl_residual_long --out results/rl/learning_curve.png

More run folders after the first draw their curves on the same axes (they must share its evaluation episodes);
the wall-clock axis is the first run's.

A fine-tuned run (`firenav train --init`) continues another: `--before CURVE.json` (this script's JSON output for
the run it started from, e.g. results/rl/learning_curve_round4.json) draws that curve first and shifts this
run's frames and wall-clock by that curve's end, so both axes count the RL frames and minutes of both runs:

    python benchmarks/ppo_learning_curve.py runs/rl_residual_r5 --before results/rl/learning_curve_round4.json \
        --refs results/rl/learning_curve_round4_refs.json --out results/rl/round5/learning_curve.png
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


def reference(specs: list, scenario: str, max_steps: int, agent_name: str) -> dict[str, Any]:
    """One agent, one episode at a time, on the run's evaluation episodes (the trainer's env, sparse reward)."""
    from firenav.agents.base import EpisodeContext, make_agent
    from firenav.bench.harness import Protocol, agent_env_kwargs, reset_to_spec, resolve
    from firenav.bench.protocol import make_env

    protocol, building = resolve(Protocol(scenario=str(scenario), max_steps=int(max_steps)))
    agent = make_agent(agent_name)
    env = make_env(protocol, **agent_env_kwargs(agent, protocol, building))
    wins, covs = [], []
    for spec in specs:
        obs, info = reset_to_spec(env, spec)
        agent.reset(EpisodeContext.from_env(env), obs, info)
        term = trunc = False
        while not (term or trunc):
            obs, _, term, trunc, info = env.step(int(agent.act(obs, info)))
        wins.append(info["outcome"] == "success")
        covs.append(spec.coverage)
    w, c = np.array(wins), np.array(covs)
    return {
        "agent": agent_name,
        "tier": agent.knowledge,
        "success": float(w.mean()),
        "success_by_coverage": {f"{x:g}": float(w[c == x].mean()) for x in sorted(set(c.tolist()))},
    }


def curve_of(run: str) -> list[dict[str, Any]]:
    with open(os.path.join(run, "metrics.csv"), newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("eval_success") not in ("", None)]
    return [
        {
            "frames": int(r["frames"]),
            "rl_frames": int(r["rl_frames"]),
            "wall_s": float(r["wall_s"]),
            "eval_success": float(r["eval_success"]),
            "eval_departure": float(r["eval_departure"] or 0.0),
        }
        for r in rows
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="a PPO run directory (config.json, metrics.csv, eval_specs.json)")
    ap.add_argument("more", nargs="*", help="more run directories drawn on the same axes (same evaluation episodes)")
    ap.add_argument("--agents", default="dstar-lite,astar-replan-observed,astar-replan")
    ap.add_argument("--out", default="", help="PNG to write (atomically)")
    ap.add_argument("--refs", default="", help="JSON cache of the references' levels (read if present, else written)")
    ap.add_argument(
        "--before",
        default="",
        help="learning-curve JSON of the run this one was --init from: drawn first, this run's axes offset by its end",
    )
    args = ap.parse_args()
    from firenav.io import atomic_path
    from firenav.training.evaluate import certified_specs
    from firenav.training.ppo import load_run_config

    cfg = load_run_config(args.run)
    spec_file = os.path.join(args.run, "eval_specs.json")
    if not os.path.exists(spec_file):
        raise SystemExit(f"error: {spec_file} does not exist (the run has not evaluated yet)")
    specs = certified_specs(cfg.scenario, [], cfg.max_steps, spec_file)
    curve = curve_of(args.run)
    before: list[dict[str, Any]] = []
    if args.before:
        with open(args.before, encoding="utf-8") as f:
            before = json.load(f)["curve"]
        f0, w0 = before[-1]["rl_frames"], before[-1]["wall_s"]
        # this run's first evaluation (frames 0) is its start: the previous run's last checkpoint again
        curve = [
            dict(p, frames=p["frames"] + f0, rl_frames=p["rl_frames"] + f0, wall_s=p["wall_s"] + w0) for p in curve
        ]
    more = {}
    for run in args.more:
        other = os.path.join(run, "eval_specs.json")
        with open(spec_file, encoding="utf-8") as f, open(other, encoding="utf-8") as g:
            if json.load(f) != json.load(g):
                raise SystemExit(f"error: {other} holds other evaluation episodes than {spec_file}")
        more[run] = curve_of(run)
    names = [n.strip() for n in args.agents.split(",") if n.strip()]
    refs = None
    if args.refs and os.path.exists(args.refs):
        with open(args.refs, encoding="utf-8") as f:
            cached = json.load(f)
        if cached.get("eval_specs") == spec_file and [r["agent"] for r in cached["references"]] == names:
            refs = cached["references"]
    if refs is None:
        refs = [reference(specs, cfg.scenario, cfg.max_steps, n) for n in names]
        if args.refs:
            from firenav.io import atomic_write_json

            atomic_write_json(args.refs, {"eval_specs": spec_file, "references": refs})
    res = {"run": args.run, "eval_episodes": len(specs), "curve": curve, "references": refs}
    if before:
        res["before"] = {"curve": args.before, "rl_frames": before[-1]["rl_frames"], "wall_s": before[-1]["wall_s"]}
    if more:
        res["more"] = more
    if args.out and curve:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(9, 4) if more else (7, 4))
        x = [p["frames"] / 1e6 for p in curve]
        label = f"{cfg.name} (greedy)" if not more else os.path.basename(os.path.normpath(args.run))
        if before:
            ax.plot(
                [p["frames"] / 1e6 for p in before],
                [p["eval_success"] for p in before],
                marker="o",
                color="tab:grey",
                label=f"{args.before.rsplit('/', 1)[-1].removesuffix('.json')} (the start of this run)",
            )
            ax.axvline(before[-1]["frames"] / 1e6, color="tab:grey", lw=0.8, ls=":")
        ax.plot(x, [p["eval_success"] for p in curve], marker="o", label=label)
        for run, c in more.items():
            ax.plot(
                [p["frames"] / 1e6 for p in c],
                [p["eval_success"] for p in c],
                marker=".",
                lw=1,
                alpha=0.8,
                label=os.path.basename(os.path.normpath(run)),
            )
        for ref, style in zip(refs, ("--", ":", "-."), strict=False):
            ax.axhline(ref["success"], ls=style, color="grey", label=f"{ref['agent']} ({ref['tier']})")
        ax.set_xlabel("env frames (millions)")
        ax.set_ylabel(f"success, {len(specs)} certified evaluation episodes")
        lo = min([p["eval_success"] for c in [before, curve, *more.values()] for p in c] + [r["success"] for r in refs])
        ax.set_ylim(max(0.0, lo - 0.1), 1.0)
        # second x-axis: the wall-clock at each evaluation (frames -> seconds is monotone, not linear)
        top = ax.twiny()
        top.set_xlim(ax.get_xlim())
        ticks = before + curve  # with --before, both runs' evaluations (every other one: they are dense)
        ticks = ticks[:: 2 if len(ticks) > 24 else 1]
        top.set_xticks([p["frames"] / 1e6 for p in ticks])
        top.set_xticklabels([f"{p['wall_s'] / 60:.0f}" for p in ticks], fontsize=7)
        top.set_xlabel("training wall-clock (minutes, evaluation included)")
        if more:  # many curves: the legend beside the axes, not over them
            ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=7)
        else:
            ax.legend(loc="lower right", fontsize=8)
        fig.tight_layout()
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with atomic_path(args.out) as tmp:
            fig.savefig(tmp, dpi=90, format="png")
        plt.close(fig)
        res["figure"] = args.out
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
