"""Wildfire episodes: parameters, per-pair travel times, ignitions, warm-up, spot fires and the rollout.

An episode's fire is a pure function of (terrain, EpisodeSpec, WildfireScenario), as in buildings:
`init_wildfire` builds the state at agent step 0 and `wildfire_rollout` replays the whole episode with the same
kernels the env steps (a test checks them against each other step by step), returning the building fire's
`FireTimeline`, so the oracle and the one-shot planners run unchanged. `WildfireScenario.rollout` is the hook
`firenav.fire.scenario.fire_rollout` calls for a scenario that brings its own fire.

Coverage: for a wildfire, `coverage` c is the fraction of burnable area the fire has reached (burning or burnt
out). Grass fronts flame for seconds, so the fraction *burning* at any moment is a thin band and could never
reach 0.5; the reached fraction is what the wildland literature calls the burned area. About 3 c ignitions (at
least 1), at least 6 cells from start and target and, in a wind, in the upwind third of the terrain,
develop before the agent starts until initial_fraction * c
has been reached; spread then continues while the reached fraction is below c and stops (the fronts burn out)
once it is at c. Spot fires (the flare-ups: embers thrown ahead of the front) land on the route that was
shortest at step 0, where a detour remains, like the building's flare-ups.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from firenav.fire.kernels import BURNING, UNBURNT
from firenav.fire.scenario import MAX_FLAREUPS, EpisodeSpec, FireTimeline
from firenav.wildfire import kernels as WK
from firenav.wildfire.fuels import HEAT_CONTENT_MJ_KG, RothermelParams, rothermel, wind_factor
from firenav.wildfire.terrain import Terrain

#: Alexandridis et al. (2008) constants: wind c1, c2 (V in m/s) and slope a (slope angle in degrees)
ALEX_C1 = 0.045
ALEX_C2 = 0.131
ALEX_A = 0.078
#: smoke: mass-specific extinction 8700 m^2/kg (FDS default) and soot yield of wood 0.015 g/g (fire-and-safety.md)
SOOT_EXTINCTION_M2_KG = 8700.0
SOOT_YIELD = 0.015
SPREAD_MODELS = ("rothermel", "alexandridis")


@dataclass(frozen=True)
class WildfireParams:
    """Constants of the wildland fire, heat and smoke model (SI units)."""

    dt_s: float = 1.0
    """Seconds per fire step (no rate of spread may exceed cell_m / dt_s: one cell per step)."""
    wind_m_s: float = 3.0
    """Midflame wind speed, m/s (Rothermel's U; smoke drifts at it too)."""
    wind_from_deg: float = 270.0
    """Direction the wind blows from, degrees clockwise from north (270: a west wind, blowing east)."""
    moisture: float = 0.06
    """Dead fuel moisture content, fraction of dry weight (6 %: a dry summer afternoon)."""
    spread_model: str = "rothermel"
    """'rothermel': R = R0 (1 + phi_w + phi_s) with the wind and slope components along each spread direction
    (Rothermel 1972; no wind or slope gain backing or downhill); 'alexandridis': R = R0 exp(c1 V)
    exp(c2 V (cos theta - 1)) exp(a theta_s) (Alexandridis et al. 2008's wind and slope factors on the rate)."""
    heterogeneity: float = 0.3
    """Standard deviation of the log of a per-cell rate factor of mean 1 (fuel and moisture patchiness), drawn
    from the episode seed; 0 for uniform fuel."""
    ambient_c: float = 20.0
    """Ambient air temperature, deg C."""
    flame_c: float = 800.0
    """Temperature a burning cell's exposure relaxes to, deg C (wildland flames 800-1000 C)."""
    flame_heating: float = 0.5
    """Fraction of the gap to flame temperature a burning cell closes per fire step."""
    heat_diffusion: float = 0.08
    """Heat exchange weight per 4-neighbour per fire step."""
    heat_loss: float = 0.3
    """Fraction of the excess over ambient lost per fire step (open air: the plume rises away from head height)."""
    smoke_diffusion: float = 0.06
    """Smoke exchange weight per 4-neighbour per fire step."""
    smoke_decay: float = 0.02
    """Fraction of smoke lost per fire step (lofted above head height)."""
    smoke_max: float = 20.0
    """Cap on the extinction coefficient, 1/m."""
    mixing_height_m: float = 10.0
    """Depth of the air layer near the ground that a burning cell's soot mixes into, m."""
    agent_step_s: float = 4.0
    """Seconds per agent step (a 5 m cell walked at 1.25 m/s); a whole number of fire steps."""

    def __post_init__(self) -> None:
        if self.dt_s <= 0:
            raise ValueError(f"WildfireParams.dt_s must be > 0, got {self.dt_s}")
        if self.wind_m_s < 0 or not math.isfinite(self.wind_m_s):
            raise ValueError(f"WildfireParams.wind_m_s must be a finite number >= 0, got {self.wind_m_s}")
        if not 0.0 < self.moisture < 1.0:
            raise ValueError(f"WildfireParams.moisture must be a fraction in (0, 1), got {self.moisture}")
        if self.spread_model not in SPREAD_MODELS:
            raise ValueError(f"WildfireParams.spread_model must be one of {SPREAD_MODELS}, got {self.spread_model!r}")
        if self.heterogeneity < 0:
            raise ValueError(f"WildfireParams.heterogeneity must be >= 0, got {self.heterogeneity}")
        if not 0.0 <= self.flame_heating <= 1.0:
            raise ValueError(f"WildfireParams.flame_heating must be in [0, 1], got {self.flame_heating}")
        for name in ("heat_diffusion", "heat_loss", "smoke_diffusion", "smoke_decay"):
            if getattr(self, name) < 0:
                raise ValueError(f"WildfireParams.{name} must be >= 0, got {getattr(self, name)}")
        k = self.agent_step_s / self.dt_s
        if k < 1 or abs(k - round(k)) > 1e-9:
            raise ValueError(
                f"WildfireParams.agent_step_s ({self.agent_step_s}) must be a whole number (>= 1) of dt_s ({self.dt_s})"
            )

    @property
    def fire_steps_per_agent_step(self) -> int:
        return int(round(self.agent_step_s / self.dt_s))

    def wind_vector(self) -> tuple[float, float]:
        """Unit vector (row, col) the wind blows towards (rows grow southwards, columns eastwards)."""
        th = math.radians(self.wind_from_deg)
        return math.cos(th), -math.sin(th)

    def kernel_array(self, cell_m: float) -> np.ndarray:
        """float64 [NUM_Q] for the kernels (`kernels.Q_*`), transport sub-steps chosen so every heat and smoke
        update is a convex combination."""
        wr, wc = self.wind_vector()
        adv = self.wind_m_s * self.dt_s / float(cell_m) * (abs(wr) + abs(wc))
        total = max(4 * self.heat_diffusion + self.heat_loss, 4 * self.smoke_diffusion + self.smoke_decay) + adv
        n = max(1, math.ceil(total / 0.95))
        q = np.zeros(WK.NUM_Q)
        q[WK.Q_DT_S] = self.dt_s
        q[WK.Q_AMBIENT_C] = self.ambient_c
        q[WK.Q_FLAME_C] = self.flame_c
        q[WK.Q_FLAME_HEATING] = 1.0 - (1.0 - self.flame_heating) ** (1.0 / n)
        q[WK.Q_HEAT_DIFFUSION] = self.heat_diffusion / n
        q[WK.Q_HEAT_LOSS] = self.heat_loss / n
        q[WK.Q_SMOKE_DIFFUSION] = self.smoke_diffusion / n
        q[WK.Q_SMOKE_DECAY] = self.smoke_decay / n
        q[WK.Q_SMOKE_MAX] = self.smoke_max
        q[WK.Q_ADV_ROW] = self.wind_m_s * wr * self.dt_s / float(cell_m) / n
        q[WK.Q_ADV_COL] = self.wind_m_s * wc * self.dt_s / float(cell_m) / n
        q[WK.Q_SUBSTEPS] = n
        return q

    def rothermel(self) -> RothermelParams:
        hit = self.__dict__.get("_rothermel")
        if hit is None:
            hit = rothermel(self.moisture)
            object.__setattr__(self, "_rothermel", hit)
        return hit


def directional_rates(terrain: Terrain, params: WildfireParams) -> np.ndarray:
    """float64 [8, H, W]: rate of spread (m/s) into each cell from its neighbour in each direction (index d:
    the fire moves by (OFF_R[d], OFF_C[d]) from the neighbour to the cell); 0 where it cannot pass."""
    h, w = terrain.shape
    rp = params.rothermel()
    fuel = terrain.fuel.astype(np.int64)
    r0 = rp.r0_m_s[fuel]
    wr, wc = params.wind_vector()
    v = params.wind_m_s
    elev = terrain.elevation.astype(np.float64)
    out = np.zeros((8, h, w))
    pad = np.pad(elev, 1, mode="edge")
    inside = np.zeros((h + 2, w + 2), bool)
    inside[1:-1, 1:-1] = True
    for d in range(8):
        dr, dc = int(WK.OFF_R[d]), int(WK.OFF_C[d])
        # the source cell of the fire entering (r, c) is (r - dr, c - dc)
        src_e = pad[1 - dr : 1 - dr + h, 1 - dc : 1 - dc + w]
        src_in = inside[1 - dr : 1 - dr + h, 1 - dc : 1 - dc + w]
        run = WK.DIST_CELLS[d] * terrain.cell_m
        tan_slope = (elev - src_e) / run  # uphill positive
        cos_t = (dr * wr + dc * wc) / WK.DIST_CELLS[d]
        if params.spread_model == "rothermel":
            phi_w = wind_factor(rp, v * max(cos_t, 0.0))[fuel]
            phi_s = rp.slope_k[fuel] * np.maximum(tan_slope, 0.0) ** 2  # fuels.slope_factor, per cell
            rate = r0 * (1.0 + phi_w + phi_s)
        else:
            theta_s = np.degrees(np.arctan(tan_slope))
            rate = r0 * math.exp(ALEX_C1 * v) * math.exp(ALEX_C2 * v * (cos_t - 1.0)) * np.exp(ALEX_A * theta_s)
        out[d] = np.where(src_in, rate, 0.0)
    return out


def travel_times(terrain: Terrain, params: WildfireParams, rng: np.random.Generator | None = None) -> np.ndarray:
    """float32 [8, H, W]: seconds for the fire to travel from each neighbour's centre into each cell (inf where it
    cannot), each cell's rates scaled by its heterogeneity factor (drawn from `rng`)."""
    rate = directional_rates(terrain, params)
    if params.heterogeneity > 0 and rng is not None:
        s = params.heterogeneity
        rate = rate * np.exp(s * rng.standard_normal(terrain.shape) - 0.5 * s * s)[None]
    run = (WK.DIST_CELLS * terrain.cell_m)[:, None, None]
    with np.errstate(divide="ignore"):
        tt = np.where(rate > 0, run / np.where(rate > 0, rate, 1.0), np.inf)
    return tt.astype(np.float32)


def _cell_maps(terrain: Terrain, params: WildfireParams) -> tuple[np.ndarray, np.ndarray]:
    """(residence s, soot source 1/m per s) per cell, float32 [H, W]."""
    rp = params.rothermel()
    fuel = terrain.fuel.astype(np.int64)
    resid = rp.residence_s[fuel].astype(np.float32)
    burn_rate = rp.reaction_kw_m2[fuel] / (HEAT_CONTENT_MJ_KG * 1000.0)  # kg/m^2/s of fuel
    soot = SOOT_EXTINCTION_M2_KG * SOOT_YIELD * burn_rate / params.mixing_height_m
    return resid, soot.astype(np.float32)


@dataclass(frozen=True)
class WildfireScenario:
    """How a wildfire episode starts and evolves on one terrain (hashable: the oracle memoises on it)."""

    terrain: Terrain
    """The world (compared by identity)."""
    coverage: float = 0.3
    """Requested reached fraction of burnable area, in [0, 1]; 0 means no fire."""
    params: WildfireParams = field(default_factory=WildfireParams)
    """Physical constants."""
    initial_fraction: float = 0.5
    """Fraction of `coverage` already reached when the agent starts."""
    ignitions: int | None = None
    """Ignition points; None: max(1, round(3 * coverage))."""
    flareups: int = 2
    """Spot fires during the episode."""
    flareup_on_route: bool = True
    """Place spot fires on the start-to-target route that was shortest at step 0 (where a detour remains)."""
    flareup_window: tuple[int, int] = (3, 60)
    """Agent steps within which spot fires land."""
    flareup_radius: int = 1
    """Chebyshev radius of the cluster a spot fire ignites."""
    max_warmup_steps: int = 3000
    """Cap on fire steps spent developing the fire before the agent starts."""

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.coverage) <= 1.0:
            raise ValueError(f"fire_coverage must be in [0, 1], got {self.coverage!r}")
        if not 0.0 <= float(self.initial_fraction) <= 1.0:
            raise ValueError(f"initial_fraction must be in [0, 1], got {self.initial_fraction!r}")
        if self.flareups < 0 or self.flareups > MAX_FLAREUPS:
            raise ValueError(f"flareups must be in 0..{MAX_FLAREUPS}, got {self.flareups!r}")
        lo, hi = self.flareup_window
        if not 0 <= lo <= hi:
            raise ValueError(f"flareup_window must be (lo, hi) with 0 <= lo <= hi, got {self.flareup_window!r}")

    @property
    def fire_steps_per_agent_step(self) -> int:
        return self.params.fire_steps_per_agent_step

    def with_coverage(self, coverage: float) -> WildfireScenario:
        return replace(self, coverage=float(coverage))

    def coverage_profile(self, burn: np.ndarray) -> np.ndarray:
        """float64 [T]: this scenario's coverage (reached fraction of burnable area) of each timeline slice
        `burn` [T, 1, H, W] (the certifier's hook: buildings count the burning fraction of floor area)."""
        burnable = self.terrain.burnable.reshape(-1)
        flat = burn.reshape(burn.shape[0], -1)[:, burnable]
        return (flat != UNBURNT).mean(axis=1) if flat.shape[1] else np.zeros(burn.shape[0])

    def rollout(self, kind: np.ndarray, cell_m: float, spec: EpisodeSpec, agent_steps: int) -> FireTimeline:
        """The `fire_rollout` hook: this scenario's fire for `agent_steps` agent steps."""
        own = self.terrain.building.kind
        if tuple(kind.shape) != tuple(own.shape) or not np.array_equal(kind, own):
            raise ValueError("WildfireScenario.rollout: the building is not this scenario's terrain")
        return wildfire_rollout(self.terrain, spec, self, agent_steps)


