"""The one camera caster: every first-person frame, of a building or of terrain, is rendered here.

A frame is columns; each column is one ray, cast through the scene into span records (`raycast.cast_column` for
a building's floor, `terrain_camera.cast_terrain_column` over a height field: both walk the grid with the same
ray and gas helpers of `raycast`), then shaded by the mode's shader (thermal, depth and semantic alike for both
scenes; RGB under a headlamp indoors and daylight outdoors). `render_batch` runs the columns of every env, or of
env x column-block tasks for small batches, in one parallel region, and finishes thermal frames (gain control
with hysteresis, noise, 8 bits). `Camera` holds the pinhole geometry and the scene constants; a `TerrainCamera`
is a Camera over a `TerrainGround`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from firenav._jit import batch_kernel, borrowed
from firenav.sensors import raycast as RC
from firenav.sensors.raycast import (
    MODE_DEPTH,
    MODE_RGB,
    MODE_SEMANTIC,
    MODE_THERMAL,
    NFIELDS,
    NPARAMS,
    P_AMB_C,
    P_CELL_M,
    P_CY,
    P_DOWN,
    P_FLAME_C,
    P_FPX,
    P_HC,
    P_HOT,
    P_INVSTEP,
    P_KIR,
    P_MAXD,
    P_SIGMA,
    P_UP,
    _finish_thermal,
    _shade_depth,
    _shade_rgb,
    _shade_semantic,
    _shade_thermal,
    cast_column,
    parse_resolution,
)
from firenav.sensors.terrain_camera import (
    EYE_HEIGHT_M,
    SMOKE_LAYER_M,
    SURFACE_RAISE_M,
    T_MAT_EMISSIVE,
    T_MAT_EMISSIVITY,
    T_MAT_RGB,
    TerrainGround,
    _shade_rgb_day,
    cast_terrain_column,
    sky_temperature_c,
)
from firenav.sensors.thermal import EXITANCE_TABLE

__all__ = ["Camera", "TerrainCamera", "render_batch"]


@nb.njit(cache=True, nogil=True)
def _render_columns(
    mode, terrain, b, xa, xb, kind, burn, temp, smoke, elev, surf, raise_m, t_sky, cam, heading, person, u, v,
    inv_v, inv_v32, s3, p, mtab, emis, mat_rgb, mat_emissive, smoke_rgb, glow_rgb, sig, out_u8, out_rgb, out_f32,
    sp, zb, ib, kb,
):  # fmt: skip
    """Columns [xa, xb) of env b, of a building (terrain False: `kind` is read) or over terrain (`elev`, `surf`
    and `raise_m` describe the ground, the sky is at `t_sky`); thermal: returns how many of their pixels read
    above the high span. sp, zb, ib, kb: the caller's scratch (`_scratch`)."""
    nrows = v.shape[0]
    f = cam[b, 0]
    cnt = 0
    pr = person[b, 1] if person[b, 0] == f else -1
    pc = person[b, 2] if person[b, 0] == f else -1
    # Every array the column loop hands to the casters and shaders, borrowed (`_jit.borrowed`: no reference
    # count; all are arguments or views of them, alive for the whole call): passing a dozen counted arrays to
    # `cast_column` and the shader per column cost two atomic operations each, about a third of a thermal frame.
    # The views of env b are made once per env, not per column.
    sp, zb, ib, kb = borrowed(sp), borrowed(zb), borrowed(ib), borrowed(kb)
    v, inv_v, inv_v32, s3, p = borrowed(v), borrowed(inv_v), borrowed(inv_v32), borrowed(s3), borrowed(p)
    mtab, emis, elev, surf = borrowed(mtab), borrowed(emis), borrowed(elev), borrowed(surf)
    mat_rgb, mat_emissive = borrowed(mat_rgb), borrowed(mat_emissive)
    smoke_rgb, glow_rgb = borrowed(smoke_rgb), borrowed(glow_rgb)
    kf = borrowed(kind[b, f])
    bb = borrowed(burn[b, f])
    tb = borrowed(temp[b, f])
    mb = borrowed(smoke[b, f])
    # each output's frame of env b (env 0's stand-in when the mode does not write that output)
    sig_b = borrowed(sig[b if mode == MODE_THERMAL else 0])
    u8_b = borrowed(out_u8[b if mode == MODE_SEMANTIC else 0])
    f32_b = borrowed(out_f32[b if mode == MODE_DEPTH else 0])
    rgb_b = borrowed(out_rgb[b if mode == MODE_RGB else 0])
    r0 = cam[b, 1]
    c0 = cam[b, 2]
    hb = heading[b]
    kir = p[P_KIR]
    hot = p[P_HOT]
    maxd = p[P_MAXD]
    for x in range(xa, xb):
        if terrain:
            n = cast_terrain_column(
                mode, bb, tb, mb, elev, surf, raise_m, r0, c0, hb, u[x], pr, pc, v, nrows, p, mtab, emis, t_sky,
                SMOKE_LAYER_M, sp, zb, ib, kb,
            )  # fmt: skip
        else:
            n = cast_column(mode, kf, bb, tb, mb, r0, c0, hb, u[x], pr, pc, nrows, p, mtab, emis, sp)
        if mode == MODE_THERMAL:
            cnt += _shade_thermal(sp, n, x, inv_v32, s3, kir, hot, sig_b)
        elif mode == MODE_DEPTH:
            _shade_depth(sp, n, x, inv_v, maxd, f32_b)
        elif mode == MODE_SEMANTIC:
            _shade_semantic(sp, n, x, u8_b)
        elif terrain:
            _shade_rgb_day(sp, n, x, s3, p, mat_rgb, mat_emissive, smoke_rgb, glow_rgb, inv_v, rgb_b)
        else:
            _shade_rgb(sp, n, x, v, inv_v, s3, p, mat_rgb, mat_emissive, smoke_rgb, glow_rgb, rgb_b)
    return cnt


