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
from dataclasses import dataclass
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
from firenav.bench.report import write_reports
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


@dataclass(frozen=True)
class SlotInfo:
    """What the protocol knows of an episode before any agent runs it (certified episodes only)."""

    optimal_length: int
    draws: int
    replaced: int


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


# --- running episodes -------------------------------------------------------------------------------------


def agent_env_kwargs(agent: Any, protocol: Protocol, building: Building) -> dict[str, Any]:
    """The env arguments for an agent: the protocol's, its sensors and its own extras (checked)."""
    extra = dict(agent.env_kwargs() or {})
    bad = sorted(set(extra) & PROTOCOL_ENV_KEYS)
    if bad:
        raise BenchError(f"agent {agent.name!r}: env_kwargs() may not change protocol argument(s) {', '.join(bad)}")
    sensors = tuple(agent.required_sensors() or ()) or ("pose",)
    kw = {"plan": building, "sensors": sensors, **protocol.env_kwargs()}
    kw.update(extra)
    return kw


def reset_to_spec(env: Any, spec: EpisodeSpec) -> tuple[dict[str, Any], dict[str, Any]]:
    """Reset a single env to exactly this episode (start, target, heading, fire seed, coverage)."""
    options = {
        "start": spec.start,
        "target": spec.target,
        "heading": spec.heading,
        "fire_seed": spec.seed,
        "coverage": spec.coverage,
    }
    return env.reset(seed=int(spec.seed), options=options)


class EpisodeRunner:
    """Owns the agents and envs of one process and runs episodes (each worker builds its own)."""

    def __init__(self, protocol: Protocol, building: Building) -> None:
        from firenav.bench.protocol import make_env  # FireEnv, or WildfireEnv for a terrain scenario

        self.protocol = protocol
        self.building = building
        self._envs: dict[str, Any] = {}
        self._agents: dict[str, Any] = {}
        self._label_env = make_env(protocol, plan=building, sensors=("pose",), **protocol.env_kwargs())

    def agent(self, name: str) -> Any:
        from firenav.agents.base import make_agent

        if name not in self._agents:
            self._agents[name] = make_agent(name)
        return self._agents[name]

    def env_for(self, agent: Any) -> Any:
        from firenav.bench.protocol import make_env

        kw = agent_env_kwargs(agent, self.protocol, self.building)
        key = json.dumps({k: v for k, v in kw.items() if k != "plan"}, sort_keys=True, default=repr)
        if key not in self._envs:
            self._envs[key] = make_env(self.protocol, **kw)
        return self._envs[key]

    def label(self, spec: EpisodeSpec) -> Any:
        """The oracle's verdict on an episode (solvable, optimal length), shared by all agents."""
        from firenav.planners.oracle import solve_episode

        core = self._label_env.core
        return solve_episode(
            self.building,
            spec,
            core.scenario.with_coverage(spec.coverage),
            self.protocol.max_steps,
            core.step_seconds / 60.0,
        )

    def run(
        self,
        agent_name: str,
        spec: EpisodeSpec,
        episode: int,
        label: Any = None,
        env: Any = None,
        on_frame: Callable[[Any], None] | None = None,
    ) -> dict[str, Any]:
        """Run one episode; returns its record. `env` overrides the agent's env (e.g. one that renders);
        `on_frame(env.render())` is called after the reset and after every step when given."""
        from firenav.agents.base import EpisodeContext
        from firenav.env import kernels as AK

        t_wall = time.perf_counter()
        label = self.label(spec) if label is None else label
        agent = self.agent(agent_name)
        env = self.env_for(agent) if env is None else env
        obs, info = reset_to_spec(env, spec)
        if on_frame is not None:
            on_frame(env.render())
        core = env.core
        ctx = EpisodeContext.from_env(env)
        t0 = time.perf_counter()
        agent.reset(ctx, obs, info)
        think = time.perf_counter() - t0
        min_fd = float(info["fire_distance"])
        decisions: list[float] = []  # per-decision cost, ms (the p99 of a sweep: benchmarks/decision_cost.py)
        while True:
            t0 = time.perf_counter()
            a = agent.act(obs, info)
            dt = time.perf_counter() - t0
            think += dt
            decisions.append(round(1e3 * dt, 4))
            obs, _, term, trunc, info = env.step(a)
            if on_frame is not None:
                on_frame(env.render())
            min_fd = min(min_fd, float(info["fire_distance"]))
            if term or trunc:
                break
        success = info["outcome"] == "success"
        return {
            "agent": agent_name,
            "tier": str(agent.knowledge),
            "coverage": float(spec.coverage),
            "episode": int(episode),
            "seed": int(spec.seed),
            "start": list(spec.start),
            "target": list(spec.target),
            "heading": int(spec.heading),
            "outcome": info["outcome"],
            "success": bool(success),
            "steps": int(info["steps"]),
            "path_length": int(info["moves"]),
            "bumps": int(info["bumps"]),
            "optimal_length": None if label.length is None else int(label.length),
            "solvable": bool(label.solvable),
            "fire_contacts": int(core.stats[0, AK.S_CONTACTS]),
            "min_fire_distance_m": min_fd,
            "heat_dose": float(info["heat_dose"]),
            "final_distance_to_target": int(info["distance_to_target"]),
            "agent_ms": 1e3 * think,
            "decision_ms": decisions,
            "wall_ms": 1e3 * (time.perf_counter() - t_wall),
        }

    def run_task(self, task: Task, on_agent: Callable[[int, str], None] | None = None) -> list[dict[str, Any]]:
        """All requested agents on one episode (the oracle label is computed once, or taken from certification).
        on_agent(i, name) is called before each agent runs (the compile stage's progress)."""
        _, episode, spec, agents, info = task
        if on_agent is not None:
            on_agent(-1, "oracle label" if info is None else agents[0])
        if info is None:
            label = self.label(spec)
        else:  # certified: the oracle solved it when the protocol was certified
            from firenav.planners.oracle import OracleResult

            label = OracleResult(True, int(info.optimal_length), None, None, None)
        recs = []
        for i, a in enumerate(agents):
            if on_agent is not None:
                on_agent(i, a)
            recs.append(self.run(a, spec, episode, label))
        for r in recs:
            r["protocol"] = self.protocol.kind
            if info is not None:
                r["draws"] = int(info.draws)
                r["replaced"] = int(info.replaced)
        return recs


