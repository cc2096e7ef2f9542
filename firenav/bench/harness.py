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

import hashlib
import itertools
import json
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from firenav.bench.report import write_reports
from firenav.fire.scenario import EpisodeSpec
from firenav.world.building import Building

HARNESS_SEED_BASE = 1_000_000
SEED_STRIDE = 100_000_000
COVERAGE_STRIDE = 10_000
MAX_EPISODES = COVERAGE_STRIDE
DEFAULT_COVERAGES = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
DEFAULT_EPISODES = 100
DEFAULT_MAX_STEPS = 400
RUN_FILE = "run.json"
EPISODES_FILE = "episodes.jsonl"
CERTIFIED_FILE = "certified.json"
FORMAT_VERSION = 1
PROTOCOL_KINDS = ("certified", "raw")
BACKENDS = ("local", "ray")
"""Where episodes run: this machine's process pool, or Ray tasks (firenav.bench.ray_backend)."""

#: env arguments that define the protocol's episodes; an agent's env_kwargs() may not change them
PROTOCOL_ENV_KEYS = frozenset(
    {
        "plan",
        "generator",
        "regenerate_each_episode",
        "fire_coverage",
        "initial_fire_fraction",
        "ignitions",
        "flareups",
        "flareup_on_route",
        "flareup_window",
        "fire_steps_per_agent_step",
        "fire_params",
        "max_steps",
        "sensors",
        "render_mode",
    }
)


class BenchError(ValueError):
    """Bad benchmark input, raised before any episode runs."""


@dataclass(frozen=True)
class Protocol:
    """What fixes a benchmark's episodes (agents and workers do not)."""

    scenario: str = "paper"
    coverages: tuple[float, ...] = DEFAULT_COVERAGES
    episodes: int = DEFAULT_EPISODES
    seed: int = 0
    max_steps: int = DEFAULT_MAX_STEPS
    flareups: int | None = None
    """Flare-ups per episode; None: the env's default (EnvConfig.flareups)."""
    kind: str = "certified"
    """'certified': every episode is one the oracle solves (see `firenav.bench.certify`); 'raw': one fire seed
    per slot, solvable or not (the protocol of the first benchmark runs)."""
    max_draws: int = 64
    """Certified: fire draws per target before the slot moves on to the next target."""
    max_replacements: int = 4
    """Certified: targets a slot may move on to before it stays empty."""
    plan_sha256: str = field(default="", compare=True)
    """sha256 of the building's plan text (filled by `resolve`): a changed plan file is another run."""
    fire_sha256: str = field(default="", compare=True)
    """sha256 of the effective fire settings (filled by `resolve`): changed env fire defaults are another run."""

    def validate(self) -> None:
        if not self.coverages:
            raise BenchError("coverage: give at least one level")
        for c in self.coverages:
            if not isinstance(c, (int, float)) or not 0.0 <= float(c) <= 1.0 or c != c:
                raise BenchError(f"coverage must be in [0, 1], got {c!r}")
        if len(set(round(float(c), 6) for c in self.coverages)) != len(self.coverages):
            raise BenchError(f"coverage lists a level twice: {list(self.coverages)}")
        if not isinstance(self.episodes, int) or not 1 <= self.episodes <= MAX_EPISODES:
            raise BenchError(f"episodes must be an int in 1..{MAX_EPISODES}, got {self.episodes!r}")
        if not isinstance(self.seed, int) or not 0 <= self.seed < 2**30:
            raise BenchError(f"seed must be an int in 0..2**30 - 1, got {self.seed!r}")
        if not isinstance(self.max_steps, int) or self.max_steps < 1:
            raise BenchError(f"max_steps must be an int >= 1, got {self.max_steps!r}")
        if self.flareups is not None and (not isinstance(self.flareups, int) or self.flareups < 0):
            raise BenchError(f"flareups must be None or an int >= 0, got {self.flareups!r}")
        if self.kind not in PROTOCOL_KINDS:
            raise BenchError(f"protocol must be one of {', '.join(PROTOCOL_KINDS)}, got {self.kind!r}")
        from firenav.bench.certify import MAX_DRAWS_LIMIT, MAX_REPLACEMENTS_LIMIT

        if not isinstance(self.max_draws, int) or not 1 <= self.max_draws <= MAX_DRAWS_LIMIT:
            raise BenchError(f"max_draws must be an int in 1..{MAX_DRAWS_LIMIT}, got {self.max_draws!r}")
        if not isinstance(self.max_replacements, int) or not 0 <= self.max_replacements <= MAX_REPLACEMENTS_LIMIT:
            raise BenchError(
                f"max_replacements must be an int in 0..{MAX_REPLACEMENTS_LIMIT}, got {self.max_replacements!r}"
            )

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["coverages"] = [float(c) for c in self.coverages]
        return d

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Protocol:
        d = dict(d)
        d["coverages"] = tuple(float(c) for c in d["coverages"])
        d.setdefault("flareups", None)
        d.setdefault("fire_sha256", "")
        d.setdefault("kind", "raw")  # run folders written before certification existed hold raw runs
        d.setdefault("max_draws", 64)
        d.setdefault("max_replacements", 4)
        known = {f.name for f in fields(cls)}
        bad = sorted(set(d) - known)
        if bad:
            raise BenchError(f"protocol: unknown field(s) {', '.join(bad)}")
        return cls(**d)

    def env_kwargs(self) -> dict[str, Any]:
        """The env arguments this protocol fixes (besides the building)."""
        kw: dict[str, Any] = {"max_steps": self.max_steps, "fire_coverage": 0.0}
        if self.flareups is not None:
            kw["flareups"] = self.flareups
        return kw


