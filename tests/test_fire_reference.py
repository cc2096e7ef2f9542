"""The numba fire step against an independent numpy reference of the same update rules.

The kernel indexes its arrays flat and unsigned so that LLVM vectorises it; this reference instead pads the
grid and shifts whole arrays, so an indexing mistake at a row, floor or grid edge shows up as a mismatch.
Both evaluate the same float32 expressions in the same order, so they must agree bit for bit.
"""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest

from firenav.fire import kernels as K
from firenav.fire.scenario import EpisodeSpec, FireScenario, init_fire
from firenav.world.builtin import paper_building, tiny_building
from firenav.world.cells import CellKind
from firenav.world.generator import generate_building


@nb.njit(cache=True)
def _draws(key, t, n):
    out = np.empty(n)
    for i in range(n):
        out[i] = K.uniform(key, t, i)
    return out


def _shift(a: np.ndarray, dr: int, dc: int) -> np.ndarray:
    """a[f, r + dr, c + dc], edge-padded (the edge value is then multiplied by a zero mask bit)."""
    p = np.pad(a, ((0, 0), (1, 1), (1, 1)), mode="edge")
    nh, nw = a.shape[1], a.shape[2]
    return p[:, 1 + dr : 1 + dr + nh, 1 + dc : 1 + dc + nw]


def reference_step(kind, nbr, fuel, burn, temp, smoke, key, t, coverage_target, cell_area, p, coverage_before):
    f32 = np.float32
    m = nbr.astype(np.int32)
    wn, we, ws, ww = (((m >> s) & 1).astype(f32) for s in range(4))
    is_open = ((m >> 4) & 1).astype(f32)
    is_exit = ((m >> 5) & 1).astype(f32)
    nwin = ((m >> 6) & 3).astype(f32)
    dt = p[K.P_DT_S]
    amb, d_t, d_s = f32(p[K.P_AMBIENT_C]), f32(p[K.P_HEAT_DIFFUSION]), f32(p[K.P_SMOKE_DIFFUSION])
    heat_loss = f32(1.0 - (1.0 - p[K.P_HEAT_LOSS]) ** dt)
    wall_w = f32(p[K.P_WALL_HEATING])
    flame_w = f32(1.0 - (1.0 - p[K.P_FLAME_HEATING]) ** dt)
    flame = f32(p[K.P_FLAME_C])
    leak_keep = f32((1.0 - p[K.P_SMOKE_LEAK]) ** dt)
    vent = f32(1.0 - (1.0 - p[K.P_EXIT_VENT]) ** dt)
    soot = f32(p[K.P_SOOT_K_PER_S] * dt)
    smax = f32(p[K.P_SMOKE_MAX])
    T, S = temp, smoke
    n_open = wn + we + ws + ww
    ex = wn * _shift(T, -1, 0) + we * _shift(T, 0, 1) + ws * _shift(T, 1, 0) + ww * _shift(T, 0, -1) - n_open * T
    burning = (burn == K.BURNING).astype(f32)
    one = f32(1.0)
    t_new = T + is_open * (d_t * ex + burning * flame_w * (flame - T)) + (one - is_open) * wall_w * ex
    t_new = t_new - heat_loss * (t_new - amb)
    new_t = np.minimum(np.maximum(t_new, amb), flame)
    sx = wn * _shift(S, -1, 0) + we * _shift(S, 0, 1) + ws * _shift(S, 1, 0) + ww * _shift(S, 0, -1) - (n_open + nwin) * S
    s_new = (S + d_s * sx + burning * soot) * (one - vent * is_exit) * leak_keep
    s_new = np.minimum(np.maximum(s_new, f32(0.0)), smax)
    new_s = is_open * (s_new >= f32(K.SMOKE_FLOOR_PER_M)).astype(f32) * s_new
    # stairwells
    up = (kind[:-1] == CellKind.STAIRS_UP) & (kind[1:] == CellKind.STAIRS_DOWN)
    d_t64, d_s64 = p[K.P_HEAT_DIFFUSION], p[K.P_SMOKE_DIFFUSION]  # the stairs exchange runs in float64
    for f, r, c in zip(*np.nonzero(up)):
        tl, tu = T[f, r, c], T[f + 1, r, c]
        q = d_t64 * (tu - tl) - p[K.P_BUOYANCY] * max(tl - tu, 0.0)
        new_t[f, r, c] = min(max(new_t[f, r, c] + q, p[K.P_AMBIENT_C]), p[K.P_FLAME_C])
        new_t[f + 1, r, c] = min(max(new_t[f + 1, r, c] - q, p[K.P_AMBIENT_C]), p[K.P_FLAME_C])
        sl, su = S[f, r, c], S[f + 1, r, c]
        qs = d_s64 * (su - sl) - p[K.P_BUOYANCY] * sl
        lo = min(max(new_s[f, r, c] + qs, 0.0), p[K.P_SMOKE_MAX])
        hi = min(max(new_s[f + 1, r, c] - qs, 0.0), p[K.P_SMOKE_MAX])
        new_s[f, r, c] = lo if lo >= K.SMOKE_FLOOR_PER_M else 0.0
        new_s[f + 1, r, c] = hi if hi >= K.SMOKE_FLOOR_PER_M else 0.0
    # burning and ignition
    new_b, new_fuel = burn.copy(), fuel.copy()
    opened = (m & K.M_SELF_OPEN) != 0
    on_fire = opened & (burn == K.BURNING)
    left = (fuel.astype(np.float64) - p[K.P_HRR_MW_PER_M2] * cell_area * dt).astype(np.float32)  # float64, stored float32
    out = on_fire & ((fuel.astype(np.float64) - p[K.P_HRR_MW_PER_M2] * cell_area * dt) <= 0)
    new_fuel[on_fire] = np.where(out[on_fire], 0.0, left[on_fire])
    new_b[out] = K.BURNT_OUT
    n_fire = np.zeros(kind.shape, np.int64)
    for s, (dr, dc) in enumerate(((-1, 0), (0, 1), (1, 0), (0, -1))):
        n_fire += ((m >> s) & 1).astype(bool) & (_shift(burn, dr, dc) == K.BURNING)
    p_stair = np.zeros(kind.shape)
    p_stair[:-1][up & (burn[1:] == K.BURNING)] = p[K.P_SPREAD_DOWN_PROB]
    p_stair[1:][up & (burn[:-1] == K.BURNING)] = p[K.P_SPREAD_UP_PROB]
    hot = T > p[K.P_IGNITION_C]
    cand = opened & (burn == K.UNBURNT) & (fuel > 0) & ((n_fire > 0) | (p_stair > 0) | hot)
    cand &= coverage_before < coverage_target
    q = (1.0 - p[K.P_SPREAD_PROB]) ** n_fire * (1.0 - p_stair) * np.where(hot, 1.0 - p[K.P_HEAT_IGNITION_PROB], 1.0)
    ign = K.IGNITABILITY[kind] * np.where((m & K.M_CIRCULATION) != 0, K.CIRCULATION_IGNITABILITY, 1.0)
    u = _draws(key, t, kind.size).reshape(kind.shape)
    new_b[cand & (u < (1.0 - q) * ign)] = K.BURNING
    cov = float((new_b[opened] == K.BURNING).sum()) / max(int(opened.sum()), 1)
    return new_fuel, new_b, new_t, new_s, cov


