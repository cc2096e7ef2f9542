"""Training the segmenter on frames from generated buildings at every coverage level.

Recipe (all from scratch, CPU): `buildings` generated buildings (`frames.training_building`), one episode per
coverage level of `frames.TRAIN_COVERAGES` in each, walked in turn by the route agents; the last
`val_fraction` of the buildings is held out to pick the best epoch. Cross-entropy weighted by inverse fourth
root class frequency (`class_weights`), AdamW with a cosine
schedule, mirror augmentation (a mirrored frame is a valid frame of the mirrored building), batches of 64,
stopping at `minutes` of wall time. Torch uses `threads` threads (the machine is shared).
"""

from __future__ import annotations

import os
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from firenav.perceive.frames import (
    ROUTE_AGENTS,
    TRAIN_COVERAGES,
    FrameSet,
    episode_frames,
    random_specs,
    training_building,
)
from firenav.sensors.semantic_classes import NUM_SEMANTIC_CLASSES, SEMANTIC_NAMES


def confusion(gt: np.ndarray, pred: np.ndarray, k: int = NUM_SEMANTIC_CLASSES) -> np.ndarray:
    """int64 [k, k] confusion matrix (rows truth, columns prediction)."""
    idx = gt.astype(np.int64).ravel() * k + pred.astype(np.int64).ravel()
    return np.bincount(idx, minlength=k * k).reshape(k, k)


def iou_from_confusion(cm: np.ndarray) -> dict[str, float | None]:
    """Per-class IoU (None for a class absent from both truth and prediction)."""
    tp = np.diag(cm).astype(np.float64)
    union = cm.sum(0) + cm.sum(1) - tp
    return {SEMANTIC_NAMES[i]: (float(tp[i] / union[i]) if union[i] > 0 else None) for i in range(cm.shape[0])}


def mean_iou(cm: np.ndarray) -> float:
    """Mean IoU over the classes present in the truth (a class never in view cannot be scored)."""
    tp = np.diag(cm).astype(np.float64)
    union = cm.sum(0) + cm.sum(1) - tp
    present = cm.sum(1) > 0
    return float(np.mean(tp[present] / union[present])) if present.any() else 0.0


def make_training_frames(
    buildings: int, seed: int = 0, rgb: bool = False, progress: bool = False, thermal_gain: str = "auto"
) -> tuple[FrameSet, list[int]]:
    """Frames of `buildings` generated buildings, one episode per training coverage level each, from the thermal
    camera `thermal_gain` ('auto' or 'fixed', the env option); also returns the building index of every frame's
    episode."""
    parts, owner = [], []
    t0 = time.time()
    for i in range(int(buildings)):
        b = training_building(i)
        specs = random_specs(b, len(TRAIN_COVERAGES), seed * 100_003 + i)
        agents = ROUTE_AGENTS[i % len(ROUTE_AGENTS) :] + ROUTE_AGENTS[: i % len(ROUTE_AGENTS)]
        fs = episode_frames(b, specs, agents=agents, rgb=rgb, max_steps=200, env_kwargs={"thermal_gain": thermal_gain})
        parts.append(fs)
        owner.append(np.full(len(fs), i, np.int32))
        if progress:
            print(f"  building {i + 1}/{buildings}: {len(fs)} frames ({time.time() - t0:.0f} s)", flush=True)
    out = FrameSet.concat(parts)
    return out, list(np.concatenate(owner))


def save_frames(path: str | os.PathLike[str], fs: FrameSet, owner: np.ndarray, thermal_gain: str = "auto") -> None:
    from firenav.io import atomic_path

    arrays = {"thermal": fs.thermal, "semantic": fs.semantic, "coverage": fs.coverage, "episode": fs.episode,
              "pose": fs.pose, "owner": np.asarray(owner, np.int32), "buildings": np.array(fs.buildings),
              "thermal_gain": np.array(thermal_gain)}  # fmt: skip
    if fs.rgb is not None:
        arrays["rgb"] = fs.rgb
    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)


