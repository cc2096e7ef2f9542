"""Measure the spread kernel's fire on uniform fuel against Behave's rates (`fuels.spread_rates`).

A single cell is ignited at t = 0 on a uniform terrain (flat, or an incline rising east with the wind blowing
east: straight upslope, as `spread_rates` assumes) and the kernel (`scenario.FireRun`, the loop the env steps)
runs until the head fire nears the far edge. Along the three rays from the ignition point that Behave's
direction-of-interest rates describe (head: east; flank: north, 90 degrees; back: west, 180 degrees), the
measured rate is the least-squares slope of distance against the cells' ignition times (sub-step arrival times,
read from the kernel's state). `shape_errors` compares every burnt cell's arrival time with the ellipse's,
|x| / R(theta_x) from the ignition point, which also covers winds off the grid's axes.
"""

from __future__ import annotations

import math

import numpy as np

from firenav.fire.kernels import UNBURNT
from firenav.wildfire.fuels import FUEL_MODELS, SHORT_GRASS, model_number, spread_rates
from firenav.wildfire.scenario import FireRun, WildfireParams, cell_ellipses, travel_times
from firenav.wildfire.terrain import Terrain, terrain_from_grids

#: front directions: name -> (row, col) unit vector
DIRECTIONS = {"east": (0, 1), "west": (0, -1), "north": (-1, 0), "south": (1, 0)}


def uniform_terrain(
    size: int = 60,
    fuel: int | str = SHORT_GRASS,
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
        layout,
        elev.astype(np.float32),
        np.full((size, width), model_number(fuel), np.uint8),
        cell_m=cell_m,
        name="uniform",
    )


def point_fire(
    terrain: Terrain,
    params: WildfireParams,
    origin: tuple[int, int],
    seed: int | None = None,
    stop_at: list[tuple[int, int]] | None = None,
) -> FireRun:
    """Ignite `origin` at t = 0 on `terrain` and run the kernel until every cell of `stop_at` has burnt (None: any
    cell within 3 of the edge), or the fire stops. seed: the heterogeneity draw (None: uniform rates)."""
    rng = None if seed is None else np.random.default_rng(seed)
    run = FireRun.unlit(terrain, params, travel_times(terrain, params, rng))
    run.ignite([origin], 0.0)
    h, w = terrain.shape
    edge = np.ones((h, w), bool)
    edge[3:-3, 3:-3] = False
    need = None
    if stop_at is not None:
        need = np.zeros((h, w), bool)
        for cell in stop_at:
            need[cell] = True
    tt = run.state.tt
    max_steps = int(4 * max(h, w) * float(np.max(np.where(np.isfinite(tt), tt, 0.0))) / params.dt_s) + 10
    while run.state.t0 < max_steps:
        run.advance(10, 1.0)
        b = run.state.burn
        done = (b[need] != UNBURNT).all() if need is not None else (b[edge] != UNBURNT).any()
        if done or not ((b == 2).any() or np.isfinite(run.state.arr[b == UNBURNT]).any()):
            break
    return run


def _ray_rate(t_ign: np.ndarray, origin: tuple[int, int], step: tuple[int, int], cell_m: float) -> float:
    """Least-squares rate (m/s) from ignition times along the ray from origin by `step`, through the origin."""
    r, c = origin
    h, w = t_ign.shape
    ds, ts = [], []
    k = 1
    while (
        0 <= r + k * step[0] < h and 0 <= c + k * step[1] < w and np.isfinite(t_ign[r + k * step[0], c + k * step[1]])
    ):
        ds.append(k * cell_m)
        ts.append(t_ign[r + k * step[0], c + k * step[1]])
        k += 1
    if len(ds) < 2:
        return float("nan")
    d, t = np.array(ds), np.array(ts)
    return float((d * t).sum() / (t * t).sum())  # distance = rate x time, through the ignition at t = 0


