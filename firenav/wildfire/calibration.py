"""Measure the spread kernel's front speed on flat or inclined uniform fuel, against the model's own rate.

A straight line of cells is ignited at t = 0 across a uniform terrain and the kernel (`kernels.fire_advance`,
the same code the env steps) runs until the front has crossed it; the measured speed is the least-squares
slope of distance against arrival time along the middle row or column (ignition times of cells are read
from the kernel's state, so sub-step arrival times count). The model's rate for a planar front with unit
normal n on the Moore grid is max_d R_d (e_d . n) over the 8 spread directions e_d (Huygens' principle
on the 8 directions: a diagonal step of sqrt(2) cells in sqrt(2) L / R_d advances the front by one cell),
which for a front moving along a grid axis with wind or slope along it is the head, back or flank rate of
the spread formula itself.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from firenav.fire.kernels import UNBURNT
from firenav.wildfire import kernels as WK
from firenav.wildfire.fuels import FUEL_MODELS, SHORT_GRASS
from firenav.wildfire.scenario import WildfireParams, _cell_maps, directional_rates, travel_times
from firenav.wildfire.terrain import Terrain, terrain_from_grids

#: front directions: name -> (row, col) unit normal
DIRECTIONS = {"east": (0, 1), "west": (0, -1), "north": (-1, 0), "south": (1, 0)}


def uniform_terrain(
    size: int = 60,
    fuel: int = SHORT_GRASS,
    cell_m: float = 5.0,
    slope_deg: float = 0.0,
    uphill: str = "east",
    width: int | None = None,
) -> Terrain:
    """A size x width (default square) field of one fuel model, flat or on a uniform incline rising towards
    `uphill`."""
    width = size if width is None else width
    layout = np.full((size, width), ".", dtype="<U1")
    layout[0, 0] = "A"
    layout[0, 1] = "P"
    rr, cc = np.mgrid[0:size, 0:width].astype(np.float64)
    nr, nc = DIRECTIONS[uphill]
    elev = math.tan(math.radians(slope_deg)) * cell_m * (rr * nr + cc * nc)
    return terrain_from_grids(
        layout, elev.astype(np.float32), np.full((size, width), fuel, np.uint8), cell_m=cell_m, name="uniform"
    )


def model_rate(terrain: Terrain, params: WildfireParams, direction: str) -> float:
    """The model's planar-front rate (m/s) in `direction` at the terrain's centre."""
    rates = directional_rates(terrain, params)
    h, w = terrain.shape
    n = np.array(DIRECTIONS[direction], dtype=np.float64)
    best = 0.0
    for d in range(8):
        e = np.array([WK.OFF_R[d], WK.OFF_C[d]], dtype=np.float64) / WK.DIST_CELLS[d]
        proj = float(e @ n)
        if proj > 1e-9:
            best = max(best, float(rates[d, h // 2, w // 2]) * proj)
    return best


def measure_front_speed(terrain: Terrain, params: WildfireParams, direction: str, seed: int | None = None) -> dict:
    """Ignite the edge opposite `direction`, run the kernel, fit the front speed (m/s) along the middle line.

    A front moving north or south gains speed through diagonal steps downwind only where the ignition line
    extends far enough upwind (the line's end starts a slower wedge at 45 degrees), so measure those on a
    terrain at least twice as wide as it is tall.

    seed: with params.heterogeneity > 0, the seed of the per-cell rate factors (None: uniform fuel)."""
    h, w = terrain.shape
    rng = None if seed is None else np.random.default_rng(seed)
    tt = travel_times(terrain, params, rng)
    resid, soot = _cell_maps(terrain, params)
    allow = terrain.burnable.copy()
    burn = np.zeros((h, w), np.uint8)
    temp = np.full((h, w), params.ambient_c, np.float32)
    smoke = np.zeros((h, w), np.float32)
    t_ign = np.full((h, w), np.inf)
    arr = np.full((h, w), np.inf)
    arr_tt = np.zeros((h, w), np.float32)
    t_out = np.full((h, w), np.inf)
    newbuf = np.empty(h * w, np.int64)
    nr, nc = DIRECTIONS[direction]
    line = [(r, 0 if nc > 0 else w - 1) for r in range(h)] if nc else [(0 if nr > 0 else h - 1, c) for c in range(w)]
    for r, c in line:
        WK._ignite(r, c, 0.0, float(tt[:, r, c].min()), burn, t_ign, t_out, resid, newbuf, 0)
    for r, c in line:
        WK.push_arrivals(r, c, burn, t_ign, arr, arr_tt, tt, allow)
    q = params.kernel_array(terrain.cell_m)
    st = np.empty((h + 2, w + 2), np.float32)
    ss = np.empty((h + 2, w + 2), np.float32)
    spots = np.zeros((0, 5), np.int64)
    t, n = 0, len(line)
    max_steps = int(10 * max(h, w) * float(np.max(np.where(np.isfinite(tt), tt, 0.0))) / params.dt_s) + 10
    while t < max_steps:
        t, n = WK.fire_advance(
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
            n,
            int(allow.sum()),
            t,
            20,
            1.0,
            spots,
            0,
            q,
        )
        mid = burn[h // 2] if nc else burn[:, w // 2]
        if (mid != UNBURNT).all():
            break
    if nc:
        times = t_ign[h // 2]
        dist = np.arange(w, dtype=np.float64) if nc > 0 else np.arange(w - 1, -1, -1, dtype=np.float64)
    else:
        times = t_ign[:, w // 2]
        dist = np.arange(h, dtype=np.float64) if nr > 0 else np.arange(h - 1, -1, -1, dtype=np.float64)
    dist = dist * terrain.cell_m
    # skip the cells next to the ignition line and the far edge
    keep = (dist > 3 * terrain.cell_m) & (dist < dist.max() - 3 * terrain.cell_m) & np.isfinite(times)
    slope = np.polyfit(times[keep], dist[keep], 1)[0]
    return {
        "direction": direction,
        "measured_m_s": float(slope),
        "model_m_s": model_rate(terrain, params, direction),
        "fire_steps": int(t),
    }


def spread_table(
    wind_m_s: float = 3.0,
    slope_deg: float = 15.0,
    fuel: int = SHORT_GRASS,
    spread_model: str = "rothermel",
    heterogeneity_seed: int | None = None,
    size: int = 60,
) -> list[dict]:
    """The rows the benchmark and the tests check: flat calm, flat with a west wind, a calm incline."""
    base = WildfireParams(spread_model=spread_model, heterogeneity=0.0 if heterogeneity_seed is None else 0.3)
    rows = []
    flat = uniform_terrain(size, fuel)
    wide = uniform_terrain(size, fuel, width=3 * size)
    for label, params in (
        ("calm", replace(base, wind_m_s=0.0)),
        ("wind", replace(base, wind_m_s=wind_m_s, wind_from_deg=270.0)),
    ):
        for d, role in (("east", "head"), ("west", "back"), ("north", "flank")):
            m = measure_front_speed(wide if d == "north" else flat, params, d, heterogeneity_seed)
            rows.append({"case": f"flat, {label}", "front": role, **m, "wind_m_s": params.wind_m_s, "slope_deg": 0.0})
    hill = uniform_terrain(size, fuel, slope_deg=slope_deg, uphill="east")
    calm = replace(base, wind_m_s=0.0)
    for d, role in (("east", "upslope"), ("west", "downslope")):
        m = measure_front_speed(hill, calm, d, heterogeneity_seed)
        rows.append(
            {"case": f"incline {slope_deg:g} deg, calm", "front": role, **m, "wind_m_s": 0.0, "slope_deg": slope_deg}
        )
    for r in rows:
        r["fuel"] = FUEL_MODELS[fuel].name
        r["spread_model"] = spread_model
        r["error"] = r["measured_m_s"] / r["model_m_s"] - 1.0 if r["model_m_s"] > 0 else float("nan")
    return rows
