"""Camera sensors on constructed scenes with known answers."""

from __future__ import annotations

import numpy as np
import pytest

import firenav
from firenav.env import FireEnv
from firenav.fire.kernels import BURNING
from firenav.sensors import raycast as RC
from firenav.sensors.thermal import (
    GAIN_HIGH,
    GAIN_LOW,
    ThermalModel,
    apparent_temperature,
    band_exitance,
    exitance,
)
from firenav.world.building import Building
from firenav.world.cells import CellKind

SEM = firenav.SEMANTIC_CLASSES
CAMS = ("thermal", "rgb", "depth", "semantic", "target_view")
E = 1  # heading east


def room(h: int = 9, w: int = 16, cell_m: float = 1.0, cells: dict | None = None, target=(0, 4, 1)) -> Building:
    """One floor: a wall ring around an open h x w room; `cells` maps (r, c) -> CellKind."""
    kind = np.full((1, h, w), CellKind.WALL, np.uint8)
    kind[0, 1:-1, 1:-1] = CellKind.FLOOR
    for (r, c), k in (cells or {}).items():
        kind[0, r, c] = k
    return Building(kind=kind, targets=[target], starts=[(0, 4, 2)], cell_m=cell_m, name="test-room")


def make(bld: Building, start=(0, 4, 2), heading=E, target=None, sensors=CAMS, **kw) -> FireEnv:
    env = FireEnv(plan=bld, sensors=sensors, fire_coverage=0.0, flareups=0, **kw)
    opts = {"start": start, "heading": heading}
    if target is not None:
        opts["target"] = target
    env.reset(seed=0, options=opts)
    return env


def look(env: FireEnv) -> dict[str, np.ndarray]:
    return {s.name: s.observe(env.core)[0] for s in env.sensors}


def sensor(env: FireEnv, name: str):
    return next(s for s in env.sensors if s.name == name)


# --- geometry ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("k", [1, 3, 6])
@pytest.mark.parametrize("cell_m", [1.0, 0.5])
def test_depth_equals_distance_to_wall_k_cells_ahead(k: int, cell_m: float) -> None:
    # a wall straight ahead, k cells from the agent; the room is wide, so every column sees it
    bld = room(h=41, w=12, cell_m=cell_m, target=(0, 20, 1), cells={(r, 2 + k): CellKind.WALL for r in range(1, 40)})
    env = make(bld, start=(0, 20, 2), target=(0, 20, 1), sensors=("depth", "semantic"))
    o = look(env)
    want = (k - 0.5) * cell_m
    wall = o["semantic"] == SEM["wall"]
    assert wall[32, 32]
    assert o["depth"][32, 32] == pytest.approx(want, rel=1e-6)
    # z-depth: the same in every pixel that sees the wall, off-axis columns included
    np.testing.assert_allclose(o["depth"][wall], want, rtol=1e-5)
    assert wall[32].all()


def test_floor_and_ceiling_depth_are_perspective_correct() -> None:
    bld = room(h=41, w=40, target=(0, 20, 1))
    env = make(bld, start=(0, 20, 2), target=(0, 20, 1), sensors=("depth", "semantic"))
    o = look(env)
    cam = sensor(env, "depth").camera
    y = np.arange(cam.height)
    v = (cam.height / 2 - (y + 0.5)) / cam.focal_px
    col = 32
    floor_rows = o["semantic"][:, col] == SEM["floor"]
    ceil_rows = o["semantic"][:, col] == SEM["ceiling"]
    assert floor_rows[-1] and ceil_rows[0]
    np.testing.assert_allclose(o["depth"][floor_rows, col], RC.CAMERA_HEIGHT_M / -v[floor_rows], rtol=1e-5)
    np.testing.assert_allclose(
        o["depth"][ceil_rows, col], (RC.CEILING_M - RC.CAMERA_HEIGHT_M) / v[ceil_rows], rtol=1e-5
    )


def row_of(cam, v: float) -> int:
    """The image row whose centre looks along elevation tan v."""
    return int(round(cam.height / 2 - 0.5 - v * cam.focal_px))


