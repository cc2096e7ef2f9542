"""First-person raycaster over a floor's grid: the scene model, the building's column caster and the shaders of
the one camera caster (`firenav.sensors.caster` runs them over a batch of envs; `terrain_camera` casts the
terrain's columns with the same ray, gas and colour helpers defined here).

Why one file of about 800 lines: the span record, the scene's surfaces, the column caster that emits them and
the shaders that read them are one data format and its two sides; split, every change to a span field would
touch three files.

Geometry. A camera stands at the centre of its cell, `CAMERA_HEIGHT_M` (1.6 m, a firefighter's helmet) above
the floor, looking along the heading (0 N, 1 E, 2 S, 3 W), a pinhole with square pixels and horizontal field
of view `fov_deg`: column x looks along fwd + u * right, u = (2 (x + 0.5) / W - 1) tan(fov / 2); row y has
v = (H / 2 - (y + 0.5)) / f, f = (W / 2) / tan(fov / 2), so the vertical field of view follows from the aspect.

One ray per column walks the floor's grid cell by cell (DDA). The scene of a column is a vertical slice, so its
pixels are filled in two runs, bottom-up (floor, low blocks, anything standing on the floor) and top-down
(ceiling, door lintels), each surface clipped against what nearer surfaces already cover. This is exact for
the scene model and costs O(cells + rows) per column. Per-row distances of the floor, ceiling and block tops
are perspective-correct: a plane at height h meets row y's ray at z = (h - 1.6 m) / v.

The scene, per cell kind (cells are `cell_m` wide):
  WALL       opaque, floor to ceiling (2.5 m)
  WINDOW     opaque; glass between 0.9 m and 2.1 m, wall sill and lintel (glass is opaque at 8-14 um too)
  DOOR/EXIT  open doorway with a lintel and soffit at 2.05 m; exits also have a green floor and sign
  FURNITURE  a block 0.8 m high covering the cell (front and top faces)
  STAIRS_UP  a block 0.5 m high (the first steps of a flight); STAIRS_DOWN: a floor of class 'stairs'
  burning    any cell on fire holds a flame volume 2.0 m high over the whole cell (at flame temperature)
  burnt out  charred floor (and charred furniture)
  person     a 0.5 m wide, 1.7 m tall box (37 C, emissivity 0.98) centred on the agent's target cell
  outside    beyond the grid (through an exit): sky at ambient temperature, depth = `max_depth`

Depth is z-depth: the distance along the view direction (not along the ray), in metres. A wall k cells
straight ahead (k - 1 open cells between) is at depth (k - 0.5) * cell_m, the same in every row and column
that sees it.

Smoke: extinction coefficient K (1/m) is uniform within a cell; along a pixel's ray the optical depth to
z-depth z is |D| * integral_0^z K dz', |D| = sqrt(1 + u^2 + v^2) the 3-D path length per metre of depth.
Visible light keeps exp(-optical depth) of a surface's contrast, so a lit surface fades to 5 % at the
visibility S = 3 / K (Jin; ../shared/reference/fire-and-safety.md, "Smoke and visibility"); the thermal
camera sees through it with the infrared extinction (`firenav.sensors.thermal`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from firenav._jit import borrowed
from firenav.sensors.semantic_classes import SEMANTIC_CLASSES as SC
from firenav.sensors.thermal import MATERIAL_EMISSIVITY, exitance_lookup, gain_update, map_frame
from firenav.world.cells import CellKind
from firenav.world.motion import DC, DR

# --- scene dimensions (metres) ------------------------------------------------------------------------------
CAMERA_HEIGHT_M = 1.6
CEILING_M = 2.5
LINTEL_M = 2.05
SILL_M = 0.9
WINDOW_TOP_M = 2.1
FURNITURE_M = 0.8
STAIRS_M = 0.5
FLAME_M = 2.0
PERSON_M = 1.7
PERSON_HEAD_M = 1.45
PERSON_HALF_WIDTH_M = 0.25
PERSON_C = 37.0

# --- materials (rows of the colour / emissivity tables) -----------------------------------------------------
MAT_OUTSIDE, MAT_WALL, MAT_FLOOR, MAT_CEILING, MAT_DOOR, MAT_GLASS, MAT_FURN, MAT_STAIRS = 0, 1, 2, 3, 4, 5, 6, 7
MAT_FLAME, MAT_BODY, MAT_HEAD, MAT_EXIT_FLOOR, MAT_EXIT_SIGN, MAT_CHAR, MAT_STAIRS_DOWN = 8, 9, 10, 11, 12, 13, 14
NUM_MATS = 15

_EM = MATERIAL_EMISSIVITY
MAT_EMISSIVITY = np.array(
    [
        _EM["outside"],
        _EM["wall"],
        _EM["floor"],
        _EM["ceiling"],
        _EM["door"],
        _EM["window"],
        _EM["furniture"],
        _EM["stairs"],
        _EM["flame"],
        _EM["person"],
        _EM["person"],
        _EM["exit"],
        _EM["exit"],
        _EM["floor"],
        _EM["stairs"],
    ],
    np.float64,
)
#: linear RGB in [0, 1]: diffuse colour (lit by a headlamp) or, for emissive materials, emitted colour
MAT_RGB = np.array(
    [
        (0.72, 0.82, 0.95),  # outside: daylight
        (0.80, 0.78, 0.73),  # wall: plaster
        (0.58, 0.46, 0.34),  # floor: wood
        (0.88, 0.88, 0.86),  # ceiling
        (0.52, 0.33, 0.17),  # door lintel: timber
        (0.62, 0.80, 0.95),  # glass (daylight behind it)
        (0.50, 0.36, 0.62),  # furniture: upholstery
        (0.35, 0.62, 0.88),  # stairs
        (1.00, 0.90, 0.40),  # flame (base colour; the top fades to red)
        (0.95, 0.62, 0.10),  # person's clothes (high-visibility orange)
        (0.92, 0.72, 0.58),  # person's head
        (0.25, 0.72, 0.36),  # exit floor
        (0.10, 1.00, 0.35),  # exit sign (emissive)
        (0.11, 0.09, 0.08),  # char
        (0.18, 0.38, 0.62),  # stairs down
    ],
    np.float64,
)
MAT_EMISSIVE = np.zeros(NUM_MATS, np.bool_)
MAT_EMISSIVE[[MAT_OUTSIDE, MAT_GLASS, MAT_FLAME, MAT_EXIT_SIGN]] = True
SMOKE_RGB = np.array((0.46, 0.46, 0.48))
GLOW_RGB = np.array((0.95, 0.45, 0.10))

# --- render modes -------------------------------------------------------------------------------------------
MODE_THERMAL, MODE_RGB, MODE_DEPTH, MODE_SEMANTIC = 0, 1, 2, 3

# --- span record fields -------------------------------------------------------------------------------------
F_Y0, F_Y1, F_PLANE, F_Z, F_ZREF, F_IREF, F_K, F_SEM, F_MAT, F_TS, F_MSURF, F_MGAS, F_GLOW, F_SHADE = range(14)
NFIELDS = 14

# --- scalar parameter vector (Camera.params) ----------------------------------------------------------------
P_CELL_M, P_HC, P_FLAME_C, P_AMB_C, P_KIR, P_FPX, P_CY, P_MAXD, P_HOT, P_UP, P_DOWN, P_INVSTEP, P_SIGMA = range(13)
NPARAMS = 13

_K_WALL = np.uint8(CellKind.WALL)
_K_WINDOW = np.uint8(CellKind.WINDOW)
_K_DOOR = np.uint8(CellKind.DOOR)
_K_FURN = np.uint8(CellKind.FURNITURE)
_K_UP = np.uint8(CellKind.STAIRS_UP)
_K_DOWN = np.uint8(CellKind.STAIRS_DOWN)
_K_EXIT = np.uint8(CellKind.EXIT)
_BURNING = np.uint8(1)
_BURNT = np.uint8(2)

_S_OUT = SC["outside"]
_S_WALL = SC["wall"]
_S_FLOOR = SC["floor"]
_S_CEIL = SC["ceiling"]
_S_DOOR = SC["door"]
_S_WIN = SC["window"]
_S_FURN = SC["furniture"]
_S_STAIRS = SC["stairs"]
_S_FIRE = SC["fire"]
_S_TARGET = SC["target"]
_S_EXIT = SC["exit"]


@nb.njit(cache=True, nogil=True, inline="always")
def _row_at(v: float, cy: float, fpx: float, nrows: int, up: bool) -> int:
    """The image row where a ray of slope v (height / depth) lands, rounded up (`up`) or down, clamped to
    [-1, nrows]."""
    x = cy - 0.5 - v * fpx
    if x < -1.0:
        return -1
    if x > nrows:
        return nrows
    return int(math.ceil(x)) if up else int(math.floor(x))


@nb.njit(cache=True, nogil=True, inline="always")
def _row_ceil(v: float, cy: float, fpx: float, nrows: int) -> int:
    return _row_at(v, cy, fpx, nrows, True)


@nb.njit(cache=True, nogil=True, inline="always")
def _row_floor(v: float, cy: float, fpx: float, nrows: int) -> int:
    return _row_at(v, cy, fpx, nrows, False)


@nb.njit(cache=True, nogil=True, inline="always")
def _emit(sp, n, y0, y1, plane, z, zref, iref, k, sem, mat, ts, msurf, mgas, glow, shade):
    sp[n, F_Y0] = y0
    sp[n, F_Y1] = y1
    sp[n, F_PLANE] = plane
    sp[n, F_Z] = z
    sp[n, F_ZREF] = zref
    sp[n, F_IREF] = iref
    sp[n, F_K] = k
    sp[n, F_SEM] = sem
    sp[n, F_MAT] = mat
    sp[n, F_TS] = ts
    sp[n, F_MSURF] = msurf
    sp[n, F_MGAS] = mgas
    sp[n, F_GLOW] = glow
    sp[n, F_SHADE] = shade
    return n + 1


@nb.njit(cache=True, nogil=True, inline="always")
def _rad(thermal, eps, mtab, ts, m_refl):
    """Surface band exitance eps * M(T_s) + (1 - eps) * M(T_r) (only the thermal mode needs it)."""
    if not thermal:
        return 0.0
    return eps * exitance_lookup(mtab, ts) + (1.0 - eps) * m_refl


@nb.njit(cache=True, nogil=True, inline="always")
def _clip_top(y: int, top: int) -> int:
    return y if y >= top else top


@nb.njit(cache=True, nogil=True, inline="always")
def _clip_bot(y: int, bot: int) -> int:
    return y if y <= bot else bot


@nb.njit(cache=True, nogil=True, inline="always")
def _wall_spans(sp, n, top, bot, k, z0, ts, m_wall, m_glass, big_i, mg, gl, shade, hc, cy, fpx, nrows):
    """A wall fills the rest of the column; a window is lintel wall, then glass down to the sill, then sill wall.
    Returns n (the ray ends here)."""
    if k == _K_WALL:
        return _emit(sp, n, top, bot, 0.0, z0, z0, big_i, 0.0, _S_WALL, MAT_WALL, ts, m_wall, mg, gl, shade)
    y_a = _clip_bot(_row_floor((WINDOW_TOP_M - hc) / z0, cy, fpx, nrows), bot)
    y_b = _clip_bot(_row_floor((SILL_M - hc) / z0, cy, fpx, nrows), bot)
    if y_a >= top:
        n = _emit(sp, n, top, y_a, 0.0, z0, z0, big_i, 0.0, _S_WALL, MAT_WALL, ts, m_wall, mg, gl, shade)
        top = y_a + 1
    if y_b >= top:
        n = _emit(sp, n, top, y_b, 0.0, z0, z0, big_i, 0.0, _S_WIN, MAT_GLASS, ts, m_glass, mg, gl, shade)
        top = y_b + 1
    if top <= bot:
        n = _emit(sp, n, top, bot, 0.0, z0, z0, big_i, 0.0, _S_WALL, MAT_WALL, ts, m_wall, mg, gl, shade)
    return n


@nb.njit(cache=True, nogil=True, inline="always")
def _face_spans(
    sp, n, top, bot, k, z0, y_flame, burning, big_i, kk, tg, m_gas, m_fl, mg, gl, shade, hc, cy, fpx, nrows, flame_c
):
    """Faces on a cell's entry plane: a doorway's lintel (top down) and flames (bottom up). Returns (n, top, bot)."""
    if k == _K_DOOR or k == _K_EXIT:
        y_b = _clip_bot(_row_floor((LINTEL_M - hc) / z0, cy, fpx, nrows), bot)
        if y_b >= top:
            mat = MAT_DOOR if k == _K_DOOR else MAT_EXIT_SIGN
            sem = _S_DOOR if k == _K_DOOR else _S_EXIT
            n = _emit(sp, n, top, y_b, 0.0, z0, z0, big_i, kk, sem, mat, tg, m_gas, mg, gl, shade)
            top = y_b + 1
    if burning:
        y_a = _clip_top(_row_ceil((y_flame - hc) / z0, cy, fpx, nrows), top)
        if y_a <= bot:
            n = _emit(sp, n, y_a, bot, 0.0, z0, z0, big_i, kk, _S_FIRE, MAT_FLAME, flame_c, m_fl, mg, gl, 1.0)
            bot = y_a - 1
    return n, top, bot


@nb.njit(cache=True, nogil=True, inline="always")
def _block_spans(
    sp,
    n,
    top,
    bot,
    k,
    bstate,
    own,
    z0,
    z1,
    big_i,
    kk,
    tg,
    m_gas,
    mg_front,
    gl_front,
    mg_in,
    gl_in,
    shade,
    block_h,
    hc,
    cy,
    fpx,
    nrows,
):
    """Furniture or an up-stairs block: its front face (unless the camera stands in it) and its top.
    Returns (n, bot)."""
    if k == _K_FURN:
        mat = MAT_CHAR if bstate == _BURNT else MAT_FURN
        sem = _S_FURN
    else:
        mat = MAT_CHAR if bstate == _BURNT else MAT_STAIRS
        sem = _S_STAIRS
    if not own:
        y_a = _clip_top(_row_ceil((block_h - hc) / z0, cy, fpx, nrows), top)
        if y_a <= bot:
            n = _emit(sp, n, y_a, bot, 0.0, z0, z0, big_i, kk, sem, mat, tg, m_gas, mg_front, gl_front, shade)
            bot = y_a - 1
    y_a = _clip_top(_row_ceil((block_h - hc) / z1, cy, fpx, nrows), top)
    if y_a <= bot:
        n = _emit(sp, n, y_a, bot, 1.0, block_h - hc, z0, big_i, kk, sem, mat, tg, m_gas, mg_in, gl_in, 1.1)
        bot = y_a - 1
    return n, bot


@nb.njit(cache=True, nogil=True, inline="always")
def _floor_material(k, bstate):
    """(material, semantic class) of a cell's floor."""
    if bstate == _BURNT:
        return MAT_CHAR, _S_FLOOR
    if k == _K_EXIT:
        return MAT_EXIT_FLOOR, _S_EXIT
    if k == _K_DOWN:
        return MAT_STAIRS_DOWN, _S_STAIRS
    return MAT_FLOOR, _S_FLOOR


