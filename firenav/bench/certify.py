"""Certified episodes: only episodes that some agent can win count.

The raw protocol gives episode slot i at coverage c one fire seed; in the paper building most of those fires
cut the target off from every start (the oracle solves 55 % at coverage 0.1 and 11 % at 0.8), so most of an
agent's raw score is the scenario, not the agent. The certified protocol asks the paper's question instead:
*with fire covering c of the floor, does the agent reach a target that can be reached?*

For every coverage level and slot i (the protocol's i-th target, start and heading):

1. draw fire seeds from a fixed sequence (draw 0 is the raw protocol's seed, so a raw episode the oracle
   solves is also the certified one) and keep the first draw the oracle solves under the env's own rules
   (contact, heat dose, stairs, jumps, `max_steps`: `firenav.planners.oracle.solve`);
2. after `max_draws` unsolvable draws, move to the next target in a fixed order (target
   `order[(i + 100 j) % M]` for replacement j, so in protocols of up to 100 episodes no slot takes another
   slot's own target first) with a start and heading drawn for it, and count the replacement;
3. after `max_replacements` replacements the slot stays empty (counted as unfilled).

Every (level, slot) is certified independently of the others and of how many there are, so the list is
deterministic in (plan, protocol seed, levels, episodes, scenario options, caps) however the work is split
between processes, and a protocol with fewer levels or episodes is a slice of a larger one's list. Each draw's
developed coverage (mean burning fraction of the floor area over agent steps 150..200, the window
`tests/test_fire.py` checks) is kept, so a report can show that certification does not quietly select mild
fires.

The list is stored as JSON with a fingerprint (`certified.json` in a run folder; `--protocol-file` reuses one
for other runs); lists for the built-in protocols ship in `firenav/bench/protocols/`, and computed ones are
cached under `~/.cache/firenav/certified/`.

Why one file of about 700 lines: one protocol (the certification rule, its records, its cache and its worker pool);
the harness calls only its public part.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from firenav.bench.protocol import DRAW_STRIDE, MAX_DRAWS_LIMIT, MAX_REPLACEMENTS_LIMIT, REPLACEMENT_STRIDE  # noqa: F401
from firenav.fire.kernels import BURNING
from firenav.fire.scenario import EpisodeSpec, FireScenario, fire_rollout
from firenav.world.building import Building

if TYPE_CHECKING:
    from firenav.bench.protocol import Protocol

CERTIFY_VERSION = 2
CERT_SEED_BASE = 1 << 40
"""Fire seeds of draws after the first: CERT_SEED_BASE + (((seed * 1001 + permille) * 10_000 + slot) * 16 +
replacement) * 1024 + draw, all >= 1_000_000 (never trained on) and distinct from the raw protocol's."""
DEFAULT_MAX_DRAWS = 64
DEFAULT_MAX_REPLACEMENTS = 4
REPLACEMENT_SPACING = 100
"""Replacement j of slot i takes target order[(i + REPLACEMENT_SPACING * j) % M]."""
DEVELOPED_WINDOW = (150, 200)
"""Agent steps over which an episode's developed coverage is averaged (as in tests/test_fire.py)."""
FILE_FORMAT = "firenav-certified"
SHIPPED_DIR = Path(__file__).resolve().parent / "protocols"


class CertifyError(ValueError):
    """A certified episode list that cannot be used (wrong file, other protocol, damaged)."""


