"""Do demonstrations speed up DQN training? No demos / human-style recordings / expert recordings (prints JSON).

Every run trains the same network for the same wall-clock budget (dataset loading, pretraining, RL and the
periodic evaluations all count), one run at a time, on the paper building. The network reads only sensors
without whole-fire knowledge (local_map: 11 x 11 cells around the agent, pointgoal, the floor-plan waypoint).
Conditions:

- ``none``: no demonstrations (DQNConfig's exploration, epsilon 1 -> 0.05 over 150,000 frames);
- ``human``: the dataset recorded by ``firenav play --keys`` from a human-style key log (``--human``);
- ``expert``: the dataset recorded by ``firenav demos record --agent fire-waypoint`` (``--expert``);

with the `fast` preset's DQfD settings for the two demo conditions (a quarter of each minibatch from the
demonstrations, margin 0.8, epsilon 0.1 -> 0.02) except the pretraining: `--pretrain` updates (default 1,000, not
the preset's 5,000: the recordings are 1/20 to 1/60 of the preset's 50,000 expert frames, and 5,000 updates took
150 s of a 240 s budget on the busy machine). The learner's periodic evaluation (64
fixed episodes, seeds 500,000+, coverage 0.1 / 0.3 / 0.5 / 0.7) gives the learning curve; D* Lite runs on the
same 64 episodes for its level; at the end every run's final policy and D* Lite are also scored on the subset
of those episodes the oracle solves (the certified ones).

    python benchmarks/demos_ablation.py --human results/demos/human-style-v0 --expert results/demos/expert-fw-v0 \\
        --budget 240 --seeds 0,1 --out results/demos/ablation.json

``--preset camera`` runs the same three conditions on the camera agent (`camera_config`: 4 stacked 64 x 64
thermal frames, pointgoal, waypoint, vitals, seen_fire, seen_waypoint; the `camera` network), with datasets
recorded with those sensors (``bash benchmarks/demos_camera_datasets.sh``). Every run gets the same budget of
training wall-clock (Trainer construction with dataset loading, pretraining and RL count; the evaluations do not,
the clock is stopped for them), one run at a time; the learner's own evaluation is replaced by one on certified
episodes (`firenav.bench.certify.certified_eval_specs`: fire seeds from 500,000, below the benchmark's and the
recordings'; training envs draw 62-bit fire seeds at random; the oracle solves every one), before training,
after pretraining, every --eval-every seconds of training and at the end. D* Lite's success on the same episodes
is the threshold. Writes --out (JSON) and a figure (--figure) atomically:

    nice -n 5 env OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 MKL_NUM_THREADS=1 \\
    .venv/bin/python benchmarks/demos_ablation.py --preset camera \\
        --human results/demos/human-style-camera-v0 --expert results/demos/expert-fw-camera-v0 \\
        --budget 420 --eval-every 60 --per-level 6 --seeds 0,1 --pretrain 1000 \\
        --out results/demos/ablation_camera.json --figure results/demos/ablation_camera.png
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SENSORS = ("local_map", "pointgoal", "waypoint")
CHUNK = 10_000


def base_cfg(seed: int, **kw: Any):
    from firenav.agents.dqn.config import fast_config

    base = dict(
        scenario="paper",
        sensors=SENSORS,
        seed=seed,
        total_frames=10**9,
        eval_every=50_000,
        log_every=10_000,
        save_every=10**12,
        demo_expert="",
        demo_frames=0,
    )
    base.update(kw)
    return fast_config(**base)


CONDITIONS = {
    "none": lambda seed, a: base_cfg(seed, pretrain_updates=0, eps_start=1.0, eps_end=0.05, eps_frames=150_000),
    "human": lambda seed, a: base_cfg(seed, demo_datasets=(a.human,), pretrain_updates=a.pretrain),
    "expert": lambda seed, a: base_cfg(seed, demo_datasets=(a.expert,), pretrain_updates=a.pretrain),
}


def reference(cfg, agent_name: str) -> dict[str, Any]:
    """An agent on the learner's evaluation episodes, each labelled by the oracle (solvable or not)."""
    from firenav.agents.base import EpisodeContext, make_agent
    from firenav.bench.harness import EpisodeRunner, Protocol, agent_env_kwargs, resolve
    from firenav.env.fire_env import FireEnv
    from firenav.training.dqn import eval_plan

    seeds, covs = eval_plan(cfg)
    protocol, building = resolve(Protocol(scenario="paper", max_steps=int(cfg.max_steps)))
    agent = make_agent(agent_name)
    kw = agent_env_kwargs(agent, protocol, building)
    kw["sensors"] = tuple(dict.fromkeys(kw["sensors"] + tuple(cfg.sensors)))
    env = FireEnv(**kw)
    runner = EpisodeRunner(protocol, building)
    out = []
    for s, c in zip(seeds, covs, strict=True):
        obs, info = env.reset(seed=int(s), options={"coverage": float(c)})
        sp = env.spec_episode
        ctx = EpisodeContext(
            building=env.building,
            spec=sp,
            scenario=env.core.scenario.with_coverage(sp.coverage),
            max_steps=int(env.config.max_steps),
            core=env.core,
            env_index=0,
            camera_fov_deg=float(env.config.camera_fov_deg),
        )
        agent.reset(ctx, obs, info)
        while True:
            obs, _, term, trunc, info = env.step(int(agent.act(obs, info)))
            if term or trunc:
                break
        out.append(
            {
                "seed": int(s),
                "coverage": float(c),
                "outcome": info["outcome"],
                "solvable": bool(runner.label(sp).solvable),
            }
        )
    succ = np.array([o["outcome"] == "success" for o in out])
    solv = np.array([o["solvable"] for o in out])
    return {
        "agent": agent_name,
        "success": float(succ.mean()),
        "solvable": int(solv.sum()),
        "success_certified": float(succ[solv].mean()) if solv.any() else 0.0,
        "episodes": out,
    }