@nb.njit(cache=True, nogil=True, inline="always")
def _slab(cr, d, ph, t_near, t_far):
    """One axis of the slab test: the ray (direction d per cell of depth) against [cr - ph, cr + ph] narrows
    (t_near, t_far); a ray parallel to the axis hits only if it starts inside. Returns (t_near, t_far, hit)."""
    if d != 0.0:
        ta = (cr - ph) / d
        tb = (cr + ph) / d
        if ta > tb:
            ta, tb = tb, ta
        return max(t_near, ta), min(t_far, tb), True
    return t_near, t_far, not abs(cr) > ph


@nb.njit(cache=True, nogil=True, inline="always")
def _person_depth(pr, pc, r0, c0, dr, dc, ph, cell_m, z1):
    """Depth (m) at which this column's ray enters the person's box in their cell, else z1 (slab test, in
    cells along the ray)."""
    t_near, t_far, hit_r = _slab(pr - r0, dr, ph, -1e30, 1e30)
    t_near, t_far, hit_c = _slab(pc - c0, dc, ph, t_near, t_far)
    if hit_r and hit_c and t_near <= t_far and t_near > 1e-6:
        return t_near * cell_m
    return z1


@nb.njit(cache=True, nogil=True, inline="always")
def _floor_spans(
    sp, n, top, bot, mat, sem, z0, z1, z_split, big_i, kk, tg, m_gas, m_body, mg, gl, checker, hc, cy, fpx, nrows
):
    """The floor up to z_split; when the person stands in the cell (z_split < z1) their body, their head and the
    floor behind them. Returns (n, bot)."""
    y_a = _clip_top(_row_ceil(-hc / z_split, cy, fpx, nrows), top)
    if y_a <= bot:
        n = _emit(sp, n, y_a, bot, 1.0, -hc, z0, big_i, kk, sem, mat, tg, m_gas, mg, gl, checker)
        bot = y_a - 1
    if z_split < z1:
        ip = big_i + kk * (z_split - z0)
        y_a = _clip_top(_row_ceil((PERSON_HEAD_M - hc) / z_split, cy, fpx, nrows), top)
        if y_a <= bot:
            n = _emit(
                sp, n, y_a, bot, 0.0, z_split, z_split, ip, kk, _S_TARGET, MAT_BODY, PERSON_C, m_body, mg, gl, 1.0
            )
            bot = y_a - 1
        y_a = _clip_top(_row_ceil((PERSON_M - hc) / z_split, cy, fpx, nrows), top)
        if y_a <= bot:
            n = _emit(
                sp, n, y_a, bot, 0.0, z_split, z_split, ip, kk, _S_TARGET, MAT_HEAD, PERSON_C, m_body, mg, gl, 1.0
            )
            bot = y_a - 1
        y_a = _clip_top(_row_ceil(-hc / z1, cy, fpx, nrows), top)
        if y_a <= bot:
            n = _emit(sp, n, y_a, bot, 1.0, -hc, z0, big_i, kk, sem, mat, tg, m_gas, mg, gl, checker)
            bot = y_a - 1
    return n, bot


