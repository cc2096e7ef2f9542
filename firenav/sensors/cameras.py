"""Egocentric camera sensors: `thermal`, `rgb`, `depth`, `semantic` and `target_view`.

All cameras share the raycaster of `firenav.sensors.raycast` (geometry, scene model and depth convention are
documented there) and the env arguments `camera_resolution` (int or (H, W), default 64) and `camera_fov_deg`
(horizontal, default 90; the vertical field of view follows from the aspect ratio with square pixels).

- `thermal`  uint8 [H, W]: a thermal imaging camera (`firenav.sensors.thermal`): band radiance, smoke
  transmission and hot-gas emission, white-hot grey over an automatic high (0-150 C) / low (0-650 C)
  sensitivity span with hysteresis, NETD noise seeded by the episode. The current gain of each env is
  `ThermalSensor.gain_mode` (0 high, 1 low), the fraction of pixels above the high span `hot_fraction`.
- `rgb`      uint8 [H, W, 3]: shaded materials lit by a headlamp, fire glow, smoke veil with visibility 3 / K.
- `depth`    float32 [H, W]: z-depth (distance along the view direction) in metres; `max_depth` outside.
- `semantic` uint8 [H, W]: ids of `firenav.SEMANTIC_CLASSES`.
- `target_view` uint8 [H, W]: the thermal view from the target cell looking back along the best approach:
  heading opposite to the last in-plane step of the geodesic shortest path from the episode's start to the
  target (`firenav.world.geodesic.shortest_cell_path`). It is rendered once per reset, from the fire as it
  stands at step 0, and cached per env for the whole episode: it is the goal specification (the paper's
  target observation s_t), so it must not change under the policy, and re-rendering it every step would
  double the camera cost for no new information about where to go. Its gain is chosen from its own frame.

Why one file of about 550 lines: the five camera sensors share one render path (`_render_view`) and one thermal
camera model, so a change to what a camera sees is made once, here; the caster itself is `raycast.py`.
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

import numpy as np
from gymnasium import spaces

from firenav.sensors import raycast as RC
from firenav.sensors.base import Sensor, register_sensor
from firenav.sensors.caster import Camera, TerrainCamera
from firenav.sensors.semantic_classes import NUM_SEMANTIC_CLASSES
from firenav.sensors.thermal import (
    GAIN_HIGH,
    GAIN_NAMES,
    ThermalModel,
    apparent_surface_temp,
    apparent_temperature,
    auto_gain_batch,
    noise_key,
)

if TYPE_CHECKING:
    from firenav.env.config import EnvConfig
    from firenav.env.core import BatchCore
    from firenav.world.building import Building

CAMERA_SENSORS = ("thermal", "rgb", "depth", "semantic", "target_view")

# thermal sensors by the core they last saw, so the render panel can show the same gain (read-only)
_THERMAL_BY_CORE: weakref.WeakKeyDictionary[object, ThermalSensor] = weakref.WeakKeyDictionary()


def thermal_model_from_config(config: EnvConfig) -> ThermalModel:
    """The thermal camera constants: defaults, with `thermal_netd_k` and `thermal_gain` taken from the config when
    it has them."""
    kw: dict[str, object] = {}
    netd = getattr(config, "thermal_netd_k", None)
    if netd is not None:
        kw["netd_k"] = float(netd)
    gain = getattr(config, "thermal_gain", None)
    if gain is not None:
        kw["gain"] = str(gain)
    return ThermalModel(**kw)  # type: ignore[arg-type]


def _thermal_inputs(model: ThermalModel, core: BatchCore) -> np.ndarray:
    """The temperature field a thermal camera renders: the core's own, or for the 'auto' camera over a building
    the surface temperatures of `thermal.apparent_surface_temp` (terrain keeps its own)."""
    if model.gain != "auto" or getattr(core, "ground", None) is not None:
        return core.temp
    return apparent_surface_temp(core.temp, core.kind)


class CameraSensor(Sensor):
    """Common set-up of the camera sensors: one `caster.Camera` built from the env config."""

    def __init__(self, config: EnvConfig, building: Building) -> None:
        super().__init__(config, building)
        self.model = thermal_model_from_config(config)
        self.camera = Camera(
            config.camera_resolution,
            config.camera_fov_deg,
            building.shape,
            float(building.cell_m),
            config.fire_params,
            self.model,
        )
        self.height, self.width = self.camera.shape
        self._ones: np.ndarray | None = None
        self._terrain: TerrainCamera | None = None

    def configure(self, model: ThermalModel) -> None:
        """Use other thermal camera constants (e.g. ThermalModel(netd_k=0.2)); takes effect from the next frame."""
        if not isinstance(model, ThermalModel):
            raise TypeError(f"configure: model must be a ThermalModel, got {type(model).__name__}")
        self.model = model
        self.camera = Camera(
            self.config.camera_resolution,
            self.config.camera_fov_deg,
            self.building.shape,
            float(self.building.cell_m),
            self.config.fire_params,
            model,
        )
        self._terrain = None

    def _cam(self, core: BatchCore) -> Camera:
        """The building camera, or, for a core over terrain (one with a `ground`: `terrain_camera.TerrainGround`),
        a `TerrainCamera` with the same settings; building frames never take the terrain path."""
        ground = getattr(core, "ground", None)
        if ground is None:
            return self.camera
        tc = self._terrain
        if tc is None or tc.ground is not ground:
            tc = self._terrain = TerrainCamera(
                self.config.camera_resolution,
                self.config.camera_fov_deg,
                self.building.shape,
                float(self.building.cell_m),
                self.config.fire_params,
                self.model,
                ground,
            )
        return tc

    def _render_view(self, core: BatchCore, mode: int, active: np.ndarray, temp=None, **out: np.ndarray) -> None:
        """Render `mode` from each active env's agent pose (the person on its target) into the `out` arrays
        (`Camera.render`'s keywords); `temp`: the temperatures the camera sees (default the core's)."""
        self._cam(core).render(
            mode,
            core.kind,
            core.burn,
            core.temp if temp is None else temp,
            core.smoke,
            core.pos,
            core.heading,
            core.target,
            active,
            **out,
        )

    def _all(self, core: BatchCore) -> np.ndarray:
        if self._ones is None or self._ones.shape[0] != core.num_envs:
            self._ones = np.ones(core.num_envs, np.bool_)
        return self._ones


class _ThermalState:
    """Per-env gain state, noise keys and scratch of a thermal camera."""

    def __init__(self, num_envs: int, width: int, height: int) -> None:
        self.gain = np.full(num_envs, GAIN_HIGH, np.int8)
        self.hot_fraction = np.zeros(num_envs, np.float64)
        self.keys = np.zeros(num_envs, np.uint64)
        self.sig = np.zeros((num_envs, width, height), np.float32)


@register_sensor("thermal")
class ThermalSensor(CameraSensor):
    """uint8 [H, W]: first-person thermal image (white hot), automatic gain with hysteresis per env."""

    VIEW = 0

    def __init__(self, config: EnvConfig, building: Building) -> None:
        super().__init__(config, building)
        self._st: _ThermalState | None = None

    def space(self) -> spaces.Space:
        return spaces.Box(0, 255, (self.height, self.width), np.uint8)

    def _state(self, core: BatchCore) -> _ThermalState:
        if self._st is None or self._st.gain.shape[0] != core.num_envs:
            self.on_reset(core, np.arange(core.num_envs))
        return self._st  # type: ignore[return-value]

    def on_reset(self, core: BatchCore, env_ids: np.ndarray) -> None:
        """High gain and a fresh noise key (from the episode seed) for each reset env."""
        if self._st is None or self._st.gain.shape[0] != core.num_envs:
            self._st = _ThermalState(core.num_envs, self.width, self.height)
            env_ids = np.arange(core.num_envs)
        st = self._st
        ids = np.asarray(env_ids, np.int64)
        st.gain[ids] = GAIN_HIGH
        st.hot_fraction[ids] = 0.0
        for b in ids:
            st.keys[b] = noise_key(int(core.episode_seed[b]), self.VIEW)
        _THERMAL_BY_CORE[core] = self

    def observe(self, core: BatchCore) -> np.ndarray:
        out = np.empty((core.num_envs, self.height, self.width), np.uint8)
        self._render(core, self._all(core), out)
        return out

    def observe_rows(self, core: BatchCore, ids: np.ndarray, prev: np.ndarray) -> np.ndarray:
        """Frames of envs `ids` only (the others' state, gain included, is unchanged: a frame decides its gain
        the same way twice)."""
        out = prev.copy()
        active = np.zeros(core.num_envs, np.bool_)
        active[ids] = True
        self._render(core, active, out)
        return out

    def _render(self, core: BatchCore, active: np.ndarray, out: np.ndarray) -> None:
        st = self._state(core)
        self._render_view(
            core,
            RC.MODE_THERMAL,
            active,
            _thermal_inputs(self.model, core),
            sig=st.sig,
            out_u8=out,
            gain=st.gain,
            hot_frac=st.hot_fraction,
            keys=st.keys,
            tick=core.t,
        )
        if self.model.gain == "auto":
            auto_gain_batch(self.model, st.sig, out, st.gain, st.keys, core.t, active)

    def state_dict(self) -> dict[str, np.ndarray]:
        """Gain mode, the last frame's hot fraction (the hysteresis input) and noise keys per env."""
        if self._st is None:
            return {}
        return {
            "gain": self._st.gain.copy(),
            "hot_fraction": self._st.hot_fraction.copy(),
            "keys": self._st.keys.copy(),
        }

    def load_state_dict(self, core: BatchCore, state: dict[str, np.ndarray]) -> None:
        if not state:
            return
        st = self._state(core)
        self._load_arrays(state, {"gain": st.gain, "hot_fraction": st.hot_fraction, "keys": st.keys})

    @property
    def gain_mode(self) -> np.ndarray:
        """int8 [B]: current gain of each env (thermal.GAIN_HIGH = 0, GAIN_LOW = 1), as of the last frame."""
        return np.zeros(0, np.int8) if self._st is None else self._st.gain.copy()

    @property
    def gain_names(self) -> list[str]:
        """'high' / 'low' per env."""
        return [GAIN_NAMES[int(g)] for g in self.gain_mode]

    @property
    def hot_fraction(self) -> np.ndarray:
        """float64 [B]: fraction of the last frame's pixels reading above the high span (gain control input)."""
        return np.zeros(0) if self._st is None else self._st.hot_fraction.copy()