def _render_batch_py(
    mode, terrain, active, kind, burn, temp, smoke, elev, surf, raise_m, t_sky, cam, heading, person, u, v, inv_v,
    inv_v32, s3, p, mtab, emis, mat_rgb, mat_emissive, smoke_rgb, glow_rgb, nblk, sig, out_u8, out_rgb, out_f32,
    gain, hot_frac, lut, last, noise_field, keys, tick,
):  # fmt: skip
    """Render `mode` for every env b with active[b].

    cam int64 [B, 3] (floor, row, col), heading int64 [B], person int64 [B, 3] (floor -1: none).
    Thermal: `sig` float32 [B, W, H] is scratch, the grey frame goes to out_u8 [B, H, W], gain [B] (int8) is
    updated with hysteresis and hot_frac [B] receives the fraction of pixels above the high span.
    RGB -> out_rgb [B, H, W, 3]; depth -> out_f32 [B, H, W]; semantic -> out_u8.
    Tasks are env x column block, nblk blocks per env, in one parallel region: nblk = 1 (batches large enough
    to fill the threads) finishes each thermal frame in its env's task; nblk > 1 (small batches) sums the
    blocks' hot-pixel counts and finishes the frames in a second region.
    """
    nb_env = burn.shape[0]
    ncols = u.shape[0]
    nrows = v.shape[0]
    nh = burn.shape[2]
    nw = burn.shape[3]
    per = (ncols + nblk - 1) // nblk
    counts = np.zeros(nb_env * nblk, np.int64)
    for task in nb.prange(nb_env * nblk):
        b = task // nblk
        if not active[b]:
            continue
        xa = (task % nblk) * per
        # span scratch of this task (allocated here, so it outlives the borrowed views `_render_columns` makes of
        # it): a building column emits at most 8 spans per cell it crosses; terrain adds a span per row of sloped
        # ground and sky
        sp = np.empty((3 * nrows + 8 * (nh + nw + 4) + 16, NFIELDS), np.float64)
        zb = np.empty(nh + nw + 5)
        ib = np.empty(nh + nw + 5)
        kb = np.empty(nh + nw + 5)
        cnt = _render_columns(
            mode, terrain, b, xa, min(ncols, xa + per), kind, burn, temp, smoke, elev, surf, raise_m, t_sky, cam,
            heading, person, u, v, inv_v, inv_v32, s3, p, mtab, emis, mat_rgb, mat_emissive, smoke_rgb, glow_rgb,
            sig, out_u8, out_rgb, out_f32, sp, zb, ib, kb,
        )  # fmt: skip
        if nblk == 1 and mode == MODE_THERMAL:
            _finish_thermal(b, cnt, p, sig, out_u8, gain, hot_frac, lut, last, noise_field, keys, tick)
        else:
            counts[task] = cnt
    if nblk > 1 and mode == MODE_THERMAL:
        for b in nb.prange(nb_env):
            if active[b]:
                cnt = 0
                for blk in range(nblk):
                    cnt += counts[b * nblk + blk]
                _finish_thermal(b, cnt, p, sig, out_u8, gain, hot_frac, lut, last, noise_field, keys, tick)


