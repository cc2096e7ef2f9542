"""The benchmark harness: the paper's protocol, episode specs, running agents, resumable episodes.jsonl.

Protocol (defaults reproduce the paper's experiment): the paper building; fire coverage 0.1, 0.2, ..., 0.8;
100 episodes per coverage level, one per target; every agent meets exactly the same episodes (same start,
target, heading and fire seed through the env's reset options), so their fires are identical.

Episode i (the same start / target / heading at every coverage level):
- target: the i-th of a fixed ordering of every target reachable from a start, round-robin over floors and,
  within a floor, in bit-reversed (van der Corput) order of the sorted candidates, so any first N are spread
  over all floors and over each floor (and the first len(targets) are distinct); independent of N;
- start and heading: drawn from `np.random.default_rng([seed, i, 0x5EC])` among the building's start cells
  that reach the target (the fixed start set);
- fire seed: `HARNESS_SEED_BASE + seed * SEED_STRIDE + round(1000 * coverage) * COVERAGE_STRIDE + i`, i.e. at
  least 1_000_000. Training and evaluation code elsewhere must keep its fire seeds below 1_000_000 so the
  benchmark's fires are never trained on.

Each worker process builds its own env(s) from `make_agent(name)`'s `required_sensors()` and `env_kwargs()`
only (so learned agents plug in through the registry) and labels every episode once with the oracle
(solvable, optimal length); records go to `DIR/episodes.jsonl` as they finish, one JSON object per line.
"""

from __future__ import annotations

import itertools
import json
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from firenav.bench.protocol import (  # noqa: F401  (re-exported: the harness is where users and tests look)
    BACKENDS,
    CERTIFIED_FILE,
    COVERAGE_STRIDE,
    DEFAULT_COVERAGES,
    DEFAULT_EPISODES,
    DEFAULT_MAX_STEPS,
    EPISODES_FILE,
    FIRE_FIELDS,
    FORMAT_VERSION,
    HARNESS_SEED_BASE,
    MAX_EPISODES,
    PROTOCOL_ENV_KEYS,
    PROTOCOL_KINDS,
    RUN_FILE,
    SEED_STRIDE,
    BenchError,
    Protocol,
    episode_placements,
    fire_fingerprint,
    fire_seed,
    load_building,
    placement_for_target,
    plan_fingerprint,
    raw_episode_specs,
    resolve,
    target_order,
    worker_pool,
)
from firenav.bench.records import (  # noqa: F401  (re-exported)
    _complete,
    _summarize_run,
    _write_json_atomic,
    prepare_out_dir,
    read_episodes,
    record_key,
    report_only,
    reused_records,
)
from firenav.bench.report import write_reports
from firenav.bench.runner import (  # noqa: F401  (re-exported)
    EpisodeRunner,
    SlotInfo,
    Task,
    _init_worker,
    _worker_task,
    agent_env_kwargs,
    reset_to_spec,
)
from firenav.fire.scenario import EpisodeSpec
from firenav.world.building import Building


def episode_specs(building: Building, protocol: Protocol, certified: Any = None) -> list[list[EpisodeSpec]]:
    """specs[coverage index][episode] of a protocol: the raw specs, or the certified ones (every one solvable
    by the oracle; from `certified`, a `CertifiedSet`, else shipped, cached or computed)."""
    return [[spec for _, spec, _ in lvl] for lvl in protocol_episodes(building, protocol, certified)]


def slot_spec(building: Building, protocol: Protocol, coverage_index: int, slot: int) -> EpisodeSpec:
    """The spec of one slot of a resolved protocol (certified slots are certified alone, in seconds);
    BenchError if a certified slot stays empty."""
    if protocol.kind == "raw":
        place = placement_for_target(
            building,
            tuple(int(x) for x in target_order(building)[slot % len(target_order(building))]),
            np.random.default_rng([int(protocol.seed), slot, 0x5EC]),
        )
        c = float(protocol.coverages[coverage_index])
        return EpisodeSpec(
            start=place[0], target=place[1], heading=place[2], seed=fire_seed(protocol.seed, c, slot), coverage=c
        )
    from firenav.bench.certify import SlotCertifier

    res = SlotCertifier(protocol, building).certify_slot(coverage_index, slot)
    if res.episode is None:
        raise BenchError(
            f"slot {slot} at coverage {protocol.coverages[coverage_index]:g}: no target of its "
            f"sequence has a solvable fire within {protocol.max_draws} draws"
        )
    return res.episode.spec