Task = tuple[int, int, EpisodeSpec, tuple[str, ...], "SlotInfo | None"]
"""(coverage index, slot, spec, agent names, certification info)."""


_RUNNER: EpisodeRunner | None = None


def _init_worker(protocol_json: dict[str, Any], building: Building) -> None:
    global _RUNNER
    _RUNNER = EpisodeRunner(Protocol.from_json(protocol_json), building)


def _worker_task(task: Task) -> list[dict[str, Any]]:
    assert _RUNNER is not None
    return _RUNNER.run_task(task)


# --- the output folder ------------------------------------------------------------------------------------


def _write_json_atomic(path: Path, obj: Any) -> None:
    from firenav.io import atomic_write_json

    atomic_write_json(path, obj)


def read_episodes(path: Path, repair: bool = False) -> list[dict[str, Any]]:
    """Records of an episodes.jsonl (or a shipped episodes.jsonl.gz); a torn last line (interrupted write) is
    dropped (and cut off if repair)."""
    path = Path(path)
    if not path.exists():
        return []
    if path.suffix == ".gz":
        import gzip

        try:
            data = gzip.decompress(path.read_bytes())
        except (OSError, EOFError) as exc:
            raise BenchError(f"{path}: not a readable gzip file ({exc})") from None
        repair = False  # a compressed record is published, never appended to
    else:
        data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if repair and end < len(data):
        with open(path, "r+b") as fh:
            fh.truncate(end)
    out = []
    for i, line in enumerate(data[:end].splitlines()):
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError as exc:
            raise BenchError(f"{path}: line {i + 1} is not valid JSON ({exc.msg}); the file is damaged") from None
    return out


def record_key(r: dict[str, Any]) -> tuple[str, float, int]:
    return str(r["agent"]), round(float(r["coverage"]), 6), int(r["episode"])


