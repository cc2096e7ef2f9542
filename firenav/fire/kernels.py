"""Numba kernels of the fire, heat and smoke cellular automaton.

State per env (batch-first arrays [B, F, H, W]): `fuel` (MJ left), `burn` (UNBURNT / BURNING / BURNT_OUT),
`temp` (gas temperature, deg C; walls hold their surface temperature), `smoke` (extinction coefficient, 1/m).
The fire never reads the agent. Its randomness is counter-based: the draw for cell i at fire step t of an
episode with key s is `uniform(s, t, i)`, so any step can be recomputed on its own and envs stay independent.

Why one file of about 600 lines: one cellular automaton's numba kernels; they call each other inline and their order
of passes is the model, so they stay together.
"""

from __future__ import annotations

from dataclasses import fields

import numba as nb
import numpy as np

from firenav._jit import batch_kernel as _batch_kernel
from firenav.fire.params import FireParams
from firenav.world.cells import CIRCULATION_IGNITABILITY, FLOOR_AREA, FUEL_MJ_PER_M2, OPEN_TO_GAS, SMOKE_VENT, CellKind
from firenav.world.motion import DC as _DC
from firenav.world.motion import DR as _DR
from firenav.world.motion import stairs_partner

UNBURNT = np.uint8(0)
BURNING = np.uint8(1)
BURNT_OUT = np.uint8(2)

# indices into FireParams.as_array(), by field name (the order is the dataclass's: it cannot drift)
_P = {f.name: i for i, f in enumerate(fields(FireParams))}
P_DT_S = _P["dt_s"]
P_AMBIENT_C = _P["ambient_c"]
P_FLAME_C = _P["flame_c"]
P_HRR_MW_PER_M2 = _P["hrr_mw_per_m2"]
P_IGNITION_C = _P["ignition_c"]
P_FLAME_HEATING = _P["flame_heating"]
P_HEAT_DIFFUSION = _P["heat_diffusion"]
P_HEAT_LOSS = _P["heat_loss"]
P_WALL_HEATING = _P["wall_heating"]
P_BUOYANCY = _P["buoyancy"]
P_SPREAD_PROB = _P["spread_prob"]
P_SPREAD_UP_PROB = _P["spread_up_prob"]
P_SPREAD_DOWN_PROB = _P["spread_down_prob"]
P_HEAT_IGNITION_PROB = _P["heat_ignition_prob"]
P_SOOT_K_PER_S = _P["soot_k_per_s"]
P_SMOKE_DIFFUSION = _P["smoke_diffusion"]
P_SMOKE_LEAK = _P["smoke_leak"]
P_EXIT_VENT = _P["exit_vent"]
P_SMOKE_MAX = _P["smoke_max"]
del _P

_K_WALL = np.uint8(CellKind.WALL)
_K_WINDOW = np.uint8(CellKind.WINDOW)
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


@nb.njit(inline="always")
def _mix64(z: np.uint64) -> np.uint64:
    # splitmix64 finaliser: a fast, well-tested 64-bit hash
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@nb.njit(inline="always")
def step_key(key: np.uint64, t: np.int64) -> np.uint64:
    """The part of `uniform` that depends on (episode key, fire step) only: computed once per fire step."""
    return _mix64(key + np.uint64(t) * np.uint64(0x9E3779B97F4A7C15))


@nb.njit(inline="always")
def uniform_at(kt: np.uint64, i: np.int64) -> float:
    """`uniform(key, t, i)` given kt = step_key(key, t)."""
    z = _mix64(kt ^ (np.uint64(i) * np.uint64(0xD1B54A32D192ED03)))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@nb.njit(inline="always")
def uniform(key: np.uint64, t: np.int64, i: np.int64) -> float:
    """Counter-based U[0, 1) draw for (episode key, fire step, cell index)."""
    return uniform_at(step_key(key, t), i)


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
M_STAIR_LOW = 512  # bit 9: a '^' with its paired 'v' on the floor above
M_STAIR_HIGH = 1024  # bit 10: a 'v' with its paired '^' on the floor below
M_STAIR_PAIR = M_STAIR_LOW | M_STAIR_HIGH


