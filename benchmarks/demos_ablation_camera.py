"""The camera-agent mode of benchmarks/demos_ablation.py (``--preset camera``; see that file's docstring).

Three conditions train the `camera` preset (`firenav.agents.dqn.config.camera_config`) on the paper building:

- ``none``: no demonstrations, epsilon 1 -> 0.05 over the preset's 100,000 frames;
- ``human``: DQfD's demonstration memory from the human-style dataset (``--human``; `firenav play --keys`);
- ``expert``: the same from the fire-waypoint dataset (``--expert``; `firenav demos record`);

the two demo conditions with the preset's DQfD settings (a quarter of each minibatch from the demonstrations,
margin 0.8, epsilon 0.1 -> 0.02) and ``--pretrain`` pretraining updates. Each run has ``--budget`` seconds of
training wall-clock; evaluations stop the clock.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

COVERAGES = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
STEP_FRAMES = 20 * 32
"""RL frames between budget checks (20 vector steps of the preset's 32 envs)."""


def camera_cfg(seed: int, **kw: Any):
    from firenav.agents.dqn.config import camera_config

    base = dict(
        scenario="paper",
        seed=seed,
        device="cpu",
        threads=1,
        total_frames=10**9,
        eval_every=10**12,  # the learner's own evaluation is replaced (see train_camera)
        save_every=10**12,
        log_every=10_000,
        demo_expert="",
        demo_frames=0,
        pretrain_updates=0,
    )
    base.update(kw)
    return camera_config(**base)


CONDITIONS = {
    "none": lambda seed, a: camera_cfg(seed, pretrain_updates=0, eps_start=1.0, eps_end=0.05),
    "human": lambda seed, a: camera_cfg(seed, demo_datasets=(a.human,), pretrain_updates=a.pretrain),
    "expert": lambda seed, a: camera_cfg(seed, demo_datasets=(a.expert,), pretrain_updates=a.pretrain),
}


def eval_specs(per_level: int, max_steps: int = 400) -> list:
    """`per_level` certified evaluation episodes per coverage level (slot i at COVERAGES[i mod 8])."""
    from firenav.bench.certify import certified_eval_specs
    from firenav.bench.harness import load_building

    covs = [COVERAGES[i % len(COVERAGES)] for i in range(per_level * len(COVERAGES))]
    return certified_eval_specs(load_building("paper"), covs, max_steps=max_steps)


def reference_levels(specs: list, agents: tuple[str, ...] = ("dstar-lite", "fire-waypoint")) -> dict[str, Any]:
    """Success of harness agents on the evaluation episodes (D* Lite's is the threshold)."""
    from firenav.bench import harness as H

    proto, building = H.resolve(H.Protocol(scenario="paper", episodes=1, max_steps=400))
    runner = H.EpisodeRunner(proto, building)
    out: dict[str, Any] = {}
    for name in agents:
        t0 = time.perf_counter()
        wins = [bool(runner.run(name, s, i)["success"]) for i, s in enumerate(specs)]
        covs = np.array([s.coverage for s in specs])
        w = np.array(wins)
        out[name] = {
            "success": float(w.mean()),
            "success_by_coverage": {f"{c:g}": float(w[covs == c].mean()) for c in sorted(set(covs.tolist()))},
            "per_episode": wins,
            "wall_s": round(time.perf_counter() - t0, 1),
        }
    return out


def dataset_check(paths: dict[str, str], specs: list) -> dict[str, Any]:
    """The datasets' episodes against the evaluation episodes: fire seeds must be disjoint (no recorded fire is
    evaluated on), and whether human and expert play the same starts."""
    from firenav.demos.dataset import load_episodes, summary

    def key(ep) -> tuple:
        o = ep.options
        return (tuple(o["start"]), tuple(o["target"]), int(o["fire_seed"]), float(o["coverage"]))

    eps = {name: load_episodes(p) for name, p in paths.items()}
    eval_seeds = {int(s.seed) for s in specs}
    eval_keys = {(tuple(s.start), tuple(s.target), int(s.seed), float(s.coverage)) for s in specs}
    out: dict[str, Any] = {"datasets": {name: summary(p) for name, p in paths.items()}}
    for name, lst in eps.items():
        seeds = {int(ep.options["fire_seed"]) for ep in lst}
        shared = sorted(seeds & eval_seeds)
        if shared or any(key(ep) in eval_keys for ep in lst):
            raise SystemExit(f"dataset {paths[name]} shares fire seeds with the evaluation episodes: {shared}")
        out[name] = {"fire_seeds_min": min(seeds), "fire_seeds_in_eval": 0, "episodes": len(lst)}
    if len(eps) == 2:
        a, b = eps.values()
        out["same_episodes"] = sorted(map(key, a)) == sorted(map(key, b))
    out["eval_fire_seeds"] = [min(eval_seeds), max(eval_seeds)]
    return out


def warm_up(args: argparse.Namespace, specs: list) -> float:
    """Compile every numba kernel and torch path once (a throwaway run) so the first run's clock does not pay for
    it; seconds taken."""
    import tempfile

    t0 = time.perf_counter()
    w = argparse.Namespace(**{**vars(args), "budget": 1.0, "eval_every": 1e9, "pretrain": 2})
    name = "expert" if args.expert else ("human" if args.human else "none")
    with tempfile.TemporaryDirectory() as d:
        train_camera(name, 99, argparse.Namespace(**{**vars(w), "work": d}), specs[:2], 2.0)
    return round(time.perf_counter() - t0, 1)


def train_camera(name: str, seed: int, args: argparse.Namespace, specs: list, level: float) -> dict[str, Any]:
    """One run of `--budget` training seconds; the certified success curve against training seconds and frames."""
    import torch

    from firenav.training.dqn import Trainer
    from firenav.training.peers import _Clock, dqn_policy_fn, evaluate_specs

    cfg = CONDITIONS[name](seed, args)
    out = Path(args.work) / f"camera_{name}_s{seed}"
    shutil.rmtree(out, ignore_errors=True)
    torch.set_num_threads(1)
    # resumable snapshots (a 60,000-frame replay; the constructor writes one when demonstrations are given) are
    # not needed here and would cost the demo conditions budget: off for every condition alike
    Trainer.save_state = lambda self: None  # type: ignore[method-assign]
    Trainer.plot = lambda self: None  # type: ignore[method-assign]
    curve: list[dict[str, Any]] = []
    loads: list[float] = []
    clock = _Clock()
    tr = Trainer(cfg, str(out), progress=False)
    init_s = clock.now()
    tr._evaluate = lambda: setattr(tr, "last_eval", None)  # the learner's uncertified 48 episodes: replaced

    def evaluate(tag: str) -> None:
        saved = tr.policy.stacker.buf
        t0 = time.perf_counter()
        res = evaluate_specs(dqn_policy_fn(tr.policy), cfg, specs, epsilon=cfg.eval_epsilon, seed=0)
        tr.policy.stacker.buf = saved
        load1 = os.getloadavg()[0]
        loads.append(load1)
        curve.append(
            {
                "at": tag,
                "train_s": round(clock.now(), 1),
                "rl_frames": int(tr.frames),
                "updates": int(tr.updates),
                "pretrain_updates": int(tr.pretrained),
                "success": res["success"],
                "success_by_coverage": res["success_by_coverage"],
                "eval_s": round(time.perf_counter() - t0, 1),
                "load1": round(load1, 2),
            }
        )
        print(f"  {name} s{seed} {tag}: {clock.now():.0f} s, {tr.frames} frames, {res['success']:.3f}", file=sys.stderr)

    clock.pause(lambda: evaluate("start"))
    t0 = clock.now()
    tr._pretrain()
    pretrain_s = clock.now() - t0
    if tr.pretrained:
        clock.pause(lambda: evaluate("pretrained"))
    every = float(args.eval_every)
    next_eval = every * (math.floor(clock.now() / every) + 1)
    while clock.now() < args.budget:
        tr.run(stop_at=tr.frames + STEP_FRAMES, snapshot=False)
        if args.budget > clock.now() >= next_eval:
            clock.pause(lambda: evaluate("periodic"))
            next_eval = every * (math.floor(clock.now() / every) + 1)
    clock.pause(lambda: evaluate("final"))
    reach = next((p for p in curve if p["success"] >= level), None)
    return {
        "condition": name,
        "seed": seed,
        "train_s": round(clock.now(), 1),
        "init_s": round(init_s, 1),
        "pretrain_s": round(pretrain_s, 1),
        "eval_s": round(sum(p["eval_s"] for p in curve), 1),
        "rl_frames": int(tr.frames),
        "rl_updates": int(tr.updates),
        "pretrain_updates": int(tr.pretrained),
        "demo_frames": int((tr.demo_stats or {}).get("frames", 0)),
        "rl_frames_per_s": round(tr.frames / max(clock.now() - init_s - pretrain_s, 1e-9), 1),
        "reached_dstar_lite": None if reach is None else {k: reach[k] for k in ("train_s", "rl_frames", "success")},
        "best_success": max(p["success"] for p in curve),
        "final_success": curve[-1]["success"],
        "load1_during": {"min": min(loads), "mean": round(float(np.mean(loads)), 2), "max": max(loads)},
        "curve": curve,
    }


def summarise(res: dict[str, Any]) -> dict[str, Any]:
    table = {}
    for name in dict.fromkeys(r["condition"] for r in res["runs"]):
        rs = [r for r in res["runs"] if r["condition"] == name]
        row = {k: round(float(np.mean([r[k] for r in rs])), 4) for k in ("final_success", "best_success", "rl_frames")}
        row["seeds"] = len(rs)
        row["reached_dstar_lite"] = sum(r["reached_dstar_lite"] is not None for r in rs)
        table[name] = row
    res["summary"] = table
    return res


def markdown_table(res: dict[str, Any]) -> str:
    """The per-run table of docs/DEMOS.md."""

    def pct(x: float) -> str:
        return f"{100 * x:.1f} %"

    lines = [
        "| condition | seed | D* Lite's level reached at (training s / RL frames) | best | final | RL frames "
        "| pretraining s (updates) | demo frames |",
        "|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    for r in res["runs"]:
        reach = r["reached_dstar_lite"]
        at = "not reached" if reach is None else f"{reach['train_s']:g} s / {reach['rl_frames']:,}"
        lines.append(
            f"| {r['condition']} | {r['seed']} | {at} | {pct(r['best_success'])} | {pct(r['final_success'])} "
            f"| {r['rl_frames']:,} | {r['pretrain_s']:g} ({r['pretrain_updates']:,}) | {r['demo_frames']:,} |"
        )
    for name, row in res.get("summary", {}).items():
        lines.append(
            f"| **{name}, mean** | | {row['reached_dstar_lite']} of {row['seeds']} | {pct(row['best_success'])} "
            f"| **{pct(row['final_success'])}** | {row['rl_frames']:,.0f} | | |"
        )
    return "\n".join(lines)


def figure(res: dict[str, Any], path: str) -> None:
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from firenav.io import atomic_open

    colours = {"none": "tab:grey", "human": "tab:blue", "expert": "tab:orange"}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for run in res["runs"]:
        xs_t = [p["train_s"] for p in run["curve"]]
        xs_f = [p["rl_frames"] for p in run["curve"]]
        ys = [100 * p["success"] for p in run["curve"]]
        style = "-" if run["seed"] == 0 else "--"
        label = f"{run['condition']}, seed {run['seed']}"
        axes[0].plot(xs_t, ys, style, marker="o", ms=3, color=colours.get(run["condition"]), label=label)
        axes[1].plot(xs_f, ys, style, marker="o", ms=3, color=colours.get(run["condition"]), label=label)
    ref = res["reference"]
    for ax in axes:
        ax.axhline(100 * ref["dstar-lite"]["success"], color="tab:red", lw=1.2, label="D* Lite (threshold)")
        ax.axhline(100 * ref["fire-waypoint"]["success"], color="tab:green", lw=1, ls=":", label="fire-waypoint")
        ax.set_ylim(0, 100)
        ax.grid(alpha=0.3)
    axes[0].set_xlabel("training wall-clock, s (dataset loading, pretraining and RL; evaluations excluded)")
    axes[1].set_xlabel("RL frames, thousands (demonstration frames not counted)")
    axes[1].xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1000:g}"))
    axes[0].set_ylabel(f"success on {res['eval']['episodes']} certified episodes, %")
    axes[1].legend(fontsize=7, loc="center right")
    fig.suptitle(
        f"camera agent, demonstrations ablation: {res['budget_s']:g} s per run, one run at a time", fontsize=10
    )
    fig.tight_layout()
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)


