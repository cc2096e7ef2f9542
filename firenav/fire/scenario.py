"""Episode fire scenarios: ignitions, development to the requested coverage, and flare-ups.

An episode's fire is a pure function of (building, EpisodeSpec, FireScenario): nothing the agent does
changes it. `init_fire` builds the state at agent step 0; the env and `fire_rollout` then advance it with the
same kernels, so an oracle can replay the whole future exactly.

Coverage: `coverage` c is the fraction of floor area (every cell that is not wall or window) burning once the
fire has developed. Ignitions (about 10 c of them, at random, at least 3 cells from start and target) are
developed before the agent starts until `initial_fraction * c` burns; during the episode the fire keeps
growing while coverage < c and stops spreading (but keeps burning, consuming fuel and burning out) while it
is >= c, so measured coverage settles at c to within a step's growth; flare-ups add sudden ignitions on top.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from firenav.fire import kernels as K
from firenav.fire.params import FireParams
from firenav.world.cells import FLOOR_AREA
from firenav.world.geodesic import shortest_cell_path


@dataclass(frozen=True)
class FireScenario:
    """How an episode's fire starts and evolves."""

    coverage: float = 0.5
    """Requested burning fraction of floor area once developed, in [0, 1]; 0 means no fire."""
    initial_fraction: float = 0.5
    """Fraction of `coverage` already burning when the agent starts (the rest develops during the episode)."""
    ignitions: int | None = None
    """Number of ignition points; None: max(1, round(10 * coverage))."""
    flareups: int = 2
    """Sudden new ignitions during the episode."""
    flareup_on_route: bool = True
    """Place flare-ups on the start-to-target shortest route as it stood at agent step 0 (stales one-shot plans),
    only where a detour remains (see `_schedule_flareups`)."""
    flareup_radius: int = 0
    """Chebyshev radius of the cluster a flare-up ignites."""
    flareup_window: tuple[int, int] = (3, 60)
    """Agent steps within which flare-ups happen (inclusive bounds; on-route ones also before the agent could
    have walked past the spot)."""
    fire_steps_per_agent_step: int = 1
    """Fire steps (of FireParams.dt_s seconds each) per agent step."""
    max_warmup_steps: int = 2000
    """Cap on fire steps spent developing the fire before the agent starts."""
    params: FireParams = field(default_factory=FireParams)
    """Physical constants."""

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.coverage) <= 1.0:
            raise ValueError(f"fire_coverage must be in [0, 1], got {self.coverage!r}")
        if not 0.0 <= float(self.initial_fraction) <= 1.0:
            raise ValueError(f"initial_fraction must be in [0, 1], got {self.initial_fraction!r}")
        if self.ignitions is not None and self.ignitions < 0:
            raise ValueError(f"ignitions must be >= 0, got {self.ignitions!r}")
        if self.flareups < 0:
            raise ValueError(f"flareups must be >= 0, got {self.flareups!r}")
        if int(self.fire_steps_per_agent_step) < 1:
            raise ValueError(f"fire_steps_per_agent_step must be an int >= 1, got {self.fire_steps_per_agent_step!r}")
        lo, hi = self.flareup_window
        if not 0 <= lo <= hi:
            raise ValueError(f"flareup_window must be (lo, hi) with 0 <= lo <= hi, got {self.flareup_window!r}")

    def with_coverage(self, coverage: float) -> FireScenario:
        from dataclasses import replace

        return replace(self, coverage=float(coverage))


@dataclass(frozen=True)
class EpisodeSpec:
    """Everything that fixes one episode: where the agent starts, where it must go, and the fire's seed."""

    start: tuple[int, int, int]
    target: tuple[int, int, int]
    heading: int
    seed: int
    coverage: float


MAX_FLAREUPS = 8


@dataclass
class FireInit:
    """Fire state at agent step 0 plus its schedule."""

    fuel: np.ndarray
    burn: np.ndarray
    temp: np.ndarray
    smoke: np.ndarray
    key: np.uint64
    t0: int
    """Fire steps already run (warm-up); the next fire step index."""
    flareups: np.ndarray
    """int64 [MAX_FLAREUPS, 5] (fire_step, floor, row, col, radius); unused rows have fire_step -1."""
    n_flareups: int


def episode_key(seed: int) -> np.uint64:
    """64-bit key of an episode's counter-based fire randomness."""
    ss = np.random.SeedSequence([int(seed) & (2**63 - 1), 0xF12E])
    return np.uint64(ss.generate_state(1, dtype=np.uint64)[0])