def protocol_episodes(
    building: Building, protocol: Protocol, certified: Any = None
) -> list[list[tuple[int, EpisodeSpec, SlotInfo | None]]]:
    """Per coverage level: (slot, spec, certification info or None) in slot order."""
    if protocol.kind == "raw":
        return [[(i, spec, None) for i, spec in enumerate(lvl)] for lvl in raw_episode_specs(building, protocol)]
    from firenav.bench.certify import check_matches, load_or_certify

    if certified is None:
        if not protocol.plan_sha256:
            protocol, building = resolve(protocol)
        certified = load_or_certify(protocol, building)
    else:
        check_matches(certified, protocol, "the certified episode list")
    return [
        [(e.slot, e.spec, SlotInfo(e.optimal_length, e.draws, e.replaced)) for e in lvl] for lvl in certified.levels
    ]


# --- the sweep --------------------------------------------------------------------------------------------


def validate_agents(names: Iterable[str], protocol: Protocol, building: Building) -> list[str]:
    """Build every agent once (unknown names raise) and check its env arguments."""
    from firenav.agents.base import make_agent

    out = []
    for name in names:
        name = name.strip()
        if not name:
            continue
        try:
            agent = make_agent(name)
        except ValueError as exc:
            raise BenchError(str(exc)) from None
        kw = agent_env_kwargs(agent, protocol, building)
        from firenav.env.config import EnvConfig

        try:
            EnvConfig.from_kwargs(**kw)  # sensor names and env arguments checked now, not in a worker
        except (TypeError, ValueError) as exc:
            raise BenchError(f"agent {name!r}: its env settings are invalid: {exc}") from None
        if name in out:
            raise BenchError(f"agents lists {name!r} twice")
        out.append(name)
    if not out:
        raise BenchError("agents: give at least one agent name")
    return out


def certified_for_run(
    out: Path,
    protocol: Protocol,
    building: Building,
    protocol_file: str | os.PathLike[str] | None = None,
    workers: int = 1,
    progress: bool = False,
    backend: str = "local",
    address: str | None = None,
) -> tuple[Any, float]:
    """The certified list of a run folder: its certified.json, else `protocol_file`, else shipped / cached /
    computed; written into the folder. Returns (CertifiedSet, seconds spent certifying now, 0 if reused)."""
    from firenav.bench.certify import CertifiedSet, CertifyError, check_matches, load_or_certify

    path = out / CERTIFIED_FILE
    t0 = time.perf_counter()
    computed = False
    try:
        if path.exists():
            cs = CertifiedSet.load(path)
            check_matches(cs, protocol, str(path))
        elif protocol_file is not None:
            cs = CertifiedSet.load(protocol_file)
            check_matches(cs, protocol, str(protocol_file))
        else:
            from firenav.bench.certify import find_stored

            hit = find_stored(protocol)
            cs = (
                hit[0]
                if hit is not None
                else load_or_certify(
                    protocol, building, workers=workers, progress=progress, backend=backend, address=address
                )
            )
            computed = hit is None
    except CertifyError as exc:
        raise BenchError(str(exc)) from None
    if not path.exists():
        cs.save(path)
    return cs, (time.perf_counter() - t0 if computed else 0.0)


def protocol_from_file(path: str | os.PathLike[str]) -> Protocol:
    """The protocol a certified episode list (a run's certified.json or a shipped list) was made for."""
    from firenav.bench.certify import CertifiedSet, CertifyError

    try:
        cs = CertifiedSet.load(path)
        return Protocol.from_json(cs.protocol)
    except (CertifyError, TypeError) as exc:
        raise BenchError(str(exc)) from None


