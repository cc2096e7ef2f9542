"""Numba kernels of the fire, heat and smoke cellular automaton.

State per env (batch-first arrays [B, F, H, W]): `fuel` (MJ left), `burn` (UNBURNT / BURNING / BURNT_OUT),
`temp` (gas temperature, deg C; walls hold their surface temperature), `smoke` (extinction coefficient, 1/m).
The fire never reads the agent. Its randomness is counter-based: the draw for cell i at fire step t of an
episode with key s is `uniform(s, t, i)`, so any step can be recomputed on its own and envs stay independent.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from firenav.world.cells import FLOOR_AREA, OPEN_TO_GAS, SMOKE_VENT, CellKind

UNBURNT = np.uint8(0)
BURNING = np.uint8(1)
BURNT_OUT = np.uint8(2)

# indices into FireParams.as_array()
P_DT_S = 0
P_AMBIENT_C = 1
P_FLAME_C = 2
P_HRR_MW_PER_M2 = 3
P_IGNITION_C = 4
P_FLAME_HEATING = 5
P_HEAT_DIFFUSION = 6
P_HEAT_LOSS = 7
P_WALL_HEATING = 8
P_BUOYANCY = 9
P_SPREAD_PROB = 10
P_SPREAD_UP_PROB = 11
P_SPREAD_DOWN_PROB = 12
P_HEAT_IGNITION_PROB = 13
P_SOOT_K_PER_S = 14
P_SMOKE_DIFFUSION = 15
P_SMOKE_LEAK = 16
P_EXIT_VENT = 17
P_SMOKE_MAX = 18

_K_WALL = np.uint8(CellKind.WALL)
_K_WINDOW = np.uint8(CellKind.WINDOW)
_K_UP = np.uint8(CellKind.STAIRS_UP)
_K_DOWN = np.uint8(CellKind.STAIRS_DOWN)
_K_EXIT = np.uint8(CellKind.EXIT)

GAS_OPEN = OPEN_TO_GAS.copy()
AREA = FLOOR_AREA.copy()
VENT = SMOKE_VENT.copy()
#: relative ease of ignition by kind (doors are solid timber, exits mostly non-combustible)
IGNITABILITY = np.zeros(len(CellKind), dtype=np.float64)
IGNITABILITY[CellKind.FLOOR] = 1.0
IGNITABILITY[CellKind.DOOR] = 0.6
IGNITABILITY[CellKind.FURNITURE] = 1.4
IGNITABILITY[CellKind.STAIRS_UP] = 1.0
IGNITABILITY[CellKind.STAIRS_DOWN] = 1.0
IGNITABILITY[CellKind.EXIT] = 0.3

_DR = np.array([-1, 0, 1, 0], dtype=np.int64)
_DC = np.array([0, 1, 0, -1], dtype=np.int64)


@nb.njit(inline="always")
def _mix64(z: np.uint64) -> np.uint64:
    # splitmix64 finaliser: a fast, well-tested 64-bit hash
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@nb.njit(inline="always")
def uniform(key: np.uint64, t: np.int64, i: np.int64) -> float:
    """Counter-based U[0, 1) draw for (episode key, fire step, cell index)."""
    z = _mix64(key + np.uint64(t) * np.uint64(0x9E3779B97F4A7C15))
    z = _mix64(z ^ (np.uint64(i) * np.uint64(0xD1B54A32D192ED03)))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@nb.njit(cache=True, nogil=True)
def burning_fraction(kind: np.ndarray, burn: np.ndarray) -> float:
    """Fraction of floor area (non-wall, non-window cells) that is burning, for one env [F, H, W]."""
    n_area = 0
    n_burn = 0
    for f in range(kind.shape[0]):
        for r in range(kind.shape[1]):
            for c in range(kind.shape[2]):
                if AREA[kind[f, r, c]]:
                    n_area += 1
                    if burn[f, r, c] == BURNING:
                        n_burn += 1
    return n_burn / max(n_area, 1)


@nb.njit(cache=True, nogil=True)
def fire_step_one(
    kind: np.ndarray,
    fuel: np.ndarray,
    burn: np.ndarray,
    temp: np.ndarray,
    smoke: np.ndarray,
    scratch_burn: np.ndarray,
    scratch_temp: np.ndarray,
    scratch_smoke: np.ndarray,
    key: np.uint64,
    t: np.int64,
    coverage_target: float,
    cell_area_m2: float,
    p: np.ndarray,
    coverage_before: float,
) -> float:
    """Advance one env's fire by one step, in place; returns the burning fraction after it.

    Spread is gated off while `coverage_before` (the burning fraction at the start of the step) >= target.
    """
    nf, nh, nw = kind.shape
    scratch_burn[:] = burn
    scratch_temp[:] = temp
    scratch_smoke[:] = smoke
    ob, ot, os_ = scratch_burn, scratch_temp, scratch_smoke  # old state
    gate = coverage_before < coverage_target
    n_area = 0
    n_burning = 0
    amb = p[P_AMBIENT_C]
    dt = p[P_DT_S]
    d_t = p[P_HEAT_DIFFUSION]
    d_s = p[P_SMOKE_DIFFUSION]
    buoy = p[P_BUOYANCY]
    burn_mj = p[P_HRR_MW_PER_M2] * cell_area_m2 * dt
    heat_loss = 1.0 - (1.0 - p[P_HEAT_LOSS]) ** dt
    leak = 1.0 - (1.0 - p[P_SMOKE_LEAK]) ** dt
    vent = 1.0 - (1.0 - p[P_EXIT_VENT]) ** dt
    flame_w = 1.0 - (1.0 - p[P_FLAME_HEATING]) ** dt
    soot = p[P_SOOT_K_PER_S] * dt
    smax = p[P_SMOKE_MAX]
    lam = p[P_SPREAD_PROB]
    lam_up = p[P_SPREAD_UP_PROB]
    lam_down = p[P_SPREAD_DOWN_PROB]
    qtab = np.empty(6)
    for i in range(6):
        qtab[i] = (1.0 - lam) ** i
    for f in range(nf):
        for r in range(nh):
            for c in range(nw):
                k = kind[f, r, c]
                T = ot[f, r, c]
                if not GAS_OPEN[k]:
                    # walls and windows: the surface follows the gas beside it but passes no heat through
                    s = 0.0
                    n = 0
                    for h in range(4):
                        r1 = r + _DR[h]
                        c1 = c + _DC[h]
                        if 0 <= r1 < nh and 0 <= c1 < nw and GAS_OPEN[kind[f, r1, c1]]:
                            s += ot[f, r1, c1]
                            n += 1
                    if n > 0:
                        T = T + p[P_WALL_HEATING] * (s / n - T)
                    temp[f, r, c] = T - heat_loss * (T - amb)
                    smoke[f, r, c] = 0.0
                    continue
                # open cell: exchange heat and smoke with open neighbours; windows count as smoke sinks (K = 0)
                dT = 0.0
                dS = 0.0
                n_fire = 0
                for h in range(4):
                    r1 = r + _DR[h]
                    c1 = c + _DC[h]
                    if r1 < 0 or r1 >= nh or c1 < 0 or c1 >= nw:
                        continue
                    k1 = kind[f, r1, c1]
                    if GAS_OPEN[k1]:
                        dT += d_t * (ot[f, r1, c1] - T)
                        dS += d_s * (os_[f, r1, c1] - os_[f, r, c])
                        if ob[f, r1, c1] == BURNING:
                            n_fire += 1
                    elif k1 == _K_WINDOW:
                        dS -= d_s * os_[f, r, c]
                # stairwell link: same (r, c) one floor up (from ^) or down (from v); hot gas and smoke rise
                p_up_fire = 0.0
                if k == _K_UP and f + 1 < nf and kind[f + 1, r, c] == _K_DOWN:
                    Tu = ot[f + 1, r, c]
                    dT += d_t * (Tu - T) - buoy * max(T - Tu, 0.0)
                    dS += d_s * (os_[f + 1, r, c] - os_[f, r, c]) - buoy * os_[f, r, c]
                    if ob[f + 1, r, c] == BURNING:
                        p_up_fire = lam_down
                elif k == _K_DOWN and f >= 1 and kind[f - 1, r, c] == _K_UP:
                    Tl = ot[f - 1, r, c]
                    dT += d_t * (Tl - T) + buoy * max(Tl - T, 0.0)
                    dS += d_s * (os_[f - 1, r, c] - os_[f, r, c]) + buoy * os_[f - 1, r, c]
                    if ob[f - 1, r, c] == BURNING:
                        p_up_fire = lam_up
                b0 = ob[f, r, c]
                T_new = T + dT - heat_loss * (T - amb)
                S_new = os_[f, r, c] + dS
                if b0 == BURNING:
                    T_new += flame_w * (p[P_FLAME_C] - T)
                    S_new += soot
                    fu = fuel[f, r, c] - burn_mj
                    if fu <= 0.0:
                        fu = 0.0
                        burn[f, r, c] = BURNT_OUT
                    fuel[f, r, c] = fu
                elif b0 == UNBURNT and fuel[f, r, c] > 0.0 and gate and (n_fire > 0 or p_up_fire > 0.0 or T > p[P_IGNITION_C]):
                    q = qtab[n_fire] * (1.0 - p_up_fire)
                    if T > p[P_IGNITION_C]:
                        q *= 1.0 - p[P_HEAT_IGNITION_PROB]
                    pr = (1.0 - q) * IGNITABILITY[k]
                    if uniform(key, t, (f * nh + r) * nw + c) < pr:
                        burn[f, r, c] = BURNING
                if k == _K_EXIT:
                    S_new -= vent * S_new
                S_new -= leak * S_new
                temp[f, r, c] = min(max(T_new, amb), p[P_FLAME_C])
                smoke[f, r, c] = min(max(S_new, 0.0), smax)
                if AREA[k]:
                    n_area += 1
                    if burn[f, r, c] == BURNING:
                        n_burning += 1
    return n_burning / max(n_area, 1)


@nb.njit(cache=True, nogil=True)
def ignite_cluster(kind: np.ndarray, fuel: np.ndarray, burn: np.ndarray, f: int, r: int, c: int, radius: int) -> int:
    """Set every unburnt fuelled cell within Chebyshev `radius` of (f, r, c) burning. Returns how many."""
    nf, nh, nw = kind.shape
    n = 0
    for r1 in range(max(r - radius, 0), min(r + radius + 1, nh)):
        for c1 in range(max(c - radius, 0), min(c + radius + 1, nw)):
            if burn[f, r1, c1] == UNBURNT and fuel[f, r1, c1] > 0.0 and AREA[kind[f, r1, c1]]:
                burn[f, r1, c1] = BURNING
                n += 1
    return n


@nb.njit(cache=True, nogil=True)
def advance_one(
    kind, fuel, burn, temp, smoke, sb, st, ss, key, t0, n_steps, coverage_target, cell_area_m2, p, flareups, n_flareups,
    coverage_before,
):
    """Run `n_steps` fire steps from fire step t0, applying flare-ups scheduled for those steps.

    flareups: int64 [K, 5] rows (fire_step, floor, row, col, radius); only the first n_flareups are used.
    A flare-up ignites at the start of its step, ignoring the coverage gate (it is sudden).
    `coverage_before` is the burning fraction now. Returns (t0 + n_steps, burning fraction after).
    """
    t = t0
    cov = coverage_before
    for _ in range(n_steps):
        flared = False
        for j in range(n_flareups):
            if flareups[j, 0] == t:
                flared |= ignite_cluster(kind, fuel, burn, flareups[j, 1], flareups[j, 2], flareups[j, 3], flareups[j, 4]) > 0
        if flared:
            cov = burning_fraction(kind, burn)
        cov = fire_step_one(kind, fuel, burn, temp, smoke, sb, st, ss, key, t, coverage_target, cell_area_m2, p, cov)
        t += 1
    return t, cov


@nb.njit(cache=True, nogil=True, parallel=True)
def advance_batch(kind, fuel, burn, temp, smoke, sb, st, ss, keys, t, n_steps, active, coverage_target, cell_area_m2, p, flareups, n_flareups, cov):
    """`advance_one` for every env b with active[b]; t[b] and cov[b] (burning fraction) are updated in place."""
    for b in nb.prange(kind.shape[0]):
        if active[b]:
            t[b], cov[b] = advance_one(
                kind[b], fuel[b], burn[b], temp[b], smoke[b], sb[b], st[b], ss[b], keys[b], t[b], n_steps,
                coverage_target[b], cell_area_m2, p, flareups[b], n_flareups[b], cov[b],
            )


@nb.njit(cache=True, nogil=True)
def develop_one(kind, fuel, burn, temp, smoke, sb, st, ss, key, coverage_target, stop_fraction, max_steps, cell_area_m2, p) -> np.int64:
    """Warm-up: step the fire from its ignitions until coverage >= stop_fraction (or max_steps). Returns steps run."""
    t = np.int64(0)
    empty = np.zeros((0, 5), dtype=np.int64)
    cov = burning_fraction(kind, burn)
    while t < max_steps and cov < stop_fraction:
        t, cov = advance_one(kind, fuel, burn, temp, smoke, sb, st, ss, key, t, 1, coverage_target, cell_area_m2, p, empty, 0, cov)
    return t
