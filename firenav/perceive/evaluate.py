"""`firenav perceive evaluate` and `map-evaluate`: the segmenter and the map on the certified episodes of a plan.

Frames come from the plan's certified benchmark episodes (`frames.certified_specs`: the oracle solves each),
walked by the route agents, so the frames are the ones agents actually see. A plan the segmenter was trained
on is refused (its cell grid's fingerprint is in the model's metadata).
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from firenav.perceive.frames import EVAL_COVERAGES, ROUTE_AGENTS, certified_specs, episode_frames
from firenav.perceive.segmenter import Segmenter, load_segmenter
from firenav.perceive.train import confusion, iou_from_confusion, mean_iou
from firenav.sensors.semantic_classes import NUM_SEMANTIC_CLASSES


def time_segmenter(seg: Segmenter, frames: np.ndarray, repeats: int = 3) -> dict[str, float]:
    """ms per frame on one thread: batch 1 (up to 200 frames) and batch 64 (up to 20 batches); best of
    `repeats` passes (the machine is shared: the best pass is the one least disturbed)."""
    import torch

    from firenav.perceive.net import predict_labels
    from firenav.perceive.segmenter import frames_to_tensor

    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        one = [frames_to_tensor(frames[i : i + 1], seg.input).contiguous(memory_format=torch.channels_last)
               for i in range(min(200, len(frames)))]  # fmt: skip
        nb = max(1, min(20, len(frames) // 64))
        big = [frames_to_tensor(frames[64 * i : 64 * (i + 1)], seg.input).contiguous(memory_format=torch.channels_last)
               for i in range(nb)]  # fmt: skip
        res = {}
        with torch.inference_mode():
            for name, xs in (("batch1", one), ("batch64", big)):
                predict_labels(seg._fast, xs[0])
                best = float("inf")
                for _ in range(repeats):
                    t = time.perf_counter()
                    for x in xs:
                        predict_labels(seg._fast, x)
                    best = min(best, (time.perf_counter() - t) / sum(x.shape[0] for x in xs))
                res[name] = 1e3 * best
        return res
    finally:
        torch.set_num_threads(old)


def evaluate_segmenter(
    scenario: str,
    episodes: int,
    seed: int,
    model: str | os.PathLike[str] | None = None,
    coverages: tuple[float, ...] = EVAL_COVERAGES,
    agents: tuple[str, ...] = ROUTE_AGENTS,
) -> dict[str, Any]:
    """{"iou": {class: float or None}, "miou", "ms_per_frame" (batch 1, one core), "ms_per_frame_batch64",
    "frames", ...} of the segmenter on the frames of PLAN's certified episodes."""
    from firenav.bench.harness import load_building

    seg = load_segmenter(model)
    seg.check_not_trained_on(load_building(scenario), what=f"scenario {scenario!r}:")
    building, specs = certified_specs(scenario, episodes, seed, coverages)
    if not specs:
        raise ValueError(f"scenario {scenario!r}: no certified episode at coverage {list(coverages)}")
    fs = episode_frames(building, specs, agents=agents, rgb=(seg.input == "rgb"),
                        env_kwargs={"thermal_gain": seg.thermal_gain})  # fmt: skip
    frames = fs.thermal if seg.input == "thermal" else fs.rgb
    assert frames is not None
    pred = seg.predict(frames)
    cm = confusion(fs.semantic, pred)
    ious = iou_from_confusion(cm)
    timing = time_segmenter(seg, frames)
    freq = cm.sum(1) / max(1, cm.sum())
    return {
        "iou": {k: (None if v is None else round(v, 4)) for k, v in ious.items()},
        "miou": round(mean_iou(cm), 4),
        "ms_per_frame": round(timing["batch1"], 4),
        "ms_per_frame_batch64": round(timing["batch64"], 4),
        "frames": int(len(fs)),
        "pixel_accuracy": round(float(np.trace(cm) / max(1, cm.sum())), 4),
        "majority_class_accuracy": round(float(freq.max()), 4),
        "truth_pixel_share": {k: round(float(f), 5) for k, f in zip(ious, freq, strict=True)},
        "scenario": scenario,
        "episodes": len(specs),
        "seed": int(seed),
        "coverages": [float(c) for c in coverages],
        "route_agents": list(agents),
        "model": str(model) if model is not None else "shipped",
        "input": seg.input,
        "thermal_gain": seg.thermal_gain,
        "classes": NUM_SEMANTIC_CLASSES,
    }


def evaluate_map(
    scenario: str,
    pose_drift: float,
    episodes: int = 4,
    seed: int = 0,
    labels: str = "detections",
    model: str | os.PathLike[str] | None = None,
    coverages: tuple[float, ...] = EVAL_COVERAGES,
    agents: tuple[str, ...] = ("oracle",),
) -> dict[str, Any]:
    """{"wall_iou", "door_recall", "cells_seen", ...}: the map built from the walks of PLAN's certified
    episodes (depth + pose with `pose_drift` of distance walked + the segmenter's labels, or the true
    `semantic` labels with labels='semantic')."""
    from firenav.env.fire_env import FireEnv
    from firenav.perceive.mapping import CameraModel, DriftingPose, build_map, map_scores

    if labels not in ("detections", "semantic"):
        raise ValueError(f"labels must be 'detections' (the segmenter's) or 'semantic' (the truth), got {labels!r}")
    if not 0.0 <= float(pose_drift) <= 1.0:
        raise ValueError(f"--pose-drift is a fraction of distance walked in [0, 1] (0.02 for 2 %), got {pose_drift!r}")
    building, specs = certified_specs(scenario, episodes, seed, coverages)
    if not specs:
        raise ValueError(f"scenario {scenario!r}: no certified episode at coverage {list(coverages)}")
    seg = load_segmenter(model) if labels == "detections" else None
    gain = seg.thermal_gain if seg is not None else "fixed"
    fs = episode_frames(building, specs, agents=agents, depth=True, env_kwargs={"thermal_gain": gain})
    assert fs.depth is not None
    if seg is not None:
        lab = seg.predict(fs.thermal)
    else:
        lab = fs.semantic
    env = FireEnv(plan=building, sensors=("depth",))
    cam = CameraModel(fs.depth.shape[2], fs.depth.shape[1], float(env.config.camera_fov_deg),
                      float(env.sensors[0].camera.max_depth))  # fmt: skip
    est = DriftingPose(float(pose_drift), seed).estimate(fs.pose, fs.episode, building.cell_m)
    t = time.perf_counter()
    m, _ = build_map(building.shape, building.cell_m, cam, fs.depth, lab, est, fs.episode, match=False)
    ms = 1e3 * (time.perf_counter() - t) / len(fs)
    scores = map_scores(m.classes(), building.kind)
    err = np.hypot(*(est[:, 1:3] - (fs.pose[:, 1:3] + 0.5) * building.cell_m).T)
    return {
        **scores,
        "wall_iou": round(scores["wall_iou"], 4),
        "door_recall": round(scores["door_recall"], 4),
        "frames": int(len(fs)),
        "ms_per_frame": round(ms, 3),
        "pose_error_m": {"mean": round(float(err.mean()), 3), "max": round(float(err.max()), 3)},
        "pose_drift": float(pose_drift),
        "labels": labels,
        "scenario": scenario,
        "episodes": len(specs),
        "seed": int(seed),
    }
