"""The benchmark protocol: its settings, building, fingerprints and the raw protocol's episode placements.

In the bench package's one-way chain `scenarios` < `protocol` < `certify` < `ray_backend` < `runner` < `records` <
`harness`: it imports only `scenarios` of bench, so certification and the Ray backend can use the protocol
without importing the harness.
The protocol's rules (targets, starts, fire seeds) are described in `firenav.bench.harness`'s docstring.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from firenav.env.config import FIRE_FIELDS, PROTOCOL_ENV_KEYS  # noqa: F401  (re-exported)
from firenav.fire.scenario import EpisodeSpec
from firenav.world.building import Building

#: certification's seed layout bounds the protocol's draws and target replacements (certify.draw_seed)
REPLACEMENT_STRIDE = 16
DRAW_STRIDE = 1024
MAX_DRAWS_LIMIT = DRAW_STRIDE
MAX_REPLACEMENTS_LIMIT = REPLACEMENT_STRIDE - 1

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
    from firenav.bench.scenarios import scenario_for
    from firenav.world.plan_format import PlanError

    try:
        return scenario_for(scenario).load(scenario)
    except PlanError as exc:
        msg = str(exc)  # a plan error already names its file: do not say the path twice
        raise BenchError(msg if msg.startswith(str(scenario)) else f"scenario {scenario!r}: {msg}") from None
    except OSError as exc:
        raise BenchError(f"scenario {scenario!r}: cannot read plan: {exc}") from None


def plan_fingerprint(building: Building) -> str:
    """sha256 of a building's plan text (the building kind's scenario fingerprint)."""
    from firenav.bench.scenarios import BuildingScenario

    return BuildingScenario().fingerprint(building.name, building)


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
    from firenav.bench.scenarios import scenario_for  # a terrain's elevation and fuel are not in its plan text

    plan_sha = scenario_for(protocol.scenario).fingerprint(protocol.scenario, b)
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


def make_env(protocol: Protocol, **kwargs: Any) -> Any:
    """An env of the protocol's scenario (a FireEnv on a building, a WildfireEnv on a terrain); kwargs are FireEnv's,
    as the harness passes them (`plan` is the scenario's Building)."""
    from firenav.bench.scenarios import scenario_for

    return scenario_for(protocol.scenario).make_env(protocol.scenario, **kwargs)


def make_vec_env(protocol: Protocol, num_envs: int, **kwargs: Any) -> Any:
    """`num_envs` envs of the protocol's scenario stepped together (`Scenario.make_vec_env`); kwargs as `make_env`."""
    from firenav.bench.scenarios import scenario_for

    return scenario_for(protocol.scenario).make_vec_env(protocol.scenario, num_envs, **kwargs)
