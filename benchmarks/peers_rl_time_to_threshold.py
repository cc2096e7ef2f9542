"""Time-to-threshold of the PPO agents' learners: ours (firenav/training/ppo.py) against Stable-Baselines3's PPO
and DQN on the same Dict observations and our network (firenav/training/peers_rl.py), runs of equal training
wall-clock, one at a time, each evaluated every --eval-every seconds (evaluation not counted) by our trainer's
greedy evaluation on our trainer's certified episodes (fire seeds 500,000+; never trained on). The levels are
D* Lite's and astar-replan-observed's success on those episodes (both tier observed, as the agents), and the
preset's goal (rl-residual: D* Lite + 5 points; rl-camera: D* Lite - 20). Prints a JSON line per run and
writes everything to --out (+ a PNG of the curves beside it).

    nice -n 15 python benchmarks/peers_rl_time_to_threshold.py --config rl-residual --minutes 5 --eval-every 60 \\
        --seeds 0,1 --algos ours,ppo,dqn --out results/rl/peers/rl_residual.json

Every learner trains on the preset's certified training pool of its seed, from reset seeds seed * 1000 + i.
--ours-set K=V changes our config only (e.g. bc_frames for rl-camera, whose imitation counts in the budget).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import firenav  # noqa: F401  (first: it sets OMP_WAIT_POLICY before torch loads the OpenMP runtime)

sys.path.insert(0, str(Path(__file__).resolve().parent))

GOALS = {"rl-residual": ("dstar-lite+5", 0.05), "rl-camera": ("dstar-lite-20", -0.20)}


def parse_set(items: list[str]) -> dict:
    out = {}
    for it in items:
        if "=" not in it:
            raise SystemExit(f"error: --ours-set wants KEY=VALUE, got {it!r}")
        k, v = it.split("=", 1)
        try:
            out[k] = json.loads(v)
        except ValueError:
            out[k] = v
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="rl-residual", choices=("rl-residual", "rl-camera"))
    ap.add_argument("--minutes", type=float, default=5.0, help="training wall-clock of every run")
    ap.add_argument("--eval-every", type=float, default=60.0, help="seconds of training between evaluations")
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--algos", default="ours,ppo,dqn", help="ours, ppo, dqn (SB3's)")
    ap.add_argument("--ours-set", action="append", default=[], metavar="K=V", help="override in our config only")
    ap.add_argument("--pool-seed", type=int, default=None, help="training pool's seed (default: each run's)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--table", action="store_true", help="only print --out's results as a Markdown table")
    args = ap.parse_args()
    if args.table:
        with open(args.out, encoding="utf-8") as f:
            print(table(json.load(f)))
        return
    import torch
    from ppo_learning_curve import reference

    from firenav.io import atomic_write_json
    from firenav.training import peers_rl as P
    from firenav.training.config import preset
    from firenav.training.evaluate import certified_specs

    cfg = preset(args.config)
    torch.set_num_threads(int(cfg.threads))
    base = os.path.splitext(args.out)[0]
    covs = [cfg.eval_coverages[i % len(cfg.eval_coverages)] for i in range(cfg.eval_episodes)]
    specs = certified_specs(cfg.scenario, covs, cfg.max_steps, base + "_specs.json")
    refs_path = base + "_refs.json"
    if os.path.exists(refs_path):
        with open(refs_path, encoding="utf-8") as f:
            refs = json.load(f)
    else:
        refs = [reference(specs, cfg.scenario, cfg.max_steps, n) for n in ("dstar-lite", "astar-replan-observed")]
        atomic_write_json(refs_path, refs)
    levels = {r["agent"]: r["success"] for r in refs}
    goal, delta = GOALS[args.config]
    levels[goal] = levels["dstar-lite"] + delta
    ours_over = parse_set(args.ours_set)
    out = {
        "config": args.config,
        "command": "python " + " ".join(sys.argv),
        "eval_episodes": len(specs),
        "levels": levels,
        "references": refs,
        "minutes": args.minutes,
        "eval_every_s": args.eval_every,
        "ours_overrides": ours_over,
        "torch_threads": int(cfg.threads),
        "nice": os.nice(0),
        "pool_seed": args.pool_seed if args.pool_seed is not None else "each run's seed",
        "cpus": os.cpu_count(),
        "runs": [],
    }
    for seed in [int(s) for s in args.seeds.split(",")]:
        scfg = cfg.replace(seed=seed)
        # certified once per building and seed (cached), outside every budget
        pool = P.training_pool(scfg, args.pool_seed)
        for algo in [a.strip() for a in args.algos.split(",") if a.strip()]:
            t0, load0 = time.perf_counter(), P.load_avg()
            if algo == "ours":
                with tempfile.TemporaryDirectory() as d:
                    r = P.train_ours(scfg.replace(**ours_over), d, pool, specs, 60 * args.minutes, args.eval_every)
            elif algo in ("ppo", "dqn"):
                r = P.train_sb3(algo, scfg, pool, specs, 60 * args.minutes, args.eval_every)
            else:
                raise SystemExit(f"error: unknown algo {algo!r}; known: ours, ppo, dqn")
            r["train_pool"] = len(pool)
            r["wall_s_with_evals"] = round(time.perf_counter() - t0, 1)
            r["load_avg_before"], r["load_avg_after"] = load0, P.load_avg()
            r["thresholds"] = P.thresholds(r["curve"], levels)
            r.update(P.curve_summary(r["curve"]))
            r["frames_per_train_s"] = round(r["final_frames"] / max(r["train_s"], 1e-9), 1)
            out["runs"].append(r)
            print(json.dumps({k: v for k, v in r.items() if k not in ("curve", "thresholds")}), flush=True)
            atomic_write_json(args.out, out)
    plot(out, base + ".png")
    print(json.dumps({"levels": levels, "episodes": len(specs)}))
    print(table(out))


def table(out: dict) -> str:
    """One row per run: frames, start / final / best success, time (and frames) to each level or 'not reached'."""
    names = list(out["levels"])
    head = ["learner", "seed", "frames in budget", "frames/s", "start", "final", "best", "departure (final)"]
    head += [f"to {n} ({out['levels'][n]:.1%})" for n in names] + ["load avg (1 min) before / after"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in out["runs"]:
        cells = [r["algo"], str(r["seed"]), f"{r['final_frames']:,}", f"{r['frames_per_train_s']:,.0f}"]
        cells += [f"{r[k]:.1%}" for k in ("start_success", "final_success", "best_success")]
        cells.append(f"{r['final_departure']:.1%}")
        for n in names:
            t = r["thresholds"][n]
            if t["time_s"] is None:
                cells.append(f"not reached (final {r['final_success']:.1%})")
            else:
                cells.append(("at start" if t["at_start"] else f"{t['time_s']:.0f} s") + f", {t['frames']:,} frames")
        cells.append(f"{r['load_avg_before'][0]:.1f} / {r['load_avg_after'][0]:.1f}")
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def plot(out: dict, path: str) -> None:
    """Certified success against frames and against training wall-clock, the levels as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from firenav.io import atomic_open

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    colors = {"sb3-ppo": "C2", "sb3-dqn": "C1"}
    for r in out["runs"]:
        c = colors.get(r["algo"], "C0")
        ls = "-" if r["seed"] == 0 else "--"
        succ = [p["success"] for p in r["curve"]]
        ax[0].plot([p["frames"] for p in r["curve"]], succ, marker="o", ms=3, ls=ls, color=c)
        ax[1].plot([p["train_s"] / 60 for p in r["curve"]], succ, marker="o", ms=3, ls=ls, color=c)
        ax[1].plot([], [], ls=ls, color=c, label=f"{r['algo']} seed {r['seed']}")
    for a in ax:
        for (name, level), ls in zip(out["levels"].items(), ("--", ":", "-."), strict=False):
            a.axhline(level, color="k", ls=ls, lw=0.8, label=f"{name} ({level:.3f})")
        a.set_ylim(0, 1.03)
        a.set_ylabel(f"greedy success, {out['eval_episodes']} certified episodes")
    ax[0].set_xlabel("training frames")
    ax[1].set_xlabel("training wall-clock, min (shared 2-core machine, evaluations excluded)")
    ax[1].legend(fontsize=7)
    fig.suptitle(f"{out['config']}: equal wall-clock budgets of {out['minutes']:g} min", fontsize=9)
    fig.tight_layout()
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    main()