def run_bench(
    protocol: Protocol,
    agents: list[str],
    out: str | os.PathLike[str],
    workers: int = 1,
    resume: bool = False,
    progress: bool = True,
    start_method: str = "spawn",
    stop_after: int | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    protocol_file: str | os.PathLike[str] | None = None,
    backend: str = "local",
    address: str | None = None,
    reuse: str | os.PathLike[str] | None = None,
    batch: int = 0,
) -> dict[str, Any]:
    """Run (or resume) a sweep into `out`; returns the summary (also written as summary.json/.md/.png).

    batch: run the learned agents that can act in batches (`Agent.batch_actor`, e.g. the DQN checkpoints) on
    this many episodes at once, in this process: one vector env, one batched network forward per step. Their
    records are those of the per-episode run (timing fields aside); 0 runs every agent episode by episode.

    reuse: another run's folder (or its episodes.jsonl[.gz]) whose records of these agents on the same
    episodes (same scenario, fire settings, start, target, heading and fire seed) are taken instead of being
    run again: an unchanged planner need not be re-run beside a new agent.
    protocol_file: a certified episode list to use (it must have been certified for this protocol).
    backend: 'local' (this machine's processes) or 'ray' (Ray tasks at `address`; `firenav.bench.ray_backend`).
    stop_after: stop after writing that many new records (simulates an interruption; for tests).
    """
    if not isinstance(workers, int) or workers < 1:
        raise BenchError(f"workers must be an int >= 1, got {workers!r}")
    if not isinstance(batch, int) or batch < 0:
        raise BenchError(f"batch must be an int >= 0 (0: no batching), got {batch!r}")
    if backend not in BACKENDS:
        raise BenchError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if start_method not in mp.get_all_start_methods():
        raise BenchError(f"start_method must be one of {mp.get_all_start_methods()}, got {start_method!r}")
    protocol, building = resolve(protocol)
    agents = validate_agents(agents, protocol, building)
    out = Path(out)
    all_agents, done = prepare_out_dir(out, protocol, agents, resume)
    t_start = time.perf_counter()
    certified, cert_s = (None, 0.0)
    if protocol.kind == "certified":
        certified, cert_s = certified_for_run(
            out, protocol, building, protocol_file, workers, progress, backend, address
        )
    elif protocol_file is not None:
        raise BenchError("--protocol-file holds certified episodes; it cannot be used with the raw protocol")
    levels = protocol_episodes(building, protocol, certified)
    if reuse is not None:
        taken = reused_records(reuse, protocol, agents, levels, {record_key(r) for r in done})
        if taken:
            with open(out / EPISODES_FILE, "a", encoding="utf-8") as fh:
                fh.writelines(json.dumps(r) + "\n" for r in taken)
                fh.flush()
                os.fsync(fh.fileno())
            done = done + taken
    done_keys = {record_key(r) for r in done}
    runner0 = None
    batched: list[str] = []
    if batch:
        runner0 = EpisodeRunner(protocol, building)
        batched = [a for a in agents if _can_batch(runner0.agent(a))]
    tasks: list[Task] = []
    jobs: list[tuple[str, list[tuple[int, EpisodeSpec, SlotInfo | None]]]] = []  # batched: (agent, episodes)
    max_slots = max((len(lvl) for lvl in levels), default=0)
    for k in range(max_slots):  # slot-major, so a partial run covers every level
        for ci, c in enumerate(protocol.coverages):
            if k >= len(levels[ci]):
                continue
            slot, spec, info = levels[ci][k]
            todo = tuple(a for a in agents if (a, round(float(c), 6), slot) not in done_keys and a not in batched)
            if todo:
                tasks.append((ci, slot, spec, todo, info))
    for a in batched:
        eps = [(slot, spec, info) for lvl in levels for slot, spec, info in lvl]
        eps = [e for e in eps if (a, round(float(e[1].coverage), 6), e[0]) not in done_keys]
        jobs += [(a, eps[i : i + batch]) for i in range(0, len(eps), batch)]
    total = sum(len(t[3]) for t in tasks) + sum(len(e) for _, e in jobs)
    written = 0
    t_episodes = time.perf_counter()
    # The first slot runs here, before any worker starts: on a first run numba compiles every kernel the agents
    # use, once, under a progress line of its own, and the workers then load them from the disk cache instead
    # of each compiling them again in silence (a bench bar sat at 0/210 for 4 minutes).
    first: list[list[dict[str, Any]]] = []
    if tasks and backend == "local":
        runner0 = runner0 or EpisodeRunner(protocol, building)
        first.append(_first_task(runner0, tasks[0], progress))
        tasks = tasks[1:]
    bar = None
    if progress and total:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=sum(len(r) for r in first), unit="ep", desc="bench", smoothing=0.05)
    ep_path = out / EPISODES_FILE
    fh = open(ep_path, "a", encoding="utf-8")
    pool = None
    try:
        if backend == "ray" and tasks:
            from firenav.bench.ray_backend import ray_pool

            pool = ray_pool(
                workers,
                _init_worker,
                (protocol.to_json(), building),
                address,
                what="one episode slot (its agents on one coverage level)",
            )
            results = pool.imap_unordered(_worker_task, tasks, chunksize=1)
        elif workers == 1 or len(tasks) <= 1:
            runner = runner0 or EpisodeRunner(protocol, building)
            results: Iterable[list[dict[str, Any]]] = (runner.run_task(t) for t in tasks)
        else:
            pool = worker_pool(min(workers, len(tasks)), _init_worker, (protocol.to_json(), building), start_method)
            results = pool.imap_unordered(_worker_task, tasks, chunksize=1)
        if jobs:  # the batched agents run here, while the workers (if any) run the others
            runner0 = runner0 or EpisodeRunner(protocol, building)
            results = itertools.chain((runner0.run_batch(a, eps) for a, eps in jobs), results)
        for n_res, recs in enumerate(itertools.chain(first, results)):
            for r in recs:
                fh.write(json.dumps(r) + "\n")
                written += 1
                if on_record is not None:
                    on_record(r)
            fh.flush()
            os.fsync(fh.fileno())
            if bar is not None and n_res >= len(first):  # the first slot's records are already counted
                bar.update(len(recs))
            if stop_after is not None and written >= stop_after:
                break
    finally:
        fh.close()
        if bar is not None:
            bar.close()
        if pool is not None:
            pool.terminate()
            pool.join()
    summary = _summarize_run(out, protocol, all_agents, certified)
    summary["timing"] = {
        "certification_s": cert_s,
        "episodes_s": time.perf_counter() - t_episodes,
        "episodes_written": written,
    }
    write_reports(out, summary)
    summary["_wall_s"] = time.perf_counter() - t_start
    summary["_written"] = written
    return summary