def test_semantic_ids_match_the_scene() -> None:
    W = CellKind
    # a wall line 4 cells ahead with a doorway, a window at the far end, furniture 2 cells ahead
    cells = {(r, 6): W.WALL for r in range(1, 8) if r != 4}
    cells.update({(4, 6): W.DOOR, (4, 15): W.WINDOW, (4, 4): W.FURNITURE})
    env = make(room(h=9, w=16, cells=cells), sensors=("semantic",))
    o = look(env)["semantic"]
    cam = sensor(env, "semantic").camera
    hc = RC.CAMERA_HEIGHT_M
    assert o[-1, 32] == SEM["furniture"]  # front face at 1.5 m, 0.8 m high
    assert o[row_of(cam, (0.4 - hc) / 1.5), 32] == SEM["furniture"]
    assert o[row_of(cam, (0.8 - hc) / 2.2), 32] == SEM["furniture"]  # its top
    assert o[row_of(cam, (2.3 - hc) / 3.5), 32] == SEM["door"]  # lintel of the doorway at 3.5 m
    assert o[32, 32] == SEM["window"]  # the glass at eye level, 12.5 m away through the doorway
    assert o[row_of(cam, (2.3 - hc) / 12.5), 32] == SEM["wall"]  # above the window
    assert o[row_of(cam, (2.3 - hc) / 3.5), 5] == SEM["wall"]  # the wall line beside the doorway
    assert o[0, 32] == SEM["ceiling"]
    assert o[-1, 2] == SEM["floor"]
    # stairs: an up flight (0.5 m block) and a down flight (floor of class stairs), both 2 cells ahead
    bld = room(h=9, w=16, cells={(4, 4): W.STAIRS_UP, (5, 4): W.STAIRS_DOWN})
    o = look(make(bld, sensors=("semantic",)))["semantic"]
    assert o[row_of(cam, (0.25 - hc) / 1.5), 32] == SEM["stairs"]
    assert o[row_of(cam, -hc / 2.0), 32 + 14] == SEM["stairs"]  # the down flight, to the right
    # the person on the target cell, 3 cells ahead; fire: a burning cell 1 ahead fills the centre
    env = make(room(target=(0, 4, 5)), target=(0, 4, 5), sensors=("semantic",))
    o = look(env)["semantic"]
    assert o[32, 32] == SEM["target"] and o[row_of(cam, (1.0 - hc) / 2.75), 32] == SEM["target"]
    assert o[row_of(cam, (1.8 - hc) / 2.75), 32] != SEM["target"]  # above the head
    env.core.burn[0, 0, 4, 3] = BURNING
    o = look(env)["semantic"]
    assert o[32, 32] == SEM["fire"] and o[-1, 32] == SEM["fire"]


def test_exit_and_outside() -> None:
    bld = room(h=9, w=8, cells={(4, 7): CellKind.EXIT}, target=(0, 4, 1))
    env = make(bld, start=(0, 4, 5), sensors=("semantic", "depth"))
    o = look(env)
    assert o["semantic"][32, 32] == SEM["outside"]
    assert o["depth"][32, 32] == pytest.approx(sensor(env, "depth").camera.max_depth)
    assert SEM["exit"] in set(np.unique(o["semantic"]).tolist())


