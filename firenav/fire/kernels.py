"""Numba kernels of the fire, heat and smoke cellular automaton.

State per env (batch-first arrays [B, F, H, W]): `fuel` (MJ left), `burn` (UNBURNT / BURNING / BURNT_OUT),
`temp` (gas temperature, deg C; walls hold their surface temperature), `smoke` (extinction coefficient, 1/m).
The fire never reads the agent. Its randomness is counter-based: the draw for cell i at fire step t of an
episode with key s is `uniform(s, t, i)`, so any step can be recomputed on its own and envs stay independent.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from firenav.world.cells import CIRCULATION_IGNITABILITY, FLOOR_AREA, FUEL_MJ_PER_M2, OPEN_TO_GAS, SMOKE_VENT, CellKind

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

#: smoke below this extinction coefficient (1/m) is set to 0. Visibility S = 3 / K (Jin; reference
#: fire-and-safety.md) is then 3,000 km, so nothing that reads smoke can tell; the fire and heat never read it.
SMOKE_FLOOR_PER_M = 1e-6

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


# bits of the static neighbour mask (see `neighbour_masks`)
M_OPEN_N, M_OPEN_E, M_OPEN_S, M_OPEN_W = 1, 2, 4, 8
M_SELF_OPEN = 16
M_SELF_EXIT = 32
M_WINDOWS_SHIFT = 6  # bits 6-7: number of window neighbours (0..3)
M_CIRCULATION = 256  # bit 8: a circulation cell (corridor, hall, stairwell: little fuel, hard to ignite)


def neighbour_masks(kind: np.ndarray) -> np.ndarray:
    """uint16 [F, H, W] static per building: which 4-neighbours are open to gas (bits 0-3, N E S W), whether
    the cell itself is (bit 4) and is an exit (bit 5), how many windows border it (bits 6-7), and whether it
    is a circulation cell (bit 8, see `world.zones.circulation_mask`)."""
    from firenav.world.zones import circulation_mask

    kind = np.ascontiguousarray(kind, dtype=np.uint8)
    key = (kind.shape, kind.tobytes())
    hit = _NBR_CACHE.get(key)
    if hit is None:
        hit = _neighbour_masks(kind, circulation_mask(kind))
        _NBR_CACHE[key] = hit
        while len(_NBR_CACHE) > _STATIC_CACHE_SIZE:
            _NBR_CACHE.pop(next(iter(_NBR_CACHE)))
    return hit.copy()  # a 5 KB copy keeps the memo safe from callers that change their array


#: per-layout memo of the static maps (a reset asks for them several times; generated scenarios bring a new
#: building per episode, so the memo is bounded)
_STATIC_CACHE_SIZE = 64
_NBR_CACHE: dict = {}


@nb.njit(cache=True, nogil=True)
def _neighbour_masks(kind: np.ndarray, circulation: np.ndarray) -> np.ndarray:
    nf, nh, nw = kind.shape
    out = np.zeros(kind.shape, np.uint16)
    for f in range(nf):
        for r in range(nh):
            for c in range(nw):
                m = 0
                nwin = 0
                for h in range(4):
                    r1 = r + _DR[h]
                    c1 = c + _DC[h]
                    if 0 <= r1 < nh and 0 <= c1 < nw:
                        k1 = kind[f, r1, c1]
                        if GAS_OPEN[k1]:
                            m |= 1 << h
                        elif k1 == _K_WINDOW:
                            nwin += 1
                k = kind[f, r, c]
                if GAS_OPEN[k]:
                    m |= M_SELF_OPEN
                if k == _K_EXIT:
                    m |= M_SELF_EXIT
                m |= min(nwin, 3) << M_WINDOWS_SHIFT
                if circulation[f, r, c]:
                    m |= M_CIRCULATION
                out[f, r, c] = m
    return out


@nb.njit(cache=True, nogil=True, inline="always")
def _flush(k: float) -> float:
    return k if k >= SMOKE_FLOOR_PER_M else 0.0


@nb.njit(cache=True, nogil=True)
def _packed_burn(i, iu, ie, isd, iw, m_f, b_f):
    """Cell i's burn state (bits 0-1) with its count of burning open 4-neighbours (bits 2-4), branch-free so
    the copy of the old burn state vectorises and pass 3 needs no neighbour loads (same index rules as
    `_gas_cell`)."""
    m = m_f[i]
    cnt = (
        (np.uint8(m & 1) & np.uint8(b_f[iu] == BURNING))
        + (np.uint8((m >> 1) & 1) & np.uint8(b_f[ie] == BURNING))
        + (np.uint8((m >> 2) & 1) & np.uint8(b_f[isd] == BURNING))
        + (np.uint8((m >> 3) & 1) & np.uint8(b_f[iw] == BURNING))
    )
    return np.uint8(b_f[i] | (cnt << np.uint8(2)))


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _gas_cell(i, iu, ie, isd, iw, m_f, b_f, t_f, s_f, t_o, s_o, consts):
    """Heat and smoke of flat cell i from the old state; iu / ie / isd / iw index its N / E / S / W neighbours.

    A neighbour that is not open to gas (or off the grid) has a zero mask bit, so its index only has to be
    in bounds: its value is multiplied by 0. Indices are unsigned so numba emits no negative-index
    wraparound, which would turn the loads into gathers (measured: 5x slower than the vectorised loop).
    """
    amb, d_t, d_s, heat_loss, wall_w, flame_w, flame, leak_keep, vent, soot, smax = consts
    one = np.float32(1.0)
    m = np.int32(m_f[i])
    wn = np.float32(m & 1)
    we = np.float32((m >> 1) & 1)
    ws = np.float32((m >> 2) & 1)
    ww = np.float32((m >> 3) & 1)
    is_open = np.float32((m >> 4) & 1)
    is_exit = np.float32((m >> 5) & 1)
    nwin = np.float32((m >> 6) & 3)
    T = t_f[i]
    S = s_f[i]
    n_open = wn + we + ws + ww
    exchange = wn * t_f[iu] + we * t_f[ie] + ws * t_f[isd] + ww * t_f[iw] - n_open * T
    burning = np.float32((b_f[i] & 3) == BURNING)  # b_f packs the neighbour count above bit 1
    # open cell: exchange with open neighbours, heat towards flame temperature while burning;
    # wall / window surface: follows the gas beside it, passes nothing through
    t_new = T + is_open * (d_t * exchange + burning * flame_w * (flame - T)) + (one - is_open) * wall_w * exchange
    t_new = t_new - heat_loss * (t_new - amb)
    t_o[i] = min(max(t_new, amb), flame)
    s_exchange = wn * s_f[iu] + we * s_f[ie] + ws * s_f[isd] + ww * s_f[iw] - (n_open + nwin) * S  # windows: K = 0
    s_new = (S + d_s * s_exchange + burning * soot) * (one - vent * is_exit) * leak_keep
    s_new = min(max(s_new, np.float32(0.0)), smax)
    # flush traces below SMOKE_FLOOR_PER_M to 0: the diffusion front otherwise leaves float32 denormals
    # (K ~ 1e-38), which cost CPUs ~100x per operation and made this pass 1.5x slower while smoke spreads
    s_o[i] = is_open * np.float32(s_new >= np.float32(SMOKE_FLOOR_PER_M)) * s_new


@nb.njit(cache=True, nogil=True, error_model="numpy")
def fire_step_one(
    kind: np.ndarray,
    nbr: np.ndarray,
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

    `nbr` is `neighbour_masks(kind)`. Spread is gated off while `coverage_before` (the burning fraction at
    the start of the step) >= target. Three passes over the old state: heat and smoke (dense, vectorised),
    stairwell exchange (the few stairs cells), burning and ignition. All passes index the [F, H, W] arrays
    flat (cell i = (f * H + r) * W + c, the same index the random draws use), so every array must be
    C-contiguous (as the env's batch slices and `init_fire`'s arrays are): `ravel` of any other layout is a
    copy, and the step would be lost. The scratch arrays come back holding packed values, not a state.
    """
    nf, nh, nw = kind.shape
    # flat views: the old state (scratch) and the new state (in place); explicit loops copy it 5x faster
    # than slice assignment, which goes through numba's generic (overlap-checking) path
    k_f = kind.ravel()
    m_f = nbr.ravel()
    fu_f = fuel.ravel()
    ob = scratch_burn.ravel()
    ot = scratch_temp.ravel()
    os_ = scratch_smoke.ravel()
    nb_f = burn.ravel()
    t_o = temp.ravel()
    s_o = smoke.ravel()
    for i in range(k_f.size):
        ot[i] = t_o[i]
        os_[i] = s_o[i]
    n = np.uint64(k_f.size)
    unw = np.uint64(nw)
    one_u = np.uint64(1)
    floor_n = np.uint64(nh * nw)
    # old burn state, packed with each cell's count of burning open neighbours (see _packed_burn)
    if n > 2 * unw:
        for ii in range(nw, k_f.size - nw):
            i = np.uint64(ii)
            ob[i] = _packed_burn(i, i - unw, i + one_u, i + unw, i - one_u, m_f, nb_f)
    for j in range(min(unw, n)):
        for i in (j, n - one_u - j):
            iu = i - unw if i >= unw else i
            isd = i + unw if i + unw < n else i
            ie = i + one_u if i + one_u < n else i
            iw = i - one_u if i >= one_u else i
            ob[i] = _packed_burn(i, iu, ie, isd, iw, m_f, nb_f)
    gate = coverage_before < coverage_target
    dt = p[P_DT_S]
    amb = p[P_AMBIENT_C]
    d_t = p[P_HEAT_DIFFUSION]
    d_s = p[P_SMOKE_DIFFUSION]
    buoy = p[P_BUOYANCY]
    burn_mj = p[P_HRR_MW_PER_M2] * cell_area_m2 * dt
    # float32 constants keep pass 1 in float32 (twice the SIMD width)
    consts = (
        np.float32(amb),
        np.float32(d_t),
        np.float32(d_s),
        np.float32(1.0 - (1.0 - p[P_HEAT_LOSS]) ** dt),
        np.float32(p[P_WALL_HEATING]),
        np.float32(1.0 - (1.0 - p[P_FLAME_HEATING]) ** dt),
        np.float32(p[P_FLAME_C]),
        np.float32((1.0 - p[P_SMOKE_LEAK]) ** dt),
        np.float32(1.0 - (1.0 - p[P_EXIT_VENT]) ** dt),
        np.float32(p[P_SOOT_K_PER_S] * dt),
        np.float32(p[P_SMOKE_MAX]),
    )
    # pass 1: heat and smoke everywhere. Interior cells (all but the first and last grid rows) take their
    # neighbours at i -+ W and i -+ 1 in one branch-free loop; a row's first / last cell then reads the
    # previous / next row's cell, and a floor's first / last row the other floor's, always with a zero
    # mask bit (the grid edge is closed), so the result is the same as clamping.
    if n > 2 * unw:
        # (an int64 loop cast to uint64, and _gas_cell left to LLVM's inliner rather than numba's
        # inline="always": both measured to be what lets this loop vectorise)
        for ii in range(nw, k_f.size - nw):
            i = np.uint64(ii)
            _gas_cell(i, i - unw, i + one_u, i + unw, i - one_u, m_f, ob, ot, os_, t_o, s_o, consts)
    for j in range(min(unw, n)):  # first row of the first floor, last row of the last floor: clamp
        for i in (j, n - one_u - j):
            iu = i - unw if i >= unw else i
            isd = i + unw if i + unw < n else i
            ie = i + one_u if i + one_u < n else i
            iw = i - one_u if i >= one_u else i
            _gas_cell(i, iu, ie, isd, iw, m_f, ob, ot, os_, t_o, s_o, consts)
    # pass 2: stairwells link (k, r, c) '^' with (k + 1, r, c) 'v'; hot gas and smoke rise
    for il in range(n - floor_n if n > floor_n else 0):
        iu = il + floor_n
        if k_f[il] == _K_UP and k_f[iu] == _K_DOWN:
            Tl = ot[il]
            Tu = ot[iu]
            q = d_t * (Tu - Tl) - buoy * max(Tl - Tu, 0.0)  # heat into the lower cell
            t_o[il] = min(max(t_o[il] + q, amb), p[P_FLAME_C])
            t_o[iu] = min(max(t_o[iu] - q, amb), p[P_FLAME_C])
            Sl = os_[il]
            Su = os_[iu]
            qs = d_s * (Su - Sl) - buoy * Sl
            s_o[il] = _flush(min(max(s_o[il] + qs, 0.0), p[P_SMOKE_MAX]))
            s_o[iu] = _flush(min(max(s_o[iu] - qs, 0.0), p[P_SMOKE_MAX]))
    # pass 3: burning cells consume fuel; fuelled cells beside fire (or in hot gas) may ignite
    lam = p[P_SPREAD_PROB]
    lam_up = p[P_SPREAD_UP_PROB]
    lam_down = p[P_SPREAD_DOWN_PROB]
    t_ign = p[P_IGNITION_C]
    q_heat = 1.0 - p[P_HEAT_IGNITION_PROB]
    qtab = np.empty(6)
    for i in range(6):
        qtab[i] = (1.0 - lam) ** i
    n_area = 0
    n_burning = 0
    for i in range(n):
        m = m_f[i]
        if not (m & M_SELF_OPEN):
            continue
        n_area += 1
        b0 = ob[i] & 3
        if b0 == BURNING:
            fu = fu_f[i] - burn_mj
            if fu <= 0.0:
                fu_f[i] = 0.0
                nb_f[i] = BURNT_OUT
            else:
                fu_f[i] = fu
                n_burning += 1
            continue
        if b0 != UNBURNT or not gate or fu_f[i] <= 0.0:
            continue
        n_fire = ob[i] >> 2
        k = k_f[i]
        p_stair = 0.0
        if k == _K_UP and i + floor_n < n and k_f[i + floor_n] == _K_DOWN and (ob[i + floor_n] & 3) == BURNING:
            p_stair = lam_down
        elif k == _K_DOWN and i >= floor_n and k_f[i - floor_n] == _K_UP and (ob[i - floor_n] & 3) == BURNING:
            p_stair = lam_up
        hot = ot[i] > t_ign
        if n_fire == 0 and p_stair == 0.0 and not hot:
            continue
        q = qtab[n_fire] * (1.0 - p_stair)
        if hot:
            q *= q_heat
        ign = IGNITABILITY[k] * (CIRCULATION_IGNITABILITY if m & M_CIRCULATION else 1.0)
        if uniform(key, t, np.int64(i)) < (1.0 - q) * ign:
            nb_f[i] = BURNING
            n_burning += 1
    return n_burning / max(n_area, 1)