def load_frames(path: str | os.PathLike[str], thermal_gain: str | None = None) -> tuple[FrameSet, np.ndarray]:
    """A frame cache written by `save_frames` (no pickles); ValueError naming what is wrong, or when its thermal
    frames come from another camera than `thermal_gain` (a cache without the record holds 'fixed' frames)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: not a readable frame cache ({exc})") from None
    need = ("thermal", "semantic", "coverage", "episode", "pose", "owner", "buildings")
    missing = [k for k in need if k not in d]
    if missing:
        raise ValueError(f"{path}: frame cache lacks {', '.join(missing)}")
    n = d["thermal"].shape[0]
    if any(d[k].shape[0] != n for k in need[:6]) or d["semantic"].shape != d["thermal"].shape:
        raise ValueError(f"{path}: frame cache arrays disagree in length or shape")
    cached_gain = str(d["thermal_gain"]) if "thermal_gain" in d else "fixed"
    if thermal_gain is not None and cached_gain != thermal_gain:
        raise ValueError(f"{path}: frame cache holds thermal_gain={cached_gain!r} frames, not {thermal_gain!r}")
    fs = FrameSet(d["thermal"], d["semantic"], d["coverage"], d["episode"], d["pose"], d.get("rgb"), None,
                  [str(x) for x in d["buildings"]])  # fmt: skip
    return fs, d["owner"]


def class_weights(labels: np.ndarray) -> np.ndarray:
    """Inverse fourth-root frequency weights (mean weight per pixel 1, capped at 10): rare classes (target,
    stairs) count more without the noisy gradients of full inverse-frequency weights (on the tiny plan, 40
    steps reached mIoU 0.097 with inverse square-root weights and 0.116 with none)."""
    freq = np.bincount(labels.ravel(), minlength=NUM_SEMANTIC_CLASSES).astype(np.float64)
    freq = np.maximum(freq / freq.sum(), 1e-5)
    w = freq**-0.25
    w = w / (w * freq).sum()
    return np.minimum(w, 10.0).astype(np.float32)


def fit(
    frames: np.ndarray,
    labels: np.ndarray,
    input_kind: str = "thermal",
    width: int = 16,
    minutes: float | None = 10.0,
    max_steps: int | None = None,
    seed: int = 0,
    lr: float = 3e-3,
    val: tuple[np.ndarray, np.ndarray] | None = None,
    progress: bool = False,
    batch: int = 64,
    init: Any = None,
) -> tuple[Any, dict[str, Any]]:
    """Train a SmallUNet on (frames, labels) until `minutes` of wall time or `max_steps` steps, fresh or from the
    network `init` (a loaded `Segmenter`'s, same width and input: a second budget of training); with `val`, the
    epoch with the best validation mIoU is kept. Returns (net in eval mode, facts)."""
    import torch
    from torch.nn import functional as F

    from firenav.perceive.net import SmallUNet, fuse_for_inference, predict_labels
    from firenav.perceive.segmenter import INPUTS, frames_to_tensor

    if input_kind not in INPUTS:
        raise ValueError(f"input must be one of {', '.join(INPUTS)}, got {input_kind!r}")
    if minutes is None and max_steps is None:
        raise ValueError("fit: give minutes or max_steps")
    torch.manual_seed(seed)
    weight = torch.from_numpy(class_weights(labels))
    net = SmallUNet(INPUTS[input_kind], NUM_SEMANTIC_CLASSES, width).to(memory_format=torch.channels_last)
    if init is not None:
        net.load_state_dict(init.state_dict())
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    budget = float("inf") if minutes is None else float(minutes) * 60.0
    total = float("inf") if max_steps is None else int(max_steps)
    rng = np.random.default_rng(seed)
    bs = min(int(batch), len(frames))
    step, epoch = 0, 0
    best: tuple[float, dict[str, Any] | None, int] = (-1.0, None, 0)
    history: list[dict[str, Any]] = []
    t0 = time.time()

    def done() -> bool:
        return time.time() - t0 >= budget or step >= total

    def validate() -> float:
        assert val is not None
        fast = fuse_for_inference(net).to(memory_format=torch.channels_last)
        cm = np.zeros((NUM_SEMANTIC_CLASSES, NUM_SEMANTIC_CLASSES), np.int64)
        with torch.inference_mode():
            for i in range(0, len(val[0]), 256):
                x = frames_to_tensor(val[0][i : i + 256], input_kind).contiguous(memory_format=torch.channels_last)
                cm += confusion(val[1][i : i + 256], predict_labels(fast, x).numpy())
        return mean_iou(cm)

    loss = torch.zeros(())
    net.train()
    while not done():
        perm = rng.permutation(len(frames))
        for i in range(0, len(perm) - bs + 1, bs):
            frac = min(1.0, max((time.time() - t0) / budget, step / total))
            for g in opt.param_groups:
                g["lr"] = lr * 0.5 * (1.0 + np.cos(np.pi * frac))
            j = np.sort(perm[i : i + bs])
            x = frames_to_tensor(frames[j], input_kind)
            y = torch.from_numpy(labels[j].astype(np.int64))
            flip = torch.from_numpy(rng.random(len(j)) < 0.5)
            x[flip] = x[flip].flip(-1)  # a mirrored frame is a frame of the mirrored building
            y[flip] = y[flip].flip(-1)
            loss = F.cross_entropy(net(x.contiguous(memory_format=torch.channels_last)), y, weight=weight)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            step += 1
            if done():
                break
        epoch += 1
        rec: dict[str, Any] = {"epoch": epoch, "step": step, "seconds": round(time.time() - t0, 1),
                               "loss": round(float(loss.detach()), 4)}  # fmt: skip
        if val is not None:
            net.eval()
            rec["val_miou"] = round(validate(), 4)
            net.train()
            if rec["val_miou"] > best[0]:
                best = (rec["val_miou"], {k: v.detach().clone() for k, v in net.state_dict().items()}, epoch)
        history.append(rec)
        if progress:
            print(f"epoch {epoch}: {rec}", flush=True)
    if best[1] is not None:
        net.load_state_dict(best[1])
    net.eval()
    return net, {"steps": step, "epochs": epoch, "best_epoch": best[2], "val_miou": round(best[0], 4),
                 "seconds": round(time.time() - t0, 1), "class_weights": [round(float(v), 4) for v in weight],
                 "history": history}  # fmt: skip


def train_segmenter(
    out: str | os.PathLike[str],
    input_kind: str = "thermal",
    buildings: int = 48,
    width: int = 16,
    minutes: float = 12.0,
    seed: int = 0,
    threads: int = 2,
    val_fraction: float = 0.1,
    cache: str | os.PathLike[str] | None = None,
    progress: bool = True,
    lr: float = 3e-3,
    thermal_gain: str = "auto",
    init: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Generate (or read from `cache`) the training frames (thermal frames from the camera `thermal_gain`), train,
    and save a segmenter at stem `out`; returns its metadata."""
    import torch

    from firenav.perceive.segmenter import INPUTS, save_segmenter

    if input_kind not in INPUTS:
        raise ValueError(f"input must be one of {', '.join(INPUTS)}, got {input_kind!r}")
    if buildings < 2:
        raise ValueError(f"need at least 2 training buildings (one held out), got {buildings}")
    start = None
    if init is not None:
        from firenav.perceive.segmenter import load_segmenter

        start = load_segmenter(init)
        if start.input != input_kind or start.thermal_gain != thermal_gain or start.net.config().get("width") != width:
            raise ValueError(
                f"--init {init}: it reads {start.input!r} frames of thermal_gain {start.thermal_gain!r} at width "
                f"{start.net.config().get('width')}; this run trains {input_kind!r}, {thermal_gain!r}, width {width}"
            )
    torch.set_num_threads(int(threads))
    t_start = time.time()
    if cache is not None and Path(cache).is_file():
        fs, owner = load_frames(cache, thermal_gain)
        if input_kind == "rgb" and fs.rgb is None:
            raise ValueError(f"{cache}: the frame cache holds no rgb frames")
    else:
        fs, owner_l = make_training_frames(buildings, seed, rgb=(input_kind == "rgb" or cache is not None),
                                           progress=progress, thermal_gain=thermal_gain)  # fmt: skip
        owner = np.asarray(owner_l, np.int32)
        if cache is not None:
            save_frames(cache, fs, owner, thermal_gain)
    n_b = int(owner.max()) + 1
    n_val = max(1, int(round(val_fraction * n_b)))
    val = owner >= n_b - n_val
    tr_idx, va_idx = np.flatnonzero(~val), np.flatnonzero(val)
    frames = fs.thermal if input_kind == "thermal" else fs.rgb
    assert frames is not None
    t_data = time.time() - t_start
    if progress:
        print(f"data: {len(fs)} frames of {n_b} buildings ({len(tr_idx)} train, {len(va_idx)} val), {t_data:.0f} s",
              flush=True)  # fmt: skip
    net, facts = fit(frames[tr_idx], fs.semantic[tr_idx], input_kind, width, minutes, seed=seed, lr=lr,
                     val=(frames[va_idx], fs.semantic[va_idx]), progress=progress,
                     init=None if start is None else start.net)  # fmt: skip
    if start is not None:
        # the budgets add up: the facts of the run this one continued are kept beside its own
        facts["continued_from"] = {k: v for k, v in start.meta.get("training", {}).items() if k != "class_weights"}
        facts["total_steps"] = int(facts["steps"]) + int(start.meta.get("training", {}).get("total_steps",
                                   start.meta.get("training", {}).get("steps", 0)))  # fmt: skip
    meta = {
        "input": input_kind,
        "thermal_gain": thermal_gain,
        "classes": list(SEMANTIC_NAMES),
        "trained_on": sorted(set(fs.buildings)),
        "training": {
            "buildings": n_b,
            "validation_buildings": n_val,
            "frames": int(len(fs)),
            "train_frames": int(len(tr_idx)),
            "coverages": list(TRAIN_COVERAGES),
            "route_agents": list(ROUTE_AGENTS),
            "seed": int(seed),
            "threads": int(threads),
            "data_seconds": round(t_data, 1),
            **facts,
        },
    }
    save_segmenter(out, net, meta)
    return meta