@nb.njit(cache=True, nogil=True, inline="always")
def _ceiling_span(sp, n, top, bot, k, z0, z1, big_i, kk, tg, m_gas, mg, gl, hc, cy, fpx, nrows):
    """The ceiling (a doorway's soffit under its lintel). Returns (n, top)."""
    is_door = k == _K_DOOR or k == _K_EXIT
    ceil_h = LINTEL_M if is_door else CEILING_M
    y_b = _clip_bot(_row_floor((ceil_h - hc) / z1, cy, fpx, nrows), bot)
    if y_b >= top:
        if is_door:
            mat = MAT_DOOR
            sem = _S_DOOR if k == _K_DOOR else _S_EXIT
        else:
            mat = MAT_CEILING
            sem = _S_CEIL
        n = _emit(sp, n, top, y_b, 1.0, ceil_h - hc, z0, big_i, kk, sem, mat, tg, m_gas, mg, gl, 1.0)
        top = y_b + 1
    return n, top


# --- the ray and its gas: shared by the building and the terrain scene (`terrain_camera.cast_terrain_column`) ---
@nb.njit(cache=True, nogil=True, inline="always")
def _ray_start(h, u):
    """Column ray of a camera facing h at image coordinate u: its direction (dr, dc per unit of depth), its 3-D
    path per metre of depth along the horizon row, its grid steps and the depths (in cells) between row and
    column boundaries (1e30: never)."""
    hr = (h + 1) % 4
    dr = DR[h] + u * DR[hr]
    dc = DC[h] + u * DC[hr]
    s_mid = math.sqrt(1.0 + u * u)  # 3-D path per metre of depth along the horizon row
    step_r = 1 if dr > 0 else -1
    step_c = 1 if dc > 0 else -1
    t_dr = abs(1.0 / dr) if dr != 0.0 else 1e30
    t_dc = abs(1.0 / dc) if dc != 0.0 else 1e30
    # the camera stands at its cell's centre: half a cell to the first row / column boundary
    return dr, dc, s_mid, step_r, step_c, t_dr, t_dc, 0.5 * t_dr, 0.5 * t_dc