@register_sensor("rgb")
class RgbSensor(CameraSensor):
    """uint8 [H, W, 3]: first-person colour image; smoke hides the scene (visibility 3 / K)."""

    def space(self) -> spaces.Space:
        return spaces.Box(0, 255, (self.height, self.width, 3), np.uint8)

    def observe(self, core: BatchCore) -> np.ndarray:
        out = np.empty((core.num_envs, self.height, self.width, 3), np.uint8)
        self._render_view(core, RC.MODE_RGB, self._all(core), out_rgb=out)
        return out


@register_sensor("depth")
class DepthSensor(CameraSensor):
    """float32 [H, W]: z-depth in metres (distance along the view direction), `max_depth` where the ray leaves."""

    def space(self) -> spaces.Space:
        return spaces.Box(0.0, self.camera.max_depth, (self.height, self.width), np.float32)

    def observe(self, core: BatchCore) -> np.ndarray:
        out = np.empty((core.num_envs, self.height, self.width), np.float32)
        self._render_view(core, RC.MODE_DEPTH, self._all(core), out_f32=out)
        return out


@register_sensor("semantic")
class SemanticSensor(CameraSensor):
    """uint8 [H, W]: class id (firenav.SEMANTIC_CLASSES) of the first surface each pixel sees."""

    def space(self) -> spaces.Space:
        return spaces.Box(0, NUM_SEMANTIC_CLASSES - 1, (self.height, self.width), np.uint8)

    def observe(self, core: BatchCore) -> np.ndarray:
        out = np.empty((core.num_envs, self.height, self.width), np.uint8)
        self._render_view(core, RC.MODE_SEMANTIC, self._all(core), out_u8=out)
        return out