def _can_batch(agent: Any) -> bool:
    """Whether an agent acts in batches (it overrides `Agent.batch_actor`)."""
    from firenav.agents.base import Agent

    return type(agent).batch_actor is not Agent.batch_actor


def _first_task(runner: EpisodeRunner, task: Task, progress: bool) -> list[dict[str, Any]]:
    """Run one task in this process under the compile stage (shown only while numba compiles)."""
    import sys

    from firenav._jit import CompileStage

    agents = task[3]
    with CompileStage(
        total=len(agents), unit="agent", echo=lambda m: print(m, file=sys.stderr), enabled=progress
    ) as stage:

        def on_agent(i: int, name: str) -> None:
            if i > 0:
                stage.advance()
            stage.set_label(f"first episode of {name}")

        recs = runner.run_task(task, on_agent=on_agent)
        stage.advance()
    return recs


def run_benchmark(
    out: str | os.PathLike[str],
    agents: Iterable[str] | str = (
        "random-walk",
        "bfs",
        "dfs",
        "dijkstra",
        "astar",
        "astar-replan",
        "dstar-lite",
        "risk-astar",
        "oracle",
    ),
    scenario: str = "paper",
    coverages: Iterable[float] | str = DEFAULT_COVERAGES,
    episodes: int = DEFAULT_EPISODES,
    seed: int = 0,
    max_steps: int = DEFAULT_MAX_STEPS,
    workers: int = 1,
    resume: bool = False,
    progress: bool = True,
    flareups: int | None = None,
    protocol: str = "certified",
    max_draws: int = 64,
) -> dict[str, Any]:
    """Keyword-friendly `run_bench`: agents and coverages may be comma-separated strings."""
    if isinstance(agents, str):
        agents = [a.strip() for a in agents.split(",") if a.strip()]
    if isinstance(coverages, str):
        try:
            coverages = [float(c) for c in coverages.split(",") if c.strip()]
        except ValueError:
            raise BenchError(f"coverage must be comma-separated numbers in [0, 1], got {coverages!r}") from None
    proto = Protocol(
        scenario=scenario,
        coverages=tuple(float(c) for c in coverages),
        episodes=int(episodes),
        seed=int(seed),
        max_steps=int(max_steps),
        flareups=flareups,
        kind=protocol,
        max_draws=int(max_draws),
    )
    return run_bench(proto, list(agents), out, workers=workers, resume=resume, progress=progress)