@dataclass(frozen=True)
class CertifiedEpisode:
    """One certified episode of a slot: its spec, the oracle's verdict and what certifying it took."""

    slot: int
    """The protocol's episode index (the record's `episode`)."""
    spec: EpisodeSpec
    optimal_length: int
    """The oracle's fewest agent steps to the target."""
    draws: int
    """Fire draws it took, over all targets tried (1: the first draw was solvable)."""
    replaced: int
    """Targets replaced before this one (0: the slot's own target)."""
    coverage_start: float
    """Burning fraction of the floor area at agent step 0."""
    coverage_developed: float
    """Mean burning fraction of the floor area over agent steps 150..200."""

    def to_json(self) -> dict[str, Any]:
        s = self.spec
        return {
            "slot": self.slot,
            "start": list(s.start),
            "target": list(s.target),
            "heading": s.heading,
            "seed": s.seed,
            "coverage": s.coverage,
            "optimal_length": self.optimal_length,
            "draws": self.draws,
            "replaced": self.replaced,
            "coverage_start": self.coverage_start,
            "coverage_developed": self.coverage_developed,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> CertifiedEpisode:
        spec = EpisodeSpec(
            start=tuple(int(x) for x in d["start"]),
            target=tuple(int(x) for x in d["target"]),
            heading=int(d["heading"]),
            seed=int(d["seed"]),
            coverage=float(d["coverage"]),
        )
        return cls(
            slot=int(d["slot"]),
            spec=spec,
            optimal_length=int(d["optimal_length"]),
            draws=int(d["draws"]),
            replaced=int(d["replaced"]),
            coverage_start=float(d["coverage_start"]),
            coverage_developed=float(d["coverage_developed"]),
        )


@dataclass(frozen=True)
class SlotResult:
    """What certifying one slot gave: the episode (None when unfilled) and every draw's developed coverage."""

    coverage_index: int
    slot: int
    episode: CertifiedEpisode | None
    draw_coverages: tuple[float, ...]
    seconds: float


@dataclass
class CertifiedSet:
    """The certified episodes of a protocol: `levels[coverage index]` lists its episodes in slot order."""

    fingerprint: str
    protocol: dict[str, Any]
    coverages: tuple[float, ...]
    levels: list[list[CertifiedEpisode]]
    draw_coverages: list[list[float]]
    """Per level: the developed coverage of every draw made (accepted and rejected)."""
    unfilled: list[list[int]]
    """Per level: slots no target could fill."""
    seconds: float
    """CPU-side wall time the certification took when it was computed (0 if unknown)."""

    # --- views ------------------------------------------------------------------------------------------
    def specs(self) -> list[list[EpisodeSpec]]:
        return [[e.spec for e in lvl] for lvl in self.levels]

    def level_stats(self) -> list[dict[str, Any]]:
        """Per level: draws, rejection rate, targets replaced, unfilled slots, and mean developed coverage of the
        certified episodes next to that of all draws."""
        out = []
        for ci, c in enumerate(self.coverages):
            eps = self.levels[ci]
            n_draws = len(self.draw_coverages[ci])
            cov_all = self.draw_coverages[ci]
            out.append(
                {
                    "coverage": float(c),
                    "episodes": len(eps),
                    "unfilled": len(self.unfilled[ci]),
                    "draws": n_draws,
                    "draws_per_episode": _mean([float(e.draws) for e in eps]),
                    "rejection_rate": (1.0 - len(eps) / n_draws) if n_draws else None,
                    "targets_replaced": sum(e.replaced for e in eps) + self._unfilled_replacements(ci),
                    "episodes_on_replaced_target": sum(1 for e in eps if e.replaced),
                    "mean_coverage_developed_certified": _mean([e.coverage_developed for e in eps]),
                    "mean_coverage_developed_all_draws": _mean(cov_all),
                    "mean_coverage_start_certified": _mean([e.coverage_start for e in eps]),
                    "mean_optimal_length": _mean([float(e.optimal_length) for e in eps]),
                }
            )
        return out

    def _unfilled_replacements(self, ci: int) -> int:
        # an unfilled slot gave up its own target and every replacement
        return len(self.unfilled[ci]) * (int(self.protocol.get("max_replacements", 0)) + 1)

    # --- files ------------------------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        return {
            "format": FILE_FORMAT,
            "version": CERTIFY_VERSION,
            "fingerprint": self.fingerprint,
            "protocol": self.protocol,
            "coverages": [float(c) for c in self.coverages],
            "seconds": self.seconds,
            "levels": [[e.to_json() for e in lvl] for lvl in self.levels],
            "draw_coverages": [[round(float(x), 6) for x in lvl] for lvl in self.draw_coverages],
            "unfilled": self.unfilled,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any], source: str = "<data>") -> CertifiedSet:
        if not isinstance(d, dict) or d.get("format") != FILE_FORMAT:
            raise CertifyError(f"{source}: not a firenav certified episode list (format {FILE_FORMAT!r} expected)")
        if d.get("version") != CERTIFY_VERSION:
            raise CertifyError(
                f"{source}: certified list version {d.get('version')!r}, this firenav reads "
                f"{CERTIFY_VERSION}; certify again"
            )
        try:
            cov = tuple(float(c) for c in d["coverages"])
            levels = [[CertifiedEpisode.from_json(e) for e in lvl] for lvl in d["levels"]]
            draws = [[float(x) for x in lvl] for lvl in d["draw_coverages"]]
            unfilled = [[int(x) for x in lvl] for lvl in d["unfilled"]]
            out = cls(
                fingerprint=str(d["fingerprint"]),
                protocol=dict(d["protocol"]),
                coverages=cov,
                levels=levels,
                draw_coverages=draws,
                unfilled=unfilled,
                seconds=float(d.get("seconds", 0.0)),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise CertifyError(f"{source}: damaged certified episode list ({type(exc).__name__}: {exc})") from None
        if not (len(out.levels) == len(cov) == len(out.draw_coverages) == len(out.unfilled)):
            raise CertifyError(f"{source}: damaged certified episode list (level counts disagree)")
        return out

    def save(self, path: str | os.PathLike[str]) -> None:
        from firenav.io import atomic_write_text

        atomic_write_text(Path(path), json.dumps(self.to_json(), separators=(",", ":")) + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> CertifiedSet:
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise CertifyError(f"{path}: cannot read the certified episode list ({exc.strerror or exc})") from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise CertifyError(
                f"{path}: line {exc.lineno}, column {exc.colno}: not valid JSON ({exc.msg}); the file is damaged"
            ) from None
        return cls.from_json(data, str(path))


def _mean(xs: list[float]) -> float | None:
    return float(sum(xs) / len(xs)) if xs else None


# --- the fixed sequences -----------------------------------------------------------------------------------


def draw_seed(seed: int, coverage: float, slot: int, replacement: int, draw: int) -> int:
    """Fire seed of draw `draw` for target replacement `replacement` of `slot` (draw 0 of the slot's own target
    is the raw protocol's seed)."""
    from firenav.bench.protocol import fire_seed

    if replacement == 0 and draw == 0:
        return fire_seed(seed, coverage, slot)
    permille = int(round(1000 * float(coverage)))
    return (
        CERT_SEED_BASE
        + (((int(seed) * 1001 + permille) * 10_000 + int(slot)) * REPLACEMENT_STRIDE + int(replacement)) * DRAW_STRIDE
        + int(draw)
    )


def slot_placement(
    building: Building, order: np.ndarray, seed: int, slot: int, replacement: int
) -> tuple[tuple[int, int, int], tuple[int, int, int], int]:
    """(start, target, heading) of `slot` after `replacement` target replacements; replacement 0 is the raw
    protocol's placement."""
    from firenav.bench.protocol import placement_for_target

    tgt = tuple(int(x) for x in order[(slot + replacement * REPLACEMENT_SPACING) % len(order)])
    key = [int(seed), int(slot), 0x5EC] + ([int(replacement)] if replacement else [])
    return placement_for_target(building, tgt, np.random.default_rng(key))


def protocol_fingerprint(protocol: Protocol) -> str:
    """sha256 of everything that fixes the certified list: the protocol (plan and fire fingerprints, levels,
    episodes, seed, caps) and the certification version."""
    d = protocol.to_json()
    d.pop("kind", None)
    blob = json.dumps({"certify_version": CERTIFY_VERSION, "protocol": d}, sort_keys=True)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


# --- certifying ---------------------------------------------------------------------------------------------


class SlotCertifier:
    """Certifies slots of one protocol (each worker process builds its own)."""

    def __init__(self, protocol: Protocol, building: Building) -> None:
        from firenav.bench.protocol import (
            make_env,  # FireEnv, or WildfireEnv for a terrain scenario
            target_order,
        )
        from firenav.planners.graph import state_graph

        self.protocol = protocol
        self.building = building
        # the env's own scenario and step length, so certification judges by the rules agents play under
        core = make_env(protocol, plan=building, sensors=("pose",), **protocol.env_kwargs()).core
        self.scenario: FireScenario = core.scenario
        self.dose_min_per_step = float(core.step_seconds) / 60.0
        self.graph = state_graph(building)
        self.order = target_order(building)
        self.area = building.floor_area

    def coverage_profile(self, burn: np.ndarray) -> np.ndarray:
        if hasattr(self.scenario, "coverage_profile"):  # a wildfire counts the reached share of burnable area
            return self.scenario.coverage_profile(burn)
        return (burn[:, self.area] == BURNING).mean(axis=1)

    def developed(self, profile: np.ndarray) -> float:
        lo, hi = DEVELOPED_WINDOW
        seg = profile[lo : hi + 1] if len(profile) > lo else profile[-1:]
        return float(seg.mean())

    def certify_slot(
        self, coverage_index: int, slot: int, seed_fn: Callable[[float, int, int, int], int] | None = None
    ) -> SlotResult:
        """Certify one (level, slot); `seed_fn(coverage, slot, replacement, draw)` overrides the protocol's fire
        seeds (training evaluation draws its own, below the benchmark's)."""
        from firenav.planners.oracle import solve

        t0 = time.perf_counter()
        p = self.protocol
        c = float(p.coverages[coverage_index])
        scen = self.scenario.with_coverage(c)
        covs: list[float] = []
        draws = 0
        if seed_fn is None:

            def seed_fn(cov: float, i: int, j: int, k: int) -> int:
                return draw_seed(p.seed, cov, i, j, k)

        for j in range(p.max_replacements + 1):
            start, target, heading = slot_placement(self.building, self.order, p.seed, slot, j)
            for k in range(p.max_draws):
                spec = EpisodeSpec(start=start, target=target, heading=heading, seed=seed_fn(c, slot, j, k), coverage=c)
                tl = fire_rollout(self.building.kind, self.building.cell_m, spec, scen, p.max_steps)
                prof = self.coverage_profile(tl.burn)
                dev = self.developed(prof)
                covs.append(dev)
                draws += 1
                res = solve(self.graph, spec, tl, p.max_steps, self.dose_min_per_step)
                if res.solvable:
                    ep = CertifiedEpisode(
                        slot=slot,
                        spec=spec,
                        optimal_length=int(res.length),
                        draws=draws,
                        replaced=j,
                        coverage_start=float(prof[0]),
                        coverage_developed=dev,
                    )
                    return SlotResult(coverage_index, slot, ep, tuple(covs), time.perf_counter() - t0)
        return SlotResult(coverage_index, slot, None, tuple(covs), time.perf_counter() - t0)


_CERTIFIER: SlotCertifier | None = None


def _init_worker(protocol_json: dict[str, Any], building: Building) -> None:
    global _CERTIFIER
    from firenav.bench.protocol import Protocol

    _CERTIFIER = SlotCertifier(Protocol.from_json(protocol_json), building)


def _worker(task: tuple[int, int]) -> SlotResult:
    assert _CERTIFIER is not None
    return _CERTIFIER.certify_slot(*task)


def certify(
    protocol: Protocol,
    building: Building,
    workers: int = 1,
    progress: bool = False,
    slots: range | None = None,
    backend: str = "local",
    address: str | None = None,
) -> CertifiedSet:
    """Certify every (level, slot) of a resolved protocol; `slots` restricts to some slots (tests);
    backend 'ray' runs the slots as Ray tasks at `address` (firenav.bench.ray_backend)."""
    from firenav.bench.protocol import worker_pool

    t0 = time.perf_counter()
    slot_ids = range(protocol.episodes) if slots is None else slots
    tasks = [(ci, i) for i in slot_ids for ci in range(len(protocol.coverages))]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), unit="slot", desc="certify", smoothing=0.05)
    results: list[SlotResult] = []
    pool = None
    try:
        if backend == "ray" and tasks:
            from firenav.bench.ray_backend import ray_pool

            pool = ray_pool(
                workers,
                _init_worker,
                (protocol.to_json(), building),
                address,
                what="certifies one slot (fire draws until the oracle solves one)",
            )
            it = pool.imap_unordered(_worker, tasks, chunksize=1)
        elif workers <= 1 or len(tasks) <= 1:
            cert = SlotCertifier(protocol, building)
            it = (cert.certify_slot(*t) for t in tasks)
        else:
            pool = worker_pool(min(workers, len(tasks)), _init_worker, (protocol.to_json(), building))
            it = pool.imap_unordered(_worker, tasks, chunksize=1)
        for r in it:
            results.append(r)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        if pool is not None:
            pool.terminate()
            pool.join()
    results.sort(key=lambda r: (r.coverage_index, r.slot))
    n = len(protocol.coverages)
    levels: list[list[CertifiedEpisode]] = [[] for _ in range(n)]
    draw_cov: list[list[float]] = [[] for _ in range(n)]
    unfilled: list[list[int]] = [[] for _ in range(n)]
    for r in results:
        draw_cov[r.coverage_index].extend(r.draw_coverages)
        if r.episode is None:
            unfilled[r.coverage_index].append(r.slot)
        else:
            levels[r.coverage_index].append(r.episode)
    return CertifiedSet(
        fingerprint=protocol_fingerprint(protocol),
        protocol=protocol.to_json(),
        coverages=tuple(float(c) for c in protocol.coverages),
        levels=levels,
        draw_coverages=draw_cov,
        unfilled=unfilled,
        seconds=time.perf_counter() - t0,
    )


