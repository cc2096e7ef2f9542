"""`firenav perceive ...`: train and evaluate the thermal segmenter, evaluate the map from the helmet's cameras."""

from __future__ import annotations

import json
from typing import Annotated, Optional

import typer

perceive_app = typer.Typer(no_args_is_help=True, add_completion=False, help="Thermal segmenter and camera mapping.")


def _coverages(text: str | None, default: tuple[float, ...]) -> tuple[float, ...]:
    if text is None:
        return default
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise typer.BadParameter(f"coverage must be comma-separated numbers in [0, 1], got {text!r}") from None
    if not vals or any(not 0.0 <= v <= 1.0 for v in vals):
        raise typer.BadParameter(f"coverage must be comma-separated numbers in [0, 1], got {text!r}")
    return vals


def _write(out: str, result: dict) -> None:
    from firenav.io import atomic_write_json

    atomic_write_json(out, result, indent=1)
    typer.echo(json.dumps({k: v for k, v in result.items() if k not in ("truth_pixel_share",)}, indent=1))


@perceive_app.command("train")
def train_cmd(
    out: Annotated[
        str, typer.Option(help="Stem of the model files (STEM.safetensors + STEM.json).")
    ] = "runs/perceive/thermal_segmenter",
    input: Annotated[
        str, typer.Option("--input", help="Frames to read: 'thermal' or 'rgb' (the baseline).")
    ] = "thermal",
    buildings: Annotated[int, typer.Option(help="Generated training buildings (the last 10 % held out).")] = 48,
    width: Annotated[int, typer.Option(help="Network width (channels of the first stage).")] = 16,
    minutes: Annotated[float, typer.Option(help="Wall-clock training budget (data generation not counted).")] = 12.0,
    seed: Annotated[int, typer.Option(help="Seed of episodes, initialisation and batches.")] = 0,
    threads: Annotated[int, typer.Option(help="Torch threads (the machine is shared).")] = 2,
    cache: Annotated[
        Optional[str], typer.Option(help="Frame cache (.npz): written if missing, reused if present.")
    ] = None,
    thermal_gain: Annotated[
        str, typer.Option(help="Thermal camera of the frames: 'auto' (scene-adaptive, sees cold structure) or 'fixed'.")
    ] = "auto",
    init: Annotated[
        Optional[str], typer.Option(help="Continue training this segmenter stem (same input, gain and width).")
    ] = None,
    lr: Annotated[float, typer.Option(help="Peak learning rate (cosine schedule over the budget).")] = 3e-3,
) -> None:
    """Train a segmenter on frames of generated buildings at every coverage level."""
    from firenav.perceive.train import train_segmenter

    if thermal_gain not in ("auto", "fixed"):
        raise typer.BadParameter(f"--thermal-gain must be 'auto' or 'fixed', got {thermal_gain!r}")
    try:
        meta = train_segmenter(out, input, buildings, width, minutes, seed, threads, cache=cache,
                               thermal_gain=thermal_gain, init=init, lr=lr)  # fmt: skip
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    t = meta["training"]
    typer.echo(f"saved {out}.safetensors / .json: val mIoU {t['val_miou']}, {t['frames']} frames, {t['epochs']} epochs")


@perceive_app.command("evaluate")
def evaluate_cmd(
    scenario: Annotated[str, typer.Option(help="Plan: a built-in name or a plan file.")],
    out: Annotated[str, typer.Option(help="JSON file to write.")],
    episodes: Annotated[int, typer.Option(help="Certified episodes per coverage level.")] = 10,
    seed: Annotated[int, typer.Option(help="Protocol seed of the certified episodes.")] = 0,
    model: Annotated[
        Optional[str], typer.Option(help="Segmenter stem (default: the shipped thermal segmenter).")
    ] = None,
    coverage: Annotated[
        Optional[str], typer.Option(help="Comma-separated coverage levels. [default: 0.1,...,0.8]")
    ] = None,
) -> None:
    """Per-class IoU, mIoU and speed of a segmenter on frames of PLAN's certified episodes."""
    from firenav.perceive.evaluate import evaluate_segmenter
    from firenav.perceive.frames import EVAL_COVERAGES

    try:
        res = evaluate_segmenter(scenario, episodes, seed, model, _coverages(coverage, EVAL_COVERAGES))
    except ValueError as exc:  # bad plan, model file, refused training building
        raise typer.BadParameter(str(exc)) from None
    _write(out, res)


@perceive_app.command("map-evaluate")
def map_evaluate_cmd(
    scenario: Annotated[str, typer.Option(help="Plan: a built-in name or a plan file.")],
    out: Annotated[str, typer.Option(help="JSON file to write.")],
    pose_drift: Annotated[float, typer.Option(help="Position drift per distance walked (0.02 for 2 %).")] = 0.0,
    episodes: Annotated[int, typer.Option(help="Certified episodes per coverage level.")] = 2,
    seed: Annotated[int, typer.Option(help="Protocol seed (also seeds the drift).")] = 0,
    labels: Annotated[
        str, typer.Option(help="'detections' (the segmenter's) or 'semantic' (the truth).")
    ] = "detections",
    model: Annotated[Optional[str], typer.Option(help="Segmenter stem (default: the shipped one).")] = None,
    coverage: Annotated[
        Optional[str], typer.Option(help="Comma-separated coverage levels. [default: 0.1,...,0.8]")
    ] = None,
) -> None:
    """Wall IoU, door recall and cells seen of the map built from the walks of PLAN's certified episodes."""
    from firenav.perceive.evaluate import evaluate_map
    from firenav.perceive.frames import EVAL_COVERAGES

    try:
        res = evaluate_map(scenario, pose_drift, episodes, seed, labels, model, _coverages(coverage, EVAL_COVERAGES))
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    _write(out, res)


def register(app: typer.Typer) -> None:
    app.add_typer(perceive_app, name="perceive", help="Thermal segmenter (seeing through smoke) and camera mapping.")