def neighbour_masks(kind: np.ndarray) -> np.ndarray:
    """uint16 [F, H, W] static per building: which 4-neighbours are open to gas (bits 0-3, N E S W), whether
    the cell itself is (bit 4) and is an exit (bit 5), how many windows border it (bits 6-7), whether it
    is a circulation cell (bit 8, see `world.zones.circulation_mask`), and whether it is the lower (bit 9) or
    upper (bit 10) cell of a stairwell pair."""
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
                partner = stairs_partner(kind, f, r, c)  # the stairwell's other end (world/motion.py)
                if partner == f + 1:
                    m |= M_STAIR_LOW
                elif partner >= 0:
                    m |= M_STAIR_HIGH
                out[f, r, c] = m
    return out


@nb.njit(cache=True, nogil=True, inline="always")
def _flush(k: float) -> float:
    return k if k >= SMOKE_FLOOR_PER_M else 0.0


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _gas_cell(i, iu, ie, isd, iw, m_f, b_f, t_f, s_f, t_o, s_o, consts):
    """Heat and smoke of flat cell i from the old state; iu / ie / isd / iw index its N / E / S / W neighbours.

    A neighbour that is not open to gas (or off the grid) has a zero mask bit, so its index only has to be
    in bounds: its value is replaced by 0. Indices are unsigned so numba emits no negative-index
    wraparound, which would turn the loads into gathers (measured: 5x slower than the vectorised loop).
    Every 0/1 weight of the model is applied as a select of two values computed in the same order, which
    gives the same float32 results as multiplying by 0.0 / 1.0 with fewer operations per cell.
    """
    amb, d_t, d_s, heat_loss, wall_w, flame_w, flame, leak_keep, exit_keep, soot, smax = consts
    zero = np.float32(0.0)
    m = m_f[i]
    one = np.float32(1.0)
    # bit tests only (LLVM keeps them 16 bits wide; integer arithmetic on the mask is widened to 64)
    on = (m & 1) != 0
    oe = (m & 2) != 0
    os_ = (m & 4) != 0
    ow = (m & 8) != 0
    n_open = (one if on else zero) + (one if oe else zero) + (one if os_ else zero) + (one if ow else zero)
    nwin = (one if (m & 64) != 0 else zero) + (np.float32(2.0) if (m & 128) != 0 else zero)
    T = t_f[i]
    S = s_f[i]
    # loads are unconditional (every index is in bounds): selects of loaded values vectorise
    tu, te, ts, tw = t_f[iu], t_f[ie], t_f[isd], t_f[iw]
    su, se, ss, sw = s_f[iu], s_f[ie], s_f[isd], s_f[iw]
    exchange = (tu if on else zero) + (te if oe else zero) + (ts if os_ else zero) + (tw if ow else zero) - n_open * T
    burning = (b_f[i] & 3) == BURNING  # b_f packs the neighbour count and flags above bit 1
    # open cell: exchange with open neighbours, heat towards flame temperature while burning;
    # wall / window surface: follows the gas beside it, passes nothing through
    flame_gain = flame_w * (flame - T)
    t_open = T + (d_t * exchange + (flame_gain if burning else zero))
    t_wall = T + wall_w * exchange
    t_new = t_open if (m & M_SELF_OPEN) else t_wall
    t_new = t_new - heat_loss * (t_new - amb)
    t_o[i] = min(max(t_new, amb), flame)
    # windows count as neighbours with K = 0 (smoke vents through them)
    s_exchange = (
        (su if on else zero) + (se if oe else zero) + (ss if os_ else zero) + (sw if ow else zero) - (n_open + nwin) * S
    )
    s_new = (
        (S + d_s * s_exchange + (soot if burning else zero))
        * (exit_keep if (m & M_SELF_EXIT) else np.float32(1.0))
        * leak_keep
    )
    s_new = min(max(s_new, zero), smax)
    # flush traces below SMOKE_FLOOR_PER_M to 0: the diffusion front otherwise leaves float32 denormals
    # (K ~ 1e-38), which cost CPUs ~100x per operation and made this pass 1.5x slower while smoke spreads
    s_o[i] = s_new if ((m & M_SELF_OPEN) and s_new >= np.float32(SMOKE_FLOOR_PER_M)) else zero