def cache_dir() -> Path:
    base = os.environ.get("FIRENAV_CERTIFIED_CACHE")
    return Path(base) if base else Path.home() / ".cache" / "firenav" / "certified"


def check_matches(cs: CertifiedSet, protocol: Protocol, source: str) -> None:
    """CertifyError unless `cs` was certified for exactly this protocol."""
    want = protocol_fingerprint(protocol)
    if cs.fingerprint != want:
        a, b = cs.protocol, protocol.to_json()
        diff = ", ".join(f"{k}: {a.get(k)!r} there vs {b[k]!r} now" for k in b if k != "kind" and a.get(k) != b[k])
        raise CertifyError(f"{source} was certified for another protocol ({diff or 'certification version'})")


def _slice_key(protocol_json: dict[str, Any]) -> str:
    d = {k: v for k, v in protocol_json.items() if k not in ("kind", "coverages", "episodes")}
    return json.dumps(d, sort_keys=True)


def slice_for(cs: CertifiedSet, protocol: Protocol) -> CertifiedSet | None:
    """The part of a larger list that is `protocol`'s list (its levels a subset, its episodes no more), else None:
    every (level, slot) is certified on its own, so a slice equals certifying the smaller protocol."""
    want = protocol.to_json()
    if _slice_key(cs.protocol) != _slice_key(want) or int(cs.protocol["episodes"]) < protocol.episodes:
        return None
    index = {round(c, 6): i for i, c in enumerate(cs.coverages)}
    picks = [index.get(round(float(c), 6)) for c in protocol.coverages]
    if any(i is None for i in picks):
        return None
    n = protocol.episodes
    return CertifiedSet(
        fingerprint=protocol_fingerprint(protocol),
        protocol=want,
        coverages=tuple(float(c) for c in protocol.coverages),
        levels=[[e for e in cs.levels[i] if e.slot < n] for i in picks],
        draw_coverages=[_slot_draws(cs, i, n) for i in picks],
        unfilled=[[s for s in cs.unfilled[i] if s < n] for i in picks],
        seconds=0.0,
    )