#: call as render_batch(tasks, *args), tasks = envs x column blocks: a frame is tens of microseconds or more,
#: so two tasks can pay for threads; BatchKernel keeps whichever build runs faster on this machine's load
render_batch = batch_kernel(_render_batch_py, min_batch=2)

# the building scene's stand-ins for the ground arrays (read only over terrain)
_NO_ELEV = np.zeros((1, 1), np.float64)
_NO_SURF = np.zeros((1, 1), np.uint8)
for _a in (_NO_ELEV, _NO_SURF):
    _a.setflags(write=False)


class Camera:
    """Pinhole camera geometry (resolution, field of view) and the scene constants, ready for `render_batch`: a
    building's floor, or, with `ground` (a `TerrainGround`), terrain seen from `eye_m` above it."""

    def __init__(
        self,
        resolution: object,
        fov_deg: float,
        building_shape: tuple[int, int, int],
        cell_m: float,
        fire_params,
        thermal_model,
        ground: TerrainGround | None = None,
        eye_m: float = EYE_HEIGHT_M,
    ) -> None:
        self.height, self.width = parse_resolution(resolution)
        fov = float(fov_deg)
        if not 1.0 <= fov <= 170.0:
            raise ValueError(f"camera_fov_deg must be in [1, 170] degrees, got {fov_deg!r}")
        self.fov_deg = fov
        th = math.tan(math.radians(fov) / 2.0)
        nh, nw = self.height, self.width
        self.focal_px = (nw / 2.0) / th
        self.u = ((2.0 * (np.arange(nw) + 0.5) / nw - 1.0) * th).astype(np.float64)
        self.v = ((nh / 2.0 - (np.arange(nh) + 0.5)) / self.focal_px).astype(np.float64)
        with np.errstate(divide="ignore"):
            self.inv_v = np.where(self.v != 0.0, 1.0 / np.where(self.v != 0.0, self.v, 1.0), 1e30)
        self.inv_v32 = self.inv_v.astype(np.float32)
        self.s3 = np.ascontiguousarray(np.sqrt(1.0 + self.u[:, None] ** 2 + self.v[None, :] ** 2).astype(np.float32))
        self.vfov_deg = float(np.degrees(2.0 * np.arctan((nh / 2.0) / self.focal_px)))
        _, gh, gw = building_shape
        self.max_depth = float(np.hypot(gh, gw) * cell_m)
        self.model = thermal_model
        self.lut, self.last = thermal_model.luts()
        p = np.zeros(NPARAMS, np.float64)
        p[P_CELL_M] = cell_m
        p[P_HC] = RC.CAMERA_HEIGHT_M
        p[P_FLAME_C] = fire_params.flame_c
        p[P_AMB_C] = fire_params.ambient_c
        p[P_KIR] = thermal_model.ir_extinction_ratio
        p[P_FPX] = self.focal_px
        p[P_CY] = nh / 2.0
        p[P_MAXD] = self.max_depth
        p[P_HOT] = thermal_model.hot_signal
        p[P_UP] = thermal_model.switch_up_fraction
        p[P_DOWN] = thermal_model.switch_down_fraction
        p[P_INVSTEP] = 1.0 / thermal_model.lut_step
        p[P_SIGMA] = thermal_model.noise_sigma
        self.params = p
        # the scene: a building's floor, or terrain (its ground, the eye above it, the sky's temperature)
        self.ground = ground
        if ground is None:
            self.mat_rgb, self.mat_emissivity, self.mat_emissive = RC.MAT_RGB, RC.MAT_EMISSIVITY, RC.MAT_EMISSIVE
            self.t_sky_c = float(fire_params.ambient_c)
        else:
            if ground.elevation.shape != (gh, gw):
                raise ValueError(f"TerrainCamera: ground is {ground.elevation.shape}, the grid is {(gh, gw)}")
            self.params[P_HC] = float(eye_m)
            self.t_sky_c = sky_temperature_c(float(fire_params.ambient_c))
            self.mat_rgb, self.mat_emissivity, self.mat_emissive = T_MAT_RGB, T_MAT_EMISSIVITY, T_MAT_EMISSIVE
        self._dummy_u8 = np.zeros((1, 1, 1), np.uint8)
        self._dummy_rgb = np.zeros((1, 1, 1, 3), np.uint8)
        self._dummy_f32 = np.zeros((1, 1, 1), np.float32)
        self._dummy_sig = np.zeros((1, 1, 1), np.float32)
        self._dummy_i8 = np.zeros(1, np.int8)
        self._dummy_f64 = np.zeros(1, np.float64)
        self._dummy_u64 = np.zeros(1, np.uint64)
        self._dummy_i64 = np.zeros(1, np.int64)

    @property
    def shape(self) -> tuple[int, int]:
        return self.height, self.width

    def blocks(self, num_envs: int) -> int:
        """Column blocks per env so a small batch still uses every thread."""
        threads = nb.get_num_threads()
        if num_envs >= 2 * threads:
            return 1
        return int(max(1, min(self.width // 8, -(-2 * threads // num_envs))))

    def render(
        self,
        mode: int,
        kind,
        burn,
        temp,
        smoke,
        cam,
        heading,
        person,
        active,
        *,
        sig=None,
        out_u8=None,
        out_rgb=None,
        out_f32=None,
        gain=None,
        hot_frac=None,
        keys=None,
        tick=None,
    ) -> None:
        """Run `render_batch` over the given [B, F, H, W] state arrays (outputs written in place; over terrain
        `kind` is not read: the ground's surface classes describe the scene)."""
        from firenav.sensors.thermal import NOISE_FIELD

        nblk = self.blocks(burn.shape[0])
        g = self.ground
        render_batch(
            burn.shape[0] * nblk,
            mode,
            g is not None,
            active,
            kind,
            burn,
            temp,
            smoke,
            _NO_ELEV if g is None else g.elevation,
            _NO_SURF if g is None else g.surface,
            SURFACE_RAISE_M,
            self.t_sky_c,
            cam,
            heading,
            person,
            self.u,
            self.v,
            self.inv_v,
            self.inv_v32,
            self.s3,
            self.params,
            EXITANCE_TABLE,
            self.mat_emissivity,
            self.mat_rgb,
            self.mat_emissive,
            RC.SMOKE_RGB,
            RC.GLOW_RGB,
            nblk,
            self._dummy_sig if sig is None else sig,
            self._dummy_u8 if out_u8 is None else out_u8,
            self._dummy_rgb if out_rgb is None else out_rgb,
            self._dummy_f32 if out_f32 is None else out_f32,
            self._dummy_i8 if gain is None else gain,
            self._dummy_f64 if hot_frac is None else hot_frac,
            self.lut,
            self.last,
            NOISE_FIELD,
            self._dummy_u64 if keys is None else keys,
            self._dummy_i64 if tick is None else tick,
        )


class TerrainCamera(Camera):
    """A `Camera` whose frames are drawn over a `TerrainGround` (same geometry, outputs and arguments; the ground
    is required and the eye is `eye_m` above it)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if not isinstance(self.ground, TerrainGround):
            raise TypeError(f"TerrainCamera needs a TerrainGround, got {type(self.ground).__name__}")