def approach_heading(kind: np.ndarray, start, target) -> int:
    """Heading (0 N .. 3 W) from the target looking back along the last in-plane step of the shortest path.

    Falls back to the heading with the longest open view from the target when the path has no in-plane step
    (or no path exists).
    """
    from firenav.world.geodesic import shortest_cell_path

    path = shortest_cell_path(kind, np.asarray(start), np.asarray(target))
    if path is not None:
        for i in range(len(path) - 1, 0, -1):
            d = path[i] - path[i - 1]
            if d[0] == 0 and (d[1] != 0 or d[2] != 0):
                dr, dc = int(np.sign(d[1])), int(np.sign(d[2]))
                step_heading = {(-1, 0): 0, (0, 1): 1, (1, 0): 2, (0, -1): 3}[(dr, dc)]
                return (step_heading + 2) % 4
    return most_open_heading(kind, target)


def most_open_heading(kind: np.ndarray, cell) -> int:
    """Heading (0 N .. 3 W) with the most walkable or furniture cells in a straight line from `cell`."""
    from firenav.world.cells import WALKABLE, CellKind

    f, r, c = (int(x) for x in cell)
    _, nh, nw = kind.shape
    best, best_n = 0, -1
    for h, (dr, dc) in enumerate(((-1, 0), (0, 1), (1, 0), (0, -1))):
        n = 0
        rr, cc = r + dr, c + dc
        while 0 <= rr < nh and 0 <= cc < nw and (WALKABLE[kind[f, rr, cc]] or kind[f, rr, cc] == CellKind.FURNITURE):
            n += 1
            rr, cc = rr + dr, cc + dc
        if n > best_n:
            best, best_n = h, n
    return best