def _slot_draws(cs: CertifiedSet, level: int, n: int) -> list[float]:
    """Developed coverages of the draws of slots < n at a level (draws are stored in slot order)."""
    slots = sorted(
        [(e.slot, e.draws) for e in cs.levels[level]]
        + [(s, int(cs.protocol["max_draws"]) * (int(cs.protocol["max_replacements"]) + 1)) for s in cs.unfilled[level]]
    )
    k = sum(d for s, d in slots if s < n)
    return cs.draw_coverages[level][:k]


def find_stored(protocol: Protocol) -> tuple[CertifiedSet, str] | None:
    """A shipped or cached certified list of this protocol, or of a larger one it is a slice of."""
    fp = protocol_fingerprint(protocol)
    folders = [f for f in (SHIPPED_DIR, cache_dir()) if f.is_dir()]
    for folder in folders:
        path = folder / f"{fp[:16]}.json"
        if path.exists():
            try:
                cs = CertifiedSet.load(path)
            except CertifyError:
                continue  # a damaged cache entry is recomputed
            if cs.fingerprint == fp:
                return cs, str(path)
    for folder in folders:
        for path in sorted(folder.glob("*.json")):
            try:
                cs = CertifiedSet.load(path)
            except CertifyError:
                continue
            part = slice_for(cs, protocol)
            if part is not None:
                return part, f"{path} (a slice)"
    return None