@nb.njit(cache=True, nogil=True, inline="always")
def _gas_start():
    """The gas sums along a ray before its first cell: (big_i, a_ir, w_ir, tau_ir, g_vis, w_vis, tau_vis).
    I = integral K dz; thermal: A / W is the IR-opacity-weighted mean gas exitance (emission (1 - tau) M_gas);
    rgb: G / WV the visible-opacity-weighted glow of hot smoke."""
    return 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0


@nb.njit(cache=True, nogil=True, inline="always")
def _cell_depths(t_r, t_c, z_in, cell_m):
    """Where the ray leaves the cell it is in (cells) and its entry and exit depths (m): (z_out, z0, z1)."""
    z_out = t_r if t_r < t_c else t_c
    return z_out, z_in * cell_m, z_out * cell_m


@nb.njit(cache=True, nogil=True, inline="always")
def _scene_params(p, mode):
    """(thermal mode?, rgb mode?, cell_m, camera height, flame and ambient temperature, IR extinction ratio,
    focal length px, centre row)."""
    return (
        mode == MODE_THERMAL,
        mode == MODE_RGB,
        p[P_CELL_M],
        p[P_HC],
        p[P_FLAME_C],
        p[P_AMB_C],
        p[P_KIR],
        p[P_FPX],
        p[P_CY],
    )