def load_building(scenario: str) -> Building:
    """The protocol's building ('paper', 'tiny', a plan path, or a terrain 'wildfire[:SEED|:PATH]'); BenchError
    with the plan's message if unusable."""
    from firenav.wildfire import bench as wildfire  # terrain scenarios (issue 17)
    from firenav.world.builtin import resolve_scenario
    from firenav.world.plan_format import PlanError

    try:
        return wildfire.load_building(scenario) if wildfire.is_wildfire(scenario) else resolve_scenario(scenario)
    except PlanError as exc:
        msg = str(exc)  # a plan error already names its file: do not say the path twice
        raise BenchError(msg if msg.startswith(str(scenario)) else f"scenario {scenario!r}: {msg}") from None
    except OSError as exc:
        raise BenchError(f"scenario {scenario!r}: cannot read plan: {exc}") from None


def plan_fingerprint(building: Building) -> str:
    return hashlib.sha256(building.to_text().encode("utf-8")).hexdigest()


#: EnvConfig fields that shape an episode's fire
FIRE_FIELDS = (
    "initial_fire_fraction",
    "ignitions",
    "flareups",
    "flareup_on_route",
    "flareup_window",
    "fire_steps_per_agent_step",
    "fire_params",
    "max_steps",
)


def fire_fingerprint(protocol: Protocol) -> str:
    """sha256 of the env's effective fire settings under this protocol (defaults included)."""
    from dataclasses import asdict, is_dataclass

    from firenav.env.config import EnvConfig

    cfg = EnvConfig(**protocol.env_kwargs())
    vals = {}
    for name in FIRE_FIELDS:
        v = getattr(cfg, name)
        vals[name] = asdict(v) if is_dataclass(v) else (list(v) if isinstance(v, tuple) else v)
    return hashlib.sha256(json.dumps(vals, sort_keys=True, default=repr).encode("utf-8")).hexdigest()


def resolve(protocol: Protocol) -> tuple[Protocol, Building]:
    """Validate the protocol, load its building and stamp the plan and fire fingerprints."""
    protocol.validate()
    b = load_building(protocol.scenario)
    from dataclasses import replace

    try:
        fire = fire_fingerprint(protocol)
    except (TypeError, ValueError) as exc:
        raise BenchError(f"protocol env settings: {exc}") from None
    from firenav.wildfire import bench as wildfire  # a terrain's elevation and fuel are not in its plan text

    plan_sha = (
        wildfire.terrain_fingerprint(protocol.scenario)
        if wildfire.is_wildfire(protocol.scenario)
        else plan_fingerprint(b)
    )
    return replace(
        protocol, coverages=tuple(float(c) for c in protocol.coverages), plan_sha256=plan_sha, fire_sha256=fire
    ), b


# --- episode specs ----------------------------------------------------------------------------------------


def _bit_reversed_order(n: int) -> list[int]:
    if n <= 1:
        return list(range(n))
    bits = (n - 1).bit_length()
    out = []
    for k in range(1 << bits):
        r = int(format(k, f"0{bits}b")[::-1], 2)
        if r < n:
            out.append(r)
    return out


