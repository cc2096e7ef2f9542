"""Issue 29: the thermal segmenter, its files, the `detections` sensor and the map from the helmet's cameras."""

from __future__ import annotations

import json

import numpy as np
import pytest

from firenav.perceive.frames import FrameSet, episode_frames, random_specs
from firenav.perceive.mapping import UNSEEN, CameraModel, DriftingPose, build_map, map_scores, truth_classes
from firenav.world.builtin import tiny_building
from firenav.world.plan_format import parse_plan

torch = pytest.importorskip("torch")

CORRIDOR = """firenav-plan 1
name: corridor
cell_m: 1.0
source: test corridor: a straight hall with two doorways, a desk and an exit
floor 0
#############
#A.....F...T#
#####D###D###
#.....#.....#
#############
"""


@pytest.fixture(scope="module")
def tiny_frames() -> FrameSet:
    # the 'auto' thermal camera, the segmenter's: a cold building shows its structure too (with the default fixed
    # gain a cold frame is one grey level, docs/PERCEPTION.md), so fire-free episodes are in the mix
    b = tiny_building()
    return episode_frames(b, random_specs(b, 12, seed=3, coverages=(0.0, 0.5, 0.7)), agents=("oracle", "astar"),
                          env_kwargs={"thermal_gain": "auto"})  # fmt: skip


def test_segmenter_beats_the_per_pixel_majority_after_a_short_run(tiny_frames):
    from firenav.perceive.net import predict_labels
    from firenav.perceive.segmenter import frames_to_tensor
    from firenav.perceive.train import confusion, fit, mean_iou

    torch.set_num_threads(1)
    train = tiny_frames.episode < 8
    test = ~train
    assert train.sum() > 50 and test.sum() > 30
    net, facts = fit(tiny_frames.thermal[train], tiny_frames.semantic[train], "thermal", width=8,
                     minutes=None, max_steps=300, batch=16, lr=1e-2)  # fmt: skip
    assert facts["steps"] == 300
    with torch.inference_mode():
        pred = predict_labels(net, frames_to_tensor(tiny_frames.thermal[test], "thermal")).numpy()
    gt = tiny_frames.semantic[test]
    # the per-pixel majority: the most frequent training class at each pixel position
    counts = np.stack([(tiny_frames.semantic[train] == k).sum(0) for k in range(11)])
    majority = counts.argmax(0)[None].repeat(gt.shape[0], 0)
    # scored by mean IoU (the class-weighted loss trades pixel accuracy on the big classes for the small ones)
    ours, base = mean_iou(confusion(gt, pred)), mean_iou(confusion(gt, majority))
    assert ours > base + 0.02 and ours > 1.5 * base, (ours, base)


def _save_small(tmp_path, trained_on):
    from firenav.perceive.net import SmallUNet
    from firenav.perceive.segmenter import save_segmenter
    from firenav.sensors.semantic_classes import SEMANTIC_NAMES

    stem = tmp_path / "seg"
    meta = {"input": "thermal", "classes": list(SEMANTIC_NAMES), "trained_on": trained_on, "training": {}}
    save_segmenter(stem, SmallUNet(1, 11, 4), meta)
    return stem


def test_evaluate_refuses_a_building_it_trained_on(tmp_path):
    from firenav.perceive.evaluate import evaluate_segmenter
    from firenav.perceive.segmenter import building_fingerprint, load_segmenter

    plan = tmp_path / "corridor.plan"
    plan.write_text(CORRIDOR)
    stem = _save_small(tmp_path, [building_fingerprint(parse_plan(CORRIDOR))])
    # the same grid under another name is still the training building
    renamed = tmp_path / "renamed.plan"
    renamed.write_text(CORRIDOR.replace("name: corridor", "name: other"))
    for p in (plan, renamed):
        with pytest.raises(ValueError, match="trained on"):
            evaluate_segmenter(str(p), 1, 0, model=stem)
    assert load_segmenter(stem).trained_on  # the file itself is fine