def _open_edges(building):
    """The same layout with its outer wall ring opened (floor), so the grid edge itself is open."""
    kind = building.kind.copy()
    for sl in ((slice(None), 0, slice(None)), (slice(None), -1, slice(None)), (slice(None), slice(None), 0), (slice(None), slice(None), -1)):
        ring = kind[sl]
        ring[ring == CellKind.WALL] = CellKind.FLOOR
    return kind


@pytest.mark.parametrize("case", ["paper", "tiny", "generated-1-floor", "paper-open-edges", "paper-1.3m-cells"])
def test_fire_step_matches_numpy_reference(case):
    cell_area = 1.0
    if case in ("paper", "paper-1.3m-cells"):
        # 1.3 m cells: the burn per step (0.25 MW/m^2 x 1.69 m^2 x 1 s) is not a float32 value, so the kernel
        # takes its float64 fuel path rather than the float32 one
        cell_area = 1.69 if case == "paper-1.3m-cells" else 1.0
        b = paper_building()
        kind = b.kind
    elif case == "tiny":
        b = tiny_building()
        kind = b.kind
    elif case == "generated-1-floor":
        b = generate_building(seed=7, floors=1, height=15, width=23)
        kind = b.kind
    else:
        b = paper_building()
        kind = _open_edges(b)
    sc = FireScenario(coverage=0.6)
    spec = EpisodeSpec(start=tuple(b.starts[0]), target=tuple(b.targets[-1]), heading=0, seed=3, coverage=0.6)
    init = init_fire(kind, b.cell_m, spec, sc)
    nbr = K.neighbour_masks(kind)
    p = sc.params.as_array()
    fuel, burn, temp, smoke = init.fuel.copy(), init.burn.copy(), init.temp.copy(), init.smoke.copy()
    if not (burn == K.BURNING).any():  # make sure the step has fire to work on
        burn.reshape(-1)[np.flatnonzero(((nbr & K.M_SELF_OPEN) != 0).reshape(-1) & (fuel.reshape(-1) > 0))[:3]] = K.BURNING
    sb, st, ss = np.empty_like(burn), np.empty_like(temp), np.empty_like(smoke)
    cov = K.burning_fraction(kind, burn)
    for t in range(init.t0, init.t0 + 25):
        ref = reference_step(kind, nbr, fuel, burn, temp, smoke, init.key, t, 0.6, cell_area, p, cov)
        cov = K.fire_step_one(kind, nbr, fuel, burn, temp, smoke, sb, st, ss, init.key, t, 0.6, cell_area, p, cov)
        for name, a, r in zip(("fuel", "burn", "temp", "smoke"), (fuel, burn, temp, smoke), ref[:4]):
            np.testing.assert_array_equal(a, r, err_msg=f"{case}: {name} differs at fire step {t}")
        assert cov == pytest.approx(ref[4], abs=0)


def test_smoke_traces_are_flushed_and_static_maps_are_safe_to_change():
    b = paper_building()
    spec = EpisodeSpec(start=tuple(b.starts[0]), target=tuple(b.targets[0]), heading=0, seed=5, coverage=0.5)
    init = init_fire(b.kind, b.cell_m, spec, FireScenario(coverage=0.5))
    s = init.smoke
    assert ((s == 0) | (s >= K.SMOKE_FLOOR_PER_M)).all(), "no smoke traces (and no float32 denormals) below the floor"
    a = K.neighbour_masks(b.kind)
    a[:] = 0  # a caller changing its copy must not change what the next caller gets
    assert K.neighbour_masks(b.kind).any()
