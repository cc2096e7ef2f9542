"""Seeded terrain generator: hills, a valley with a river, a road network, fuels, dense vegetation, a fire
break, rock outcrops, safety zones, people to rescue and crew start points.

Everything is vectorised numpy (smooth noise by separable box blurs); the same seed gives the same terrain.
"""

from __future__ import annotations

import functools

import numpy as np

from firenav.wildfire.fuels import BRUSH, HARDWOOD_LITTER, SHORT_GRASS, TALL_GRASS, TIMBER_LITTER
from firenav.wildfire.terrain import Terrain, terrain_from_grids


def _blur(a: np.ndarray, radius: int, passes: int = 3) -> np.ndarray:
    """Approximately Gaussian smoothing by repeated box filters (edge-padded)."""
    out = a.astype(np.float64)
    k = 2 * radius + 1
    for _ in range(passes):
        for axis in (0, 1):
            pad = [(0, 0), (0, 0)]
            pad[axis] = (radius + 1, radius)
            p = np.pad(out, pad, mode="edge")
            cs = np.cumsum(p, axis=axis)
            out = (
                np.take(cs, np.arange(k, k + a.shape[axis]), axis=axis)
                - np.take(cs, np.arange(0, a.shape[axis]), axis=axis)
            ) / k
    return out


def _noise(rng: np.random.Generator, shape: tuple[int, int], radius: int) -> np.ndarray:
    n = _blur(rng.standard_normal(shape), radius)
    return (n - n.mean()) / (n.std() + 1e-12)


def _line(grid: np.ndarray, r0: float, c0: float, r1: float, c1: float, value: str) -> list[tuple[int, int]]:
    """Draw a 4-connected line (so a walker can follow it) and return its cells."""
    cells: list[tuple[int, int]] = []
    n = int(max(abs(r1 - r0), abs(c1 - c0)) * 2) + 1
    last = None
    for t in np.linspace(0.0, 1.0, n):
        r = int(round(r0 + (r1 - r0) * t))
        c = int(round(c0 + (c1 - c0) * t))
        if last is not None and r != last[0] and c != last[1]:
            cells.append((last[0], c))  # make the step 4-connected
        cells.append((r, c))
        last = (r, c)
    h, w = grid.shape
    out = []
    for r, c in cells:
        if 0 <= r < h and 0 <= c < w:
            grid[r, c] = value
            out.append((r, c))
    return out


