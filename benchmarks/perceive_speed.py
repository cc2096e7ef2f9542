"""Segmenter speed on one core: ms per 64 x 64 frame at batch 1 and batch 64 (best of 3 passes, `repeat` times),
with the load average before and after (the machine is shared). Prints one JSON object.

    nice -n 15 python benchmarks/perceive_speed.py [--model STEM] [--frames runs/perceive/frames_auto96.npz]

Without --frames, the frames are those of the tiny plan's certified episodes (the segmenter's own camera).
"""

from __future__ import annotations

import argparse
import json
import os


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=None, help="segmenter stem (default: the shipped one)")
    ap.add_argument("--frames", default=None, help="a frame cache (.npz, `firenav perceive train --cache`)")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    import numpy as np

    from firenav.perceive.evaluate import time_segmenter
    from firenav.perceive.segmenter import load_segmenter

    seg = load_segmenter(a.model)
    if a.frames:
        from firenav.perceive.train import load_frames

        fs, _ = load_frames(a.frames, seg.thermal_gain)
        frames = (fs.thermal if seg.input == "thermal" else fs.rgb)[-1500:]
    else:
        from firenav.perceive.frames import certified_specs, episode_frames

        b, specs = certified_specs("tiny", 4, 0)
        fs = episode_frames(b, specs, rgb=seg.input == "rgb", env_kwargs={"thermal_gain": seg.thermal_gain})
        frames = fs.thermal if seg.input == "thermal" else fs.rgb
    res = {"load_before": os.getloadavg(), "frames": int(len(frames))}
    runs = [time_segmenter(seg, np.asarray(frames), repeats=3) for _ in range(a.repeat)]
    res["ms_per_frame_batch1"] = [round(r["batch1"], 3) for r in runs]
    res["ms_per_frame_batch64"] = [round(r["batch64"], 3) for r in runs]
    res["load_after"] = os.getloadavg()
    print(json.dumps(res))


if __name__ == "__main__":
    main()
