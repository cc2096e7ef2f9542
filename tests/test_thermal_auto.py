"""The 'auto' thermal camera (env option thermal_gain='auto'): cold structure visible, the default unchanged."""

from __future__ import annotations

import numpy as np
import pytest

import firenav
from firenav.env import FireEnv
from firenav.sensors import raycast as RC
from firenav.sensors.caster import Camera
from firenav.sensors.thermal import (
    GAIN_HIGH,
    GAIN_LOW,
    NOISE_FIELD,
    SURFACE_OFFSET_K,
    ThermalModel,
    auto_gain_batch,
    auto_gain_frame,
    bin_temperatures,
    exitance,
    surface_offset_table,
)
from firenav.world.building import Building
from firenav.world.cells import NUM_KINDS, CellKind

SEM = firenav.SEMANTIC_CLASSES
PLAN = "tests/plans/apartments.plan"  # doors, windows, stairs, furniture


def walk(gain: str, steps: int = 40, seed: int = 3, coverage: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    env = FireEnv(plan=PLAN, sensors=("thermal", "semantic"), fire_coverage=coverage, thermal_gain=gain)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    th, se = [], []
    for _ in range(steps):
        th.append(obs["thermal"])
        se.append(obs["semantic"])
        obs, _, term, trunc, _ = env.step(int(rng.integers(0, env.action_space.n)))
        if term or trunc:
            obs, _ = env.reset(seed=seed + 1)
    return np.stack(th), np.stack(se)


def test_auto_camera_shows_a_cold_building() -> None:
    # a cold room seen from its west end: a partition ahead with a doorway and a window, stairs and furniture
    kind = np.full((1, 9, 16), CellKind.WALL, np.uint8)
    kind[0, 1:-1, 1:-1] = CellKind.FLOOR
    kind[0, 1:-1, 7] = CellKind.WALL
    kind[0, 4, 7], kind[0, 2, 7] = CellKind.DOOR, CellKind.WINDOW
    kind[0, 2, 5], kind[0, 6, 5] = CellKind.STAIRS_UP, CellKind.FURNITURE
    bld = Building(kind=kind, targets=[(0, 4, 1)], starts=[(0, 4, 2)], cell_m=1.0, name="cold-room")
    frames = {}
    for gain in ("fixed", "auto"):
        env = FireEnv(plan=bld, sensors=("thermal", "semantic"), fire_coverage=0.0, flareups=0, thermal_gain=gain)
        obs, _ = env.reset(seed=0, options={"start": (0, 4, 2), "heading": 1})
        frames[gain] = obs
    fixed, auto, sem = frames["fixed"]["thermal"], frames["auto"]["thermal"], frames["auto"]["semantic"]
    assert np.array_equal(sem, frames["fixed"]["semantic"])
    assert len(np.unique(fixed)) <= 2  # the fixed 0-150 C span: a cold building is one grey level (0.6 K each)
    assert len(np.unique(auto)) > 40 and auto.std() > 15.0

    def mean(frame: np.ndarray, cls: str) -> float:
        m = sem == SEM[cls]
        assert m.sum() > 10, cls
        return float(frame[m].mean())

    for cls in ("floor", "door", "window", "stairs", "furniture"):
        assert abs(mean(auto, cls) - mean(auto, "wall")) > 15.0, cls  # >= 1 K at <= 17 levels per K
        assert abs(mean(fixed, cls) - mean(fixed, "wall")) < 1.0, cls
    assert mean(auto, "window") < mean(auto, "stairs") < mean(auto, "floor") < mean(auto, "wall")


def test_default_camera_is_unchanged() -> None:
    """The default thermal frames are the renderer's frames of the core's own temperatures (no offsets, fixed
    gain), the same as thermal_gain='fixed'."""
    env = FireEnv(plan=PLAN, sensors=("thermal",), fire_coverage=0.4)
    env2 = FireEnv(plan=PLAN, sensors=("thermal",), fire_coverage=0.4, thermal_gain="fixed")
    s = env.sensors[0]
    assert env.config.camera.thermal_gain == "fixed" and s.model == ThermalModel()
    env.reset(seed=7)
    env2.reset(seed=7)
    core = env.core
    cam = Camera(64, 90.0, core.shape, float(core.cell_m), env.config.fire_params, ThermalModel())
    for a in (0, 0, 1, 0, 2, 0, 0, 0):
        gain = s._st.gain.copy()  # the gain control's state before the frame
        o1, *_ = env.step(a)
        o2, *_ = env2.step(a)
        assert np.array_equal(o1["thermal"], o2["thermal"])
        out = np.zeros((1, 64, 64), np.uint8)
        cam.render(RC.MODE_THERMAL, core.kind, core.burn, core.temp, core.smoke, core.pos, core.heading, core.target,
                   np.ones(1, np.bool_), sig=np.zeros((1, 64, 64), np.float32), out_u8=out, gain=gain,
                   hot_frac=np.zeros(1), keys=s._st.keys.copy(), tick=core.t.copy())  # fmt: skip
        assert np.array_equal(out[0], o1["thermal"]) and gain[0] == s._st.gain[0]


def test_auto_gain_frame_span() -> None:
    m = ThermalModel(gain="auto", netd_k=0.0)
    tab = bin_temperatures(m.lut_step, 650.0)
    inv = 1.0 / m.lut_step

    def grade(t_c: np.ndarray) -> tuple[np.ndarray, tuple[float, float]]:
        sig = np.ascontiguousarray(exitance(t_c).astype(np.float32).T)  # [W, H]
        out = np.zeros(t_c.shape, np.uint8)
        span = auto_gain_frame(sig, out, tab, inv, 0.0, NOISE_FIELD, np.uint64(1), 0, 0.0, 150.0, 4.0, 0.01)
        return out, span

    # a flat scene of two surfaces 1 K apart: stretched to the narrowest span (4 K), 64 levels per kelvin
    t = np.full((16, 16), 20.0)
    t[:, 8:] = 21.0
    g, (lo, hi) = grade(t)
    assert hi - lo == pytest.approx(4.0, abs=1e-6)
    assert abs(int(g[0, 12]) - int(g[0, 0]) - 64) <= 2
    # a wide scene: the 1 % tails saturate, grey is monotone in temperature, fire above the range is white
    t = np.linspace(10.0, 40.0, 256).reshape(16, 16)
    t[0, :4] = 800.0
    g, (lo, hi) = grade(t)
    assert 10.0 <= lo < 11.0 and 39.0 < hi <= 40.5 + 1e-9 or hi == pytest.approx(150.0)
    flat = g.ravel()[4:]
    assert np.all(np.diff(flat.astype(int)) >= 0)
    assert np.all(g[0, :4] == 255)
    # a scene at the bottom of the range keeps a span inside it
    _, (lo, hi) = grade(np.full((16, 16), -20.0))
    assert lo == 0.0 and hi == pytest.approx(4.0)


def test_auto_gain_leaves_low_sensitivity_frames_and_is_seeded() -> None:
    m = ThermalModel(gain="auto")
    rng = np.random.default_rng(0)
    sig = (exitance(20.0) + rng.random((2, 32, 32))).astype(np.float32)
    out = np.full((2, 32, 32), 7, np.uint8)
    auto_gain_batch(m, sig, out, np.array([GAIN_HIGH, GAIN_LOW], np.int8), np.array([5, 5], np.uint64),
                    np.array([3, 3]))  # fmt: skip
    assert np.all(out[1] == 7) and not np.all(out[0] == 7)
    again = out.copy()
    auto_gain_batch(m, sig, again, np.array([GAIN_HIGH, GAIN_LOW], np.int8), np.array([5, 5], np.uint64),
                    np.array([3, 3]))  # fmt: skip
    assert np.array_equal(again, out)
    other = out.copy()
    auto_gain_batch(m, sig, other, np.array([GAIN_HIGH, GAIN_LOW], np.int8), np.array([6, 5], np.uint64),
                    np.array([3, 3]))  # fmt: skip
    assert not np.array_equal(other[0], out[0])  # another episode's noise


def test_auto_camera_frames_are_reproducible() -> None:
    a, _ = walk("auto", steps=25, seed=11, coverage=0.6)
    b, _ = walk("auto", steps=25, seed=11, coverage=0.6)
    assert np.array_equal(a, b)


def test_offsets_table_and_bad_options() -> None:
    tab = surface_offset_table()
    assert tab.shape == (NUM_KINDS,) and tab[CellKind.WALL] == 0.0
    assert set(SURFACE_OFFSET_K) == {k.name for k in CellKind}
    assert tab[CellKind.WINDOW] < tab[CellKind.FLOOR] < tab[CellKind.WALL] < tab[CellKind.DOOR]
    with pytest.raises(ValueError, match="thermal_gain"):
        ThermalModel(gain="agc")
    with pytest.raises(ValueError, match="auto_min_span_k"):
        ThermalModel(auto_min_span_k=0.0)
    with pytest.raises(ValueError, match="thermal_gain"):
        FireEnv(plan="tiny", sensors=("thermal",), thermal_gain="manual")


def test_auto_camera_rows_rendered_alone_equal_the_full_frame() -> None:
    """`observe_rows` (a vector env's reset of some envs) re-grades only the rows it renders, and those equal a
    full render's."""
    from firenav.env.vector import FireVectorEnv

    env = FireVectorEnv(num_envs=3, plan=PLAN, sensors=("thermal",), fire_coverage=0.3, thermal_gain="auto")
    env.reset(seed=4)
    s = env.sensors[0]
    full = s.observe(env.core)
    prev = np.zeros_like(full)
    part = s.observe_rows(env.core, np.array([1]), prev)
    assert np.array_equal(part[1], full[1]) and not part[0].any() and not part[2].any()
