"""First-person cameras over terrain: a height field under a sky. `cast_terrain_column` is the terrain scene of
the one camera caster (`firenav.sensors.caster`: one batch driver and one `Camera` for both scenes; a
`TerrainCamera` is a Camera over a `TerrainGround`).

The building raycaster (`firenav.sensors.raycast`) draws a flat floor under a 2.5 m ceiling. Over terrain the
camera stands `EYE_HEIGHT_M` (1.7 m) above the ground's elevation at the centre of its cell, the ground is a
height field (hills hide what is behind them, a slope ahead fills more of the view) and above it is the sky.
Everything else is the building camera's: the pinhole geometry, the span records, the smoke and hot-gas optics
and the four shaders (thermal, depth and semantic are `raycast`'s own; RGB is `raycast`'s shader with daylight
instead of a headlamp), so a terrain frame and a building frame mean the same thing pixel for pixel.

The ground along a column's ray. Elevation is given at cell centres and interpolated bilinearly; the ray walks
the grid cell by cell (DDA) as in buildings, and within a cell the ground is the straight segment between its
heights where the ray enters and leaves the cell. The column is filled bottom-up only (a y-buffer: nothing
hangs from above outdoors): each cell's surface covers the rows between the lowest still-empty row and the row
its far end projects to, so a rise hides what lies lower behind it. A pixel of a sloped segment sees it at the
exact depth where its ray meets the segment, z = (h0 - s z0) / (v - s) (h0 the segment's height at its near
end z0 relative to the eye, s its rise per metre of depth, v the row's rise per metre): one span per row. A
level segment is one plane span, the building floor's record, so flat terrain renders like the building floor
(tested). What remains above the last surface when the ray leaves the grid is ground continuing level at the
edge's height (below the horizon) and sky.

Per-cell surfaces (`TerrainGround.surface`, raised by `SURFACE_RAISE_M` above the ground):
  ground, road, safety zone   the ground itself (grass, dirt track, cleared soil)
  water                       the ground at water level (a flat, dark surface)
  rock                        an outcrop 2.0 m high (taller than the eye: it hides what is behind it)
  dense vegetation            a thicket 1.2 m high (front face and top)
  fire break, ditch, fence    a fence 0.8 m high
  burning                     a flame face 2.0 m high on the cell's entry edge, standing on the surface
  burnt out                   charred surface
  person                      the building's 1.7 m box, standing on the ground at the ray's entry into it
  sky                         emissivity 1 at Swinbank's clear-sky temperature T_sky = 0.0552 T_air^1.5 (K)
                              (Swinbank 1963, Q. J. R. Meteorol. Soc. 89:339, eq. 2): about 4 C at 20 C air.

Thermal: every surface sits at its cell's exposure temperature and reflects that air (as the building's open
cells do), so the ground's signal is its cell's air temperature seen through the smoke; burning cells are
flames at the fire's flame temperature. RGB: daylight, diffuse colour times a slope factor (1 / sqrt(1 + s^2):
ground tilted along the view catches less of the overhead sky light), fire light on hot surfaces, and the
smoke veil of `raycast` with visibility 3 / K (Jin), so smoke limits what the RGB camera sees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from firenav.sensors import raycast as RC
from firenav.sensors.raycast import (
    FLAME_M,
    MAT_BODY,
    MAT_CHAR,
    MAT_FLAME,
    MAT_HEAD,
    MAT_OUTSIDE,
    P_MAXD,
    PERSON_C,
    PERSON_HEAD_M,
    PERSON_M,
    _cell_depths,
    _cell_gas,
    _emit,
    _emitters,
    _flame_tint,
    _gas_add,
    _gas_front,
    _gas_start,
    _person_depth,
    _put_rgb,
    _ray_next,
    _ray_start,
    _row_ceil,
    _scene_params,
    _shade_start,
    _span_colours,
    _span_record,
    _veil,
    exp_neg,
)
from firenav.sensors.semantic_classes import SEMANTIC_CLASSES as SC
from firenav.sensors.thermal import exitance_lookup

EYE_HEIGHT_M = 1.7
"""Camera height above the ground's elevation (the issue's eye height; the building helmet camera is 1.6 m)."""
SMOKE_LAYER_M = 10.0
"""Top of the smoke and hot air above the camera's ground, m: the layer the wildfire's soot is mixed into
(`WildfireParams.mixing_height_m`). A ray towards the sky crosses the smoke only up to it; without a top, every
sky pixel above a plume would look through an infinitely tall column of it."""

# --- surface classes (TerrainGround.surface) -----------------------------------------------------------------
SURF_GROUND, SURF_ROAD, SURF_WATER, SURF_ROCK, SURF_VEGETATION, SURF_BREAK, SURF_SAFETY = range(7)
NUM_SURFACES = 7
SURFACE_RAISE_M = np.array([0.0, 0.0, 0.0, 2.0, 1.2, 0.8, 0.0], np.float64)
"""Height (m) of each surface class above the ground: rock outcrops, thickets and fences stand on it."""

# --- terrain materials: rows appended to raycast's tables (the shared rows keep their meaning) --------------
MAT_GRASS, MAT_ROAD, MAT_WATER, MAT_ROCK, MAT_VEG, MAT_FENCE, MAT_SOIL = range(RC.NUM_MATS, RC.NUM_MATS + 7)
SURFACE_MAT = np.array([MAT_GRASS, MAT_ROAD, MAT_WATER, MAT_ROCK, MAT_VEG, MAT_FENCE, MAT_SOIL], np.int64)
SURFACE_SEM = np.array(
    [SC["floor"], SC["floor"], SC["wall"], SC["wall"], SC["furniture"], SC["furniture"], SC["exit"]], np.int64
)
"""Semantic ids: walkable ground is `floor`, impassable water and rock `wall`, thickets and fences (crossed by
`jump`) `furniture`, a safety zone `exit` (the terrain's place of safety)."""
T_MAT_RGB = np.concatenate(
    [
        RC.MAT_RGB,
        np.array(
            [
                (0.42, 0.50, 0.24),  # grass
                (0.55, 0.50, 0.42),  # road or trail: dirt and gravel
                (0.16, 0.26, 0.34),  # water
                (0.52, 0.51, 0.49),  # rock
                (0.20, 0.33, 0.14),  # dense vegetation
                (0.60, 0.46, 0.30),  # fence, fire break
                (0.68, 0.60, 0.46),  # cleared soil of a safety zone
            ]
        ),
    ]
)
T_MAT_EMISSIVITY = np.concatenate([RC.MAT_EMISSIVITY, np.array([0.96, 0.93, 0.96, 0.93, 0.96, 0.90, 0.94])])
T_MAT_EMISSIVE = np.concatenate([RC.MAT_EMISSIVE, np.zeros(7, np.bool_)])
SKY_RGB = RC.MAT_RGB[MAT_OUTSIDE]

_S_OUT = SC["outside"]
_S_FLOOR = SC["floor"]
_S_FIRE = SC["fire"]
_S_TARGET = SC["target"]
_BURNING = np.uint8(1)
_BURNT = np.uint8(2)


def sky_temperature_c(air_c: float) -> float:
    """Swinbank's (1963) clear-sky effective temperature, deg C, for air at `air_c` deg C."""
    return 0.0552 * (air_c + 273.15) ** 1.5 - 273.15


@dataclass(frozen=True, eq=False)
class TerrainGround:
    """What the terrain camera needs of a terrain: elevation (float64 [H, W], m, at cell centres) and surface
    class (uint8 [H, W], `SURF_*`). A core with a `ground` attribute holding one is drawn by `TerrainCamera`."""

    elevation: np.ndarray
    surface: np.ndarray

    def __post_init__(self) -> None:
        e = np.ascontiguousarray(self.elevation, np.float64)
        s = np.ascontiguousarray(self.surface, np.uint8)
        if e.ndim != 2 or e.shape != s.shape:
            raise ValueError(f"TerrainGround: elevation {e.shape} and surface {s.shape} must be the same [H, W]")
        if not np.isfinite(e).all():
            raise ValueError("TerrainGround: elevation must be finite")
        if int(s.max(initial=0)) >= NUM_SURFACES:
            raise ValueError(f"TerrainGround: surface classes must be < {NUM_SURFACES}")
        for a in (e, s):
            a.setflags(write=False)
        object.__setattr__(self, "elevation", e)
        object.__setattr__(self, "surface", s)

    @classmethod
    def flat(cls, shape: tuple[int, int], elevation_m: float = 0.0) -> TerrainGround:
        return cls(np.full(shape, float(elevation_m)), np.zeros(shape, np.uint8))


@nb.njit(cache=True, nogil=True, inline="always")
def _ground_at(elev, pr, pc):
    """Bilinear elevation at (pr, pc) in cell units (cell (i, j) spans [i, i + 1) x [j, j + 1), its value sits
    at its centre), clamped at the edges. Written as lerps so equal corners give their value exactly."""
    nh, nw = elev.shape
    fr = pr - 0.5
    fc = pc - 0.5
    if fr < 0.0:
        fr = 0.0
    elif fr > nh - 1:
        fr = nh - 1.0
    if fc < 0.0:
        fc = 0.0
    elif fc > nw - 1:
        fc = nw - 1.0
    i = min(int(fr), nh - 2) if nh > 1 else 0
    j = min(int(fc), nw - 2) if nw > 1 else 0
    a = fr - i
    b = fc - j
    i1 = min(i + 1, nh - 1)
    j1 = min(j + 1, nw - 1)
    top = elev[i, j] + b * (elev[i, j1] - elev[i, j])
    bottom = elev[i1, j] + b * (elev[i1, j1] - elev[i1, j])
    return top + a * (bottom - top)


@nb.njit(cache=True, nogil=True, inline="always")
def _segment(sp, n, bot, h0, s, z0, z1, big_i, kk, sem, mat, tg, msurf, mg, gl, shade, v, cy, fpx, nrows):
    """A surface segment from (z0, h0) rising s per metre of depth to z1: the rows between its far end's row
    and `bot` (a level one is one plane span, a sloped one a span per row at its exact depth). Returns
    (n, bot)."""
    h1 = h0 + s * (z1 - z0)
    y_a = _row_ceil(h1 / z1, cy, fpx, nrows)
    if y_a < 0:
        y_a = 0
    if y_a > bot:
        return n, bot
    if s == 0.0:
        n = _emit(sp, n, y_a, bot, 1.0, h0, z0, big_i, kk, sem, mat, tg, msurf, mg, gl, shade)
        return n, y_a - 1
    c0 = h0 - s * z0
    for y in range(y_a, bot + 1):
        d = v[y] - s
        z = c0 / d if d < 0.0 else z1
        if z < z0:
            z = z0
        elif z > z1:
            z = z1
        n = _emit(sp, n, y, y, 0.0, z, z0, big_i, kk, sem, mat, tg, msurf, mg, gl, shade)
    return n, y_a - 1


@nb.njit(cache=True, nogil=True, inline="always")
def _face(sp, n, bot, top_h, z0, big_i, kk, sem, mat, tg, msurf, mg, gl, shade, cy, fpx, nrows):
    """A vertical face at depth z0 up to height top_h (relative to the eye): rows from its top's row to `bot`.
    Returns (n, bot)."""
    y_a = _row_ceil(top_h / z0, cy, fpx, nrows)
    if y_a < 0:
        y_a = 0
    if y_a <= bot:
        n = _emit(sp, n, y_a, bot, 0.0, z0, z0, big_i, kk, sem, mat, tg, msurf, mg, gl, shade)
        bot = y_a - 1
    return n, bot


@nb.njit(cache=True, nogil=True)
def cast_terrain_column(
    mode, burn, temp, smoke, elev, surf, raise_m, r0, c0, h, u, pr, pc, v, nrows, p, mtab, emis, t_sky, layer_m, sp, zb,
    ib, kb,
):  # fmt: skip
    """Spans of one column over terrain (rows [y0, y1] and what they see); returns how many are in `sp`.

    burn/temp/smoke/elev/surf are [H, W]; the camera is EYE height (p[P_HC]) above the ground at the centre of
    cell (r0, c0) facing h; (pr, pc) is the person's cell (-1: none). The gas optics along the ray are those of
    `raycast.cast_column` (the same accumulations in the same order). zb / ib / kb are scratch: each cell's entry
    depth, smoke integral there and extinction, for the sky rows, which see smoke only below `layer_m`."""
    nh, nw = burn.shape
    thermal, rgb, cell_m, hc, flame_c, amb, kir, fpx, cy = _scene_params(p, mode)
    dr, dc, s_mid, step_r, step_c, t_dr, t_dc, t_r, t_c = _ray_start(h, u)
    r, c, z_in, side, n = r0, c0, 0.0, 0, 0
    bot = nrows - 1
    big_i, a_ir, w_ir, tau_ir, g_vis, w_vis, tau_vis = _gas_start()
    m_prev, m_flame, m_person, ph = _emitters(thermal, mtab, emis, temp[r0, c0], flame_c, cell_m)
    e_cam = elev[r0, c0]
    pr0 = r0 + 0.5
    pc0 = c0 + 0.5
    # the ground's height (relative to the eye) where the ray enters the current cell; the camera's own cell
    # starts at its centre, hc below the eye
    g_in = (_ground_at(elev, pr0, pc0) - e_cam) - hc
    raise_prev = raise_m[surf[r0, c0]]
    ncell = 0
    for _ in range(nh + nw + 4):
        if r < 0 or r >= nh or c < 0 or c >= nw:
            break
        z_out, z0, z1 = _cell_depths(t_r, t_c, z_in, cell_m)
        zb[ncell] = z0
        ib[ncell] = big_i
        kb[ncell] = smoke[r, c]
        ncell += 1
        g_out = (_ground_at(elev, pr0 + z_out * dr, pc0 + z_out * dc) - e_cam) - hc
        sc = surf[r, c]
        rz = raise_m[sc]
        bstate = burn[r, c]
        kk, tg, dz, m_gas, e_ir, w_c, mg_in, e_vis, wv_c, glow_c, gl_in = _cell_gas(
            thermal, rgb, mtab, smoke, temp, r, c, z0, z1, s_mid, kir, a_ir, w_ir, tau_ir, g_vis, w_vis, tau_vis
        )
        mg_front, gl_front = _gas_front(a_ir, w_ir, m_prev, g_vis, w_vis)
        mat = SURFACE_MAT[sc]
        sem = SURFACE_SEM[sc]
        if bstate == _BURNT:
            mat = MAT_CHAR
        shade_side = 1.0 if side == 0 else 0.8
        own = z0 <= 1e-9
        if not own:
            # 1. on the entry edge: flames standing on the surface, then a raised surface's front face
            if bstate == _BURNING:
                m_fl = m_flame + (1.0 - emis[MAT_FLAME]) * m_gas
                n, bot = _face(
                    sp, n, bot, g_in + rz + FLAME_M, z0, big_i, kk, _S_FIRE, MAT_FLAME, flame_c, m_fl,
                    mg_front, gl_front, 1.0, cy, fpx, nrows,
                )  # fmt: skip
            if rz > raise_prev:
                n, bot = _face(
                    sp, n, bot, g_in + rz, z0, big_i, kk, sem, mat, tg, m_gas, mg_front, gl_front, shade_side,
                    cy, fpx, nrows,
                )  # fmt: skip
        # 2. the surface across the cell (split by the person standing in it)
        s = (g_out - g_in) / dz if dz > 1e-12 else 0.0
        shade = (1.0 if (r + c) % 2 == 0 else 0.94) / math.sqrt(1.0 + s * s)
        z_split = z1
        if r == pr and c == pc:
            z_split = _person_depth(pr, pc, r0, c0, dr, dc, ph, cell_m, z1)
        if z_split < z1 and z_split > z0:
            n, bot = _segment(
                sp, n, bot, g_in + rz, s, z0, z_split, big_i, kk, sem, mat, tg, m_gas, mg_in, gl_in, shade,
                v, cy, fpx, nrows,
            )  # fmt: skip
            ip = big_i + kk * (z_split - z0)
            g_p = g_in + s * (z_split - z0)
            m_body = m_person + (1.0 - emis[MAT_BODY]) * m_gas
            n, bot = _face(
                sp, n, bot, g_p + PERSON_HEAD_M, z_split, ip, kk, _S_TARGET, MAT_BODY, PERSON_C, m_body,
                mg_in, gl_in, 1.0, cy, fpx, nrows,
            )  # fmt: skip
            n, bot = _face(
                sp, n, bot, g_p + PERSON_M, z_split, ip, kk, _S_TARGET, MAT_HEAD, PERSON_C, m_body,
                mg_in, gl_in, 1.0, cy, fpx, nrows,
            )  # fmt: skip
            # the rest of the cell behind the person
            zc_ = z_split
            n, bot = _segment(
                sp, n, bot, g_p + rz, s, zc_, z1, big_i + kk * (zc_ - z0), kk, sem, mat, tg, m_gas, mg_in,
                gl_in, shade, v, cy, fpx, nrows,
            )  # fmt: skip
        else:
            n, bot = _segment(
                sp, n, bot, g_in + rz, s, z0, z1, big_i, kk, sem, mat, tg, m_gas, mg_in, gl_in, shade,
                v, cy, fpx, nrows,
            )  # fmt: skip
        a_ir, w_ir, tau_ir, g_vis, w_vis, tau_vis, big_i = _gas_add(
            a_ir, w_ir, tau_ir, g_vis, w_vis, tau_vis, big_i, m_gas, e_ir, w_c, e_vis, wv_c, glow_c, kk, dz
        )
        m_prev = m_gas
        raise_prev = rz
        g_in = g_out
        if bot < 0:
            return n
        r, c, z_in, t_r, t_c, side = _ray_next(r, c, t_r, t_c, t_dr, t_dc, step_r, step_c)
    if bot < 0:
        return n
    # beyond the grid: the ground goes on level at the edge's height (rows below the horizon), then the sky
    mg, gl = _gas_front(a_ir, w_ir, m_prev, g_vis, w_vis)
    zr = z_in * cell_m
    y_h = int(math.floor(cy - 0.5)) + 1  # first row looking below the horizon
    if g_in < 0.0 and y_h <= bot:
        ya = y_h if y_h > 0 else 0
        ms = exitance_lookup(mtab, amb) if thermal else 0.0
        n = _emit(sp, n, ya, bot, 1.0, g_in, zr, big_i, 0.0, _S_FLOOR, MAT_GRASS, amb, ms, mg, gl, 1.0)
        bot = ya - 1
    if bot < 0:
        return n
    ms = exitance_lookup(mtab, t_sky) if thermal else 0.0
    if big_i <= 0.0:
        return _emit(sp, n, 0, bot, 0.0, p[P_MAXD], zr, big_i, 0.0, _S_OUT, MAT_OUTSIDE, t_sky, ms, mg, gl, 1.0)
    # sky rows looking up leave the smoke where their ray passes the layer's top: one span per row
    top_h = layer_m - hc
    k = ncell - 1
    for y in range(bot, -1, -1):  # upwards: the layer's top comes nearer, so the cell index only falls
        iy = big_i
        if v[y] > 0.0:
            zt = top_h / v[y]
            if zt < zr:
                while k > 0 and zb[k] > zt:
                    k -= 1
                iy = ib[k] + kb[k] * (zt - zb[k])
        n = _emit(sp, n, y, y, 0.0, p[P_MAXD], zr, iy, 0.0, _S_OUT, MAT_OUTSIDE, t_sky, ms, mg, gl, 1.0)
    return n


@nb.njit(cache=True, nogil=True, fastmath=True)
def _shade_rgb_day(sp, n, x, s3, p, mat_rgb, mat_emissive, smoke_rgb, glow_rgb, inv_v, out):
    """`raycast._shade_rgb` under daylight: diffuse colour times the span's shade (no headlamp fall-off), fire
    light on hot surfaces, the emitted colour of emissive materials, then the same smoke veil."""
    amb, heat_span, s3x = _shade_start(p, s3, x)
    for j in range(n):
        y0, y1, plane, zc, zref, iref, kk, mat, clear = _span_record(sp, j)
        br, bg, bb, ar, ag, ab, vr, vg, vb = _span_colours(
            sp, j, mat, amb, heat_span, mat_rgb, mat_emissive, smoke_rgb, glow_rgb
        )
        flame = mat == MAT_FLAME
        for y in range(y0, y1):
            z = zc * inv_v[y] if plane else zc
            cr = br + ar
            cg = bg + ag
            cb = bb + ab
            if flame:  # yellow at the base, red at the top (heights from the span's row range)
                hgt = min(max(float(y1 - 1 - y) / max(float(y1 - y0), 1.0), 0.0), 1.0)
                cg, cb = _flame_tint(cg, cb, hgt)
            if not clear:
                od = iref + kk * (z - zref)
                cr, cg, cb = _veil(exp_neg(s3x[y] * od), cr, cg, cb, vr, vg, vb)
            _put_rgb(out, y, x, cr, cg, cb)