@register_sensor("target_view")
class TargetViewSensor(CameraSensor):
    """uint8 [H, W]: thermal view from the target looking back along the best approach (rendered at reset)."""

    VIEW = 1

    def __init__(self, config: EnvConfig, building: Building) -> None:
        super().__init__(config, building)
        self._frames: np.ndarray | None = None
        self._heading: np.ndarray | None = None

    def space(self) -> spaces.Space:
        return spaces.Box(0, 255, (self.height, self.width), np.uint8)

    def state_dict(self) -> dict[str, np.ndarray]:
        """The frames rendered at each env's reset (they depend on the fire at reset, gone since) and headings."""
        if self._frames is None or self._heading is None:
            return {}
        return {"frames": self._frames.copy(), "heading": self._heading.copy()}

    def load_state_dict(self, core: BatchCore, state: dict[str, np.ndarray]) -> None:
        if not state:
            return
        if self._frames is None or self._frames.shape[0] != core.num_envs:
            self.on_reset(core, np.arange(core.num_envs))
        assert self._frames is not None and self._heading is not None
        self._load_arrays(state, {"frames": self._frames, "heading": self._heading})

    def on_reset(self, core: BatchCore, env_ids: np.ndarray) -> None:
        B = core.num_envs
        if self._frames is None or self._frames.shape[0] != B:
            self._frames = np.zeros((B, self.height, self.width), np.uint8)
            self._heading = np.zeros(B, np.int64)
            env_ids = np.arange(B)
        ids = np.asarray(env_ids, np.int64)
        if ids.size == 0:
            return
        active = np.zeros(B, np.bool_)
        active[ids] = True
        keys = np.zeros(B, np.uint64)
        for b in ids:
            self._heading[b] = approach_heading(core.kind[b], core.start[b], core.target[b])
            keys[b] = noise_key(int(core.episode_seed[b]), self.VIEW)
        nobody = np.full((B, 3), -1, np.int64)
        sig = np.zeros((B, self.width, self.height), np.float32)
        gain = np.full(B, GAIN_HIGH, np.int8)
        tick = np.zeros(B, np.int64)
        self._cam(core).render(
            RC.MODE_THERMAL,
            core.kind,
            core.burn,
            _thermal_inputs(self.model, core),
            core.smoke,
            np.ascontiguousarray(core.target),
            self._heading,
            nobody,
            active,
            sig=sig,
            out_u8=self._frames,
            gain=gain,
            hot_frac=np.zeros(B),
            keys=keys,
            tick=tick,
        )
        if self.model.gain == "auto":
            auto_gain_batch(self.model, sig, self._frames, gain, keys, tick, active)

    def observe(self, core: BatchCore) -> np.ndarray:
        if self._frames is None or self._frames.shape[0] != core.num_envs:
            self.on_reset(core, np.arange(core.num_envs))
        return self._frames.copy()

    @property
    def headings(self) -> np.ndarray:
        """int64 [B]: heading of each env's target view."""
        return np.zeros(0, np.int64) if self._heading is None else self._heading.copy()