@nb.njit(cache=True, nogil=True, inline="always")
def _ray_next(r, c, t_r, t_c, t_dr, t_dc, step_r, step_c):
    """One DDA step into the next cell: (r, c, entry depth in cells, t_r, t_c, side 0 row / 1 column)."""
    if t_r < t_c:
        return r + step_r, c, t_r, t_r + t_dr, t_c, 0
    return r, c + step_c, t_c, t_r, t_c + t_dc, 1


@nb.njit(cache=True, nogil=True, inline="always")
def _emitters(thermal, mtab, emis, t_cam, flame_c, cell_m):
    """(exitance of the camera cell's gas, flame and person emission, person half-width in cells)."""
    m_prev = exitance_lookup(mtab, t_cam) if thermal else 0.0
    # surfaces inside an open cell sit at its gas temperature and reflect that gas: eps M + (1 - eps) M = M
    m_flame = 0.0
    m_person = 0.0
    if thermal:
        m_flame = emis[MAT_FLAME] * exitance_lookup(mtab, flame_c)
        m_person = emis[MAT_BODY] * exitance_lookup(mtab, PERSON_C)
    ph = PERSON_HALF_WIDTH_M / cell_m
    if ph > 0.45:
        ph = 0.45
    return m_prev, m_flame, m_person, ph


@nb.njit(cache=True, nogil=True, inline="always")
def _gas_front(a_ir, w_ir, m_prev, g_vis, w_vis):
    """Gas in front of the cell being entered: IR-opacity-weighted mean exitance, visible glow."""
    mg = a_ir / w_ir if w_ir > 1e-12 else m_prev
    gl = g_vis / w_vis if w_vis > 1e-12 else 0.0
    return mg, gl


@nb.njit(cache=True, nogil=True, inline="always")
def _cell_gas(thermal, rgb, mtab, smoke, temp, r, c, z0, z1, s_mid, kir, a_ir, w_ir, tau_ir, g_vis, w_vis, tau_vis):
    """Gas optics of open cell (r, c) crossed from depth z0 to z1 (dz) at its gas temperature tg and extinction
    kk: (kk, tg, dz, m_gas, e_ir, w_c, mg_in, e_vis, wv_c, glow_c, gl_in), the IR terms only in thermal mode,
    the visible ones only in RGB."""
    kk = smoke[r, c]
    tg = temp[r, c]
    dz = z1 - z0
    m_gas = 0.0
    e_ir = 1.0
    w_c = 0.0
    mg_in = 0.0
    if thermal:
        m_gas = exitance_lookup(mtab, tg)
        if kk > 0.0:
            e_ir = exp_neg(kir * kk * dz * s_mid)
            w_c = tau_ir * (1.0 - e_ir)
        mg_in = (a_ir + w_c * m_gas) / (w_ir + w_c) if w_ir + w_c > 1e-12 else m_gas
    e_vis = 1.0
    wv_c = 0.0
    glow_c = 0.0
    gl_in = 0.0
    if rgb:
        glow_c = (tg - 250.0) / 500.0
        if glow_c < 0.0:
            glow_c = 0.0
        elif glow_c > 1.0:
            glow_c = 1.0
        if kk > 0.0:
            e_vis = exp_neg(kk * dz * s_mid)
            wv_c = tau_vis * (1.0 - e_vis)
        gl_in = (g_vis + wv_c * glow_c) / (w_vis + wv_c) if w_vis + wv_c > 1e-12 else glow_c
    return kk, tg, dz, m_gas, e_ir, w_c, mg_in, e_vis, wv_c, glow_c, gl_in


@nb.njit(cache=True, nogil=True, inline="always")
def _gas_add(a_ir, w_ir, tau_ir, g_vis, w_vis, tau_vis, big_i, m_gas, e_ir, w_c, e_vis, wv_c, glow_c, kk, dz):
    """The sums along the ray after crossing a cell (`_cell_gas`'s terms)."""
    return (
        a_ir + w_c * m_gas,
        w_ir + w_c,
        tau_ir * e_ir,
        g_vis + wv_c * glow_c,
        w_vis + wv_c,
        tau_vis * e_vis,
        big_i + kk * dz,
    )