def test_corrupt_segmenter_files_are_refused_cleanly(tmp_path):
    from firenav.perceive.segmenter import SegmenterFileError, load_segmenter

    stem = _save_small(tmp_path, [])
    load_segmenter(stem)
    w, m = stem.with_suffix(".safetensors"), stem.with_suffix(".json")
    good_w, good_m = w.read_bytes(), m.read_text()
    cases = [
        (lambda: w.write_bytes(good_w[: len(good_w) // 2]), "corrupt or unreadable weights"),
        (lambda: w.write_bytes(b"\x00" * 64), "corrupt or unreadable weights"),
        (lambda: m.write_text("{not json"), "unreadable segmenter metadata"),
        (lambda: m.write_text(json.dumps({**json.loads(good_m), "format": "x"})), "not a segmenter"),
        (lambda: m.write_text(json.dumps({**json.loads(good_m), "input": "sonar"})), "'input'"),
        (lambda: m.write_text(json.dumps({**json.loads(good_m), "classes": ["wall"]})), "'classes'"),
        (lambda: m.write_text(json.dumps({**json.loads(good_m), "trained_on": ["abc"]})), "'trained_on'"),
        (lambda: m.write_text(json.dumps({**json.loads(good_m), "thermal_gain": "hdr"})), "'thermal_gain'"),
        (
            lambda: m.write_text(json.dumps({**json.loads(good_m), "net": {**json.loads(good_m)["net"], "width": 8}})),
            "shape",
        ),  # fmt: skip
        (lambda: w.unlink(), "no such segmenter file"),
    ]
    for corrupt, msg in cases:
        w.write_bytes(good_w)
        m.write_text(good_m)
        corrupt()
        with pytest.raises(SegmenterFileError, match=msg) as info:
            load_segmenter(stem)
        assert str(stem.parent) in str(info.value)


def test_corrupt_frame_cache_is_refused(tmp_path):
    from firenav.perceive.train import load_frames

    bad = tmp_path / "frames.npz"
    bad.write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(ValueError, match="not a readable frame cache"):
        load_frames(bad)
    np.savez(tmp_path / "partial.npz", thermal=np.zeros((2, 64, 64), np.uint8))
    with pytest.raises(ValueError, match="lacks"):
        load_frames(tmp_path / "partial.npz")
    # a cache of the other thermal camera's frames is refused (one without the record holds 'fixed' frames)
    z = {k: np.zeros((2,) + (64, 64) * (k in ("thermal", "semantic")), np.uint8) for k in
         ("thermal", "semantic", "coverage", "episode", "owner")}  # fmt: skip
    z["pose"] = np.zeros((2, 4), np.int32)
    np.savez(tmp_path / "old.npz", buildings=np.array(["x"]), **z)
    load_frames(tmp_path / "old.npz", "fixed")
    with pytest.raises(ValueError, match="thermal_gain='fixed'"):
        load_frames(tmp_path / "old.npz", "auto")


def _walk_corridor():
    from firenav.env.fire_env import FireEnv
    from firenav.world.motion import FORWARD, TURN_LEFT

    b = parse_plan(CORRIDOR)
    env = FireEnv(plan=b, sensors=("depth", "semantic", "pose"), fire_coverage=0.0, flareups=0)
    obs, _ = env.reset(seed=0, options={"start": (0, 1, 1), "target": (0, 1, 11), "heading": 1, "coverage": 0.0})
    frames = [obs]
    for a in [FORWARD] * 9 + [TURN_LEFT, TURN_LEFT] + [FORWARD] * 3:  # east along the hall, then back west
        obs, *_ = env.step(a)
        frames.append(obs)
    cam = CameraModel(64, 64, float(env.config.camera_fov_deg), float(env.sensors[0].camera.max_depth))
    stack = {k: np.stack([f[k] for f in frames]) for k in frames[0]}
    return b, cam, stack


def test_map_of_a_corridor_walked_once_equals_the_truth_on_every_seen_cell():
    b, cam, s = _walk_corridor()
    ep = np.zeros(len(s["pose"]), np.int32)
    pose = DriftingPose(0.0).estimate(s["pose"], ep, b.cell_m)
    m, _ = build_map(b.shape, b.cell_m, cam, s["depth"], s["semantic"], pose, ep, match=False)
    pred = m.classes()
    seen = pred != UNSEEN
    truth = truth_classes(b.kind)
    assert seen.sum() >= 30
    assert seen[0, 2, 5] and seen[0, 2, 9]  # both doorways
    bad = np.argwhere(seen & (pred != truth))
    assert not len(bad), f"cells mapped wrong: {[(tuple(x), pred[tuple(x)], truth[tuple(x)]) for x in bad]}"
    sc = map_scores(pred, b.kind)
    assert sc["wall_iou"] == 1.0 and sc["door_recall"] == 1.0


def test_drift_degrades_the_map_and_is_deterministic():
    b, cam, s = _walk_corridor()
    ep = np.zeros(len(s["pose"]), np.int32)
    a = DriftingPose(0.3, seed=1).estimate(s["pose"], ep, b.cell_m)
    assert np.array_equal(a, DriftingPose(0.3, seed=1).estimate(s["pose"], ep, b.cell_m))
    walked = np.hypot(*np.diff(s["pose"][:, 1:3], axis=0).T).sum()
    err = np.hypot(*(a[:, 1:3] - (s["pose"][:, 1:3] + 0.5)).T)
    assert 0 < err[-1] <= 0.3 * walked + 0.3
    m, _ = build_map(b.shape, b.cell_m, cam, s["depth"], s["semantic"], a, ep, match=False)
    assert map_scores(m.classes(), b.kind)["wall_iou"] < 1.0
    with pytest.raises(ValueError, match="fraction of distance walked"):
        DriftingPose(2.0)


def test_detections_sensor_is_registered_with_an_observed_tier():
    from firenav.agents.base import tier_of_sensors
    from firenav.env.fire_env import FireEnv
    from firenav.perceive.segmenter import shipped_stem
    from firenav.sensors import available_sensors

    assert "detections" in available_sensors()
    assert tier_of_sensors(("detections",)) == "observed"
    if not shipped_stem().with_suffix(".safetensors").exists():
        pytest.skip("no shipped segmenter")
    env = FireEnv(plan=tiny_building(), sensors=("detections", "semantic"), fire_coverage=0.3)
    # the sensor's camera is the one its segmenter was trained on, whatever the env's thermal_gain
    seg_gain = next(s for s in env.sensors if s.name == "detections").segmenter.thermal_gain
    assert next(s for s in env.sensors if s.name == "detections").thermal.model.gain == seg_gain
    obs, _ = env.reset(seed=4)
    d = obs["detections"]
    assert d.shape == (64, 64) and d.dtype == np.uint8 and d.max() < 11
    assert env.observation_space["detections"].contains(d)
    assert (d == obs["semantic"]).mean() > 0.5  # the shipped model sees the scene, not noise