def prepare_out_dir(
    out: Path, protocol: Protocol, agents: list[str], resume: bool
) -> tuple[list[str], list[dict[str, Any]]]:
    """Check `out` against this run (BenchError if it holds another run), write run.json; returns
    (all agents of the run, records already done)."""
    out.mkdir(parents=True, exist_ok=True)
    run_path = out / RUN_FILE
    ep_path = out / EPISODES_FILE
    all_agents = list(agents)
    if run_path.exists():
        try:
            old = json.loads(run_path.read_text(encoding="utf-8"))
            old_proto = Protocol.from_json(old["protocol"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise BenchError(f"out dir {out}: {RUN_FILE} is unreadable ({exc}); use another --out") from None
        if old_proto != protocol:
            a, b = old_proto.to_json(), protocol.to_json()
            diff = ", ".join(f"{k}: {a[k]!r} there vs {b[k]!r} now" for k in a if a[k] != b.get(k))
            raise BenchError(f"out dir {out} holds another run's results ({diff}); use another --out")
        if not resume and ep_path.exists() and ep_path.stat().st_size > 0:
            raise BenchError(f"out dir {out} already holds results of this run; pass --resume to continue it")
        all_agents = list(old.get("agents", [])) + [a for a in agents if a not in old.get("agents", [])]
    elif ep_path.exists() and ep_path.stat().st_size > 0:
        raise BenchError(
            f"out dir {out} holds {EPISODES_FILE} but no {RUN_FILE}: results of an unknown run; use another --out"
        )
    done = read_episodes(ep_path, repair=True) if resume else []
    _write_json_atomic(run_path, {"format": FORMAT_VERSION, "protocol": protocol.to_json(), "agents": all_agents})
    return all_agents, done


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
) -> dict[str, Any]:
    """Run (or resume) a sweep into `out`; returns the summary (also written as summary.json/.md/.png).

    reuse: another run's folder (or its episodes.jsonl[.gz]) whose records of these agents on the same
    episodes (same scenario, fire settings, start, target, heading and fire seed) are taken instead of being
    run again: an unchanged planner need not be re-run beside a new agent.
    protocol_file: a certified episode list to use (it must have been certified for this protocol).
    backend: 'local' (this machine's processes) or 'ray' (Ray tasks at `address`; `firenav.bench.ray_backend`).
    stop_after: stop after writing that many new records (simulates an interruption; for tests).
    """
    if not isinstance(workers, int) or workers < 1:
        raise BenchError(f"workers must be an int >= 1, got {workers!r}")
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
    tasks: list[Task] = []
    max_slots = max((len(lvl) for lvl in levels), default=0)
    for k in range(max_slots):  # slot-major, so a partial run covers every level
        for ci, c in enumerate(protocol.coverages):
            if k >= len(levels[ci]):
                continue
            slot, spec, info = levels[ci][k]
            todo = tuple(a for a in agents if (a, round(float(c), 6), slot) not in done_keys)
            if todo:
                tasks.append((ci, slot, spec, todo, info))
    total = sum(len(t[3]) for t in tasks)
    written = 0
    t_episodes = time.perf_counter()
    # The first slot runs here, before any worker starts: on a first run numba compiles every kernel the agents
    # use, once, under a progress line of its own, and the workers then load them from the disk cache instead
    # of each compiling them again in silence (a bench bar sat at 0/210 for 4 minutes).
    first: list[list[dict[str, Any]]] = []
    runner0 = None
    if tasks and backend == "local":
        runner0 = EpisodeRunner(protocol, building)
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


def reused_records(
    source: str | os.PathLike[str],
    protocol: Protocol,
    agents: list[str],
    levels: list[list[tuple[int, EpisodeSpec, Any]]],
    done_keys: set[tuple[str, float, int]],
) -> list[dict[str, Any]]:
    """The records of `source` (a run folder or an episodes file) that this run would otherwise compute: its
    agents' episodes whose spec (start, target, heading, fire seed) is this run's spec of the same slot. The
    source must be a run of the same scenario and fire settings (its run.json is checked when it has one)."""
    src = Path(source)
    if src.is_dir():
        run_path = src / RUN_FILE
        files = [src / EPISODES_FILE, src / (EPISODES_FILE + ".gz")]
        ep_path = next((f for f in files if f.exists()), None)
        if ep_path is None:
            raise BenchError(f"--reuse {src}: no {EPISODES_FILE} or {EPISODES_FILE}.gz in that folder")
    else:
        if not src.exists():
            raise BenchError(f"--reuse {src}: file not found")
        ep_path, run_path = src, src.parent / RUN_FILE
    if run_path.exists():
        try:
            other = Protocol.from_json(json.loads(run_path.read_text(encoding="utf-8"))["protocol"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise BenchError(f"--reuse {run_path}: unreadable ({exc})") from None
        for name in ("scenario", "plan_sha256", "fire_sha256", "max_steps", "flareups"):
            if getattr(other, name) != getattr(protocol, name):
                raise BenchError(
                    f"--reuse {src}: another scenario or fire settings ({name}: {getattr(other, name)!r} there vs "
                    f"{getattr(protocol, name)!r} now)"
                )
    want = {(round(float(spec.coverage), 6), slot): spec for lvl in levels for slot, spec, _ in lvl}
    out = []
    for r in read_episodes(ep_path):
        key = record_key(r)
        if r.get("agent") not in agents or key in done_keys:
            continue
        spec = want.get(key[1:])
        if spec is None or [list(spec.start), list(spec.target), int(spec.heading), int(spec.seed)] != [
            list(r.get("start", ())),
            list(r.get("target", ())),
            r.get("heading"),
            r.get("seed"),
        ]:
            continue
        out.append({**r, "reused_from": str(ep_path)})
        done_keys = done_keys | {key}
    return out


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


def _summarize_run(out: Path, protocol: Protocol, agents: list[str], certified: Any) -> dict[str, Any]:
    from firenav.bench.metrics import summarize

    records = read_episodes(out / EPISODES_FILE)
    summary = summarize(records, agents, list(protocol.coverages))
    summary["protocol"] = protocol.to_json()
    summary["building"] = protocol.scenario
    summary["complete"] = _complete(records, agents, protocol, certified)
    if certified is not None:
        summary["certification"] = {
            "fingerprint": certified.fingerprint,
            "seconds": certified.seconds,
            "levels": certified.level_stats(),
        }
    return summary


def _complete(records: list[dict[str, Any]], agents: list[str], protocol: Protocol, certified: Any = None) -> bool:
    keys = {record_key(r) for r in records}
    if certified is None:
        slots = [range(protocol.episodes)] * len(protocol.coverages)
    else:
        slots = [[e.slot for e in lvl] for lvl in certified.levels]
    return all(
        (a, round(float(c), 6), i) in keys
        for a in agents
        for c, ss in zip(protocol.coverages, slots, strict=True)
        for i in ss
    )


def report_only(out: str | os.PathLike[str]) -> dict[str, Any]:
    """Rebuild summary.json / .md / .png from DIR/run.json, DIR/episodes.jsonl and DIR/certified.json."""
    from firenav.bench.certify import CertifiedSet, CertifyError

    out = Path(out)
    run_path = out / RUN_FILE
    if not run_path.exists():
        raise BenchError(f"{out}: no {RUN_FILE}; not a benchmark output folder")
    run = json.loads(run_path.read_text(encoding="utf-8"))
    protocol = Protocol.from_json(run["protocol"])
    certified = None
    if protocol.kind == "certified":
        try:
            certified = CertifiedSet.load(out / CERTIFIED_FILE)
        except CertifyError as exc:
            raise BenchError(str(exc)) from None
    summary = _summarize_run(out, protocol, list(run.get("agents", [])), certified)
    old = out / "summary.json"
    if old.exists():  # keep the timing of the run that made the records
        try:
            t = json.loads(old.read_text(encoding="utf-8")).get("timing")
            if t is not None:
                summary["timing"] = t
        except ValueError:
            pass
    write_reports(out, summary)
    return summary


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