def test_resolution_and_fov_change_shape_and_extent() -> None:
    # a 1-cell corridor with an end wall 8 cells ahead: the end wall spans |u| < 0.5 / z of the columns
    cells = {(r, c): CellKind.WALL for r in (1, 2, 3, 5, 6, 7) for c in range(1, 11)}
    bld = room(h=9, w=12, cells=cells, target=(0, 4, 1))
    for res, fov in (((48, 80), 90.0), (64, 45.0), (64, 90.0)):
        env = make(bld, sensors=("depth", "thermal", "rgb"), camera_resolution=res, camera_fov_deg=fov)
        o = look(env)
        h, w = (res, res) if isinstance(res, int) else res
        assert o["depth"].shape == (h, w) and o["thermal"].shape == (h, w) and o["rgb"].shape == (h, w, 3)
        assert env.observation_space["rgb"].shape == (h, w, 3)
        z = 8.5
        far = np.isclose(o["depth"][h // 2], z)
        expect_cols = w * (0.5 / z) / np.tan(np.radians(fov) / 2)
        assert abs(far.sum() - expect_cols) <= 2, (res, fov, far.sum(), expect_cols)
        # vertical extent of the end wall: v in [-1.6 / z, 0.9 / z] with f = (W / 2) / tan(fov / 2)
        fpx = (w / 2) / np.tan(np.radians(fov) / 2)
        rows = np.isclose(o["depth"][:, w // 2 - (w % 2 == 0)], z).sum()
        assert abs(rows - fpx * RC.CEILING_M / z) <= 2
    with pytest.raises(ValueError, match="camera_resolution"):
        make(bld, sensors=("thermal",), camera_resolution=(0, 5))
    with pytest.raises(ValueError, match="camera_fov_deg"):
        make(bld, sensors=("thermal",), camera_fov_deg=190)


# --- thermal ----------------------------------------------------------------------------------------------


def test_band_exitance_matches_reference_values() -> None:
    ref = {20: 155, 37: 201, 100: 430, 150: 678, 260: 1401, 600: 4625, 1000: 9304}
    got = band_exitance(np.array(list(ref), float))
    np.testing.assert_allclose(got, list(ref.values()), rtol=0.01)
    np.testing.assert_allclose(exitance(np.array(list(ref), float)), got, rtol=1e-4)
    np.testing.assert_allclose(apparent_temperature(got), list(ref), atol=0.05)


def test_burning_cell_and_person_brighter_than_cold_wall() -> None:
    bld = room(h=9, w=16, target=(0, 2, 6))
    env = make(bld, target=(0, 2, 6), sensors=("thermal", "semantic"))
    env.core.burn[0, 0, 6, 6] = BURNING
    o = look(env)
    th, se = o["thermal"], o["semantic"]
    wall = se == SEM["wall"]
    assert wall.any() and (se == SEM["fire"]).any() and (se == SEM["target"]).any()
    assert th[se == SEM["fire"]].min() > th[wall].max()
    assert sensor(env, "thermal").gain_mode[0] == GAIN_HIGH
    # a person (37 C) reads clearly above a 20 C wall at high gain: about 17 C of a 150 C span
    assert th[se == SEM["target"]].mean() > th[wall].mean() + 20
    # walls warm up near fire: a hotter wall cell reads brighter
    env.core.burn[:] = 0
    before = look(env)["thermal"][32, 32]
    env.core.temp[0, 0, 4, 15] = 90.0
    assert look(env)["thermal"][32, 32] > before + 50


def test_thermal_signal_follows_transmission_and_gas_emission() -> None:
    bld = room(h=41, w=12, target=(0, 20, 1))
    env = make(bld, start=(0, 20, 2), target=(0, 20, 1), sensors=("thermal",))
    s = sensor(env, "thermal")
    s.configure(ThermalModel(netd_k=0.0))
    env.core.temp[0, 0, :, 11] = 100.0  # the end wall, 8.5 m ahead
    env.core.temp[0, 0, 1:-1, 1:-1] = 60.0  # warm smoky gas in the room
    env.core.smoke[0, 0, 1:-1, 1:-1] = 2.0
    s.observe(env.core)
    sig = s._st.sig[0]  # [W, H] band exitance
    x, y = 32, 32
    tau = np.exp(-0.08 * 2.0 * 8.5 * s.camera.s3[x, y])
    eps = RC.MAT_EMISSIVITY[RC.MAT_WALL]
    m_wall = eps * exitance(100.0) + (1 - eps) * exitance(60.0)
    want = tau * m_wall + (1 - tau) * exitance(60.0)
    assert sig[x, y] == pytest.approx(want, rel=1e-3)


def test_dense_smoke_hides_rgb_but_not_thermal() -> None:
    bld = room(h=15, w=16, target=(0, 7, 1))
    env = make(bld, start=(0, 7, 2), target=(0, 7, 1), sensors=("thermal", "rgb", "semantic"))
    env.core.burn[0, 0, 7, 5] = BURNING  # flames 2.5 m ahead, the room itself cold
    clean = look(env)
    env.core.smoke[0, 0, 1:-1, 1:-1] = 10.0  # visibility 3 / K = 0.3 m
    smoky = look(env)
    se = clean["semantic"]
    fire, wall = se == SEM["fire"], se == SEM["wall"]
    assert fire.any() and wall.any()
    lum = lambda im: im.astype(float).mean(-1)  # noqa: E731
    assert lum(clean["rgb"]).std() > 20
    assert lum(smoky["rgb"]).std() < 1.0  # contrast gone
    c_clean = clean["thermal"][fire].mean() - clean["thermal"][wall].mean()
    c_smoky = smoky["thermal"][fire].mean() - smoky["thermal"][wall].mean()
    assert c_clean > 100 and c_smoky > 40  # infrared still sees the fire


def test_rgb_visibility_is_three_over_k() -> None:
    # Jin: at distance S = 3 / K a lit surface keeps exp(-3) ~ 5 % of its contrast against the smoke veil
    bld = room(h=41, w=12, target=(0, 20, 1))
    env = make(bld, start=(0, 20, 2), target=(0, 20, 1), sensors=("rgb",))
    clean = look(env)["rgb"][32, 32].astype(float)  # the end wall, 8.5 m ahead
    env.core.smoke[0, 0, 1:-1, 1:-1] = 3.0 / 8.5
    s3 = sensor(env, "rgb").camera.s3[32, 32]
    veil = RC.SMOKE_RGB * 255
    smoky = look(env)["rgb"][32, 32].astype(float)
    np.testing.assert_allclose(smoky - veil, np.exp(-3.0 * s3) * (clean - veil), atol=1.0)


def test_gain_switches_with_hysteresis() -> None:
    bld = room(h=41, w=16, target=(0, 20, 1))
    env = make(bld, start=(0, 20, 2), target=(0, 20, 1), sensors=("thermal",))
    s = sensor(env, "thermal")
    m = s.model

    def fire_at(k: int) -> float:
        env.core.burn[:] = 0
        if k:
            env.core.burn[0, 0, 20, 2 + k] = BURNING
        s.observe(env.core)
        return float(s.hot_fraction[0])

    assert fire_at(0) == 0.0 and s.gain_mode[0] == GAIN_HIGH
    assert fire_at(2) > m.switch_up_fraction and s.gain_mode[0] == GAIN_LOW
    mid = fire_at(3)
    assert m.switch_down_fraction < mid < m.switch_up_fraction
    assert s.gain_mode[0] == GAIN_LOW  # hysteresis: stays low in the band
    low_frame = s.observe(env.core)[0]
    s.on_reset(env.core, np.array([0]))
    fire_at(3)
    assert s.gain_mode[0] == GAIN_HIGH  # the same frame from high gain stays high
    high_frame = s.observe(env.core)[0]
    assert high_frame.mean() > low_frame.mean()  # the low-sensitivity span maps the room darker
    fire_at(2)
    assert fire_at(4) < m.switch_down_fraction and s.gain_mode[0] == GAIN_HIGH
    assert s.gain_names == ["high"]


def test_same_seed_same_frames_and_noise_is_seeded() -> None:
    def run(seed: int, netd: float) -> list[np.ndarray]:
        env = FireEnv(plan="tiny", sensors=("thermal", "rgb"), fire_coverage=0.3, camera_resolution=32)
        sensor(env, "thermal").configure(ThermalModel(netd_k=netd))
        obs, _ = env.reset(seed=seed)
        out = [obs["thermal"], obs["rgb"]]
        for a in (3, 0, 0, 2, 0):
            obs, _, term, trunc, _ = env.step(a)
            out += [obs["thermal"], obs["rgb"]]
            if term or trunc:
                break
        return out

    a, b = run(5, 0.05), run(5, 0.05)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    # with a visible NETD the noise differs between episodes of the same scene
    bld = room()
    frames = []
    for seed in (1, 1, 2):
        env = make(bld, sensors=("thermal",))
        sensor(env, "thermal").configure(ThermalModel(netd_k=2.0))
        env.reset(seed=seed, options={"start": (0, 4, 2), "heading": E})
        frames.append(look(env)["thermal"])
    assert np.array_equal(frames[0], frames[1])
    assert not np.array_equal(frames[0], frames[2])
    noise = frames[0].astype(float) - frames[2].astype(float)
    assert 1.0 < noise.std() < 8.0  # 2 K rms over 150 K / 255 levels: about 3.4 levels, differenced sqrt(2)


# --- target view ------------------------------------------------------------------------------------------


def test_target_view_looks_back_along_the_approach() -> None:
    # a corridor from the start (west) to the target (east): the last step is eastward, so it looks west
    cells = {(r, c): CellKind.WALL for r in (1, 2, 3, 5, 6, 7) for c in range(1, 15)}
    bld = room(h=9, w=16, cells=cells, target=(0, 4, 12))
    env = make(bld, start=(0, 4, 2), heading=E, target=(0, 4, 12), sensors=("target_view", "thermal"))
    tv = sensor(env, "target_view")
    assert tv.headings[0] == 3
    first = look(env)["target_view"]
    env.step(0)
    env.core.burn[0, 0, 4, 8] = BURNING  # fire after reset does not change the cached goal view
    assert np.array_equal(look(env)["target_view"], first)
    # it is the thermal view from the target cell facing west (no person drawn: the camera is the person)
    th = sensor(env, "thermal")
    th.configure(ThermalModel(netd_k=0.0))
    tv.configure(ThermalModel(netd_k=0.0))
    env.core.burn[:] = 0
    tv.on_reset(env.core, np.array([0]))
    env.core.pos[0] = (0, 4, 12)
    env.core.heading[0] = 3
    env.core.target[0] = (0, 4, 13)  # the thermal camera's person: behind it, out of view
    np.testing.assert_array_equal(tv.observe(env.core)[0], th.observe(env.core)[0])


# --- Gymnasium, vector env, rendering ----------------------------------------------------------------------


def test_check_env_with_all_cameras() -> None:
    from gymnasium.utils.env_checker import check_env

    env = FireEnv(plan="tiny", sensors=CAMS + ("pointgoal",), camera_resolution=24, fire_coverage=0.3)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert set(firenav.SEMANTIC_CLASSES) >= {
        "wall",
        "floor",
        "ceiling",
        "door",
        "window",
        "furniture",
        "stairs",
        "fire",
        "target",
        "exit",
    }


def test_vector_env_cameras_match_single_envs() -> None:
    kw = dict(plan="tiny", sensors=("thermal", "depth", "target_view"), camera_resolution=20, fire_coverage=0.3)
    venv = firenav.make_vec("firenav/Building-v0", 3, **kw)
    vobs, _ = venv.reset(seed=10)
    for i in range(3):
        env = FireEnv(**kw)
        obs, _ = env.reset(seed=10 + i)
        for k in kw["sensors"]:
            np.testing.assert_array_equal(vobs[k][i], obs[k])
    acts = np.array([3, 0, 2])
    vobs, *_ = venv.step(acts)
    assert vobs["thermal"].shape == (3, 20, 20) and vobs["depth"].dtype == np.float32
    assert venv.observation_space.contains(vobs)


def test_render_shows_first_person_thermal_beside_map(tmp_path) -> None:
    from firenav.env.render import core_topdown
    from firenav.env.video import record_episode, save_video

    env = FireEnv(plan="tiny", sensors=("thermal",), render_mode="rgb_array", fire_coverage=0.3, camera_resolution=16)
    frames = record_episode(env, seed=0, max_steps=6)
    top = core_topdown(env.core, 0, env.config.render_scale)
    f = frames[-1]
    assert f.dtype == np.uint8 and f.shape[1] == top.shape[1] + 4 + max(top.shape[0], 160)
    np.testing.assert_array_equal(f[: top.shape[0], : top.shape[1]], top)
    panel = f[:160, top.shape[1] + 4 :]
    assert panel.shape == (160, 160, 3)
    bar = (60, 200, 80) if env.sensors[0].gain_mode[0] == GAIN_HIGH else (255, 140, 0)
    assert tuple(panel[4, 10]) == bar  # the gain indicator
    for suffix in (".gif", ".mp4"):
        p = save_video(frames, tmp_path / f"ep{suffix}", fps=8)
        import imageio.v3 as iio

        back = iio.imread(p)
        assert back.shape[0] == len(frames) and back.shape[1:3] == (
            f.shape[0] + f.shape[0] % 2,
            f.shape[1] + f.shape[1] % 2,
        )
    with pytest.raises(ValueError, match="gif or .mp4"):
        save_video(frames, tmp_path / "ep.avi")


def test_plan_show_first_person(tmp_path) -> None:
    from typer.testing import CliRunner

    from firenav.cli import app

    out = tmp_path / "tiny.png"
    res = CliRunner().invoke(app, ["plan", "show", "tiny", "--out", str(out), "--first-person"])
    assert res.exit_code == 0, res.output
    fp = tmp_path / "tiny_first_person.png"
    import imageio.v3 as iio

    img = iio.imread(fp)
    assert img.shape == (192, 4 * 192 + 12, 3)
