"""`firenav assist record`: write the observation stream of one simulated episode, helmet frames included, for
`firenav assist --plan none` (issue 29) to guide live.

The episode is one of `firenav assist evaluate`'s certified episodes, walked by one of its person models. The
person acts on the cues of a `MapAssistant` (no floor plan) that reads each line exactly as the live stream will:
the observation and its frames are encoded, written, parsed back and decoded (`firenav.assist.mapped.
decode_frames`) before the in-loop assistant sees them. The guidance the live command gives the recorded file
is therefore the guidance the person got while it was recorded, line for line (`tests/test_assist_live_map.py`);
`--guidance FILE` writes that guidance to compare.

Frames (`firenav.assist.schema.HelmetFrames`): depth as uint16 millimetres (0 = no return: the camera's 'nothing
hit', and hits past 65.5 m, which the map ignores anyway: it uses pixels within 8 m) or float32 metres (exact),
and either the thermal camera's grey levels (the segmenter's own 'auto' camera; the live assistant runs the
segmenter on them) or the `detections` sensor's labels.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from firenav.assist.assistant import HEADINGS
from firenav.assist.evaluate import EvalConfig, _camera, certified_specs, load_plan, map_env, run_episode
from firenav.assist.mapped import decode_frames
from firenav.assist.schema import FrameData, Observation

LABELS = ("thermal", "detections")
DEPTHS = ("uint16", "float32")
#: largest depth a uint16 millimetre frame holds
_MAX_MM = 65535


def encode_depth(depth: np.ndarray, max_depth: float, dtype: str, compression: str) -> FrameData:
    """A depth frame (float32 metres, `max_depth` where nothing was hit) as a helmet client sends it."""
    if dtype == "float32":
        return FrameData.encode(np.asarray(depth, np.float32), compression)
    mm = np.rint(np.asarray(depth, np.float64) * 1000.0)
    mm[(depth >= max_depth * 0.999) | (mm > _MAX_MM)] = 0  # no return
    return FrameData.encode(mm.astype(np.uint16), compression)


def record_episode(
    plan: str,
    write: Callable[[str], None],
    coverage: float = 0.1,
    episode: int = 0,
    cfg: EvalConfig | None = None,
    knowledge: str = "observed",
    labels: str = "thermal",
    depth: str = "uint16",
    compression: str = "zlib",
    on_guidance: Callable[[Any], None] | None = None,
) -> dict[str, Any]:
    """Record certified slot `episode` of `plan` at `coverage` (person, policy, assistant options from `cfg`);
    `write` gets each observation line (JSON, no newline). Returns the episode's record plus what the live
    command needs: grid, cell_m, entry, target, lines, and `label_mismatch_frames` (frames whose labels from
    the recorded thermal frame differ from the env's `detections`: 0 when the thermal camera is the sensor's)."""
    if labels not in LABELS or depth not in DEPTHS or compression not in ("none", "zlib"):
        raise ValueError(
            f"labels must be one of {LABELS}, depth one of {DEPTHS}, compression none or zlib; got {labels!r}, "
            f"{depth!r}, {compression!r}"
        )
    if knowledge not in ("observed", "full"):
        raise ValueError(f"knowledge must be observed or full (the assisted conditions), got {knowledge!r}")
    cfg = replace(cfg or EvalConfig(person="unfamiliar"), plan="none", plans=(plan,), coverages=(float(coverage),))
    building = load_plan(plan)
    specs = certified_specs(plan, building, cfg.coverages, int(episode) + 1, cfg.seed, cfg.max_steps)
    pick = [spec for slot, spec, _ in specs if slot == int(episode)]
    if not pick:
        raise ValueError(
            f"slot {episode} of {plan!r} at coverage {coverage} is not certified (certified slots: "
            f"{[slot for slot, _, _ in specs]})"
        )
    spec = pick[0]
    env = map_env(building, cfg.max_steps, thermal=labels == "thermal")
    camera = _camera(env)
    state = {"lines": 0, "mismatch": 0}

    def tap(o: dict[str, Any], obs: dict[str, Any], heading: int) -> dict[str, Any]:
        lab = obs["thermal"] if labels == "thermal" else obs["detections"]
        frames = {
            "depth": encode_depth(obs["depth"], camera.max_depth, depth, compression).model_dump(exclude_none=True),
            labels: FrameData.encode(np.asarray(lab, np.uint8), compression).model_dump(exclude_none=True),
            "heading": HEADINGS[heading],
        }
        text = json.dumps(dict(o, frames=frames))
        write(text)
        state["lines"] += 1
        # what the live stream does with the line
        d, lab2, _ = decode_frames(Observation.model_validate_json(text).frames, camera)
        state["mismatch"] += int(not np.array_equal(lab2, obs["detections"]))
        return {"depth": d, "detections": lab2}

    def heard(g: Any, _t: int) -> None:
        if on_guidance is not None:
            on_guidance(g)

    rec = run_episode(building, env, spec, f"assisted-{knowledge}", cfg, on_guidance=heard, frames_tap=tap)
    rec.update(
        {
            "grid": list(building.shape),
            "cell_m": float(building.cell_m),
            "entry": [int(x) for x in spec.start],
            "lines": state["lines"],
            "label_mismatch_frames": state["mismatch"],
            "policy": cfg.policy,
            "knowledge": knowledge,
        }
    )
    return {k: v for k, v in rec.items() if not k.startswith("_")}