@nb.njit(cache=True, nogil=True)
def cast_column(mode, kind, burn, temp, smoke, r0, c0, h, u, pr, pc, nrows, p, mtab, emis, sp):
    """Spans of one column: rows [y0, y1] and the surface they see. Returns the number of spans in `sp`.

    kind/burn/temp/smoke are one floor's [H, W] arrays; the camera is at the centre of cell (r0, c0) facing h;
    (pr, pc) is the person's cell on this floor (-1: none). Gas optics are only accumulated for the modes
    that use them (thermal: infrared opacity-weighted gas exitance; rgb: visible opacity-weighted glow).

    The ray walks the grid cell by cell (DDA). Each surface kind emits its spans in a helper of its own, filling
    the column from the top (`top`) and the bottom (`bot`) towards the horizon: walls and windows
    (`_wall_spans`, the ray ends), doorway lintels and flames on a cell's entry plane (`_face_spans`), furniture
    and stairs blocks (`_block_spans`), the floor and the person (`_floor_spans`), the ceiling (`_ceiling_span`).
    """
    nh, nw = kind.shape
    thermal, rgb, cell_m, hc, flame_c, amb, kir, fpx, cy = _scene_params(p, mode)
    # t_r / t_c: depth (in cells) to the next row / column boundary
    dr, dc, s_mid, step_r, step_c, t_dr, t_dc, t_r, t_c = _ray_start(h, u)
    r, c, z_in, side, n = r0, c0, 0.0, 0, 0
    top = 0
    bot = nrows - 1
    big_i, a_ir, w_ir, tau_ir, g_vis, w_vis, tau_vis = _gas_start()
    m_prev, m_flame, m_person, ph = _emitters(thermal, mtab, emis, temp[r0, c0], flame_c, cell_m)
    for _ in range(nh + nw + 4):
        if r < 0 or r >= nh or c < 0 or c >= nw:
            if top <= bot:
                mg, gl = _gas_front(a_ir, w_ir, m_prev, g_vis, w_vis)
                ms = exitance_lookup(mtab, amb) if thermal else 0.0
                zr = z_in * cell_m
                n = _emit(sp, n, top, bot, 0.0, p[P_MAXD], zr, big_i, 0.0, _S_OUT, MAT_OUTSIDE, amb, ms, mg, gl, 1.0)
            return n
        z_out, z0, z1 = _cell_depths(t_r, t_c, z_in, cell_m)
        k = kind[r, c]
        shade_side = 1.0 if side == 0 else 0.8
        mg_front, gl_front = _gas_front(a_ir, w_ir, m_prev, g_vis, w_vis)
        if k == _K_WALL or k == _K_WINDOW:
            ts = temp[r, c]
            m_wall = _rad(thermal, emis[MAT_WALL], mtab, ts, m_prev)
            m_glass = _rad(thermal, emis[MAT_GLASS], mtab, ts, m_prev) if k == _K_WINDOW else 0.0
            return _wall_spans(
                sp, n, top, bot, k, z0, ts, m_wall, m_glass, big_i, mg_front, gl_front, shade_side, hc, cy, fpx, nrows
            )
        # --- an open cell: its gas optics first ------------------------------------------------------------
        bstate = burn[r, c]
        kk, tg, dz, m_gas, e_ir, w_c, mg_in, e_vis, wv_c, glow_c, gl_in = _cell_gas(
            thermal, rgb, mtab, smoke, temp, r, c, z0, z1, s_mid, kir, a_ir, w_ir, tau_ir, g_vis, w_vis, tau_vis
        )
        own = z0 <= 1e-9
        # 1. faces on the entry plane (z0): lintel (top-down), flames (bottom-up)
        if not own:
            m_fl = m_flame + (1.0 - emis[MAT_FLAME]) * m_gas
            n, top, bot = _face_spans(
                sp, n, top, bot, k, z0, FLAME_M, bstate == _BURNING, big_i, kk, tg, m_gas, m_fl, mg_front,
                gl_front, shade_side, hc, cy, fpx, nrows, flame_c,
            )  # fmt: skip
        # 2. a block's front and top, or the floor (and the person standing on it)
        block_h = 0.0
        if k == _K_FURN:
            block_h = FURNITURE_M
        elif k == _K_UP:
            block_h = STAIRS_M
        if block_h > 0.0:
            n, bot = _block_spans(
                sp, n, top, bot, k, bstate, own, z0, z1, big_i, kk, tg, m_gas, mg_front, gl_front, mg_in, gl_in,
                shade_side, block_h, hc, cy, fpx, nrows,
            )  # fmt: skip
        else:
            mat, sem = _floor_material(k, bstate)
            checker = 1.0 if (r + c) % 2 == 0 else 0.9
            z_split = _person_depth(pr, pc, r0, c0, dr, dc, ph, cell_m, z1) if (r == pr and c == pc) else z1
            m_body = m_person + (1.0 - emis[MAT_BODY]) * m_gas
            n, bot = _floor_spans(
                sp, n, top, bot, mat, sem, z0, z1, z_split, big_i, kk, tg, m_gas, m_body, mg_in, gl_in, checker,
                hc, cy, fpx, nrows,
            )  # fmt: skip
        # 3. the ceiling (the soffit of a doorway)
        n, top = _ceiling_span(sp, n, top, bot, k, z0, z1, big_i, kk, tg, m_gas, mg_in, gl_in, hc, cy, fpx, nrows)
        # accumulate the cell's gas and step to the next cell
        a_ir, w_ir, tau_ir, g_vis, w_vis, tau_vis, big_i = _gas_add(
            a_ir, w_ir, tau_ir, g_vis, w_vis, tau_vis, big_i, m_gas, e_ir, w_c, e_vis, wv_c, glow_c, kk, dz
        )
        m_prev = m_gas
        if top > bot:
            return n
        r, c, z_in, t_r, t_c, side = _ray_next(r, c, t_r, t_c, t_dr, t_dc, step_r, step_c)
    return n


@nb.njit(cache=True, nogil=True, inline="always")
def exp_neg(x):
    """exp(-x) for x >= 0, branch-free so loops over it vectorise: exp(-y), y = min(x, 24) / 32, by its cubic
    Taylor polynomial, raised to the 32nd power by 5 squarings.

    The relative error grows with x but multiplies exp(-x): the absolute error is below 1e-5 everywhere
    (relative below 2e-6 for x < 1): the signal error is below 1e-5 of the surface-gas contrast.
    """
    y = min(x, 24.0) * (1.0 / 32.0)
    p = 1.0 - y * (1.0 - y * (0.5 - y * (1.0 / 6.0)))
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    return p * p