def target_order(building: Building) -> np.ndarray:
    """int32 [M, 3]: every target reachable from some start, in the protocol's spread order."""
    from firenav.world.geodesic import UNREACHABLE, distance_field

    dist = distance_field(building.kind, building.starts)
    t = building.targets
    t = t[dist[t[:, 0], t[:, 1], t[:, 2]] < UNREACHABLE]
    per_floor = [t[t[:, 0] == f] for f in range(building.num_floors)]
    orders = [[p[i] for i in _bit_reversed_order(len(p))] for p in per_floor]
    out = []
    k = 0
    while any(k < len(o) for o in orders):
        for o in orders:
            if k < len(o):
                out.append(o[k])
        k += 1
    if not out:
        raise BenchError(f"building {building.name!r}: no target is reachable from a start cell")
    return np.array(out, dtype=np.int32).reshape(-1, 3)


def fire_seed(seed: int, coverage: float, episode: int) -> int:
    """The fire seed of episode `episode` at `coverage` under protocol seed `seed` (>= HARNESS_SEED_BASE)."""
    return (
        HARNESS_SEED_BASE
        + int(seed) * SEED_STRIDE
        + int(round(1000 * float(coverage))) * COVERAGE_STRIDE
        + int(episode)
    )


def episode_placements(
    building: Building, seed: int, episodes: int
) -> list[tuple[tuple[int, int, int], tuple[int, int, int], int]]:
    """(start, target, heading) of the raw protocol's episodes 0..episodes-1 (the same at every coverage)."""
    order = target_order(building)
    out = []
    for i in range(episodes):
        tgt = tuple(int(x) for x in order[i % len(order)])
        out.append(placement_for_target(building, tgt, np.random.default_rng([int(seed), i, 0x5EC])))
    return out


def placement_for_target(
    building: Building, target: tuple[int, int, int], rng: np.random.Generator
) -> tuple[tuple[int, int, int], tuple[int, int, int], int]:
    """(start, target, heading): a start cell that reaches `target` and a heading, drawn from `rng`."""
    from firenav.world.geodesic import UNREACHABLE, distance_field

    d = distance_field(building.kind, np.array([target]))
    s = building.starts
    ok = (d[s[:, 0], s[:, 1], s[:, 2]] < UNREACHABLE) & ~np.all(s == np.array(target), axis=1)
    cand = s[ok]
    start = tuple(int(x) for x in cand[int(rng.integers(len(cand)))])
    heading = int(rng.integers(4))
    return start, tuple(int(x) for x in target), heading


def raw_episode_specs(building: Building, protocol: Protocol) -> list[list[EpisodeSpec]]:
    """The raw protocol's specs[coverage index][slot]: one fire seed per slot, solvable or not."""
    place = episode_placements(building, protocol.seed, protocol.episodes)
    return [
        [
            EpisodeSpec(start=s, target=t, heading=h, seed=fire_seed(protocol.seed, c, i), coverage=float(c))
            for i, (s, t, h) in enumerate(place)
        ]
        for c in protocol.coverages
    ]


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
        from firenav.wildfire.bench import make_env  # FireEnv, or WildfireEnv for a terrain scenario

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
        from firenav.wildfire.bench import make_env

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
        while True:
            t0 = time.perf_counter()
            a = agent.act(obs, info)
            think += time.perf_counter() - t0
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
    """Records of an episodes.jsonl; a torn last line (interrupted write) is dropped (and cut off if repair)."""
    if not path.exists():
        return []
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


def worker_pool(n: int, initializer: Callable[..., None], initargs: tuple, start_method: str = "spawn") -> Any:
    """A process pool of `n` workers with one thread each (so two workers share two cores fairly)."""
    # spawned workers inherit these; the parent's own environment is restored at once (numba refuses a changed
    # NUMBA_NUM_THREADS once its threads are running)
    saved = {
        var: os.environ.get(var)
        for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")
    }
    try:
        for var in saved:
            os.environ.setdefault(var, "1")
        return mp.get_context(start_method).Pool(n, initializer=initializer, initargs=initargs)
    finally:
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value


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
) -> dict[str, Any]:
    """Run (or resume) a sweep into `out`; returns the summary (also written as summary.json/.md/.png).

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
    done_keys = {record_key(r) for r in done}
    tasks: list[Task] = []
    levels = protocol_episodes(building, protocol, certified)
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
