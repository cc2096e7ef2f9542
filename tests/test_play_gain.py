"""`firenav play`'s thermal view opens on automatic gain (issue 26): a cold corridor at the fixed gain is a flat
black frame (pixel values 33-34); stretched to its own range it shows the walls. Fire keeps its colour."""

from __future__ import annotations

import numpy as np

from firenav.env.fire_env import FireEnv
from firenav.sensors.cameras import auto_gain, colourise_thermal, render_thermal_view


def test_auto_gain_stretches_a_flat_cold_frame_and_leaves_a_uniform_one() -> None:
    env = FireEnv(plan="paper", fire_coverage=0.0, max_steps=10)
    env.reset(seed=0)
    grey, sig, _ = render_thermal_view(env.core, 0, 160, float(env.config.camera_fov_deg), None)
    fixed_span = int(np.percentile(grey, 99) - np.percentile(grey, 1))
    shown = auto_gain(grey, sig)
    assert fixed_span <= 2  # the fixed gain: one or two grey levels over the whole cold scene
    assert np.percentile(shown, 99) - np.percentile(shown, 1) >= 200  # automatic: the scene's full range
    assert shown.std() > 20
    # the same scene: brighter signal stays brighter (a monotone map of the signal)
    s = sig.T.ravel()
    order = np.argsort(s, kind="stable")
    assert np.all(np.diff(shown.ravel()[order].astype(int)) >= 0)
    flat_sig = np.full((8, 8), 5.0, np.float32)
    flat = np.full((8, 8), 33, np.uint8)
    assert np.array_equal(auto_gain(flat, flat_sig), flat)  # nothing to stretch: the fixed-gain frame
    rgb = colourise_thermal(shown, sig)
    assert rgb.shape == (160, 160, 3)


def test_play_session_defaults_to_auto_and_g_switches(tmp_path) -> None:
    from firenav.demos.play import KEY_COMMANDS, PlaySession

    assert KEY_COMMANDS["g"] == "toggle_gain"
    assert PlaySession.__dataclass_fields__["thermal_gain"].default == "auto"