@dataclass
class FirePrep:
    """An episode's fire between `prepare_fire` (ignitions laid) and `finish_fire` (developed, flare-ups
    scheduled). `fuel` has the start's and target's neighbourhoods emptied for the warm-up."""

    kind: np.ndarray
    cell_m: float
    spec: EpisodeSpec
    scenario: FireScenario
    fuel: np.ndarray
    burn: np.ndarray
    temp: np.ndarray
    smoke: np.ndarray
    key: np.uint64
    rng: np.random.Generator
    protected: np.ndarray
    saved_fuel: np.ndarray


def init_fire(kind: np.ndarray, cell_m: float, spec: EpisodeSpec, scenario: FireScenario) -> FireInit:
    """Ignite, develop and schedule the fire of one episode (deterministic in spec.seed)."""
    prep = prepare_fire(kind, cell_m, spec, scenario)
    if isinstance(prep, FireInit):
        return prep
    sb, st, ss = np.empty_like(prep.burn), np.empty_like(prep.temp), np.empty_like(prep.smoke)
    t0 = int(
        K.develop_one(
            prep.kind,
            K.neighbour_masks(prep.kind),
            prep.fuel,
            prep.burn,
            prep.temp,
            prep.smoke,
            sb,
            st,
            ss,
            prep.key,
            float(spec.coverage),
            scenario.initial_fraction * float(spec.coverage),
            scenario.max_warmup_steps,
            float(cell_m) ** 2,
            scenario.params.as_array(),
        )
    )
    return finish_fire(prep, t0)


def init_fires(jobs: list[tuple[np.ndarray, float, EpisodeSpec, FireScenario]]) -> list[FireInit]:
    """`init_fire` of many episodes, their warm-ups developed together by one batched kernel (threads when
    there are several): the same FireInit for each as `init_fire` gives, faster when there are many."""
    preps = [prepare_fire(*job) for job in jobs]
    todo = [i for i, pr in enumerate(preps) if isinstance(pr, FirePrep)]
    t0s: dict[int, int] = {}
    if todo:
        import numba

        first = preps[todo[0]]
        shape = (len(todo),) + first.kind.shape
        kind = np.empty(shape, np.uint8)
        nbr = np.empty(shape, np.uint16)
        fuel = np.empty(shape, np.float32)
        burn = np.empty(shape, np.uint8)
        temp = np.empty(shape, np.float32)
        smoke = np.empty(shape, np.float32)
        keys = np.empty(len(todo), np.uint64)
        cov = np.empty(len(todo))
        stop = np.empty(len(todo))
        area = np.empty(len(todo))
        for j, i in enumerate(todo):
            pr = preps[i]
            if (
                pr.kind.shape != first.kind.shape
                or pr.scenario.params != first.scenario.params
                or pr.scenario.max_warmup_steps != first.scenario.max_warmup_steps
            ):
                raise ValueError("init_fires: every job needs the same building shape, FireParams and max_warmup_steps")
            kind[j], nbr[j] = pr.kind, K.neighbour_masks(pr.kind)
            fuel[j], burn[j], temp[j], smoke[j] = pr.fuel, pr.burn, pr.temp, pr.smoke
            keys[j] = pr.key
            cov[j] = float(pr.spec.coverage)
            stop[j] = pr.scenario.initial_fraction * cov[j]
            area[j] = float(pr.cell_m) ** 2
        # longest warm-ups (highest coverage) first, handed out one at a time: threads stay balanced
        order = np.argsort(-stop, kind="stable").astype(np.int64)
        out = np.zeros(len(todo), np.int64)
        with numba.parallel_chunksize(1):
            K.develop_batch(
                len(todo),
                order,
                kind,
                nbr,
                fuel,
                burn,
                temp,
                smoke,
                keys,
                cov,
                stop,
                int(first.scenario.max_warmup_steps),
                area,
                first.scenario.params.as_array(),
                out,
            )
        for j, i in enumerate(todo):
            pr = preps[i]
            pr.fuel, pr.burn, pr.temp, pr.smoke = fuel[j], burn[j], temp[j], smoke[j]
            t0s[i] = int(out[j])
    return [finish_fire(pr, t0s[i]) if isinstance(pr, FirePrep) else pr for i, pr in enumerate(preps)]


