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

    def with_coverage(self, coverage: float) -> "FireScenario":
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


def init_fire(kind: np.ndarray, cell_m: float, spec: EpisodeSpec, scenario: FireScenario) -> FireInit:
    """Ignite, develop and schedule the fire of one episode (deterministic in spec.seed)."""
    p = scenario.params.as_array()
    area_m2 = float(cell_m) ** 2
    kind = np.ascontiguousarray(kind, dtype=np.uint8)
    shape = kind.shape
    fuel = K.fuel_map(kind, cell_m)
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
    # ignition candidates: fuelled floor area of furnished rooms (fires start in contents, not in corridors:
    # see world.zones), away from the agent's start and the target
    cand = FLOOR_AREA[kind] & (fuel > 0)
    rooms = cand & ((K.neighbour_masks(kind) & K.M_CIRCULATION) == 0)
    if rooms.any():
        cand = rooms
    for f, r, c in (start, target):
        cand[f, max(r - 3, 0) : r + 4, max(c - 3, 0) : c + 4] = False
    idx = np.flatnonzero(cand)
    n_ign = scenario.ignitions if scenario.ignitions is not None else max(1, int(round(10 * cov)))
    n_ign = min(n_ign, idx.size)
    if n_ign > 0:
        chosen = rng.choice(idx, size=n_ign, replace=False)
        burn.reshape(-1)[chosen] = K.BURNING
    sb, st, ss = np.empty_like(burn), np.empty_like(temp), np.empty_like(smoke)
    # the agent starts, and the person waits, out of the flames: their cells and neighbours cannot ignite
    # while the fire develops (no fuel during the warm-up); afterwards the fire may reach them
    protected = np.zeros(shape, dtype=bool)
    for f, r, c in (start, target):
        protected[f, max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = True
    saved_fuel = fuel[protected].copy()
    fuel[protected] = 0.0
    t0 = int(
        K.develop_one(
            kind, K.neighbour_masks(kind), fuel, burn, temp, smoke, sb, st, ss, key, cov, scenario.initial_fraction * cov,
            scenario.max_warmup_steps, area_m2, p,
        )
    )
    fuel[protected] = saved_fuel
    n_fl = min(scenario.flareups, MAX_FLAREUPS)
    if n_fl:
        flare, n_fl = _schedule_flareups(kind, fuel, burn, start, target, t0, scenario, rng, n_fl)
    return FireInit(fuel, burn, temp, smoke, key, t0, flare, n_fl)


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


def fire_rollout(kind: np.ndarray, cell_m: float, spec: EpisodeSpec, scenario: FireScenario, agent_steps: int) -> FireTimeline:
    """Replay an episode's fire for `agent_steps` agent steps, exactly as the env produces it."""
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
            kind, nbr, fuel, b, T, S, sb, st, ss, init.key, t, k, spec.coverage, float(cell_m) ** 2, p, init.flareups,
            init.n_flareups, cov,
        )
        burn[i], temp[i], smoke[i] = b, T, S
    return FireTimeline(burn, temp, smoke)
