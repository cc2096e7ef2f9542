"""`firenav play`'s thermal view opens on automatic gain (issue 26): a cold corridor at the fixed gain is a flat
black frame (pixel values 33-34); stretched to its own range it shows the walls. Fire keeps its colour."""

from __future__ import annotations

import numpy as np

from firenav.env.fire_env import FireEnv
from firenav.sensors.cameras import auto_gain, colourise_thermal, render_thermal_view


def test_auto_gain_stretches_the_signal_and_leaves_a_flat_scene() -> None:
    rng = np.random.default_rng(0)
    sig = (150.0 + rng.random((16, 12))).astype(np.float32)  # [W, H]: a faint contrast of 1 in 150
    grey = np.full((12, 16), 34, np.uint8)  # what the fixed gain makes of it: one grey level
    shown = auto_gain(grey, sig)
    assert shown.shape == grey.shape and np.percentile(shown, 99) - np.percentile(shown, 1) >= 200
    order = np.argsort(sig.T.ravel(), kind="stable")
    assert np.all(np.diff(shown.ravel()[order].astype(int)) >= 0)  # a monotone map of the signal
    flat = np.full((16, 12), 155.1, np.float32)
    assert auto_gain(grey, flat) is grey  # nothing to stretch: the fixed-gain frame itself


def test_a_cold_start_is_not_a_black_frame() -> None:
    """At the start of an episode in a cold corridor every surface is at ambient: the fixed gain shows one grey
    level (33-34), and so does any gain. The play view then shows the room's outline, and says so."""
    env = FireEnv(plan="paper", fire_coverage=0.0, max_steps=10)
    env.reset(seed=0)
    grey, sig, _ = render_thermal_view(env.core, 0, 160, float(env.config.camera_fov_deg), None)
    assert int(grey.max()) - int(grey.min()) <= 2  # the fixed gain: flat
    from firenav.demos.play import PlaySession

    class _Stub:  # the view needs only the env and the gain settings
        pass

    s = _Stub()
    s.env, s.view, s._gain, s.thermal_gain, s._flat = env, "thermal", None, "auto", False
    view = PlaySession._views(s)
    assert s._flat and view.shape == (480, 480, 3) and view.std() > 10
    s.thermal_gain = "fixed"
    assert PlaySession._views(s).std() < 2 and not s._flat
    assert colourise_thermal(grey, sig).shape == (160, 160, 3)


def test_play_session_defaults_to_auto_and_g_switches(tmp_path) -> None:
    from firenav.demos.play import KEY_COMMANDS, PlaySession

    assert KEY_COMMANDS["g"] == "toggle_gain"
    assert PlaySession.__dataclass_fields__["thermal_gain"].default == "auto"