# --- rendering for people -------------------------------------------------------------------------------------
_PANEL_CAMERAS: dict[tuple, Camera] = {}


def _panel_camera(side: int, fov: float, shape: tuple, cell_m: float, fire_params, ground=None) -> Camera:
    """A cached panel camera; over terrain (`ground` not None) a TerrainCamera."""
    key = (side, float(fov), tuple(shape), float(cell_m), fire_params, None if ground is None else id(ground))
    cam = _PANEL_CAMERAS.get(key)
    if cam is None or getattr(cam, "ground", None) is not ground:
        if len(_PANEL_CAMERAS) > 16:
            _PANEL_CAMERAS.clear()
        if ground is None:
            cam = Camera(side, fov, shape, cell_m, fire_params, ThermalModel())
        else:
            cam = TerrainCamera(side, fov, shape, cell_m, fire_params, ThermalModel(), ground)
        _PANEL_CAMERAS[key] = cam
    return cam


def colourise_thermal(
    grey: np.ndarray, signal_wh: np.ndarray, threshold_c: float = 260.0, top_c: float = 650.0
) -> np.ndarray:
    """uint8 [H, W, 3]: white-hot grey, with yellow-to-red above `threshold_c` (NFPA 1801 basic mode style).

    `signal_wh` is the float32 [W, H] band-exitance scratch the grey frame was made from.
    """
    rgb = np.repeat(grey[..., None], 3, axis=2)
    t_app = apparent_temperature(signal_wh.T)
    hot = t_app > threshold_c
    if hot.any():
        a = np.clip((t_app[hot] - threshold_c) / (top_c - threshold_c), 0.0, 1.0)
        rgb[hot, 0] = 255
        rgb[hot, 1] = np.rint(230.0 * (1.0 - a)).astype(np.uint8)
        rgb[hot, 2] = 0
    return rgb


def auto_gain(
    grey: np.ndarray, signal_wh: np.ndarray, lo_pct: float = 1.0, hi_pct: float = 99.0, min_rel_span: float = 1e-4
) -> np.ndarray:
    """uint8 [H, W] grey frame from the raw signal stretched so its 1st..99th percentile spans 0..255: the automatic
    gain control of real thermal cameras, which scale each frame to the scene's own range of sensor counts. At the
    fixed gain a cold corridor is one grey level (pixel values 33-34), though the signal still holds the walls.
    `signal_wh` is the float32 [W, H] band exitance the grey frame was made from; a scene flatter than
    `min_rel_span` of its level keeps the fixed-gain frame."""
    sig = np.asarray(signal_wh, np.float32).T
    lo, hi = np.percentile(sig, (lo_pct, hi_pct))
    if not np.isfinite(hi - lo) or hi - lo <= min_rel_span * max(abs(float(hi)), 1e-12):
        return grey
    out = (sig - lo) * (255.0 / (hi - lo))
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def _env_view_args(core: BatchCore, b: int) -> tuple:
    """`Camera.render`'s scene arguments for env b alone, seen from its agent's pose."""
    sl = slice(b, b + 1)
    return (
        core.kind[sl],
        core.burn[sl],
        core.temp[sl],
        core.smoke[sl],
        core.pos[sl],
        core.heading[sl],
        core.target[sl],
        np.ones(1, np.bool_),
    )


