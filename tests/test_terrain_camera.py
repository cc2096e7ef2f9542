"""The cameras over terrain (`firenav.sensors.terrain_camera`): height field, sky, occlusion by hills, and the
building cameras left exactly as they were."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

import firenav
from firenav.env import FireEnv
from firenav.fire.kernels import BURNING
from firenav.fire.params import FireParams
from firenav.sensors import raycast as RC
from firenav.sensors.caster import Camera, TerrainCamera
from firenav.sensors.terrain_camera import SURF_GROUND, TerrainGround, sky_temperature_c
from firenav.sensors.thermal import ThermalModel
from firenav.world.cells import CellKind

SEM = firenav.SEMANTIC_CLASSES
CAMS = ("thermal", "rgb", "depth", "semantic", "target_view")
E = 1  # heading east

# sha256[:16] of building frames rendered by the code before the terrain camera existed (commit 22ce3c0):
# the building path must not change by a bit. Checked on every camera when the terrain camera landed; kept here
# for depth and semantic only, whose shading has no fast-math float sums (thermal, RGB and the target view use
# them, and their last bit may differ on a CPU of another kind than the one that made these hashes).
GOLDEN_CAMS = ("depth", "semantic")
GOLDEN = {
    "paper:0.5:3:0:thermal": "6470a3a1fc2dab41",
    "paper:0.5:3:0:rgb": "892646a9c1f04350",
    "paper:0.5:3:0:depth": "3281b5d0b65a60da",
    "paper:0.5:3:0:semantic": "3df3d887f4d75118",
    "paper:0.5:3:0:target_view": "2efe85ecca22f508",
    "paper:0.5:3:12:thermal": "fb4afae6105240f5",
    "paper:0.5:3:12:rgb": "e4664816d4880944",
    "paper:0.5:3:12:depth": "9458e17b37d503c0",
    "paper:0.5:3:12:semantic": "36340fa01e06efa5",
    "paper:0.5:3:12:target_view": "2efe85ecca22f508",
    "paper:0.5:3:24:thermal": "5e9e43b3dd9eca86",
    "paper:0.5:3:24:rgb": "29cc0e40a45f2e97",
    "paper:0.5:3:24:depth": "2539e3b2ac17082d",
    "paper:0.5:3:24:semantic": "f40ae0b5c3ef9b28",
    "paper:0.5:3:24:target_view": "2efe85ecca22f508",
    "paper:0.2:11:0:thermal": "712d5a2e75628af7",
    "paper:0.2:11:0:rgb": "3488fddc9af4d91a",
    "paper:0.2:11:0:depth": "b90686afc0afdab5",
    "paper:0.2:11:0:semantic": "f5dd287a6d8fad17",
    "paper:0.2:11:0:target_view": "6470a3a1fc2dab41",
    "paper:0.2:11:12:thermal": "f413c544ea3a8334",
    "paper:0.2:11:12:rgb": "e04179759bc13e72",
    "paper:0.2:11:12:depth": "2539e3b2ac17082d",
    "paper:0.2:11:12:semantic": "f40ae0b5c3ef9b28",
    "paper:0.2:11:12:target_view": "6470a3a1fc2dab41",
    "paper:0.2:11:24:thermal": "628a7e37da5b6ae9",
    "paper:0.2:11:24:rgb": "e3e02b2b3bab1ff7",
    "paper:0.2:11:24:depth": "a5787f51d8f79fd2",
    "paper:0.2:11:24:semantic": "530b130a689ebe5a",
    "paper:0.2:11:24:target_view": "6470a3a1fc2dab41",
}


def _building_frames() -> dict[str, str]:
    out = {}
    for plan, cov, seed in (("paper", 0.5, 3), ("paper", 0.2, 11)):
        env = FireEnv(plan=plan, sensors=CAMS, fire_coverage=cov, camera_resolution=(48, 64))
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for t in range(25):
            if t in (0, 12, 24):
                for k in CAMS:
                    digest = hashlib.sha256(np.ascontiguousarray(obs[k]).tobytes()).hexdigest()[:16]
                    out[f"{plan}:{cov}:{seed}:{t}:{k}"] = digest
            obs, _, term, trunc, _ = env.step(int(rng.integers(0, 4)))
            if term or trunc:
                obs, _ = env.reset(seed=seed + 100)
    return out


def test_building_frames_are_bit_identical_to_before_the_terrain_camera() -> None:
    frames = _building_frames()
    want = {k: v for k, v in GOLDEN.items() if k.rsplit(":", 1)[1] in GOLDEN_CAMS}
    assert {k: frames[k] for k in want} == want


# --- a scene renderer over plain arrays -------------------------------------------------------------------


def scene(elev: np.ndarray, burning=(), smoke: np.ndarray | None = None, temp: np.ndarray | None = None):
    """State arrays [1, 1, H, W] of one open floor with `burning` cells at flame temperature."""
    h, w = elev.shape
    fp = FireParams()
    kind = np.full((1, 1, h, w), CellKind.FLOOR, np.uint8)
    burn = np.zeros((1, 1, h, w), np.uint8)
    tmp = np.full((1, 1, h, w), fp.ambient_c, np.float32) if temp is None else temp[None, None].astype(np.float32)
    smk = np.zeros((1, 1, h, w), np.float32) if smoke is None else smoke[None, None].astype(np.float32)
    for r, c in burning:
        burn[0, 0, r, c] = BURNING
        tmp[0, 0, r, c] = fp.flame_c
    return kind, burn, tmp, smk


def render(cam: Camera, arrays, pos, heading=E) -> dict[str, np.ndarray]:
    kind, burn, temp, smoke = arrays
    h, w = cam.shape
    args = (
        kind,
        burn,
        temp,
        smoke,
        np.array([[0, *pos]], np.int64),
        np.array([heading], np.int64),
        np.full((1, 3), -1, np.int64),
        np.ones(1, np.bool_),
    )
    sig = np.zeros((1, w, h), np.float32)
    out = {"thermal": np.zeros((1, h, w), np.uint8), "semantic": np.zeros((1, h, w), np.uint8)}
    out["depth"] = np.zeros((1, h, w), np.float32)
    out["rgb"] = np.zeros((1, h, w, 3), np.uint8)
    cam.render(
        RC.MODE_THERMAL,
        *args,
        sig=sig,
        out_u8=out["thermal"],
        gain=np.zeros(1, np.int8),
        hot_frac=np.zeros(1),
        keys=np.zeros(1, np.uint64),
        tick=np.zeros(1, np.int64),
    )
    cam.render(RC.MODE_SEMANTIC, *args, out_u8=out["semantic"])
    cam.render(RC.MODE_DEPTH, *args, out_f32=out["depth"])
    cam.render(RC.MODE_RGB, *args, out_rgb=out["rgb"])
    res = {k: v[0] for k, v in out.items()}
    res["signal"] = sig[0].T.copy()  # [H, W] band exitance before gain and noise
    return res


def terrain_cam(ground: TerrainGround, res=(48, 64), cell_m: float = 5.0, eye_m: float = 1.7) -> TerrainCamera:
    h, w = ground.elevation.shape
    return TerrainCamera(res, 90.0, (1, h, w), cell_m, FireParams(), ThermalModel(), ground, eye_m=eye_m)


def ridge_elevation(h: int = 21, w: int = 40, ridge_col: int = 12, ridge_m: float = 12.0) -> np.ndarray:
    """Flat at 0 m with a ridge across the view (a north-south bump `ridge_m` high, 3 cells wide)."""
    c = np.arange(w, dtype=np.float64)
    profile = ridge_m * np.clip(1.0 - np.abs(c - ridge_col) / 3.0, 0.0, None)
    return np.repeat(profile[None, :], h, axis=0)


def test_a_ridge_hides_a_fire_behind_it() -> None:
    fire = [(r, 16) for r in range(4, 17)]  # a front 40 m behind the ridge's crest, 70 m from the camera
    pos = (10, 2)
    elev = ridge_elevation(ridge_col=8)
    flat = render(terrain_cam(TerrainGround.flat((21, 40))), scene(np.zeros((21, 40)), fire), pos)
    ridge = render(terrain_cam(TerrainGround(elev, np.zeros((21, 40), np.uint8))), scene(elev, fire), pos)
    assert (flat["semantic"] == SEM["fire"]).sum() > 20  # on flat ground the front is in plain view
    assert (ridge["semantic"] == SEM["fire"]).sum() == 0  # behind the ridge it is hidden
    assert flat["signal"].max() > 10 * ridge["signal"].max()  # and the thermal camera sees no flame either
    # the ridge itself rises above the horizon: ground where the flat terrain shows sky
    horizon = ridge["semantic"].shape[0] // 2
    assert (ridge["semantic"][:horizon] == SEM["floor"]).sum() > 0
    assert (flat["semantic"][:horizon] == SEM["floor"]).sum() == 0


def test_a_fire_on_a_slope_facing_the_camera_is_visible_and_the_slope_fills_the_view() -> None:
    h, w = 21, 40
    c = np.arange(w, dtype=np.float64)
    slope = np.repeat(np.clip((c - 8.0) * 2.0, 0.0, None)[None, :], h, axis=0)  # rises 2 m per 5 m cell from col 8
    fire = [(r, 14) for r in range(7, 14)]  # on the slope, 10 m above the camera's ground
    pos = (10, 2)
    cam = terrain_cam(TerrainGround(slope, np.zeros((h, w), np.uint8)))
    seen = render(cam, scene(slope, fire), pos)
    flat = render(terrain_cam(TerrainGround.flat((h, w))), scene(np.zeros((h, w))), pos)
    fire_px = seen["semantic"] == SEM["fire"]
    assert fire_px.sum() > 15
    rows = np.nonzero(fire_px.any(axis=1))[0]
    assert rows.min() < seen["semantic"].shape[0] // 2  # the flames stand above the eye's horizon
    assert seen["signal"][fire_px].min() > 10 * seen["signal"][seen["semantic"] == SEM["floor"]].max()
    # the slope fills more of the view than flat ground, and the hill face is nearer than the flat ground
    assert (seen["semantic"] == SEM["floor"]).sum() > (flat["semantic"] == SEM["floor"]).sum() + 200
    col = seen["depth"].shape[1] // 2
    up = seen["semantic"][:, col] == SEM["floor"]
    assert np.all(np.diff(seen["depth"][up, col]) <= 1e-4)  # lower rows, nearer ground: one surface, in order


@pytest.mark.parametrize("heading", [0, 1, 2, 3])
def test_flat_terrain_renders_like_the_building_floor(heading: int) -> None:
    h, w = 21, 27
    rng = np.random.default_rng(heading)
    smoke = rng.uniform(0.0, 0.4, (h, w))  # smoke and warm air: the gas optics must agree too
    temp = rng.uniform(20.0, 120.0, (h, w))
    arrays = scene(np.zeros((h, w)), smoke=smoke, temp=temp)
    pos = (10, 13)
    fp, tm = FireParams(), ThermalModel()
    building = Camera((48, 64), 90.0, (1, h, w), 5.0, fp, tm)
    # the building camera's 1.6 m eye, over flat ground at an elevation that is not 0
    ground = TerrainGround.flat((h, w), elevation_m=312.5)
    terrain = TerrainCamera((48, 64), 90.0, (1, h, w), 5.0, fp, tm, ground, eye_m=RC.CAMERA_HEIGHT_M)
    a = render(building, arrays, pos, heading)
    b = render(terrain, arrays, pos, heading)
    floor = a["semantic"] == SEM["floor"]
    assert floor.sum() > 0.3 * floor.size
    np.testing.assert_array_equal(b["semantic"][floor], a["semantic"][floor])
    np.testing.assert_array_equal(b["depth"][floor], a["depth"][floor])
    np.testing.assert_array_equal(b["signal"][floor], a["signal"][floor])
    # above: sky instead of the ceiling, at Swinbank's clear-sky temperature
    ceiling = a["semantic"] == SEM["ceiling"]
    assert ceiling.sum() > 0 and (b["semantic"][ceiling] == SEM["outside"]).all()
    assert sky_temperature_c(20.0) == pytest.approx(4.3, abs=0.5)


def test_smoke_limits_rgb_over_terrain_but_not_thermal() -> None:
    h, w = 21, 40
    elev = ridge_elevation()
    fire = [(r, 8) for r in range(6, 15)]
    pos = (10, 2)
    cam = terrain_cam(TerrainGround(elev, np.zeros((h, w), np.uint8)))
    clear = render(cam, scene(elev, fire), pos)
    smoky = render(cam, scene(elev, fire, smoke=np.full((h, w), 0.5)), pos)  # visibility 3 / K = 6 m
    fire_px = clear["semantic"] == SEM["fire"]
    assert fire_px.sum() > 30 and np.array_equal(fire_px, smoky["semantic"] == SEM["fire"])
    contrast = lambda o: np.abs(o["rgb"].astype(float) - o["rgb"].reshape(-1, 3).mean(0)).mean()  # noqa: E731
    assert contrast(smoky) < 0.3 * contrast(clear)  # the RGB view is a grey veil
    assert smoky["signal"][fire_px].mean() > 0.2 * clear["signal"][fire_px].mean()  # the flames still show


def test_surfaces_stand_on_the_ground() -> None:
    from firenav.sensors import terrain_camera as TC

    h, w = 21, 40
    surf = np.zeros((h, w), np.uint8)
    surf[:, 6] = TC.SURF_ROCK  # a 2 m outcrop line: taller than the eye, it hides the ground behind it
    cam = terrain_cam(TerrainGround(np.zeros((h, w)), surf))
    o = render(cam, scene(np.zeros((h, w))), (10, 2))
    col = o["semantic"][:, 32]
    assert (col == SEM["wall"]).any() and not (col == SEM["outside"])[col.size // 2 :].any()
    assert o["depth"][col == SEM["wall"], 32] == pytest.approx(3.5 * 5.0)  # its face, 3.5 cells ahead
    assert SURF_GROUND == 0


# --- the wildfire env uses it -------------------------------------------------------------------------------


def test_wildfire_env_cameras_draw_the_terrain_and_checkers_pass() -> None:
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    from firenav.sensors.caster import TerrainCamera as TCam

    env = gym.make("firenav/Wildfire-v0", plan="wildfire:1", sensors=("pose", *CAMS), camera_resolution=32).unwrapped
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    sensor = next(s for s in env.sensors if s.name == "thermal")
    assert isinstance(sensor._cam(env.core), TCam)
    assert (obs["semantic"] == SEM["outside"]).any()  # a sky
    assert not (obs["semantic"] == SEM["ceiling"]).any()  # no ceiling
    for k in CAMS:
        assert obs[k].shape[:2] == (32, 32)
