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
import weakref
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from firenav.fire.kernels import BURNING, UNBURNT
from firenav.fire.scenario import MAX_FLAREUPS, EpisodeSpec, FireTimeline
from firenav.wildfire import kernels as WK
from firenav.wildfire.fuels import HEAT_CONTENT_MJ_KG, BedParams, Ellipse, Moisture, as_moisture, bed_lut, ellipse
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
    moisture: float | Mapping[str, float] | Moisture = 0.06
    """Fuel moisture, fractions of dry weight: a mapping d1, d10, d100 (dead 1-h, 10-h, 100-h), lh, lw (live
    herbaceous, woody), or one number for every dead class with the live classes at Scott & Burgan's "low" 60 % /
    90 % (`fuels.DEFAULT_LIVE_HERB`, `DEFAULT_LIVE_WOODY`). Stored as a `fuels.Moisture`. Default 6 %: a dry
    summer afternoon."""
    spread_model: str = "rothermel"
    """'rothermel': Behave's surface fire (Rothermel 1972 / Albini 1976 with the wind limit, the vector sum of
    wind and the local slope, and Anderson's 1983 ellipse, `fuels.ellipse`) in each of the 16 directions;
    'alexandridis': R = R0 exp(c1 V) exp(c2 V (cos theta - 1)) exp(a theta_s) (Alexandridis et al. 2008's wind and
    slope factors on the rate, theta_s the slope along the direction)."""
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
        object.__setattr__(self, "moisture", as_moisture(self.moisture, "WildfireParams.moisture"))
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

    def bed(self) -> BedParams:
        """Every fuel model's bed at this moisture (lookup tables by model number, `fuels.bed_lut`)."""
        return bed_lut(self.moisture)


def cell_ellipses(terrain: Terrain, params: WildfireParams) -> Ellipse:
    """Behave's fire ellipse of every cell [H, W]: its fuel, the wind, and the local slope (the elevation's
    central-difference gradient)."""
    elev = terrain.elevation.astype(np.float64)
    if elev.shape[0] > 1 and elev.shape[1] > 1:
        g_r, g_c = np.gradient(elev, float(terrain.cell_m))
    else:
        g_r = g_c = np.zeros_like(elev)
    tan_s = np.hypot(g_r, g_c)
    with np.errstate(invalid="ignore", divide="ignore"):
        up_r = np.where(tan_s > 0, g_r / np.where(tan_s > 0, tan_s, 1.0), 0.0)
        up_c = np.where(tan_s > 0, g_c / np.where(tan_s > 0, tan_s, 1.0), 0.0)
    wr, wc = params.wind_vector()
    return ellipse(params.bed(), terrain.fuel.astype(np.int64), params.wind_m_s, wr, wc, tan_s, up_r, up_c)


def cell_rates(terrain: Terrain, params: WildfireParams) -> np.ndarray:
    """float64 [N_DIR, H, W]: each cell's own rate of spread (m/s) in each of the kernel's directions (d: the
    fire moving by (OFF_R[d], OFF_C[d])); 0 where it has no fuel."""
    h, w = terrain.shape
    fuel = terrain.fuel.astype(np.int64)
    out = np.zeros((WK.N_DIR, h, w))
    if params.spread_model == "rothermel":
        el = cell_ellipses(terrain, params)
        for d in range(WK.N_DIR):
            er, ec = WK.OFF_R[d] / WK.DIST_CELLS[d], WK.OFF_C[d] / WK.DIST_CELLS[d]
            out[d] = el.rate(er * el.dir_row + ec * el.dir_col)
        return out
    r0 = params.bed().r0_m_s[fuel]
    wr, wc = params.wind_vector()
    v = params.wind_m_s
    pad = np.pad(terrain.elevation.astype(np.float64), 2, mode="edge")
    elev = pad[2:-2, 2:-2]
    for d in range(WK.N_DIR):
        dr, dc = int(WK.OFF_R[d]), int(WK.OFF_C[d])
        ahead = pad[2 + dr : 2 + dr + h, 2 + dc : 2 + dc + w]
        theta_s = np.degrees(np.arctan((ahead - elev) / (WK.DIST_CELLS[d] * terrain.cell_m)))  # uphill positive
        cos_t = (dr * wr + dc * wc) / WK.DIST_CELLS[d]
        out[d] = r0 * math.exp(ALEX_C1 * v) * math.exp(ALEX_C2 * v * (cos_t - 1.0)) * np.exp(ALEX_A * theta_s)
    return out