#: bits of the packed old-burn scratch (see `_packed_burn`) above the burn state and neighbour count
_OB_STAIR = np.uint8(0x20)  # the lower cell of a stairwell pair (its exchange runs in the sparse scan)
_OB_CAND = np.uint8(0x80)  # an ignition candidate
#: cells per block of the sparse scan (one 64-bit mask of flagged cells per block)
_SCAN_BLOCK = 64
#: count trailing zeros of a power of two x: _DEBRUIJN_CTZ[(x * _DEBRUIJN) >> 58] (de Bruijn sequence B(2, 6))
_DEBRUIJN = np.uint64(0x03F79D71B4CB0A89)
_DEBRUIJN_CTZ = np.zeros(64, dtype=np.int64)
for _k in range(64):
    _DEBRUIJN_CTZ[((1 << _k) * 0x03F79D71B4CB0A89 % (1 << 64)) >> 58] = _k
del _k


@nb.njit(cache=True, nogil=True)
def _packed_burn(i, iu, ie, isd, iw, m_f, b_f):
    """Cell i's old burn state (bits 0-1), its count of burning open 4-neighbours (bits 2-4) and whether it is
    the lower cell of a stairwell pair (bit 5); branch-free so the loop vectorises (same index rules as
    `_gas_cell`). Pass 0 then adds the candidate bit 7 in a loop of its own (floats in this loop stop it
    from vectorising well: measured 3x slower)."""
    m = m_f[i]
    cnt = (
        np.uint8(((m & 1) != 0) & (b_f[iu] == BURNING))
        + np.uint8(((m & 2) != 0) & (b_f[ie] == BURNING))
        + np.uint8(((m & 4) != 0) & (b_f[isd] == BURNING))
        + np.uint8(((m & 8) != 0) & (b_f[iw] == BURNING))
    )
    return np.uint8(b_f[i] | (cnt << np.uint8(2)) | (np.uint8((m & M_STAIR_LOW) != 0) << np.uint8(5)))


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
    the start of the step) >= target. Dense passes over the old state, each branch-free so it vectorises:
    pack (old burn state, burning-neighbour counts, flags), heat and smoke, fuel and burn-out; then one sparse
    scan that visits only flagged cells: stairwell exchange and ignition of candidates. All passes index the
    [F, H, W] arrays flat (cell i = (f * H + r) * W + c, the same index the random draws use), so every
    array must be C-contiguous (as the env's batch slices and `init_fire`'s arrays are): `ravel` of any
    other layout is a copy, and the step would be lost. The scratch arrays come back holding packed values,
    not a state.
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
    size = k_f.size
    for i in range(size):
        ot[i] = t_o[i]
        os_[i] = s_o[i]
    n = np.uint64(size)
    unw = np.uint64(nw)
    one_u = np.uint64(1)
    last = n - one_u
    floor_n = np.uint64(nh * nw)
    dt = p[P_DT_S]
    amb = p[P_AMBIENT_C]
    d_t = p[P_HEAT_DIFFUSION]
    d_s = p[P_SMOKE_DIFFUSION]
    buoy = p[P_BUOYANCY]
    burn_mj = p[P_HRR_MW_PER_M2] * cell_area_m2 * dt
    t_ign = p[P_IGNITION_C]
    t_ign32 = np.float32(t_ign)
    if t_ign32 > t_ign:
        t_ign32 = np.nextafter(t_ign32, np.float32(-np.inf))
    gate = np.uint8(coverage_before < coverage_target)
    spread = coverage_before < coverage_target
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
        np.float32(1.0) - np.float32(1.0 - (1.0 - p[P_EXIT_VENT]) ** dt),  # smoke kept at an exit
        np.float32(p[P_SOOT_K_PER_S] * dt),
        np.float32(p[P_SMOKE_MAX]),
    )
    # Interior cells (all but the first and last grid rows) take their neighbours at i -+ W and i -+ 1 in
    # branch-free loops; a row's first / last cell then reads the previous / next row's cell, and a floor's
    # first / last row the other floor's, always with a zero mask bit (the grid edge is closed), so the
    # result is the same as clamping. The two edge rows clamp their indices with selects (vectorised too); a
    # cell in both (grids of one or two rows) is computed twice from the same old state, which is harmless.
    # (Loops over int64 cast to uint64, and _gas_cell left to LLVM's inliner rather than numba's
    # inline="always": both measured to be what lets these loops vectorise.)
    e0 = min(unw, n)  # end of the first edge row
    e1 = n - e0  # start of the last edge row
    # pass 0: pack the old burn state with neighbour counts and flags
    if n > 2 * unw:
        for ii in range(nw, size - nw):
            i = np.uint64(ii)
            ob[i] = _packed_burn(i, i - unw, i + one_u, i + unw, i - one_u, m_f, nb_f)
    for ii in range(np.int64(e0)):
        i = np.uint64(ii)
        isd = i + unw if i + unw <= last else i
        ie = i + one_u if i < last else i
        iw = i - one_u if i >= one_u else i
        ob[i] = _packed_burn(i, i, ie, isd, iw, m_f, nb_f)
    for ii in range(np.int64(e1), size):
        i = np.uint64(ii)
        iu = i - unw if i >= unw else i
        ie = i + one_u if i < last else i
        iw = i - one_u if i >= one_u else i
        ob[i] = _packed_burn(i, iu, ie, i, iw, m_f, nb_f)
    # ignition candidates (bit 7): open, unburnt, fuelled, spreading allowed, and beside fire, in gas hotter
    # than ignition or on a stairwell; t_ign32 is the largest float32 <= ignition_c, so `T > t_ign32` is
    # exactly the float64 test `T > ignition_c`
    for ii in range(size):
        i = np.uint64(ii)
        m = m_f[i]
        o = ob[i]
        near = (o >= 4) | (ot[i] > t_ign32) | ((m & M_STAIR_PAIR) != 0)
        cand = spread & ((m & M_SELF_OPEN) != 0) & ((o & 3) == UNBURNT) & (fu_f[i] > np.float32(0.0)) & near
        ob[i] = np.uint8(o | (np.uint8(cand) << np.uint8(7)))
    # pass 1: heat and smoke everywhere
    if n > 2 * unw:
        for ii in range(nw, size - nw):
            i = np.uint64(ii)
            _gas_cell(i, i - unw, i + one_u, i + unw, i - one_u, m_f, ob, ot, os_, t_o, s_o, consts)
    for ii in range(np.int64(e0)):
        i = np.uint64(ii)
        isd = i + unw if i + unw <= last else i
        ie = i + one_u if i < last else i
        iw = i - one_u if i >= one_u else i
        _gas_cell(i, i, ie, isd, iw, m_f, ob, ot, os_, t_o, s_o, consts)
    for ii in range(np.int64(e1), size):
        i = np.uint64(ii)
        iu = i - unw if i >= unw else i
        ie = i + one_u if i < last else i
        iw = i - one_u if i >= one_u else i
        _gas_cell(i, iu, ie, i, iw, m_f, ob, ot, os_, t_o, s_o, consts)
    # pass 2: burning cells consume fuel and burn out. The model subtracts in float64 and stores float32;
    # when the burn per step is itself a float32 value (1 m cells, 1 s steps: 0.25 MJ) a float32
    # subtraction gives the same bits (the difference of two float32 values rounds to the same float32
    # either way, and keeps its sign), at twice the SIMD width
    bm32 = np.float32(burn_mj)
    if np.float64(bm32) == burn_mj:
        for ii in range(size):
            i = np.uint64(ii)
            m = m_f[i]
            b0 = np.uint8(ob[i] & 3)
            fu = fu_f[i]
            left32 = fu - bm32
            burning = ((m & M_SELF_OPEN) != 0) & (b0 == BURNING)
            out = burning & (left32 <= np.float32(0.0))
            still = burning & (left32 > np.float32(0.0))
            fu_f[i] = np.float32(0.0) if out else (left32 if still else fu)
            nb_f[i] = BURNT_OUT if out else b0
    else:
        for ii in range(size):
            i = np.uint64(ii)
            m = m_f[i]
            b0 = np.uint8(ob[i] & 3)
            fu = fu_f[i]
            left = np.float64(fu) - burn_mj
            burning = ((m & M_SELF_OPEN) != 0) & (b0 == BURNING)
            out = burning & (left <= 0.0)
            still = burning & (left > 0.0)
            fu_f[i] = np.float32(0.0) if out else (np.float32(left) if still else fu)
            nb_f[i] = BURNT_OUT if out else b0
    # pass 3 (sparse): stairwells link (k, r, c) '^' with (k + 1, r, c) 'v', hot gas and smoke rise (float64);
    # candidates may ignite: 1 - prod(1 - lambda) over burning neighbours and stairwell partners, raised by
    # hot gas, scaled by the cell's ignitability
    lam = p[P_SPREAD_PROB]
    lam_up = p[P_SPREAD_UP_PROB]
    lam_down = p[P_SPREAD_DOWN_PROB]
    q_heat = 1.0 - p[P_HEAT_IGNITION_PROB]
    qtab = np.ones(6)
    if gate:
        for j in range(6):
            qtab[j] = (1.0 - lam) ** j
    flags = _OB_STAIR | _OB_CAND
    kt = step_key(key, t)
    for blk in range(0, size, _SCAN_BLOCK):
        # a 64-bit mask of the block's flagged cells (branch-free), then only its set bits are visited: a
        # branch per cell mispredicted on every flagged one
        bits = np.uint64(0)
        for k in range(min(_SCAN_BLOCK, size - blk)):
            bits |= np.uint64((ob[np.uint64(blk + k)] & flags) != 0) << np.uint64(k)
        while bits:
            lowest = bits & (~bits + np.uint64(1))
            bits ^= lowest
            i = np.uint64(blk) + np.uint64(_DEBRUIJN_CTZ[(lowest * _DEBRUIJN) >> np.uint64(58)])
            o = ob[i]
            if o & _OB_STAIR:
                iu = i + floor_n
                Tl = ot[i]
                Tu = ot[iu]
                q = d_t * (Tu - Tl) - buoy * max(Tl - Tu, 0.0)  # heat into the lower cell
                t_o[i] = min(max(t_o[i] + q, amb), p[P_FLAME_C])
                t_o[iu] = min(max(t_o[iu] - q, amb), p[P_FLAME_C])
                Sl = os_[i]
                Su = os_[iu]
                qs = d_s * (Su - Sl) - buoy * Sl
                s_o[i] = _flush(min(max(s_o[i] + qs, 0.0), p[P_SMOKE_MAX]))
                s_o[iu] = _flush(min(max(s_o[iu] - qs, 0.0), p[P_SMOKE_MAX]))
            if o & _OB_CAND:
                m = m_f[i]
                n_fire = (o >> np.uint8(2)) & np.uint8(7)
                p_stair = 0.0
                if m & M_STAIR_LOW and (ob[i + floor_n] & 3) == BURNING:
                    p_stair = lam_down
                elif m & M_STAIR_HIGH and (ob[i - floor_n] & 3) == BURNING:
                    p_stair = lam_up
                hot = ot[i] > t_ign
                if n_fire == 0 and p_stair == 0.0 and not hot:
                    continue
                q = qtab[n_fire] * (1.0 - p_stair)
                if hot:
                    q *= q_heat
                ign = IGNITABILITY[k_f[i]] * (CIRCULATION_IGNITABILITY if m & M_CIRCULATION else 1.0)
                if uniform_at(kt, np.int64(i)) < (1.0 - q) * ign:
                    nb_f[i] = BURNING
    # burning fraction of the open area, counted in uint8 lanes per block of 128 cells
    n_area = 0
    n_burning = 0
    for blk in range(0, size, 128):
        end = min(blk + 128, size)
        a8 = np.uint8(0)
        b8 = np.uint8(0)
        for jj in range(blk, end):
            i = np.uint64(jj)
            op = np.uint8((m_f[i] >> 4) & 1)
            a8 = np.uint8(a8 + op)
            b8 = np.uint8(b8 + (op & np.uint8(nb_f[i] == BURNING)))
        n_area += a8
        n_burning += b8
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
    kind,
    nbr,
    fuel,
    burn,
    temp,
    smoke,
    sb,
    st,
    ss,
    key,
    t0,
    n_steps,
    coverage_target,
    cell_area_m2,
    p,
    flareups,
    n_flareups,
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
                flared |= (
                    ignite_cluster(kind, fuel, burn, flareups[j, 1], flareups[j, 2], flareups[j, 3], flareups[j, 4]) > 0
                )
        if flared:
            cov = burning_fraction(kind, burn)
        cov = fire_step_one(
            kind, nbr, fuel, burn, temp, smoke, sb, st, ss, key, t, coverage_target, cell_area_m2, p, cov
        )
        t += 1
    return t, cov