def prepare_fire(kind: np.ndarray, cell_m: float, spec: EpisodeSpec, scenario: FireScenario) -> FirePrep | FireInit:
    """Lay an episode's ignitions (the warm-up is still to run); a FireInit straight away when there is no fire."""
    kind = np.ascontiguousarray(kind, dtype=np.uint8)
    shape = kind.shape
    fuel0, ignitable = _static_maps(kind, float(cell_m))
    fuel = fuel0.copy()
    burn = np.zeros(shape, dtype=np.uint8)
    temp = np.full(shape, scenario.params.ambient_c, dtype=np.float32)
    smoke = np.zeros(shape, dtype=np.float32)
    key = episode_key(spec.seed)
    flare = np.full((MAX_FLAREUPS, 5), -1, dtype=np.int64)
    cov = float(spec.coverage)
    if cov <= 0.0:
        return FireInit(fuel, burn, temp, smoke, key, 0, flare, 0)
    rng = np.random.default_rng([int(spec.seed) & (2**63 - 1), 0x16A1])
    start = np.asarray(spec.start)
    target = np.asarray(spec.target)
    # ignition candidates (see _static_maps), away from the agent's start and the target
    cand = ignitable.copy()
    for f, r, c in (start, target):
        cand[f, max(r - 3, 0) : r + 4, max(c - 3, 0) : c + 4] = False
    idx = np.flatnonzero(cand)
    n_ign = scenario.ignitions if scenario.ignitions is not None else max(1, int(round(10 * cov)))
    n_ign = min(n_ign, idx.size)
    if n_ign > 0:
        chosen = rng.choice(idx, size=n_ign, replace=False)
        burn.reshape(-1)[chosen] = K.BURNING
    # the agent starts, and the person waits, out of the flames: their cells and neighbours cannot ignite
    # while the fire develops (no fuel during the warm-up); afterwards the fire may reach them
    protected = np.zeros(shape, dtype=bool)
    for f, r, c in (start, target):
        protected[f, max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = True
    saved_fuel = fuel[protected].copy()
    fuel[protected] = 0.0
    return FirePrep(kind, float(cell_m), spec, scenario, fuel, burn, temp, smoke, key, rng, protected, saved_fuel)


_STATIC_MAPS: dict = {}


def _static_maps(kind: np.ndarray, cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Per layout, memoised (read-only): the initial fuel map, and where fires may start: fuelled floor area of
    furnished rooms (fires start in contents, not in corridors: see world.zones), or all fuelled floor area
    in a layout without rooms."""
    key = (kind.shape, kind.tobytes(), cell_m)
    hit = _STATIC_MAPS.get(key)
    if hit is None:
        fuel = K.fuel_map(kind, cell_m)
        cand = FLOOR_AREA[kind] & (fuel > 0)
        rooms = cand & ((K.neighbour_masks(kind) & K.M_CIRCULATION) == 0)
        if rooms.any():
            cand = rooms
        fuel.flags.writeable = False
        cand.flags.writeable = False
        hit = _STATIC_MAPS[key] = (fuel, cand)
        while len(_STATIC_MAPS) > 64:  # generated scenarios bring a new layout per episode
            _STATIC_MAPS.pop(next(iter(_STATIC_MAPS)))
    return hit


def finish_fire(prep: FirePrep, t0: int) -> FireInit:
    """The developed fire (after `t0` warm-up steps) with its fuel restored and its flare-ups scheduled."""
    fuel = prep.fuel
    fuel[prep.protected] = prep.saved_fuel
    flare = np.full((MAX_FLAREUPS, 5), -1, dtype=np.int64)
    n_fl = min(prep.scenario.flareups, MAX_FLAREUPS)
    if n_fl:
        start = np.asarray(prep.spec.start)
        target = np.asarray(prep.spec.target)
        flare, n_fl = _schedule_flareups(prep.kind, fuel, prep.burn, start, target, t0, prep.scenario, prep.rng, n_fl)
    return FireInit(fuel, prep.burn, prep.temp, prep.smoke, prep.key, int(t0), flare, n_fl)


def _cluster(shape: tuple[int, ...], cell: np.ndarray, radius: int) -> np.ndarray:
    m = np.zeros(shape, dtype=bool)
    f, r, c = (int(x) for x in cell)
    m[f, max(r - radius, 0) : r + radius + 1, max(c - radius, 0) : c + radius + 1] = True
    return m


def _schedule_flareups(kind, fuel, burn, start, target, t0, scenario, rng, n_fl):
    """Flare-up rows (fire_step, floor, row, col, radius).

    On-route flare-ups land on the route that was shortest (avoiding the fire) at step 0, somewhere the agent
    would reach after the flare-up, at least 3 cells from both ends and outside the start's and the target's
    rooms (zones, see `world.zones`), and only where a detour remains around
    the flare-up and the fire at step 0: they stale a one-shot plan without sealing the target off. Where no
    such cell exists (or flareup_on_route is False) the flare-up lands on a random fuelled cell instead.
    """
    from firenav.world.geodesic import UNREACHABLE, distance_field

    shape = kind.shape
    k = int(scenario.fire_steps_per_agent_step)
    lo, hi = scenario.flareup_window
    flare = np.full((MAX_FLAREUPS, 5), -1, dtype=np.int64)
    blocked = burn == K.BURNING
    route = None
    if scenario.flareup_on_route:
        route = shortest_cell_path(kind, start, target, blocked=blocked)
    away = np.ones(shape, dtype=bool)  # flare-ups keep 3 cells from start and target, and out of their rooms
    for f, r, c in (start, target):
        away[f, max(r - 3, 0) : r + 4, max(c - 3, 0) : c + 4] = False
    from firenav.world.zones import zone_labels

    zones, _ = zone_labels(kind)
    for cell in (start, target):
        z = zones[tuple(cell)]
        if z >= 0:
            away &= zones != z
    free = np.flatnonzero(FLOOR_AREA[kind] & (fuel > 0) & (burn == K.UNBURNT) & away)
    n = 0
    for _ in range(n_fl):
        cell = None
        if route is not None and len(route) > 8:
            # early enough that a follower of the route has not passed the spot yet
            step = int(rng.integers(lo, max(lo, min(hi, len(route) - 6)) + 1))
            cand = np.arange(max(3, step + 2), len(route) - 3)
            rng.shuffle(cand)
            for i in cand[:12]:
                if not away[tuple(route[i])]:
                    continue
                trial = blocked | _cluster(shape, route[i], scenario.flareup_radius)
                if distance_field(kind, target[None, :], trial)[tuple(start)] < UNREACHABLE:
                    cell = route[i]
                    break
        else:
            step = int(rng.integers(lo, hi + 1))
        if cell is None:
            if free.size == 0:
                continue
            cell = np.array(np.unravel_index(int(rng.choice(free)), shape))
        blocked = blocked | _cluster(shape, cell, scenario.flareup_radius)
        flare[n] = (t0 + step * k, int(cell[0]), int(cell[1]), int(cell[2]), scenario.flareup_radius)
        n += 1
    return flare, n


@dataclass
class FireTimeline:
    """The whole fire of an episode, one slice per agent step (index 0 = when the agent starts)."""

    burn: np.ndarray
    """uint8 [T + 1, F, H, W]."""
    temp: np.ndarray
    """float32 [T + 1, F, H, W]."""
    smoke: np.ndarray
    """float32 [T + 1, F, H, W]."""


def fire_rollout(
    kind: np.ndarray, cell_m: float, spec: EpisodeSpec, scenario: FireScenario, agent_steps: int
) -> FireTimeline:
    """Replay an episode's fire for `agent_steps` agent steps, exactly as the env produces it."""
    if hasattr(scenario, "rollout"):  # a scenario with its own fire (firenav.wildfire.scenario.WildfireScenario)
        return scenario.rollout(kind, cell_m, spec, agent_steps)
    init = init_fire(kind, cell_m, spec, scenario)
    kind = np.ascontiguousarray(kind, dtype=np.uint8)
    p = scenario.params.as_array()
    k = int(scenario.fire_steps_per_agent_step)
    shape = (agent_steps + 1,) + kind.shape
    burn = np.empty(shape, dtype=np.uint8)
    temp = np.empty(shape, dtype=np.float32)
    smoke = np.empty(shape, dtype=np.float32)
    fuel, b, T, S = init.fuel, init.burn, init.temp, init.smoke
    sb, st, ss = np.empty_like(b), np.empty_like(T), np.empty_like(S)
    t = init.t0
    cov = K.burning_fraction(kind, b)
    nbr = K.neighbour_masks(kind)
    burn[0], temp[0], smoke[0] = b, T, S
    for i in range(1, agent_steps + 1):
        t, cov = K.advance_one(
            kind,
            nbr,
            fuel,
            b,
            T,
            S,
            sb,
            st,
            ss,
            init.key,
            t,
            k,
            spec.coverage,
            float(cell_m) ** 2,
            p,
            init.flareups,
            init.n_flareups,
            cov,
        )
        burn[i], temp[i], smoke[i] = b, T, S
    return FireTimeline(burn, temp, smoke)