_RATES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _cached_rates(terrain: Terrain, params: WildfireParams) -> np.ndarray:
    """`cell_rates`, cached per terrain and params (an episode's reset only draws its heterogeneity)."""
    per = _RATES.setdefault(terrain, {})
    hit = per.get(params)
    if hit is None:
        hit = cell_rates(terrain, params)
        hit.setflags(write=False)
        if len(per) > 8:
            per.clear()
        per[params] = hit
    return hit


def travel_times(terrain: Terrain, params: WildfireParams, rng: np.random.Generator | None = None) -> np.ndarray:
    """float32 [N_DIR, H, W]: seconds for the fire to travel from each neighbour's centre into each cell (inf where
    it cannot): half the segment at the source cell's rate in that direction, half at the cell's own (each cell's
    rates scaled by its heterogeneity factor, drawn from `rng`)."""
    rate = _cached_rates(terrain, params)
    if params.heterogeneity > 0 and rng is not None:
        s = params.heterogeneity
        rate = rate * np.exp(s * rng.standard_normal(terrain.shape) - 0.5 * s * s)[None]
    h, w = terrain.shape
    with np.errstate(divide="ignore"):
        inv = np.where(rate > 0, 1.0 / np.where(rate > 0, rate, 1.0), np.inf)
    pad = np.pad(inv, ((0, 0), (2, 2), (2, 2)), constant_values=np.inf)
    tt = np.empty((WK.N_DIR, h, w), np.float32)
    for d in range(WK.N_DIR):
        dr, dc = int(WK.OFF_R[d]), int(WK.OFF_C[d])
        src = pad[d, 2 - dr : 2 - dr + h, 2 - dc : 2 - dc + w]  # the source of the fire entering (r, c)
        tt[d] = 0.5 * WK.DIST_CELLS[d] * terrain.cell_m * (src + inv[d])
    return tt


def _cell_maps(terrain: Terrain, params: WildfireParams) -> tuple[np.ndarray, np.ndarray]:
    """(residence s, soot source 1/m per s) per cell, float32 [H, W]."""
    bed = params.bed()
    fuel = terrain.fuel.astype(np.int64)
    resid = bed.residence_s[fuel].astype(np.float32)
    burn_rate = bed.reaction_kw_m2[fuel] / (HEAT_CONTENT_MJ_KG * 1000.0)  # kg/m^2/s of fuel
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
    """Fire state of one env (2-D arrays [H, W] unless noted): at agent step 0 from `init_wildfire`, and what
    `FireRun` steps."""

    burn: np.ndarray
    temp: np.ndarray
    smoke: np.ndarray
    t_ign: np.ndarray
    arr: np.ndarray
    arr_tt: np.ndarray
    t_out: np.ndarray
    tt: np.ndarray
    """float32 [N_DIR, H, W] travel times."""
    resid: np.ndarray
    soot: np.ndarray
    allow: np.ndarray
    """bool: cells the fire may enter (burnable, less any protected during the warm-up)."""
    n_reached: int
    n_burnable: int
    t0: int
    spots: np.ndarray
    """int64 [MAX_FLAREUPS, 5] (fire_step, floor, row, col, radius)."""
    n_spots: int