def measure_point_fire(
    fuel: int | str = SHORT_GRASS,
    wind_m_s: float = 3.0,
    slope_pct: float = 0.0,
    moisture: object = 0.06,
    cell_m: float = 5.0,
    height: int = 41,
    width: int = 100,
) -> dict:
    """Head, flank and back rates measured from a point ignition (wind east, upslope east) against Behave's."""
    params = WildfireParams(wind_m_s=wind_m_s, wind_from_deg=270.0, moisture=moisture, heterogeneity=0.0)
    terrain = uniform_terrain(height, fuel, cell_m, math.degrees(math.atan(slope_pct / 100.0)), "east", width)
    want = spread_rates(fuel, params.moisture, wind_m_s, slope_pct)
    # the head runs (1 + e) / (1 - e) times the back: start where both have room, run until each ray has 3 cells
    back_room = max(4, int(round((width - 8) * want.back / (want.head + want.back))))
    origin = (height // 2, min(back_room + 3, width // 2))
    r, c = origin
    run = point_fire(terrain, params, origin, stop_at=[(r, c + 3), (r - 3, c), (r, c - 3)])
    t_ign = run.state.t_ign
    got = {
        "head": _ray_rate(t_ign, origin, (0, 1), cell_m),
        "flank": _ray_rate(t_ign, origin, (-1, 0), cell_m),
        "back": _ray_rate(t_ign, origin, (0, -1), cell_m),
    }
    out = {"fuel": FUEL_MODELS[model_number(fuel)].code, "wind_m_s": wind_m_s, "slope_pct": slope_pct}
    for k in ("head", "flank", "back"):
        out[f"{k}_m_s"] = got[k]
        out[f"behave_{k}_m_s"] = float(want[k])
        out[f"{k}_error"] = got[k] / float(want[k]) - 1.0 if want[k] > 0 else float("nan")
    out["length_to_breadth"] = float(want.length_to_breadth)
    out["fire_steps"] = int(run.state.t0)
    return out


def shape_errors(
    fuel: int | str = SHORT_GRASS,
    wind_m_s: float = 3.0,
    wind_from_deg: float = 270.0,
    moisture: object = 0.06,
    cell_m: float = 5.0,
    size: int = 81,
    min_cells: float = 5.0,
) -> dict:
    """Every burnt cell at least `min_cells` from a point ignition on flat uniform fuel: its rate |x| / t_ign
    against the ellipse's R(theta_x) from the ignition point. Returns the median and the 5th / 95th percentiles
    and extremes of measured / Behave - 1."""
    params = WildfireParams(wind_m_s=wind_m_s, wind_from_deg=wind_from_deg, moisture=moisture, heterogeneity=0.0)
    terrain = uniform_terrain(size, fuel, cell_m)
    el = cell_ellipses(terrain, params)
    head, ecc = float(el.head_m_s[0, 0]), float(el.eccentricity[0, 0])
    dr, dc = float(el.dir_row[0, 0]), float(el.dir_col[0, 0])
    wr, wc = params.wind_vector()
    back_room = max(5, int(round((size - 8) * (1 - ecc) / 2)))
    o = (int(round(size / 2 - wr * (size / 2 - back_room - 3))), int(round(size / 2 - wc * (size / 2 - back_room - 3))))
    run = point_fire(terrain, params, o)
    t = run.state.t_ign
    rr, cc = np.mgrid[0 : terrain.shape[0], 0 : terrain.shape[1]]
    xr, xc = (rr - o[0]).astype(float), (cc - o[1]).astype(float)
    dist = np.hypot(xr, xc)
    keep = np.isfinite(t) & (dist >= min_cells) & (t > 0)
    cos_t = np.where(dist > 0, (xr * dr + xc * dc) / np.where(dist > 0, dist, 1.0), 1.0)
    want = head * (1 - ecc) / (1 - ecc * cos_t)
    err = (dist * cell_m / np.where(keep, t, 1.0)) / want - 1.0
    e = err[keep]
    return {
        "fuel": FUEL_MODELS[model_number(fuel)].code,
        "wind_m_s": wind_m_s,
        "wind_from_deg": wind_from_deg,
        "cells": int(e.size),
        "median_error": float(np.median(e)),
        "p05_error": float(np.percentile(e, 5)),
        "p95_error": float(np.percentile(e, 95)),
        "min_error": float(e.min()),
        "max_error": float(e.max()),
    }


def point_fire_table(
    fuels: tuple = ("FM1", "GR2", "SH5", "TL3"), winds: tuple = (1.0, 3.0), slopes: tuple = (0.0, 30.0)
) -> list[dict]:
    """The rows the benchmark and the tests check."""
    return [measure_point_fire(f, w, s) for f in fuels for w in winds for s in slopes]


def heterogeneous_rows(seed: int = 0, wind_m_s: float = 3.0, heterogeneity: float = 0.3) -> list[dict]:
    """Short grass with patchy rates (the env's default heterogeneity): the point fire's head, flank and back
    against Behave's uniform rates (fire takes the fastest path through the patches)."""
    params = WildfireParams(wind_m_s=wind_m_s, heterogeneity=heterogeneity)
    terrain = uniform_terrain(41, SHORT_GRASS, 5.0, width=100)
    want = spread_rates(SHORT_GRASS, params.moisture, wind_m_s, 0.0)
    origin = (20, 12)
    run = point_fire(terrain, params, origin, seed, stop_at=[(20, 15), (17, 12), (20, 9)])
    t = run.state.t_ign
    row = {"fuel": "FM1", "wind_m_s": wind_m_s, "heterogeneity": heterogeneity, "seed": seed}
    for k, step in (("head", (0, 1)), ("flank", (-1, 0)), ("back", (0, -1))):
        got = _ray_rate(t, origin, step, 5.0)
        row[f"{k}_m_s"], row[f"behave_{k}_m_s"] = got, float(want[k])
        row[f"{k}_error"] = got / float(want[k]) - 1.0
    return [row]