def train_run(name: str, seed: int, args: argparse.Namespace, dstar: float, certified: list[tuple[int, float]]) -> dict:
    from firenav.training.dqn import Trainer
    from firenav.training.evaluate import evaluate_dqn as evaluate

    cfg = CONDITIONS[name](seed, args)
    out = Path(args.work) / f"{name}_s{seed}"
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    tr = Trainer(cfg, str(out), progress=False)
    tr.save_state = lambda: None  # resumable snapshots (a 100,000-frame replay) are not needed here
    tr.plot = lambda: None
    marks = {0: time.perf_counter() - t0}
    while time.perf_counter() - t0 < args.budget:
        tr.run(stop_at=tr.frames + CHUNK)
        marks[tr.frames] = time.perf_counter() - t0
    wall = time.perf_counter() - t0
    with open(out / "metrics.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["eval_success"] != ""]
    xs = sorted(marks)
    curve = [
        {
            "frames": int(r["frames"]),
            "wall_s": round(float(np.interp(int(r["frames"]), xs, [marks[x] for x in xs])), 1),
            "trainer_wall_s": float(r["wall_s"]),
            "eval_success": float(r["eval_success"]),
        }
        for r in rows
    ]
    reach = next((p for p in curve if p["eval_success"] >= dstar), None)
    final = evaluate(tr.policy, cfg, [s for s, _ in certified], [c for _, c in certified])
    last = evaluate(tr.policy, cfg, *_plan(cfg))
    return {
        "condition": name,
        "seed": seed,
        "wall_s": round(wall, 1),
        "rl_frames": int(tr.frames),
        "pretrain_updates": int(tr.pretrained),
        "updates": int(tr.updates),
        "demo_frames": int((tr.demo_stats or {}).get("frames", 0)),
        "curve": curve,
        "reached_dstar_lite": reach,
        "final_eval_success": float(last["success"]),
        "best_periodic_eval_success": max([p["eval_success"] for p in curve] + [0.0]),
        "final_certified_success": float(final["success"]),
    }


def summarise(res: dict[str, Any], work: str) -> dict[str, Any]:
    """Fill each curve point's trainer wall clock from the run's metrics.csv (runs written before the curve had
    it) and add per-condition means over seeds."""
    for run in res["runs"]:
        path = Path(work) / f"{run['condition']}_s{run['seed']}" / "metrics.csv"
        if path.exists():
            with open(path, newline="") as f:
                walls = {int(r["frames"]): float(r["wall_s"]) for r in csv.DictReader(f) if r["eval_success"] != ""}
            for p in run["curve"]:
                p["trainer_wall_s"] = walls.get(p["frames"], p.get("trainer_wall_s"))
                if p.get("wall_s") != p.get("wall_s"):  # NaN: the chunk marks missed this frame count
                    p.pop("wall_s")
    table = {}
    for name in dict.fromkeys(r["condition"] for r in res["runs"]):
        rs = [r for r in res["runs"] if r["condition"] == name]
        table[name] = {
            k: round(float(np.mean([r[k] for r in rs])), 4)
            for k in (
                "final_eval_success",
                "final_certified_success",
                "best_periodic_eval_success",
                "rl_frames",
                "wall_s",
            )
        }
        at = [next((p["eval_success"] for p in r["curve"] if p["frames"] >= 50_000), None) for r in rs]
        table[name]["eval_success_at_50k_frames"] = (
            round(float(np.mean(at)), 4) if all(a is not None for a in at) else None
        )
        table[name]["seeds"] = len(rs)
        table[name]["reached_dstar_lite"] = sum(r["reached_dstar_lite"] is not None for r in rs)
    res["summary"] = table
    return res


def _plan(cfg):
    from firenav.training.dqn import eval_plan

    return eval_plan(cfg)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--human", default="")
    ap.add_argument("--expert", default="")
    ap.add_argument("--budget", type=float, default=240.0, help="wall-clock seconds per run")
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--pretrain", type=int, default=1000, help="pretraining updates of the demo conditions")
    ap.add_argument("--conditions", default="none,human,expert")
    ap.add_argument("--work", default="runs/demos_ablation")
    ap.add_argument("--out", default="")
    ap.add_argument("--summarise", default="", help="only post-process this result JSON (with --work)")
    ap.add_argument("--preset", default="fast", choices=("fast", "camera"), help="fast: the first ablation's mode")
    ap.add_argument("--eval-every", type=float, default=60.0, help="camera: training seconds between evaluations")
    ap.add_argument("--per-level", type=int, default=6, help="camera: certified evaluation episodes per level")
    ap.add_argument("--figure", default="", help="camera: the figure (PNG) to write")
    args = ap.parse_args()
    if args.preset == "camera":
        from demos_ablation_camera import camera_main  # benchmarks/demos_ablation_camera.py

        camera_main(args)
        return
    if args.summarise:
        with open(args.summarise, encoding="utf-8") as f:
            res0 = json.load(f)
        _write(args.summarise, summarise(res0, args.work))
        print(json.dumps(res0["summary"], indent=2))
        return
    from firenav.demos.dataset import summary

    cfg0 = base_cfg(0, pretrain_updates=0)
    t0 = time.perf_counter()
    dstar = reference(cfg0, "dstar-lite")
    fw = reference(cfg0, "fire-waypoint")
    ref_s = round(time.perf_counter() - t0, 1)
    certified = [(e["seed"], e["coverage"]) for e in dstar["episodes"] if e["solvable"]]
    res: dict[str, Any] = {
        "benchmark": "demos_ablation",
        "budget_s": args.budget,
        "pretrain_updates": args.pretrain,
        "command": " ".join(sys.argv),
        "sensors": list(SENSORS),
        "scenario": "paper",
        "datasets": {"human": summary(args.human), "expert": summary(args.expert)},
        "reference": {
            "dstar-lite": {k: v for k, v in dstar.items() if k != "episodes"},
            "fire-waypoint": {k: v for k, v in fw.items() if k != "episodes"},
            "wall_s": ref_s,
        },
        "runs": [],
        "note": "one run at a time on the shared 2-core machine (other engineers' jobs ran too): wall-clock "
        "figures are indicative",
    }
    for seed in [int(s) for s in args.seeds.split(",")]:
        for name in args.conditions.split(","):
            run = train_run(name, seed, args, dstar["success"], certified)
            res["runs"].append(run)
            print(json.dumps({k: v for k, v in run.items() if k != "curve"}), file=sys.stderr, flush=True)
            if args.out:
                _write(args.out, res)
    summarise(res, args.work)
    print(json.dumps(res, indent=2))
    if args.out:
        _write(args.out, res)


def _write(path: str, obj: Any) -> None:
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(obj, f, indent=2)
    os.replace(tmp, path)


if __name__ == "__main__":
    main()