def load_or_certify(
    protocol: Protocol,
    building: Building,
    workers: int = 1,
    progress: bool = False,
    cache: bool = True,
    backend: str = "local",
    address: str | None = None,
) -> CertifiedSet:
    """The certified list of a resolved protocol: shipped or cached, else computed (and cached)."""
    hit = find_stored(protocol)
    if hit is not None:
        return hit[0]
    cs = certify(protocol, building, workers=workers, progress=progress, backend=backend, address=address)
    if cache:
        try:
            folder = cache_dir()
            folder.mkdir(parents=True, exist_ok=True)
            cs.save(folder / f"{cs.fingerprint[:16]}.json")
        except OSError:
            pass  # a read-only home: the run folder still keeps its copy
    return cs


EVAL_SEED_BASE = 500_000
EVAL_SEED_STRIDE = 1_000
"""Training evaluation: slot i's draws use fire seeds EVAL_SEED_BASE + i * 1000 + 64 j + k, below the
benchmark's 1_000_000 (so the benchmark's episodes are never selected on)."""


def certified_eval_specs(
    building: Building,
    coverages: list[float],
    env_kwargs: dict[str, Any] | None = None,
    max_steps: int = 400,
    max_draws: int = 16,
    scenario: str = "paper",
) -> list[EpisodeSpec]:
    """Certified evaluation episodes for training: episode i at coverages[i], slot i of the building's target
    order, fire seeds from EVAL_SEED_BASE (see above); an episode no draw certifies is left out."""
    from firenav.bench.protocol import Protocol

    if len(coverages) > (1_000_000 - EVAL_SEED_BASE) // EVAL_SEED_STRIDE:
        raise ValueError(f"at most 500 certified evaluation episodes, got {len(coverages)}")
    kw = dict(env_kwargs or {})
    flare = kw.get("flareups")
    proto = Protocol(
        scenario=scenario,  # the env kind (a terrain builds a WildfireEnv); the building is the one given
        coverages=tuple(sorted(set(float(c) for c in coverages))),
        episodes=max(1, len(coverages)),
        max_steps=int(max_steps),
        flareups=flare,
        max_draws=min(int(max_draws), 64),
        max_replacements=1,
    )
    cert = SlotCertifier(proto, building)
    index = {c: i for i, c in enumerate(proto.coverages)}
    out = []
    for i, c in enumerate(coverages):
        res = cert.certify_slot(
            index[float(c)], i, lambda cov, slot, j, k: EVAL_SEED_BASE + slot * EVAL_SEED_STRIDE + 64 * j + k
        )
        if res.episode is not None:
            out.append(res.episode.spec)
    return out