@functools.lru_cache(maxsize=16)
def generate_terrain(
    seed: int = 0, height: int = 48, width: int = 64, cell_m: float = 5.0, relief_m: float = 40.0
) -> Terrain:
    """A procedural terrain (cached per arguments; the arrays are read-only)."""
    if height < 16 or width < 16:
        raise ValueError(f"terrain must be at least 16 x 16 cells, got {height} x {width}")
    if not cell_m > 0:
        raise ValueError(f"cell_m must be > 0, got {cell_m}")
    rng = np.random.default_rng([int(seed), 0x7E44A1])
    h, w = height, width
    rr, cc = np.mgrid[0:h, 0:w].astype(np.float64)
    # hills: a few Gaussian bumps plus smooth noise
    elev = np.zeros((h, w))
    for _ in range(int(rng.integers(3, 6))):
        r0, c0 = rng.uniform(0, h), rng.uniform(0, w)
        s = rng.uniform(0.12, 0.25) * min(h, w)
        elev += rng.uniform(0.5, 1.0) * np.exp(-((rr - r0) ** 2 + (cc - c0) ** 2) / (2 * s * s))
    elev += 0.15 * _noise(rng, (h, w), max(2, min(h, w) // 10))
    # a valley meandering west to east; the river runs along its floor
    phase = rng.uniform(0, 2 * np.pi)
    centre = h * (0.5 + 0.18 * np.sin(2 * np.pi * cc[0] / w * rng.uniform(0.6, 1.2) + phase))
    depth = np.exp(-((rr - centre[None, :]) ** 2) / (2 * (0.12 * h) ** 2))
    elev = elev - 0.9 * depth
    elev = (elev - elev.min()) / max(np.ptp(elev), 1e-9) * relief_m
    layout = np.full((h, w), ".", dtype="<U1")
    # fuels: tall grass on the valley floor, short grass on the slopes, brush and litter higher up
    moist = _noise(rng, (h, w), 3)
    z = elev / relief_m
    fuel = np.full((h, w), SHORT_GRASS, np.uint8)
    fuel[(z < 0.3) & (moist > -0.5)] = TALL_GRASS
    fuel[(z > 0.55) & (moist > 0.0)] = BRUSH
    fuel[(z > 0.7) & (moist <= 0.0)] = TIMBER_LITTER
    fuel[(z > 0.45) & (z <= 0.7) & (moist < -1.0)] = HARDWOOD_LITTER
    # dense vegetation thickets (walk around, or push through with jump)
    thick = _noise(rng, (h, w), 2)
    layout[(thick > 1.6) & (z > 0.25)] = "V"
    fuel[layout == "V"] = BRUSH
    # rock outcrops on the highest ground
    layout[(z > 0.93) & (moist > 0.3)] = "R"
    # the river: two cells wide along the valley centre
    river_rows = np.clip(np.round(centre).astype(int), 1, h - 3)
    for c in range(w):
        layout[river_rows[c] : river_rows[c] + 2, c] = "~"
    # roads: one along the north slope of the valley, one crossing the river north to south (a bridge)
    road_n = np.clip(river_rows - max(4, h // 8), 1, h - 2)
    for c in range(w - 1):
        _line(layout, road_n[c], c, road_n[c + 1], c + 1, "=")
    bridge = int(rng.integers(w // 4, 3 * w // 4))
    _line(layout, 0, bridge, h - 1, bridge, "=")
    # a trail from the crossing road to the south-west corner area
    _line(layout, int(river_rows[bridge]) + 4, bridge, h - 3, int(rng.integers(2, w // 4)), "=")
    # a fire break (a cleared strip or fence line, crossable with jump) on the south side
    fb_row = int(np.clip(river_rows.max() + max(3, h // 6), 2, h - 3))
    fb_c0, fb_c1 = sorted(int(x) for x in rng.integers(2, w - 2, size=2))
    for c in range(fb_c0, fb_c1 + 1):
        if layout[fb_row, c] == ".":
            layout[fb_row, c] = "X"
    # safety zones: 3 x 3 cleared areas beside the roads, spread over the map
    road_cells = np.argwhere(layout == "=")
    zones = []
    for _zone in range(3):
        for _ in range(50):
            r, c = road_cells[int(rng.integers(len(road_cells)))]
            r0, c0 = int(r) + int(rng.choice([-3, 1])), int(c) - 1
            if not (1 <= r0 < h - 3 and 1 <= c0 < w - 3):
                continue
            block = layout[r0 : r0 + 3, c0 : c0 + 3]
            if not np.all(block == "."):
                continue
            if any(abs(r0 - zr) + abs(c0 - zc) < (h + w) // 5 for zr, zc in zones):
                continue
            layout[r0 : r0 + 3, c0 : c0 + 3] = "S"
            zones.append((r0, c0))
            break
    # people to rescue, scattered in the fuel
    ground = np.argwhere(layout == ".")
    for i in rng.choice(len(ground), size=min(6, len(ground)), replace=False):
        layout[tuple(ground[i])] = "P"
    # crew start points: on the roads and open ground of the north-west quarter and the east edge
    starts = [tuple(x) for x in np.argwhere(layout == ".") if x[1] < w // 5 or x[1] >= w - 3]
    for i in rng.choice(len(starts), size=min(8, len(starts)), replace=False):
        layout[starts[i]] = "A"
    fuel[layout == "="] = SHORT_GRASS  # road verges: light fuel a running fire crosses
    return terrain_from_grids(
        layout,
        elev.astype(np.float32),
        fuel,
        cell_m=cell_m,
        name=f"wildfire-{seed}",
        header={"generator": f"seed={seed} height={h} width={w} relief_m={relief_m!r}"},
    )