def render_thermal_view(
    core: BatchCore, b: int, side: int, fov_deg: float, gain: int | None = None
) -> tuple[np.ndarray, np.ndarray, int]:
    """(grey uint8 [side, side], signal float32 [side, side] (W, H order), gain used) of env b's thermal view.

    `gain` None: decided from this frame alone, else the state the gain control starts from.
    """
    cam = _panel_camera(side, fov_deg, core.shape, core.cell_m, core.fire_params, getattr(core, "ground", None))
    g = np.array([GAIN_HIGH if gain is None else gain], np.int8)
    sig = np.zeros((1, side, side), np.float32)
    out = np.zeros((1, side, side), np.uint8)
    cam.render(
        RC.MODE_THERMAL,
        *_env_view_args(core, b),
        sig=sig,
        out_u8=out,
        gain=g,
        hot_frac=np.zeros(1),
        keys=np.array([noise_key(int(core.episode_seed[b]), 2)], np.uint64),
        tick=core.t[b : b + 1].copy(),
    )
    return out[0], sig[0], int(g[0])


def first_person_panel(core: BatchCore, b: int, config: EnvConfig, topdown_rgb: np.ndarray) -> np.ndarray:
    """uint8 [H, W, 3]: the top-down map with env b's first-person thermal view beside it.

    The thermal panel is square, at least 160 px, as tall as the map otherwise; a bar in its top-left corner
    shows the gain (green: high sensitivity, orange: low). The gain follows the env's `thermal` sensor when it
    has one, else it is decided from the panel's own frame.
    """
    th, tw = topdown_rgb.shape[:2]
    side = max(int(th), 160)
    sensor = _THERMAL_BY_CORE.get(core)
    prev = None
    if sensor is not None and sensor._st is not None and sensor._st.gain.shape[0] == core.num_envs:
        prev = int(sensor._st.gain[b])
    grey, sig, gain = render_thermal_view(core, b, side, float(config.camera_fov_deg), prev)
    panel = colourise_thermal(grey, sig)
    bar = (60, 200, 80) if gain == GAIN_HIGH else (255, 140, 0)
    panel[2:8, 2:26] = bar
    gap = 4
    H = max(th, side)
    canvas = np.full((H, tw + gap + side, 3), 255, np.uint8)
    canvas[:th, :tw] = topdown_rgb
    canvas[:side, tw + gap :] = panel
    return canvas


def render_views(core: BatchCore, b: int, config: EnvConfig, side: int = 160) -> dict[str, np.ndarray]:
    """Env b's first-person thermal (colourised), rgb, depth (grey, near = bright) and semantic (palette) views,
    each uint8 [side, side, 3], for pictures (`firenav plan show --first-person`)."""
    from firenav.sensors.semantic_classes import SEMANTIC_NAMES

    cam = _panel_camera(
        side, float(config.camera_fov_deg), core.shape, core.cell_m, core.fire_params, getattr(core, "ground", None)
    )
    args = _env_view_args(core, b)
    grey, sig, _ = render_thermal_view(core, b, side, float(config.camera_fov_deg))
    rgb = np.zeros((1, side, side, 3), np.uint8)
    cam.render(RC.MODE_RGB, *args, out_rgb=rgb)
    depth = np.zeros((1, side, side), np.float32)
    cam.render(RC.MODE_DEPTH, *args, out_f32=depth)
    sem = np.zeros((1, side, side), np.uint8)
    cam.render(RC.MODE_SEMANTIC, *args, out_u8=sem)
    d = np.clip(1.0 - depth[0] / 12.0, 0.0, 1.0)
    dimg = np.repeat((d * 255).astype(np.uint8)[..., None], 3, axis=2)
    pal = semantic_palette(len(SEMANTIC_NAMES))
    return {"thermal": colourise_thermal(grey, sig), "rgb": rgb[0], "depth": dimg, "semantic": pal[sem[0]]}


def semantic_palette(n: int) -> np.ndarray:
    """uint8 [n, 3] colours for semantic ids (outside, wall, floor, ceiling, door, window, furniture, stairs,
    fire, target, exit, then greys)."""
    base = np.array(
        [
            (20, 20, 30),
            (150, 150, 155),
            (170, 130, 90),
            (230, 230, 225),
            (140, 80, 30),
            (120, 200, 250),
            (150, 90, 190),
            (60, 130, 220),
            (255, 90, 0),
            (0, 230, 0),
            (40, 200, 90),
        ],
        np.uint8,
    )
    if n <= len(base):
        return base[:n]
    extra = np.repeat(np.linspace(60, 200, n - len(base)).astype(np.uint8)[:, None], 3, axis=1)
    return np.concatenate([base, extra])
