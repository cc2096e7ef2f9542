"""Put a `firenav ablate` table into a shipped model's card (its metadata: the .safetensors header and .json).

    python benchmarks/stamp_ablation.py --model dqn-camera --ablation runs/ablate/dqn-camera \
        [--ship-note "..."]

Reads DIR/ablation.json and the command from DIR/episodes.json, and writes `ablation: {command, reference,
protocol, conditions}` (and `ship_note` when given) into the model's metadata, tensors unchanged
(`firenav.agents.dqn.checkpoint.update_metadata`). Prints the new `ablation` entry as JSON.
"""

from __future__ import annotations

import argparse
import json
import os


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", required=True, help="shipped agent name (dqn-camera, dqn-full, rl-residual, ...)")
    ap.add_argument("--ablation", required=True, help="folder written by firenav ablate")
    ap.add_argument("--ship-note", default=None, help="also set the model's ship_note")
    args = ap.parse_args(argv)

    from firenav.agents import ppo
    from firenav.agents.dqn.checkpoint import update_metadata
    from firenav.agents.dqn.policy import ALIASES, SHIPPED, resolve_checkpoint

    name = ALIASES.get(args.model, args.model)
    if name in ppo.SHIPPED:  # the PPO agents (rl-residual, rl-camera) share the checkpoint format
        resolve_checkpoint = ppo.resolve_checkpoint
    elif name not in SHIPPED:
        ap.error(f"--model {args.model!r} is not a shipped model ({', '.join([*SHIPPED, *ppo.SHIPPED])})")
    with open(os.path.join(args.ablation, "ablation.json"), encoding="utf-8") as f:
        abl = json.load(f)
    with open(os.path.join(args.ablation, "episodes.json"), encoding="utf-8") as f:
        det = json.load(f)
    if abl["agent"] != args.model:
        ap.error(f"{args.ablation} ablates {abl['agent']!r}, not {args.model!r}")
    steps = {}
    for r in det["episodes"]:
        steps.setdefault(r["condition"], [0, 0])
        steps[r["condition"]][0] += r["agreeing_steps"] or 0
        steps[r["condition"]][1] += r["steps"]
    conds = [dict(c, agreeing_steps=steps[i][0], steps=steps[i][1]) for i, c in enumerate(abl["conditions"])]
    entry = {
        "command": det["command"],
        "reference": abl["reference"],
        "protocol": {k: det["protocol"][k] for k in ("scenario", "coverages", "episodes", "seed", "max_steps")},
        "conditions": conds,
    }
    updates = {"ablation": entry}
    if args.ship_note is not None:
        updates["ship_note"] = args.ship_note
    update_metadata(resolve_checkpoint(name), updates)
    print(json.dumps(entry, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