_F1 = np.float32(1.0)
_FHALF = np.float32(0.5)
_F24 = np.float32(24.0)
_FI32 = np.float32(1.0 / 32.0)
_FI6 = np.float32(1.0 / 6.0)


@nb.njit(cache=True, nogil=True, inline="always")
def exp_neg32(x):
    """float32 `exp_neg` (8 lanes per AVX register)."""
    y = min(x, _F24) * _FI32
    p = _F1 - y * (_F1 - y * (_FHALF - y * _FI6))
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    return p * p


@nb.njit(cache=True, nogil=True, fastmath=True)
def _shade_thermal(sp, n, x, inv_v, s3, kir, hot, sig):
    """Signal of column x into sig [W, H]; returns how many of its pixels read above `hot`.

    float32 arithmetic per pixel (the signal is float32 and ends in 8 bits): twice the SIMD lanes of float64.
    """
    cnt = 0
    s3x = s3[x]
    sx = sig[x]
    ivx = inv_v
    hot32 = np.float32(hot)
    for j in range(n):
        y0 = int(sp[j, F_Y0])
        y1 = int(sp[j, F_Y1]) + 1
        zc = np.float32(sp[j, F_Z])
        zref = sp[j, F_ZREF]
        iref = sp[j, F_IREF]
        kk = sp[j, F_K]
        ms = np.float32(sp[j, F_MSURF])
        mg = np.float32(sp[j, F_MGAS])
        d = ms - mg
        if iref <= 0.0 and kk <= 0.0:  # clear air on the whole path
            for y in range(y0, y1):
                sx[y] = ms
            if ms > hot32:
                cnt += y1 - y0
        elif sp[j, F_PLANE] > 0.5:
            a = np.float32(kir * (iref - kk * zref))
            b = np.float32(kir * kk) * zc
            for y in range(y0, y1):
                val = mg + exp_neg32(s3x[y] * (a + b * ivx[y])) * d
                sx[y] = val
                cnt += val > hot32
        else:
            c = np.float32(kir * (iref + kk * (sp[j, F_Z] - zref)))
            for y in range(y0, y1):
                val = mg + exp_neg32(c * s3x[y]) * d
                sx[y] = val
                cnt += val > hot32
    return cnt


@nb.njit(cache=True, nogil=True, inline="always")
def _shade_depth(sp, n, x, inv_v, maxd, out):
    for j in range(n):
        y0 = int(sp[j, F_Y0])
        y1 = int(sp[j, F_Y1])
        zc = sp[j, F_Z]
        if sp[j, F_PLANE] > 0.5:
            for y in range(y0, y1 + 1):
                z = zc * inv_v[y]
                out[y, x] = z if z < maxd else maxd
        else:
            for y in range(y0, y1 + 1):
                out[y, x] = zc


@nb.njit(cache=True, nogil=True, inline="always")
def _shade_semantic(sp, n, x, out):
    for j in range(n):
        sem = np.uint8(int(sp[j, F_SEM]))
        for y in range(int(sp[j, F_Y0]), int(sp[j, F_Y1]) + 1):
            out[y, x] = sem


@nb.njit(cache=True, nogil=True, inline="always")
def _to_u8(c):
    return np.uint8(min(max(c, 0.0), 1.0) * 255.0 + 0.5)


@nb.njit(cache=True, nogil=True, inline="always")
def _put_rgb(out, y, x, cr, cg, cb):
    out[y, x, 0] = _to_u8(cr)
    out[y, x, 1] = _to_u8(cg)
    out[y, x, 2] = _to_u8(cb)


@nb.njit(cache=True, nogil=True, inline="always")
def _span_record(sp, j):
    """Span j's rows [y0, y1), plane flag, depth, gas references, material and whether its path is clear air."""
    iref = sp[j, F_IREF]
    kk = sp[j, F_K]
    return (
        int(sp[j, F_Y0]),
        int(sp[j, F_Y1]) + 1,
        sp[j, F_PLANE] > 0.5,
        sp[j, F_Z],
        sp[j, F_ZREF],
        iref,
        kk,
        int(sp[j, F_MAT]),
        iref <= 0.0 and kk <= 0.0,
    )


@nb.njit(cache=True, nogil=True, inline="always")
def _span_colours(sp, j, mat, amb, heat_span, mat_rgb, mat_emissive, smoke_rgb, glow_rgb):
    """RGB of span j before lighting and smoke: (diffuse colour times its shade, the light it adds (emitted, or
    fire light and incandescence of a hot surface), the colour of the smoke veil in front of it (grey, glowing
    orange where the gas is hot)). Shared by the headlamp and the daylight shader."""
    shade = sp[j, F_SHADE]
    gl = sp[j, F_GLOW]
    heat = min(max((sp[j, F_TS] - amb) * heat_span, 0.0), 1.0)
    br = mat_rgb[mat, 0] * shade
    bg = mat_rgb[mat, 1] * shade
    bb = mat_rgb[mat, 2] * shade
    if mat_emissive[mat]:
        ar, ag, ab = br, bg, bb
        br = 0.0
        bg = 0.0
        bb = 0.0
    else:  # fire light and incandescence of hot surfaces
        ar = 0.7 * heat * glow_rgb[0]
        ag = 0.7 * heat * glow_rgb[1]
        ab = 0.7 * heat * glow_rgb[2]
    vr = smoke_rgb[0] + gl * (glow_rgb[0] - smoke_rgb[0])
    vg = smoke_rgb[1] + gl * (glow_rgb[1] - smoke_rgb[1])
    vb = smoke_rgb[2] + gl * (glow_rgb[2] - smoke_rgb[2])
    return br, bg, bb, ar, ag, ab, vr, vg, vb