def certified_eval_for(cfg: Any) -> list[EpisodeSpec]:
    """The certified periodic-evaluation episodes of a `DQNConfig` run (`Trainer(eval_specs=...)`; `firenav
    train` passes them): cfg.eval_episodes episodes spread over cfg.eval_coverages like `eval_plan`, each
    certified by the oracle (`certified_eval_specs`: fire seeds from EVAL_SEED_BASE, below the benchmark's).
    [] for a generated building per episode (no fixed building to certify on: the trainer then plays raw
    seeds). Cached under `cache_dir()` like any certified list."""
    from firenav.bench.protocol import load_building, plan_fingerprint

    if cfg.scenario == "generated":
        return []
    n = int(cfg.eval_episodes)
    covs = [float(cfg.eval_coverages[i % len(cfg.eval_coverages)]) for i in range(n)]
    building = load_building(cfg.scenario)
    flare = (cfg.env_kwargs or {}).get("flareups")
    key = json.dumps(
        {"v": CERTIFY_VERSION, "plan": plan_fingerprint(building), "scenario": str(cfg.scenario), "covs": covs}
        | {"max_steps": int(cfg.max_steps), "flareups": flare},
        sort_keys=True,
    )
    path = cache_dir() / f"eval-{hashlib.sha256(key.encode()).hexdigest()[:16]}.json"
    if path.exists():
        try:
            with open(path, encoding="utf-8") as f:
                return [
                    EpisodeSpec(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})
                    for d in json.load(f)
                ]
        except (OSError, ValueError, TypeError):
            pass  # a damaged cache entry: certify again
    specs = certified_eval_specs(
        building,
        covs,
        {"flareups": flare} if flare is not None else None,
        int(cfg.max_steps),
        scenario=str(cfg.scenario),
    )
    try:
        from dataclasses import asdict

        from firenav.io import atomic_write_json

        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(path, [asdict(sp) for sp in specs])
    except OSError:
        pass  # a read-only home: the run folder keeps its copy (eval_episodes.json)
    return specs


TRAIN_PROTOCOL_SEED_BASE = 1_000_000
"""Training pools use certified protocols with protocol seeds from here on (benchmarks use small protocol
seeds, 0 by default), so no benchmark episode is ever trained on."""