class FireRun:
    """The one spread loop: a fire state on a terrain and the kernels that step it (`kernels.fire_advance`, the
    code the env's step kernel runs). `init_wildfire` (ignitions and warm-up), `wildfire_rollout` (the episode's
    replay) and `calibration` (fronts on uniform fuel) all drive their fire through it."""

    def __init__(self, terrain: Terrain, params: WildfireParams, state: WildfireInit) -> None:
        h, w = terrain.shape
        self.params = params
        self.q = params.kernel_array(terrain.cell_m)
        self.state = state
        self._st = np.empty((h + 2, w + 2), np.float32)
        self._ss = np.empty((h + 2, w + 2), np.float32)
        self._newbuf = np.empty(h * w, np.int64)

    @classmethod
    def unlit(cls, terrain: Terrain, params: WildfireParams, tt: np.ndarray) -> FireRun:
        """A fresh state: nothing burning yet, every burnable cell enterable, travel times `tt`."""
        h, w = terrain.shape
        resid, soot = _cell_maps(terrain, params)
        burnable = terrain.burnable.copy()
        state = WildfireInit(
            burn=np.zeros((h, w), np.uint8),
            temp=np.full((h, w), params.ambient_c, np.float32),
            smoke=np.zeros((h, w), np.float32),
            t_ign=np.full((h, w), np.inf),
            arr=np.full((h, w), np.inf),
            arr_tt=np.zeros((h, w), np.float32),
            t_out=np.full((h, w), np.inf),
            tt=tt,
            resid=resid,
            soot=soot,
            allow=burnable,
            n_reached=0,
            n_burnable=int(burnable.sum()),
            t0=0,
            spots=np.full((MAX_FLAREUPS, 5), -1, np.int64),
            n_spots=0,
        )
        return cls(terrain, params, state)

    def ignite(self, cells, t: float = 0.0) -> None:
        """Ignite cells [(row, col), ...] at time t (s) and offer their fire to their neighbours."""
        f = self.state
        cells = [(int(r), int(c)) for r, c in cells]
        for r, c in cells:
            cross = float((f.tt[:, r, c] / WK.DIST_CELLS).min())
            WK._ignite(r, c, float(t), cross, f.burn, f.t_ign, f.t_out, f.resid, self._newbuf, 0)
        f.n_reached += len(cells)
        for r, c in cells:
            WK.push_arrivals(r, c, f.burn, f.t_ign, f.arr, f.arr_tt, f.tt, f.allow)

    def advance(self, n_steps: int, coverage: float) -> None:
        """Run n_steps fire steps (spread while the reached fraction is below `coverage`), spot fires included."""
        f = self.state
        t, n = WK.fire_advance(
            f.burn, f.temp, f.smoke, self._st, self._ss, self._newbuf, f.t_ign, f.arr, f.arr_tt, f.t_out, f.tt,
            f.resid, f.soot, f.allow, f.n_reached, f.n_burnable, f.t0, n_steps, coverage, f.spots, f.n_spots, self.q,
        )  # fmt: skip
        f.t0, f.n_reached = int(t), int(n)

    def develop(self, coverage: float, stop_reached: int, max_steps: int) -> None:
        """Warm-up: step until `stop_reached` cells are reached (or max_steps, or the fire can go no further)."""
        f = self.state
        no_spots = np.zeros((0, 5), dtype=np.int64)  # spot fires are scheduled after the warm-up
        t, n = WK.fire_advance(
            f.burn, f.temp, f.smoke, self._st, self._ss, self._newbuf, f.t_ign, f.arr, f.arr_tt, f.t_out, f.tt,
            f.resid, f.soot, f.allow, f.n_reached, f.n_burnable, 0, max_steps, coverage, no_spots, 0, self.q,
            stop_reached, True,
        )  # fmt: skip
        f.t0, f.n_reached = int(t), int(n)

    def release(self, cells: np.ndarray, allow: np.ndarray) -> None:
        """Make `cells` (bool [H, W]) enterable again (`allow`): fire that reached their edge arrives from now."""
        f = self.state
        f.allow = allow
        idx = np.flatnonzero(cells & allow).astype(np.int64)
        WK.rearm(f.burn, f.t_ign, f.arr, f.arr_tt, f.tt, f.allow, idx, f.t0 * self.params.dt_s)


def init_wildfire(terrain: Terrain, spec: EpisodeSpec, scenario: WildfireScenario) -> WildfireInit:
    """Ignite, develop and schedule the fire of one episode (deterministic in spec.seed)."""
    p = scenario.params
    h, w = terrain.shape
    rng = np.random.default_rng([int(spec.seed) & (2**63 - 1), 0x3F1DE])
    run = FireRun.unlit(terrain, p, travel_times(terrain, p, rng))
    init = run.state
    burnable = init.allow.copy()
    cov = float(spec.coverage)
    if cov <= 0.0 or init.n_burnable == 0:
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
    # start and target neighbourhoods do not burn during the warm-up (the agent starts out of the flames)
    protected = np.zeros((h, w), bool)
    for r, c in (start, target):
        protected[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = True
    init.allow = burnable & ~protected
    picks = rng.choice(idx, size=n_ign, replace=False) if n_ign else []
    run.ignite([divmod(int(i), w) for i in picks], 0.0)
    run.develop(cov, int(math.ceil(scenario.initial_fraction * cov * init.n_burnable)), scenario.max_warmup_steps)
    # the protected cells become burnable again; fire that reached their edge arrives from now on
    run.release(protected, burnable)
    n_fl = scenario.flareups
    if n_fl:
        init.spots, init.n_spots = _schedule_spots(terrain, spec, scenario, init.burn, init.t0, rng, n_fl)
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
    run = FireRun(terrain, scenario.params, init)
    h, w = terrain.shape
    k = scenario.fire_steps_per_agent_step
    shape = (agent_steps + 1, 1, h, w)
    burn = np.empty(shape, np.uint8)
    temp = np.empty(shape, np.float32)
    smoke = np.empty(shape, np.float32)
    burn[0, 0], temp[0, 0], smoke[0, 0] = init.burn, init.temp, init.smoke
    for i in range(1, agent_steps + 1):
        run.advance(k, float(spec.coverage))
        burn[i, 0], temp[i, 0], smoke[i, 0] = init.burn, init.temp, init.smoke
    return FireTimeline(burn, temp, smoke)