@dataclass
class WildfireInit:
    """Fire state at agent step 0 of one env (2-D arrays [H, W] unless noted)."""

    burn: np.ndarray
    temp: np.ndarray
    smoke: np.ndarray
    t_ign: np.ndarray
    arr: np.ndarray
    arr_tt: np.ndarray
    t_out: np.ndarray
    tt: np.ndarray
    """float32 [8, H, W] travel times."""
    resid: np.ndarray
    soot: np.ndarray
    allow: np.ndarray
    """bool: burnable cells."""
    n_reached: int
    n_burnable: int
    t0: int
    spots: np.ndarray
    """int64 [MAX_FLAREUPS, 5] (fire_step, floor, row, col, radius)."""
    n_spots: int


def init_wildfire(terrain: Terrain, spec: EpisodeSpec, scenario: WildfireScenario) -> WildfireInit:
    """Ignite, develop and schedule the fire of one episode (deterministic in spec.seed)."""
    p = scenario.params
    h, w = terrain.shape
    rng = np.random.default_rng([int(spec.seed) & (2**63 - 1), 0x3F1DE])
    tt = travel_times(terrain, p, rng)
    resid, soot = _cell_maps(terrain, p)
    burnable = terrain.burnable.copy()
    burn = np.zeros((h, w), np.uint8)
    temp = np.full((h, w), p.ambient_c, np.float32)
    smoke = np.zeros((h, w), np.float32)
    t_ign = np.full((h, w), np.inf)
    arr = np.full((h, w), np.inf)
    arr_tt = np.zeros((h, w), np.float32)
    t_out = np.full((h, w), np.inf)
    spots = np.full((MAX_FLAREUPS, 5), -1, np.int64)
    n_burnable = int(burnable.sum())
    init = WildfireInit(
        burn, temp, smoke, t_ign, arr, arr_tt, t_out, tt, resid, soot, burnable, 0, n_burnable, 0, spots, 0
    )
    cov = float(spec.coverage)
    if cov <= 0.0 or n_burnable == 0:
        return init
    start = np.asarray(spec.start)[1:]
    target = np.asarray(spec.target)[1:]
    rr, cc = np.mgrid[0:h, 0:w]
    far = np.ones((h, w), bool)
    for r, c in (start, target):
        far &= np.maximum(np.abs(rr - r), np.abs(cc - c)) >= 6
    cand = burnable & far
    wr, wc = p.wind_vector()
    if p.wind_m_s > 0.5:
        # fires start in the upwind third of the terrain, so the head fire runs across it towards the crews
        along = rr * wr + cc * wc
        upwind = along <= np.quantile(along[cand], 1.0 / 3.0) if cand.any() else cand
        if (cand & upwind).any():
            cand &= upwind
    idx = np.flatnonzero(cand)
    n_ign = scenario.ignitions if scenario.ignitions is not None else max(1, int(round(3 * cov)))
    n_ign = min(n_ign, idx.size)
    q = p.kernel_array(terrain.cell_m)
    newbuf = np.empty(h * w, np.int64)
    # start and target neighbourhoods do not burn during the warm-up (the agent starts out of the flames)
    protected = np.zeros((h, w), bool)
    for r, c in (start, target):
        protected[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = True
    allow = burnable & ~protected
    n_reached = 0
    for i in rng.choice(idx, size=n_ign, replace=False) if n_ign else []:
        r, c = divmod(int(i), w)
        cross = float(tt[:, r, c].min())
        WK._ignite(r, c, 0.0, cross, burn, t_ign, t_out, resid, newbuf, 0)
        n_reached += 1
    for r, c in zip(*np.nonzero(burn == BURNING), strict=True):
        WK.push_arrivals(int(r), int(c), burn, t_ign, arr, arr_tt, tt, allow)
    st = np.empty((h + 2, w + 2), np.float32)
    ss = np.empty((h + 2, w + 2), np.float32)
    stop = int(math.ceil(scenario.initial_fraction * cov * n_burnable))
    t0, n_reached = WK.develop(
        burn,
        temp,
        smoke,
        st,
        ss,
        newbuf,
        t_ign,
        arr,
        arr_tt,
        t_out,
        tt,
        resid,
        soot,
        allow,
        n_reached,
        n_burnable,
        cov,
        stop,
        scenario.max_warmup_steps,
        q,
    )
    t0 = int(t0)
    # the protected cells become burnable again; fire that reached their edge arrives from now on
    now = t0 * p.dt_s
    for r, c in zip(*np.nonzero(protected & burnable), strict=True):
        best, best_tt = np.inf, 0.0
        for d in range(8):
            r1, c1 = r - WK.OFF_R[d], c - WK.OFF_C[d]
            if 0 <= r1 < h and 0 <= c1 < w and burn[r1, c1] != UNBURNT:
                a = max(t_ign[r1, c1], now) + tt[d, r, c]
                if a < best:
                    best, best_tt = a, tt[d, r, c]
        arr[r, c], arr_tt[r, c] = best, best_tt
    init.allow = burnable
    init.n_reached = int(n_reached)
    init.t0 = t0
    n_fl = scenario.flareups
    if n_fl:
        init.spots, init.n_spots = _schedule_spots(terrain, spec, scenario, burn, t0, rng, n_fl)
    return init


def _schedule_spots(terrain, spec, scenario, burn, t0, rng, n_fl):
    """Spot-fire rows (fire_step, 0, row, col, radius) on the step-0 shortest route, at least 4 cells from both
    ends, early enough that a follower of the route has not passed yet, only where a detour remains; else
    on a random unburnt burnable cell."""
    from firenav.world.geodesic import UNREACHABLE, distance_field, shortest_cell_path

    kind = terrain.building.kind
    k = scenario.fire_steps_per_agent_step
    lo, hi = scenario.flareup_window
    rad = int(scenario.flareup_radius)
    spots = np.full((MAX_FLAREUPS, 5), -1, np.int64)
    blocked = (burn == BURNING)[None]
    start = np.asarray(spec.start)
    target = np.asarray(spec.target)
    route = shortest_cell_path(kind, start, target, blocked=blocked) if scenario.flareup_on_route else None
    h, w = terrain.shape
    free = np.flatnonzero(terrain.burnable & (burn == UNBURNT))
    n = 0
    for _ in range(n_fl):
        cell = None
        if route is not None and len(route) > 10:
            step = int(rng.integers(lo, max(lo, min(hi, len(route) - 6)) + 1))
            cand = np.arange(max(4, step + 2), len(route) - 4)
            rng.shuffle(cand)
            for i in cand[:12]:
                r, c = int(route[i][1]), int(route[i][2])
                trial = blocked.copy()
                trial[0, max(r - rad, 0) : r + rad + 1, max(c - rad, 0) : c + rad + 1] = True
                if distance_field(kind, target[None, :], trial)[tuple(start)] < UNREACHABLE:
                    cell = (r, c)
                    break
        else:
            step = int(rng.integers(lo, hi + 1))
        if cell is None:
            if free.size == 0:
                continue
            cell = divmod(int(rng.choice(free)), w)
        r, c = cell
        blocked = blocked.copy()
        blocked[0, max(r - rad, 0) : r + rad + 1, max(c - rad, 0) : c + rad + 1] = True
        spots[n] = (t0 + step * k, 0, r, c, rad)
        n += 1
    return spots, n


def wildfire_rollout(terrain: Terrain, spec: EpisodeSpec, scenario: WildfireScenario, agent_steps: int) -> FireTimeline:
    """Replay an episode's fire for `agent_steps` agent steps, exactly as the env produces it."""
    init = init_wildfire(terrain, spec, scenario)
    h, w = terrain.shape
    q = scenario.params.kernel_array(terrain.cell_m)
    k = scenario.fire_steps_per_agent_step
    shape = (agent_steps + 1, 1, h, w)
    burn = np.empty(shape, np.uint8)
    temp = np.empty(shape, np.float32)
    smoke = np.empty(shape, np.float32)
    st = np.empty((h + 2, w + 2), np.float32)
    ss = np.empty((h + 2, w + 2), np.float32)
    newbuf = np.empty(h * w, np.int64)
    b, T, S = init.burn, init.temp, init.smoke
    burn[0, 0], temp[0, 0], smoke[0, 0] = b, T, S
    t, n_reached = init.t0, init.n_reached
    for i in range(1, agent_steps + 1):
        t, n_reached = WK.fire_advance(
            b,
            T,
            S,
            st,
            ss,
            newbuf,
            init.t_ign,
            init.arr,
            init.arr_tt,
            init.t_out,
            init.tt,
            init.resid,
            init.soot,
            init.allow,
            n_reached,
            init.n_burnable,
            t,
            k,
            float(spec.coverage),
            init.spots,
            init.n_spots,
            q,
        )
        burn[i, 0], temp[i, 0], smoke[i, 0] = b, T, S
    return FireTimeline(burn, temp, smoke)
