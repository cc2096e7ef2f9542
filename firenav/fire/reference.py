"""One fire step in plain numpy: the model to read first.

`fire_step_one` in `firenav.fire.kernels` is the same update, written for speed (flat unsigned indices, packed
flags, a sparse scan over the few cells that can ignite; see docs/PERFORMANCE.md). This module writes it as
whole-array operations on a padded grid instead, in the same float32 / float64 expressions and the same order,
so the two agree bit for bit: `tests/test_fire_reference.py` checks it on several plans every step. Change
a fire rule here and in the kernel together.

State per cell (arrays [F, H, W]): `fuel` (MJ left), `burn` (UNBURNT / BURNING / BURNT_OUT), `temp` (gas
temperature, deg C; walls and windows hold their surface temperature), `smoke` (extinction coefficient K, 1/m).
One step, from the old state to the new (constants in `FireParams`, sources in fire/params.py):

1. heat: every open cell exchanges `heat_diffusion` x (neighbour - own) with each gas-open 4-neighbour, a
   burning cell closes `flame_heating` of its gap to `flame_c`; a wall or window surface follows the gas beside
   it (`wall_heating`) and passes nothing through; then every cell loses `heat_loss` of its excess over
   ambient. All weights sum to <= 1, so temperatures stay in [ambient, flame].
2. smoke: the same exchange with `smoke_diffusion` (a window neighbour counts as K = 0: smoke vents), plus
   `soot_k_per_s` from a burning cell, less `exit_vent` at exits and `smoke_leak` everywhere, clipped to
   [0, smoke_max]; traces below `SMOKE_FLOOR_PER_M` become 0.
3. stairwells: a '^' at (k, r, c) under a 'v' at (k + 1, r, c) exchange heat and smoke in float64, hot gas
   and smoke rising (`buoyancy`).
4. fuel: a burning cell consumes `hrr_mw_per_m2` x area x dt MJ and burns out at 0.
5. ignition (only while the burning fraction is below the requested coverage): an unburnt fuelled open cell
   ignites with probability (1 - q) x ignitability, q = (1 - spread_prob)^(burning neighbours) x (1 - stairs
   term) x (1 - heat_ignition_prob if its gas is above ignition_c) - PyroRL-style 1 - prod(1 - lambda) - using
   the counter-based draw `uniform(key, t, cell)`.
"""

from __future__ import annotations

from dataclasses import fields

import numba as nb
import numpy as np

from firenav.fire import kernels as K
from firenav.fire.params import FireParams
from firenav.world.cells import CellKind

__all__ = ["reference_step"]


@nb.njit(cache=True)
def _draws(key: np.uint64, t: int, n: int) -> np.ndarray:
    """`uniform(key, t, i)` for every cell i = 0 .. n - 1 (the kernel's draws)."""
    out = np.empty(n)
    for i in range(n):
        out[i] = K.uniform(key, t, i)
    return out


def _shift(a: np.ndarray, dr: int, dc: int) -> np.ndarray:
    """a[f, r + dr, c + dc], edge-padded (the edge value is then multiplied by a zero mask bit)."""
    p = np.pad(a, ((0, 0), (1, 1), (1, 1)), mode="edge")
    nh, nw = a.shape[1], a.shape[2]
    return p[:, 1 + dr : 1 + dr + nh, 1 + dc : 1 + dc + nw]


#: the four neighbours in mask-bit order N, E, S, W as (row, column) offsets
_NEIGHBOURS = ((-1, 0), (0, 1), (1, 0), (0, -1))


