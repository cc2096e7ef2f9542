"""Issue 29 figures: the segmenter's IoU on the three hand-drawn plans, thermal against rgb at coverage 0.5, and
the map's wall IoU / door recall with exact pose and 2 % drift. Prints one JSON object (and writes it to --out).

    nice -n 10 python benchmarks/perceive_eval.py --rgb runs/perceive/rgb_v2 --out runs/perceive/eval.json

The same figures, one at a time, from the command line:
    firenav perceive evaluate --scenario tests/plans/office.plan --episodes 12 --seed 0 --out office.json
    firenav perceive map-evaluate --scenario tests/plans/office.plan --pose-drift 0.02 --out office_map.json
"""

from __future__ import annotations

import argparse
import json
import os
import time

PLANS = ("tests/plans/office.plan", "tests/plans/apartments.plan", "tests/plans/warehouse.plan")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", default=None, help="thermal segmenter stem (default: the shipped one)")
    ap.add_argument("--rgb", default=None, help="rgb segmenter stem for the coverage-0.5 comparison")
    ap.add_argument("--episodes", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    import torch

    from firenav.perceive.evaluate import evaluate_map, evaluate_segmenter

    torch.set_num_threads(a.threads)
    res: dict = {"load_before": os.getloadavg()}
    for plan in PLANS:
        t = time.time()
        r: dict = {"thermal": evaluate_segmenter(plan, a.episodes, a.seed, a.model)}
        r["thermal"].pop("truth_pixel_share", None)
        at = {"thermal": evaluate_segmenter(plan, a.episodes, a.seed, a.model, coverages=(0.5,))}
        if a.rgb:
            at["rgb"] = evaluate_segmenter(plan, a.episodes, a.seed, a.rgb, coverages=(0.5,))
        r["coverage_0.5"] = {k: {"miou": v["miou"], "frames": v["frames"], "iou": v["iou"]} for k, v in at.items()}
        if a.rgb:
            r["coverage_0.5"]["thermal_minus_rgb_miou"] = round(at["thermal"]["miou"] - at["rgb"]["miou"], 4)
        r["map"] = {f"drift_{d}": evaluate_map(plan, d, 2, a.seed, "detections", a.model) for d in (0.0, 0.02)}
        r["map"].update({f"drift_{d}_true_labels": evaluate_map(plan, d, 2, a.seed, "semantic") for d in (0.0, 0.02)})
        r["seconds"] = round(time.time() - t, 1)
        res[plan] = r
        print(json.dumps({plan: {"miou": r["thermal"]["miou"], "iou": r["thermal"]["iou"]}}), flush=True)
    res["load_after"] = os.getloadavg()
    text = json.dumps(res, indent=1)
    if a.out:
        from firenav.io import atomic_write_text

        atomic_write_text(a.out, text)
    print(text)


if __name__ == "__main__":
    main()