def training_pool(
    scenario: str,
    coverage: tuple[float, float],
    episodes_per_level: int = 64,
    levels: int = 8,
    seed: int = 0,
    max_steps: int = 400,
    flareups: int | None = None,
    workers: int = 1,
    progress: bool = False,
) -> list[EpisodeSpec]:
    """Oracle-certified training episodes of a fixed building (`DQNConfig.train_episodes = 'certified'`):
    `levels` coverage levels evenly over `coverage`, `episodes_per_level` slots each, certified like a
    benchmark protocol with protocol seed TRAIN_PROTOCOL_SEED_BASE + seed (cached like any certified list, so
    the oracle's cost is paid once per building and seed). Unfilled slots are left out."""
    from firenav.bench.protocol import Protocol, resolve

    lo, hi = float(coverage[0]), float(coverage[1])
    if not 0.0 <= lo <= hi <= 1.0:
        raise ValueError(f"training pool coverage must satisfy 0 <= lo <= hi <= 1, got {coverage!r}")
    if levels < 1 or episodes_per_level < 1:
        raise ValueError(
            f"training pool needs levels >= 1 and episodes_per_level >= 1, got {levels}, {episodes_per_level}"
        )
    covs = tuple(sorted({round(float(c), 3) for c in np.linspace(lo, hi, int(levels))}))
    proto, building = resolve(
        Protocol(
            scenario=scenario,
            coverages=covs,
            episodes=int(episodes_per_level),
            seed=TRAIN_PROTOCOL_SEED_BASE + int(seed),
            max_steps=int(max_steps),
            flareups=flareups,
            max_draws=16,
            max_replacements=2,
        )
    )
    cs = load_or_certify(proto, building, workers=workers, progress=progress)
    return [e.spec for level in cs.levels for e in level]


def training_pool_for(cfg: Any) -> list[EpisodeSpec]:
    """The certified training pool of a `DQNConfig` / `PPOConfig` (`train_episodes='certified'`; [] otherwise): its
    scenario, coverage range, `train_pool_per_level`, seed, max_steps and flare-ups; 2 worker processes. For
    scenario 'generated' (PPO): the pool across `train_pool_buildings` generated buildings
    (`generated_training_pool`, (building, episode) pairs)."""
    if getattr(cfg, "train_episodes", "random") != "certified":
        return []
    if cfg.scenario == "generated":  # a pool across generated buildings: (building, episode) pairs
        pool = generated_training_pool(
            tuple(cfg.coverage),
            buildings=int(cfg.train_pool_buildings),
            episodes_per_building=int(cfg.train_pool_per_building),
            seed=int(cfg.seed),
            max_steps=int(cfg.max_steps),
            flareups=(getattr(cfg, "env_kwargs", None) or {}).get("flareups"),
            generator=dict(cfg.generator),
        )
        if not pool:
            raise ValueError("no certified training episode in the generated buildings")
        return pool
    pool = training_pool(
        cfg.scenario,
        tuple(cfg.coverage),
        episodes_per_level=int(cfg.train_pool_per_level),
        seed=int(cfg.seed),
        max_steps=int(cfg.max_steps),
        flareups=cfg.env_kwargs.get("flareups"),
        workers=min(2, os.cpu_count() or 1),
    )
    if not pool:
        raise ValueError(f"no certified training episode for scenario {cfg.scenario!r}")
    return pool


# --- a certified pool across generated buildings ------------------------------------------------------------

GEN_POOL_BUILDING_SEED_BASE = 5_000_000
"""Generator seeds of the cross-building training pool's buildings: building i is `generate_building(seed=
GEN_POOL_BUILDING_SEED_BASE + i)`. Far from every plan anything is evaluated on (the paper building is generator
seed 1, the held-out plans of the generalisation study 90001-90003), so no evaluation plan is trained on."""


def generated_pool_protocol(
    building: Building,
    index: int,
    coverages: tuple[float, ...],
    episodes: int,
    seed: int = 0,
    max_steps: int = 400,
    flareups: int | None = None,
) -> Protocol:
    """The certified protocol of building `index` of a cross-building pool: ONE coverage level,
    coverages[index % len(coverages)], with `episodes` slots (so the building's episodes have `episodes` distinct
    targets, and the pool's buildings cycle through the levels), protocol seed TRAIN_PROTOCOL_SEED_BASE + seed
    (never a benchmark's), the training pool's caps (16 draws, 2 replacements). Plan and fire fingerprints are
    stamped as `bench.protocol.resolve` does, so the list is cached by fingerprint like any certified list."""
    from dataclasses import replace

    from firenav.bench.protocol import Protocol, fire_fingerprint, plan_fingerprint

    proto = Protocol(
        scenario=building.name,  # a label: the building itself is passed along (never loaded by name)
        coverages=(float(coverages[int(index) % len(coverages)]),),
        episodes=int(episodes),
        seed=TRAIN_PROTOCOL_SEED_BASE + int(seed),
        max_steps=int(max_steps),
        flareups=flareups,
        max_draws=16,
        max_replacements=2,
    )
    proto.validate()
    return replace(proto, plan_sha256=plan_fingerprint(building), fire_sha256=fire_fingerprint(proto))