def fuel_map(kind: np.ndarray, cell_m: float, nbr: np.ndarray | None = None) -> np.ndarray:
    """float32 [F, H, W] initial fuel, MJ: by kind, with circulation cells at CIRCULATION_FUEL_MJ_PER_M2."""
    from firenav.world.cells import CIRCULATION_FUEL_MJ_PER_M2

    nbr = neighbour_masks(kind) if nbr is None else nbr
    per_m2 = np.where((nbr & M_CIRCULATION) != 0, CIRCULATION_FUEL_MJ_PER_M2, FUEL_MJ_PER_M2[kind])
    return (per_m2 * float(cell_m) ** 2).astype(np.float32)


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
    kind, nbr, fuel, burn, temp, smoke, sb, st, ss, key, t0, n_steps, coverage_target, cell_area_m2, p, flareups, n_flareups,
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
        cov = fire_step_one(kind, nbr, fuel, burn, temp, smoke, sb, st, ss, key, t, coverage_target, cell_area_m2, p, cov)
        t += 1
    return t, cov


@nb.njit(cache=True, nogil=True)
def develop_one(kind, nbr, fuel, burn, temp, smoke, sb, st, ss, key, coverage_target, stop_fraction, max_steps, cell_area_m2, p) -> np.int64:
    """Warm-up: step the fire from its ignitions until coverage >= stop_fraction (or max_steps). Returns steps run."""
    t = np.int64(0)
    empty = np.zeros((0, 5), dtype=np.int64)
    cov = burning_fraction(kind, burn)
    while t < max_steps and cov < stop_fraction:
        t, cov = advance_one(kind, nbr, fuel, burn, temp, smoke, sb, st, ss, key, t, 1, coverage_target, cell_area_m2, p, empty, 0, cov)
    return t
