"""The same benchmark in-process, on the local pool and on Ray with 1 and 2 workers; Ray's per-task overhead; a
paper calculation of the full default certified sweep on a 16-node cluster. Prints JSON (and writes --out).

    python benchmarks/ray_scaling.py --tasks 24 --out results/ray/scaling.json

The benchmark is the default protocol (paper building, certified, shipped episode list, the nine default
agents), cut to its first `--tasks` episode slots in the harness's slot-major order (every coverage level
early), via run_bench's stop_after. Each configuration runs into a fresh folder; all must write the same
records (timings aside), which is checked. Timings on a shared machine are noisy: compare the ratios of one
run, and repeat with --repeats (round-robin, so a burst of load from elsewhere hits every configuration).

Per-task overhead: trivial tasks through the same RayPool path the harness uses (code check, initializer
check, result handed back), one CPU, so the time per task is the backend's cost and nothing else.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

DEFAULT_AGENTS = [
    "random-walk",
    "bfs",
    "dfs",
    "dijkstra",
    "astar",
    "astar-replan",
    "dstar-lite",
    "risk-astar",
    "oracle",
]
TIMING = ("agent_ms", "wall_ms", "decision_ms")


def _noop_init() -> None:
    pass


def _noop(x: int) -> int:
    return x


def comparable(path: Path) -> list[str]:
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        r = json.loads(line)
        for k in TIMING:
            r.pop(k)
        out.append(json.dumps(r, sort_keys=True))
    return sorted(out)


def task_seconds(path: Path) -> list[float]:
    """Per task (coverage level, slot): the summed wall time of its episodes, in seconds."""
    per: dict[tuple, float] = defaultdict(float)
    for line in path.read_text(encoding="utf-8").splitlines():
        r = json.loads(line)
        per[(r["coverage"], r["episode"])] += r["wall_ms"] / 1e3
    return list(per.values())


def overhead_per_task(n: int) -> dict:
    """Seconds per trivial task through RayPool on a private 1-CPU instance (instance already started)."""
    from firenav.bench import ray_backend as RB

    pool = RB.RayPool(1, _noop_init, (), address="local", quiet=True)
    list(pool.imap_unordered(_noop, range(20)))  # warm: the worker process exists and has imported firenav
    t0 = time.perf_counter()
    got = sorted(pool.imap_unordered(_noop, range(n)))
    dt = time.perf_counter() - t0
    assert got == list(range(n))
    pool.terminate()
    return {"tasks": n, "seconds": dt, "ms_per_task": 1e3 * dt / n}


def makespan(durations: list[float], workers: int, overhead_s: float, startup_s: float) -> float:
    """Tasks handed out in order to whichever worker frees first (what Ray's queue does), plus start-up."""
    import heapq

    free = [startup_s] * workers
    heapq.heapify(free)
    end = 0.0
    for d in durations:
        t = heapq.heappop(free) + d + overhead_s
        end = max(end, t)
        heapq.heappush(free, t)
    return end


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", type=int, default=24, help="episode slots of the default protocol to run")
    ap.add_argument("--repeats", type=int, default=1, help="round-robin repeats of every configuration")
    ap.add_argument("--overhead-tasks", type=int, default=400)
    ap.add_argument("--certify-slots", type=int, default=2, help="slots per level certified to time certification")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    import os

    from firenav.bench import harness as H
    from firenav.bench import ray_backend as RB

    load_before = os.getloadavg()
    # the default protocol's certified list as committed (results/certified_sweep), so no run certifies
    plist = Path(__file__).resolve().parents[1] / "results" / "certified_sweep" / "certified.json"
    proto = H.protocol_from_file(plist)
    assert proto == H.resolve(H.Protocol())[0], "results/certified_sweep/certified.json is not the default protocol"
    agents = DEFAULT_AGENTS
    configs = [("in-process", "local", 1), ("local pool", "local", 2), ("ray", "ray", 1), ("ray", "ray", 2)]
    runs: list[dict] = []
    reference: dict[tuple, str] = {}
    identical = True
    tmp = Path(tempfile.mkdtemp(prefix="ray-scaling-"))
    startup: dict[int, list[float]] = defaultdict(list)
    cold_start: dict[int, list[float]] = defaultdict(list)
    # warm-up: this process loads every agent's compiled kernels once, outside the timed runs
    H.run_bench(proto, agents, tmp / "warm-up", progress=False, stop_after=len(agents), protocol_file=plist)
    for rep in range(args.repeats):
        for name, backend, workers in configs:
            out = tmp / f"{name.replace(' ', '-')}-{workers}-{rep}"
            t_conn = 0.0
            if backend == "ray":  # start the private instance outside the timed sweep, and time that
                RB.shutdown()
                t0 = time.perf_counter()
                RB.connect("local", workers, quiet=True)
                t_conn = time.perf_counter() - t0
                startup[workers].append(t_conn)
                # warm workers (firenav imported, kernels loaded), as the in-process run is after its warm-up;
                # the time this takes is the workers' cold start, reported beside
                t0 = time.perf_counter()
                H.run_bench(
                    proto,
                    agents,
                    tmp / f"warm-{workers}-{rep}",
                    workers=workers,
                    backend="ray",
                    address="local",
                    progress=False,
                    stop_after=4 * workers * len(agents),
                    protocol_file=plist,
                )
                cold_start[workers].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            c0 = time.process_time()
            s = H.run_bench(
                proto,
                agents,
                out,
                workers=workers,
                backend=backend,
                address="local",
                progress=False,
                stop_after=args.tasks * len(agents),
                protocol_file=plist,
            )
            wall = time.perf_counter() - t0
            recs = comparable(out / H.EPISODES_FILE)
            # unordered backends finish other slots first: every record must equal any other run's of its key
            for line in recs:
                r = json.loads(line)
                key = (r["agent"], r["coverage"], r["episode"])
                if reference.setdefault(key, line) != line:
                    identical = False
            tasks = task_seconds(out / H.EPISODES_FILE)
            runs.append(
                {
                    "config": name,
                    "backend": backend,
                    "workers": workers,
                    "repeat": rep,
                    "episodes": len(recs),
                    "tasks": len(tasks),
                    "episodes_s": s["timing"]["episodes_s"],
                    "wall_s": wall,
                    "ray_start_s": t_conn,
                    "episode_wall_ms_mean": 1e3 * sum(tasks) / len(recs),
                    "driver_cpu_s": time.process_time() - c0,
                    "episodes_per_s": len(recs) / s["timing"]["episodes_s"],
                }
            )
            print(json.dumps(runs[-1]), file=sys.stderr, flush=True)
            if backend == "ray":
                RB.shutdown()
    # the records of every configuration are the same episodes (checked on the common subset above); the
    # in-process run's per-task times are the cleanest cost estimate (no other worker on the second core)
    RB.shutdown()
    RB.connect("local", 1, quiet=True)
    over = overhead_per_task(args.overhead_tasks)
    RB.shutdown()

    by_cfg: dict[str, list[dict]] = defaultdict(list)
    for r in runs:
        by_cfg[f"{r['config']} x{r['workers']}"].append(r)
    med = {
        k: {
            "episodes_per_s": statistics.median(r["episodes_per_s"] for r in v),
            "episode_wall_ms_mean": statistics.median(r["episode_wall_ms_mean"] for r in v),
        }
        for k, v in by_cfg.items()
    }
    base = med["in-process x1"]["episodes_per_s"]
    ratios = {k: v["episodes_per_s"] / base for k, v in med.items()}

    # --- the full default certified sweep on 16 nodes -------------------------------------------------------
    # cost of an episode on a core of its own: CPU seconds of the in-process run (the driver runs every episode
    # itself), which other engineers' load on the shared cores inflates far less than wall time
    in_proc = [r for r in runs if r["config"] == "in-process"]
    ep_ms = statistics.median(1e3 * r["driver_cpu_s"] / r["episodes"] for r in in_proc)
    ep_wall_ms = statistics.median(r["episode_wall_ms_mean"] for r in in_proc)
    from firenav.bench.certify import CertifiedSet, certify

    full = CertifiedSet.load(plist)
    # certification's own cost (a sweep of a new protocol pays it first): CPU seconds per slot, in-process
    _, building = H.resolve(proto)
    c0 = time.process_time()
    part = certify(proto, building, slots=range(args.certify_slots))
    cert_slot_cpu_s = (time.process_time() - c0) / (args.certify_slots * len(proto.coverages))
    cert_draws = sum(len(x) for x in part.draw_coverages) / (args.certify_slots * len(proto.coverages))
    n_tasks = sum(len(lvl) for lvl in full.levels)
    n_eps = n_tasks * len(agents)
    # task durations measured in-process (slot-major, every level), cycled over the full sweep's tasks
    measured = task_seconds(tmp / "in-process-1-0" / H.EPISODES_FILE)
    scale = ep_ms / ep_wall_ms  # task durations in CPU seconds: wall times rescaled by the run's CPU share
    measured = [d * scale for d in measured]
    mean_task = statistics.mean(measured)
    durations = [measured[i % len(measured)] for i in range(n_tasks)]
    cold = statistics.median(startup[2]) if startup[2] else 0.0
    calc = []
    for cores in (2, 16):
        w = 16 * cores
        ideal = n_eps * ep_ms / 1e3 / w + n_tasks * over["ms_per_task"] / 1e3 / w
        calc.append(
            {
                "nodes": 16,
                "cores_per_node": cores,
                "workers": w,
                "ideal_s": ideal,
                "list_scheduled_s": makespan(durations, w, over["ms_per_task"] / 1e3, 0.0),
                "plus_ray_start_s": makespan(durations, w, over["ms_per_task"] / 1e3, cold),
            }
        )
    one_core_s = n_eps * ep_ms / 1e3
    cert_one_core_s = n_tasks * cert_slot_cpu_s
    for row in calc:
        row["certification_ideal_s"] = cert_one_core_s / row["workers"]
    result = {
        "command": "python benchmarks/ray_scaling.py " + " ".join(sys.argv[1:]),
        "notes": "in-process and Ray runs are timed with warm workers (kernels loaded; Ray's warm-up of 4 tasks per "
        "worker is reported as ray_worker_warm_up_s); the local pool starts its processes inside the run",
        "machine": "2 cores shared with other engineers (load average well above 2 during the run): noisy",
        "protocol": "default (paper, certified, shipped list, 8 levels x 100 slots), first --tasks slots",
        "load_average_1_5_15_min": {"before": load_before, "after": os.getloadavg()},
        "agents": agents,
        "runs": runs,
        "median": med,
        "episodes_per_s_ratio_vs_in_process": ratios,
        "identical_records": identical,
        "ray_start_s": {str(k): v for k, v in startup.items()},
        "ray_worker_warm_up_s": {str(k): v for k, v in cold_start.items()},
        "overhead": over,
        "full_sweep": {
            "tasks": n_tasks,
            "episodes": n_eps,
            "episode_cpu_ms": ep_ms,
            "episode_wall_ms": ep_wall_ms,
            "mean_task_cpu_s": mean_task,
            "ray_start_s_used": cold,
            "one_core_s": one_core_s,
            "sixteen_nodes": calc,
            "certification": {
                "slot_cpu_s": cert_slot_cpu_s,
                "draws_per_slot": cert_draws,
                "slots_timed": args.certify_slots * len(proto.coverages),
                "one_core_s": cert_one_core_s,
            },
            "overhead_share": over["ms_per_task"] / 1e3 / mean_task,
        },
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