def reference_step(
    kind: np.ndarray,
    nbr: np.ndarray,
    fuel: np.ndarray,
    burn: np.ndarray,
    temp: np.ndarray,
    smoke: np.ndarray,
    key: np.uint64,
    t: int,
    coverage_target: float,
    cell_area_m2: float,
    params: FireParams | np.ndarray,
    coverage_before: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """One fire step of one env: (fuel, burn, temp, smoke, burning fraction) after it; inputs are unchanged.

    `nbr` is `fire.kernels.neighbour_masks(kind)`; `params` a `FireParams` (or its `as_array()`).
    """
    if isinstance(params, FireParams):
        params = params.as_array()
    # every constant as a float64 numpy scalar, as the kernel reads them (a Python float would make numpy
    # compute some mixed float32 expressions in float32)
    P = {f.name: params[i] for i, f in enumerate(fields(FireParams))}
    f32 = np.float32
    m = nbr.astype(np.int32)
    wn, we, ws, ww = (((m >> s) & 1).astype(f32) for s in range(4))  # gas-open neighbour N, E, S, W
    is_open = ((m >> 4) & 1).astype(f32)
    is_exit = ((m >> 5) & 1).astype(f32)
    nwin = ((m >> 6) & 3).astype(f32)
    dt = P["dt_s"]
    amb, d_t, d_s = f32(P["ambient_c"]), f32(P["heat_diffusion"]), f32(P["smoke_diffusion"])
    heat_loss = f32(1.0 - (1.0 - P["heat_loss"]) ** dt)
    wall_w = f32(P["wall_heating"])
    flame_w = f32(1.0 - (1.0 - P["flame_heating"]) ** dt)
    flame = f32(P["flame_c"])
    leak_keep = f32((1.0 - P["smoke_leak"]) ** dt)
    vent = f32(1.0 - (1.0 - P["exit_vent"]) ** dt)
    soot = f32(P["soot_k_per_s"] * dt)
    smax = f32(P["smoke_max"])
    T, S = temp, smoke
    n_open = wn + we + ws + ww

    # 1. heat
    ex = wn * _shift(T, -1, 0) + we * _shift(T, 0, 1) + ws * _shift(T, 1, 0) + ww * _shift(T, 0, -1) - n_open * T
    burning = (burn == K.BURNING).astype(f32)
    one = f32(1.0)
    t_new = T + is_open * (d_t * ex + burning * flame_w * (flame - T)) + (one - is_open) * wall_w * ex
    t_new = t_new - heat_loss * (t_new - amb)
    new_t = np.minimum(np.maximum(t_new, amb), flame)

    # 2. smoke
    sx = (
        wn * _shift(S, -1, 0)
        + we * _shift(S, 0, 1)
        + ws * _shift(S, 1, 0)
        + ww * _shift(S, 0, -1)
        - (n_open + nwin) * S
    )
    s_new = (S + d_s * sx + burning * soot) * (one - vent * is_exit) * leak_keep
    s_new = np.minimum(np.maximum(s_new, f32(0.0)), smax)
    new_s = is_open * (s_new >= f32(K.SMOKE_FLOOR_PER_M)).astype(f32) * s_new

    # 3. stairwells (float64)
    up = (kind[:-1] == CellKind.STAIRS_UP) & (kind[1:] == CellKind.STAIRS_DOWN)
    d_t64, d_s64 = P["heat_diffusion"], P["smoke_diffusion"]
    for f, r, c in zip(*np.nonzero(up), strict=True):
        tl, tu = T[f, r, c], T[f + 1, r, c]
        q = d_t64 * (tu - tl) - P["buoyancy"] * max(tl - tu, 0.0)
        new_t[f, r, c] = min(max(new_t[f, r, c] + q, P["ambient_c"]), P["flame_c"])
        new_t[f + 1, r, c] = min(max(new_t[f + 1, r, c] - q, P["ambient_c"]), P["flame_c"])
        sl, su = S[f, r, c], S[f + 1, r, c]
        qs = d_s64 * (su - sl) - P["buoyancy"] * sl
        lo = min(max(new_s[f, r, c] + qs, 0.0), P["smoke_max"])
        hi = min(max(new_s[f + 1, r, c] - qs, 0.0), P["smoke_max"])
        new_s[f, r, c] = lo if lo >= K.SMOKE_FLOOR_PER_M else 0.0
        new_s[f + 1, r, c] = hi if hi >= K.SMOKE_FLOOR_PER_M else 0.0

    # 4. fuel and burn-out (subtracted in float64, stored float32)
    new_b, new_fuel = burn.copy(), fuel.copy()
    opened = (m & K.M_SELF_OPEN) != 0
    on_fire = opened & (burn == K.BURNING)
    left64 = fuel.astype(np.float64) - P["hrr_mw_per_m2"] * cell_area_m2 * dt
    out = on_fire & (left64 <= 0)
    new_fuel[on_fire] = np.where(out[on_fire], 0.0, left64.astype(np.float32)[on_fire])
    new_b[out] = K.BURNT_OUT

    # 5. ignition
    n_fire = np.zeros(kind.shape, np.int64)
    for s, (dr, dc) in enumerate(_NEIGHBOURS):
        n_fire += ((m >> s) & 1).astype(bool) & (_shift(burn, dr, dc) == K.BURNING)
    p_stair = np.zeros(kind.shape)
    p_stair[:-1][up & (burn[1:] == K.BURNING)] = P["spread_down_prob"]
    p_stair[1:][up & (burn[:-1] == K.BURNING)] = P["spread_up_prob"]
    hot = T > P["ignition_c"]
    cand = opened & (burn == K.UNBURNT) & (fuel > 0) & ((n_fire > 0) | (p_stair > 0) | hot)
    cand &= coverage_before < coverage_target
    q = (1.0 - P["spread_prob"]) ** n_fire * (1.0 - p_stair) * np.where(hot, 1.0 - P["heat_ignition_prob"], 1.0)
    ign = K.IGNITABILITY[kind] * np.where((m & K.M_CIRCULATION) != 0, K.CIRCULATION_IGNITABILITY, 1.0)
    u = _draws(key, t, kind.size).reshape(kind.shape)
    new_b[cand & (u < (1.0 - q) * ign)] = K.BURNING
    cov = float((new_b[opened] == K.BURNING).sum()) / max(int(opened.sum()), 1)
    return new_fuel, new_b, new_t, new_s, cov