def generated_pool_cache() -> Path:
    """Where the cross-building pool's certified lists are cached: `cache_dir()/generated/`, one file per
    building and protocol (kept apart from the benchmark lists, whose look-up scans its folder for slices)."""
    return cache_dir() / "generated"


def generated_training_pool(
    coverage: tuple[float, float],
    buildings: int = 96,
    episodes_per_building: int = 8,
    levels: int = 8,
    seed: int = 0,
    max_steps: int = 400,
    flareups: int | None = None,
    generator: dict[str, Any] | None = None,
    progress: bool = False,
    time_limit_s: float | None = None,
    cache: bool = True,
) -> list[tuple[Building, EpisodeSpec]]:
    """Oracle-certified training episodes across `buildings` generated buildings (`PPOConfig.scenario='generated'`
    with `train_episodes='certified'`): (building, episode) pairs for `FireVectorEnv.set_episode_pool`.

    Building i is `generate_building(seed=GEN_POOL_BUILDING_SEED_BASE + i, **generator)` (the paper building's
    3 x 21 x 41 by default); its episodes are certified on `generated_pool_protocol` (one of `levels` coverage
    levels evenly over `coverage`, cycling with i; `episodes_per_building` slots). Each building's list is
    cached under `generated_pool_cache()`, so the oracle's cost (about 1 s an episode) is paid once; the pool is
    a function of its arguments alone. `time_limit_s` (pre-certifying in the background) stops after the
    building that passes it, returning the buildings done; unfilled slots are left out."""
    from firenav.world.generator import generate_building

    lo, hi = float(coverage[0]), float(coverage[1])
    if not 0.0 <= lo <= hi <= 1.0:
        raise ValueError(f"training pool coverage must satisfy 0 <= lo <= hi <= 1, got {coverage!r}")
    for name, v in (("buildings", buildings), ("episodes_per_building", episodes_per_building), ("levels", levels)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"generated training pool: {name} must be an int >= 1, got {v!r}")
    gen = dict(generator or {"floors": 3, "height": 21, "width": 41})
    if "seed" in gen:
        raise ValueError("generated training pool: the generator's seed is the pool's (building i: base + i)")
    covs = tuple(sorted({round(float(c), 3) for c in np.linspace(lo, hi, int(levels))}))
    folder = generated_pool_cache()
    t0 = time.perf_counter()
    out: list[tuple[Building, EpisodeSpec]] = []
    done = 0
    for i in range(int(buildings)):
        bld = generate_building(seed=GEN_POOL_BUILDING_SEED_BASE + i, **gen)
        proto = generated_pool_protocol(bld, i, covs, episodes_per_building, seed, max_steps, flareups)
        fp = protocol_fingerprint(proto)
        path = folder / f"{fp[:16]}.json"
        cs = None
        if path.exists():
            try:
                cs = CertifiedSet.load(path)
                if cs.fingerprint != fp:
                    cs = None
            except CertifyError:
                cs = None  # a damaged cache entry is recomputed
        if cs is None:
            cs = certify(proto, bld)
            if cache:
                try:
                    folder.mkdir(parents=True, exist_ok=True)
                    cs.save(path)
                except OSError:
                    pass  # a read-only home: recomputed next time
        out.extend((bld, e.spec) for level in cs.levels for e in level)
        done += 1
        if progress:
            print(
                f"generated pool: building {i + 1}/{buildings} ({bld.name}, coverage {proto.coverages[0]}): "
                f"{sum(len(lv) for lv in cs.levels)}/{episodes_per_building} certified, {len(out)} episodes, "
                f"{time.perf_counter() - t0:.0f} s",
                flush=True,
            )
        if time_limit_s is not None and time.perf_counter() - t0 >= float(time_limit_s):
            break
    return out