@nb.njit(cache=True, nogil=True)
def develop_one(
    kind, nbr, fuel, burn, temp, smoke, sb, st, ss, key, coverage_target, stop_fraction, max_steps, cell_area_m2, p
) -> np.int64:
    """Warm-up: step the fire from its ignitions until coverage >= stop_fraction (or max_steps). Returns steps run."""
    t = np.int64(0)
    empty = np.zeros((0, 5), dtype=np.int64)
    cov = burning_fraction(kind, burn)
    while t < max_steps and cov < stop_fraction:
        t, cov = advance_one(
            kind, nbr, fuel, burn, temp, smoke, sb, st, ss, key, t, 1, coverage_target, cell_area_m2, p, empty, 0, cov
        )
    return t


def _develop_batch_py(
    order, kind, nbr, fuel, burn, temp, smoke, keys, coverage_target, stop_fraction, max_steps, area, p, t0_out
):
    """`develop_one` for every job e = order[j] (arrays [K, F, H, W]), writing its warm-up steps to t0_out[e].
    Warm-ups differ in length, so the caller hands jobs out one at a time (`numba.parallel_chunksize(1)`:
    dynamic scheduling); each job allocates its own scratch (10 KB against milliseconds of work)."""
    for j in nb.prange(order.shape[0]):
        e = order[j]
        sb = np.empty(kind.shape[1:], np.uint8)
        st = np.empty(kind.shape[1:], np.float32)
        ss = np.empty(kind.shape[1:], np.float32)
        t0_out[e] = develop_one(
            kind[e],
            nbr[e],
            fuel[e],
            burn[e],
            temp[e],
            smoke[e],
            sb,
            st,
            ss,
            keys[e],
            coverage_target[e],
            stop_fraction[e],
            max_steps,
            area[e],
            p,
        )


#: call as develop_batch(K, *args): a warm-up is milliseconds of work, so two jobs already pay for threads
develop_batch = _batch_kernel(_develop_batch_py, min_batch=2)
