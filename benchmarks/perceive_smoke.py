"""Thermal against rgb where smoke is dense: the same frames, split by how much of the rgb frame the smoke veils.

Along the routes agents walk (the certified episodes' oracle, D* Lite and A* walks) most frames are in clear air
even at coverage 0.5, so an rgb network sees most of them. This script scores both segmenters on the same frames
of each plan, all of them and those where at least `--veiled` of the rgb pixels are the smoke veil's colour
(`raycast.SMOKE_RGB`, within 12 grey levels per channel), and prints one JSON object (also written to --out).

    nice -n 15 python benchmarks/perceive_smoke.py --thermal runs/perceive/thermal_auto2 --rgb runs/perceive/rgb_auto2
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

PLANS = ("tests/plans/office.plan", "tests/plans/apartments.plan", "tests/plans/warehouse.plan")


def veiled_share(rgb: np.ndarray) -> np.ndarray:
    """float [N]: share of each rgb frame's pixels at the smoke veil's colour."""
    from firenav.sensors.raycast import SMOKE_RGB

    veil = np.rint(255.0 * SMOKE_RGB).astype(np.int16)
    near = np.abs(rgb.astype(np.int16) - veil).max(-1) <= 12
    return near.reshape(len(rgb), -1).mean(1)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--thermal", default=None, help="thermal segmenter stem (default: the shipped one)")
    ap.add_argument("--rgb", required=True, help="rgb segmenter stem")
    ap.add_argument("--coverage", default="0.5")
    ap.add_argument("--episodes", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--veiled", type=float, default=0.5)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    import torch

    from firenav.bench.protocol import load_building
    from firenav.perceive.frames import certified_specs, episode_frames
    from firenav.perceive.segmenter import load_segmenter
    from firenav.perceive.train import confusion, mean_iou

    torch.set_num_threads(1)
    th, rg = load_segmenter(a.thermal), load_segmenter(a.rgb)
    covs = tuple(float(x) for x in a.coverage.split(","))
    res: dict = {"load_before": os.getloadavg(), "coverages": covs, "veiled_threshold": a.veiled}
    for plan in PLANS:
        for seg in (th, rg):
            seg.check_not_trained_on(load_building(plan), what=f"scenario {plan!r}:")
        b, specs = certified_specs(plan, a.episodes, a.seed, covs)
        fs = episode_frames(b, specs, rgb=True, env_kwargs={"thermal_gain": th.thermal_gain})
        assert fs.rgb is not None
        share = veiled_share(fs.rgb)
        dense = share >= a.veiled
        pt, pr = th.predict(fs.thermal), rg.predict(fs.rgb)
        row: dict = {
            "frames": len(fs),
            "dense_frames": int(dense.sum()),
            "mean_veiled_share": round(float(share.mean()), 3),
        }
        for name, m in (("all", np.ones(len(fs), bool)), ("dense", dense)):
            if not m.any():
                continue
            t = mean_iou(confusion(fs.semantic[m], pt[m]))
            r = mean_iou(confusion(fs.semantic[m], pr[m]))
            row[name] = {"thermal_miou": round(t, 4), "rgb_miou": round(r, 4), "thermal_minus_rgb": round(t - r, 4)}
        res[plan] = row
        print(json.dumps({plan: row}), flush=True)
    res["load_after"] = os.getloadavg()
    text = json.dumps(res, indent=1)
    if a.out:
        from firenav.io import atomic_write_text

        atomic_write_text(a.out, text)
    print(text)


if __name__ == "__main__":
    main()