@nb.njit(cache=True, nogil=True, inline="always")
def _shade_start(p, s3, x):
    """What every RGB shader reads first: (ambient temperature, 1 / the heat span that lights a hot surface,
    column x's 3-D path per metre of depth by row)."""
    amb = p[P_AMB_C]
    return amb, 1.5 / max(p[P_FLAME_C] - amb, 1.0), s3[x]


@nb.njit(cache=True, nogil=True, inline="always")
def _veil(t, cr, cg, cb, vr, vg, vb):
    """The smoke veil: blend the colour toward the veil's by 1 - t (t the smoke's visible transmittance)."""
    return vr + t * (cr - vr), vg + t * (cg - vg), vb + t * (cb - vb)


@nb.njit(cache=True, nogil=True, inline="always")
def _flame_tint(cg, cb, hgt):
    """Flames are yellow at the base (hgt 0) and red at the top (hgt 1)."""
    return cg * (1.0 - 0.65 * hgt), cb * (1.0 - 0.9 * hgt)


@nb.njit(cache=True, nogil=True, fastmath=True)
def _shade_rgb(sp, n, x, v, inv_v, s3, p, mat_rgb, mat_emissive, smoke_rgb, glow_rgb, out):
    """Colour of column x: diffuse colour lit by a headlamp (0.3 + 0.7 / (1 + (z / 7 m)^2)) plus fire light
    on hot surfaces, or the emitted colour; then the smoke veil: blend toward the veil colour (grey, glowing
    orange where the gas is hot) by 1 - exp(-integral K ds) (Jin: 5 % contrast left at S = 3 / K)."""
    amb, heat_span, s3x = _shade_start(p, s3, x)
    hc = p[P_HC]
    for j in range(n):
        y0, y1, plane, zc, zref, iref, kk, mat, clear = _span_record(sp, j)
        br, bg, bb, ar, ag, ab, vr, vg, vb = _span_colours(
            sp, j, mat, amb, heat_span, mat_rgb, mat_emissive, smoke_rgb, glow_rgb
        )
        if not plane:
            lamp = 0.3 + 0.7 / (1.0 + (zc * (1.0 / 7.0)) ** 2)
            cr0 = br * lamp + ar
            cg0 = bg * lamp + ag
            cb0 = bb * lamp + ab
            od0 = iref + kk * (zc - zref)
            flame = mat == MAT_FLAME
            for y in range(y0, y1):
                cr = cr0
                cg = cg0
                cb = cb0
                if flame:  # yellow at the base, red at the top
                    hgt = min(max((hc + v[y] * zc) * (1.0 / FLAME_M), 0.0), 1.0)
                    cg, cb = _flame_tint(cg, cb, hgt)
                if not clear:
                    cr, cg, cb = _veil(exp_neg(s3x[y] * od0), cr, cg, cb, vr, vg, vb)
                _put_rgb(out, y, x, cr, cg, cb)
        else:
            a = iref - kk * zref
            for y in range(y0, y1):
                z = zc * inv_v[y]
                lamp = 0.3 + 0.7 / (1.0 + (z * (1.0 / 7.0)) ** 2)
                cr = br * lamp + ar
                cg = bg * lamp + ag
                cb = bb * lamp + ab
                if not clear:
                    cr, cg, cb = _veil(exp_neg(s3x[y] * (a + kk * z)), cr, cg, cb, vr, vg, vb)
                _put_rgb(out, y, x, cr, cg, cb)


@nb.njit(cache=True, nogil=True)
def _finish_thermal(b, cnt, p, sig, out_u8, gain, hot_frac, lut, last, noise_field, keys, tick):
    """Gain control (hysteresis) from the frame's hot-pixel count, then the grey frame of env b (its arrays
    borrowed, `_jit.borrowed`: the frame makes a view per row, each an atomic reference count otherwise)."""
    fr = cnt / (sig.shape[1] * sig.shape[2])
    hot_frac[b] = fr
    g = gain_update(int(gain[b]), fr, p[P_UP], p[P_DOWN])
    gain[b] = g
    map_frame(
        borrowed(sig[b]), borrowed(out_u8[b]), g, borrowed(lut), borrowed(last), p[P_INVSTEP], p[P_SIGMA],
        borrowed(noise_field), keys[b], tick[b],
    )  # fmt: skip


def parse_resolution(resolution: object) -> tuple[int, int]:
    """(H, W) from an int (square) or an (H, W) pair; a ValueError naming camera_resolution otherwise."""
    if isinstance(resolution, (bool, np.bool_)):
        raise ValueError(f"camera_resolution must be an int or (H, W), got {resolution!r}")
    if isinstance(resolution, (int, np.integer)):
        hw = (int(resolution), int(resolution))
    else:
        try:
            a, b = resolution  # type: ignore[misc]
            if isinstance(a, (bool, np.bool_)) or isinstance(b, (bool, np.bool_)) or int(a) != a or int(b) != b:
                raise TypeError
            hw = (int(a), int(b))
        except (TypeError, ValueError):
            raise ValueError(f"camera_resolution must be an int or (H, W) of ints, got {resolution!r}") from None
    if not (2 <= hw[0] <= 2048 and 2 <= hw[1] <= 2048):
        raise ValueError(f"camera_resolution sides must be in [2, 2048], got {resolution!r}")
    return hw