def camera_main(args: argparse.Namespace) -> None:
    import json

    from firenav.io import atomic_write_json

    if args.summarise:
        with open(args.summarise, encoding="utf-8") as f:
            res = summarise(json.load(f))
        atomic_write_json(args.summarise, res)
        if args.figure:
            figure(res, args.figure)
        print(json.dumps(res["summary"], indent=2))
        print(markdown_table(res))
        return
    conditions = args.conditions.split(",")
    paths = {n: getattr(args, n) for n in ("human", "expert") if n in conditions}
    missing = [n for n, p in paths.items() if not p]
    if missing:
        raise SystemExit(f"--preset camera with condition(s) {', '.join(missing)} needs --{' and --'.join(missing)}")
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    specs = eval_specs(args.per_level)
    spec_s = time.perf_counter() - t0
    data = dataset_check(paths, specs) if paths else {}
    t0 = time.perf_counter()
    refs = reference_levels(specs)
    level = refs["dstar-lite"]["success"]
    cfg0 = camera_cfg(0)
    res: dict[str, Any] = {
        "benchmark": "demos_ablation",
        "preset": "camera",
        "command": " ".join(["python"] + sys.argv),
        "budget_s": args.budget,
        "budget_counts": "Trainer construction (envs, dataset loading), pretraining and RL; not the evaluations",
        "eval_every_s": args.eval_every,
        "pretrain_updates": args.pretrain,
        "sensors": list(cfg0.sensors),
        "scenario": "paper",
        "training_coverage": list(cfg0.coverage),
        "threads": {
            "torch": 1,
            "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS"),
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS"),
            "nice": os.nice(0),
        },
        "cpus": os.cpu_count(),
        "eval": {
            "source": "firenav.bench.certify.certified_eval_specs (fire seeds 500,000+; oracle-solvable)",
            "episodes": len(specs),
            "coverages": list(COVERAGES),
            "per_level": args.per_level,
            "epsilon": cfg0.eval_epsilon,
            "certify_s": round(spec_s, 1),
            "specs": [{k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(s).items()} for s in specs],
        },
        "datasets": data,
        "reference": {**refs, "wall_s": round(time.perf_counter() - t0, 1)},
        "load_avg_before": [round(x, 2) for x in load0],
        "runs": [],
    }
    res["warm_up_s"] = warm_up(args, specs)
    print(json.dumps({"episodes": len(specs), "dstar-lite": level}), file=sys.stderr, flush=True)
    for seed in [int(s) for s in args.seeds.split(",")]:
        for name in conditions:
            run = train_camera(name, seed, args, specs, level)
            res["runs"].append(run)
            print(json.dumps({k: v for k, v in run.items() if k != "curve"}), file=sys.stderr, flush=True)
            if args.out:
                atomic_write_json(args.out, summarise(res))
    res["load_avg_after"] = [round(x, 2) for x in os.getloadavg()]
    summarise(res)
    if args.out:
        atomic_write_json(args.out, res)
    if args.figure:
        figure(res, args.figure)
    print(json.dumps(res["summary"], indent=2))
    print(markdown_table(res))
