"""Export the model of a training run's latest snapshot (`RUN/state`) as a checkpoint, without training or
evaluating any further: for shipping a long run stopped between evaluations (`dqn-paper`).

    python benchmarks/export_run.py runs/paper --out firenav/agents/models/dqn_paper.safetensors --half \\
        --backbone-ref firenav/agents/models/backbone.safetensors --note "how it was trained"

--backbone-ref F leaves the frozen backbone out and records the base name of F, a file equal to the run's backbone
(looked up beside the checkpoint, then among the shipped models), with its SHA-256; loading checks the hash.
--half stores the float32 tensors as float16 (`firenav.agents.dqn.checkpoint.save_half`); the checkpoint's
metadata (frames, updates, tier, sensors, config, command) is the snapshot's. Prints the metadata's counters.

--checkpoint NAME ships one of the run's saved checkpoints (RUN/checkpoints/NAME.safetensors: best, pretrained,
last) as it is instead of the snapshot's weights, e.g. the best by the trainer's certified evaluation
(`dqn-paper-plus`); a model of a preset with declared deviations gets them (`deviations`) if it lacks them.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="a training run folder with a state/ snapshot")
    ap.add_argument("--out", required=True, help="checkpoint to write (.safetensors, plus its .json)")
    ap.add_argument("--half", action="store_true", help="store float32 tensors as float16")
    ap.add_argument("--note", default="", help="how the run was made (kept in the metadata as ship_note)")
    ap.add_argument(
        "--backbone-ref",
        default="",
        help="a backbone file (beside --out or shipped) equal to the run's frozen backbone: store a reference "
        "with its SHA-256 instead of a copy",
    )
    ap.add_argument(
        "--checkpoint",
        default="",
        help="ship RUN/checkpoints/NAME.safetensors (best, pretrained, last) instead of the latest snapshot",
    )
    args = ap.parse_args(argv)

    from firenav.agents.dqn.checkpoint import (
        load_checkpoint,
        read_metadata,
        save_checkpoint,
        save_half,
        strip_backbone,
    )
    from firenav.agents.dqn.config import PRESET_DEVIATIONS
    from firenav.training.dqn import Trainer, load_run_config

    cfg = load_run_config(args.run)
    with tempfile.TemporaryDirectory() as tmp:
        full = os.path.join(tmp, "model.safetensors")
        if args.checkpoint:
            src = os.path.join(args.run, "checkpoints", f"{args.checkpoint}.safetensors")
            if not os.path.exists(src):
                ap.error(f"--checkpoint {args.checkpoint!r}: {src} does not exist")
            tensors, meta = load_checkpoint(src)
            if cfg.name in PRESET_DEVIATIONS and "deviations" not in meta:
                meta["deviations"] = list(PRESET_DEVIATIONS[cfg.name])
            meta["shipped_checkpoint"] = args.checkpoint
            save_checkpoint(full, tensors, meta)
        else:
            trainer = Trainer(cfg, args.run, resume=True, progress=False)
            last = os.path.join(args.run, "checkpoints", "last.safetensors")
            last_meta = read_metadata(last) if os.path.exists(last) else {}
            # the command that trained the run, not this export; the evaluation when the last checkpoint is this
            # snapshot's
            trainer.command = last_meta.get("command", trainer.command)
            last_eval = last_meta.get("eval") if last_meta.get("frames") == trainer.frames else None
            trainer.save_model(full, last_eval)
        dst = os.path.join(tmp, "kept.safetensors") if args.backbone_ref else args.out
        if args.half:
            meta = save_half(full, dst, note=args.note)
        else:
            tensors, meta = load_checkpoint(full)
            if args.note:
                meta["ship_note"] = args.note
            save_checkpoint(dst, tensors, meta)
        if args.backbone_ref:
            meta = strip_backbone(dst, args.out, args.backbone_ref)
    keys = ("frames", "updates", "pretrain_updates", "rl_frames", "rl_updates", "wall_s", "tier", "sensors")
    print(json.dumps({k: meta.get(k) for k in keys} | {"out": args.out, "bytes": os.path.getsize(args.out)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
