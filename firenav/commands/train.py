"""`firenav train` (DQN training, resume) and `firenav backbone train` (the paper net's frozen backbone)."""

from __future__ import annotations

import json
import time
from typing import Any, Optional

import typer


def _parse_coverage(text: str) -> tuple[float, float]:
    parts = text.split(":")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise typer.BadParameter(f"--coverage must be LO:HI or a number, got {text!r}") from None
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2 or not 0.0 <= vals[0] <= vals[1] <= 1.0:
        raise typer.BadParameter(f"--coverage must be LO:HI with 0 <= LO <= HI <= 1, got {text!r}")
    return vals[0], vals[1]


def _common_overrides(
    scenario: str | None, coverage: str | None, seed: int | None, num_envs: int | None
) -> dict[str, Any]:
    """The config fields both trainers (DQN and PPO presets) take from their own command-line options."""
    over: dict[str, Any] = {}
    if scenario is not None:
        over["scenario"] = scenario
    if coverage is not None:
        over["coverage"] = _parse_coverage(coverage)
    if seed is not None:
        over["seed"] = int(seed)
    if num_envs is not None:
        over["num_envs"] = int(num_envs)
    return over


def train_cmd(
    config: str = typer.Option(
        "fast",
        "--config",
        help="Preset: DQN 'fast' (default), 'camera', 'paper'; PPO 'rl-residual', 'rl-camera' (and each's "
        "':generated' variant).",
    ),
    scenario: Optional[str] = typer.Option(
        None, "--scenario", help="paper | generated | tiny | PLAN_PATH (default paper)."
    ),
    coverage: Optional[str] = typer.Option(None, "--coverage", help="Training fire coverage LO:HI (default 0.1:0.8)."),
    frames: Optional[int] = typer.Option(None, "--frames", help="Total env frames (default: the preset's)."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Seed of init, exploration, replay and envs."),
    device: Optional[str] = typer.Option(None, "--device", help="cpu | cuda | auto."),
    num_envs: Optional[int] = typer.Option(None, "--num-envs", help="Training envs stepped together."),
    set_: list[str] = typer.Option([], "--set", help="Override any DQNConfig field: NAME=JSON_VALUE (repeatable)."),
    demos: Optional[str] = typer.Option(
        None,
        "--demos",
        help="DATASET[,DATASET]: fill the demonstration memory "
        "from recorded Minari datasets (firenav play / firenav demos record).",
    ),
    out: Optional[str] = typer.Option(None, "--out", help="Run directory (new)."),
    resume: Optional[str] = typer.Option(None, "--resume", help="Continue the run in this directory."),
    init: Optional[str] = typer.Option(
        None,
        "--init",
        help="Fine-tune: start a new run from this checkpoint (a shipped agent name such as dqn-camera, a "
        ".safetensors file or a run directory); it must have the preset's network and sensors.",
    ),
    no_progress: bool = typer.Option(False, "--no-progress", help="No progress bar."),
) -> None:
    """Train a navigation agent: DQN presets (fast, camera, paper) or PPO presets (rl-residual, rl-camera,
    rl-tiny); continue a run with --resume DIR; fine-tune a checkpoint with --init (DQN or PPO: its network and
    sensors must be the preset's)."""
    from firenav.training.config import PRESETS as PPO_PRESETS
    from firenav.training.ppo import is_ppo_run

    if (resume is None and config in PPO_PRESETS) or (resume is not None and is_ppo_run(resume)):
        over = _common_overrides(scenario, coverage, seed, num_envs)
        if init is not None:
            if resume is not None:
                raise typer.BadParameter("--init starts a new run (--out DIR); a resumed run goes on from its snapshot")
            over["init"] = init  # PPOConfig.init: the whole network (policy and value) starts from it
        if device not in (None, "cpu", "auto") or demos:
            raise typer.BadParameter("PPO presets run on the CPU and take no --demos (their teacher is a sensor)")
        _train_ppo(config, over, set_, frames, out, resume, no_progress)
        return
    from firenav.agents.dqn.checkpoint import CheckpointError
    from firenav.agents.dqn.config import preset
    from firenav.training.dqn import Trainer, load_run_config

    try:
        if resume is not None:
            if out is not None:
                raise typer.BadParameter("give either --resume DIR or --out DIR, not both")
            if init is not None:
                raise typer.BadParameter("--init starts a new run (--out DIR); a resumed run goes on from its snapshot")
            cfg = load_run_config(resume)
            if frames is not None:
                cfg = cfg.replace(total_frames=int(frames))
            bookkeeping = {}
            for item in set_:  # only what does not change what is learned: when to evaluate, save and log
                k, _, v = item.partition("=")
                if k not in RESUME_SETTABLE:
                    raise typer.BadParameter(
                        f"--set {k!r} cannot change on --resume (allowed: {', '.join(sorted(RESUME_SETTABLE))})"
                    )
                bookkeeping[k] = json.loads(v)
            if bookkeeping:
                cfg = cfg.replace(**bookkeeping)
            if device is not None:
                cfg = cfg.replace(device=device)
            trainer = Trainer(cfg, resume, resume=True, progress=not no_progress)
            out_dir = resume
        else:
            if out is None:
                raise typer.BadParameter("--out DIR is required for a new run (or --resume DIR)")
            over: dict = {}
            for item in set_:
                if "=" not in item:
                    raise typer.BadParameter(f"--set expects NAME=VALUE, got {item!r}")
                k, v = item.split("=", 1)
                try:
                    over[k] = json.loads(v)
                except json.JSONDecodeError:
                    over[k] = v
            over.update(_common_overrides(scenario, coverage, seed, num_envs))
            if frames is not None:
                over["total_frames"] = int(frames)
            if device is not None:
                over["device"] = device
            if demos:
                over["demo_datasets"] = tuple(d for d in demos.split(",") if d)
            cfg = preset(config, **over)
            pool = None
            if cfg.train_episodes == "certified":
                from firenav.bench.certify import training_pool_for

                t0 = time.perf_counter()
                pool = training_pool_for(cfg)
                typer.echo(f"{len(pool)} certified training episodes ({time.perf_counter() - t0:.0f} s)", err=True)
            from firenav.bench.certify import certified_eval_for

            t0 = time.perf_counter()
            eval_specs = certified_eval_for(cfg)  # the periodic evaluation plays oracle-certified episodes
            if eval_specs:
                typer.echo(
                    f"{len(eval_specs)} certified evaluation episodes ({time.perf_counter() - t0:.0f} s)", err=True
                )
            trainer = Trainer(
                cfg,
                out,
                resume=False,
                progress=not no_progress,
                episode_pool=pool,
                init=init,
                eval_specs=eval_specs,
            )
            out_dir = out
    except (ValueError, TypeError, FileExistsError, CheckpointError) as exc:  # DatasetError is a ValueError
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    row = trainer.run()
    typer.echo(json.dumps({"run_dir": out_dir, **row}))


def _train_ppo(
    config: str, over: dict, set_: list[str], frames: int | None, out: str | None, resume: str | None, quiet: bool
) -> None:
    """`firenav train --config rl-residual | rl-camera | rl-tiny` (firenav.training.ppo)."""
    from firenav.agents.dqn.checkpoint import CheckpointError
    from firenav.training.config import preset
    from firenav.training.ppo import PPOTrainer, load_run_config

    try:
        for item in set_:
            if "=" not in item:
                raise typer.BadParameter(f"--set expects NAME=VALUE, got {item!r}")
            k, v = item.split("=", 1)
            try:
                over[k] = json.loads(v)
            except json.JSONDecodeError:
                over[k] = v
        if frames is not None:
            over["total_frames"] = int(frames)
        if resume is not None:
            if out is not None:
                raise typer.BadParameter("give either --resume DIR or --out DIR, not both")
            bad = sorted(set(over) - {"total_frames", "time_limit_s"} - RESUME_SETTABLE)
            if bad:
                raise typer.BadParameter(f"--set {bad[0]!r} cannot change on --resume")
            cfg = load_run_config(resume).replace(**over)
            trainer = PPOTrainer(cfg, resume, resume=True, quiet=quiet)
            out_dir = resume
        else:
            if out is None:
                raise typer.BadParameter("--out DIR is required for a new run (or --resume DIR)")
            cfg = preset(config, **over)
            pool = None
            if cfg.train_episodes == "certified":
                from firenav.bench.certify import training_pool, training_pool_for

                t0 = time.perf_counter()
                if cfg.scenario == "generated":  # a pool across generated buildings ((building, episode) pairs)
                    pool = training_pool_for(cfg)
                    n_bld = len({id(b) for b, _ in pool})
                    typer.echo(f"certified pool across {n_bld} generated buildings", err=True)
                else:
                    pool = training_pool(
                        cfg.scenario,
                        cfg.coverage,
                        cfg.train_pool_per_level,
                        seed=cfg.seed,
                        max_steps=cfg.max_steps,
                        workers=1,
                    )
                typer.echo(f"{len(pool)} certified training episodes ({time.perf_counter() - t0:.0f} s)", err=True)
            focus = None
            if pool and float(cfg.train_pool_focus) > 0:
                from firenav.training.focus import focus_list
                from firenav.training.ppo import env_kwargs

                t0 = time.perf_counter()
                focus = focus_list(pool, env_kwargs(cfg, False))
                typer.echo(
                    f"focus list: {len(focus)} pool episodes the route rule loses ({time.perf_counter() - t0:.0f} s)",
                    err=True,
                )
            trainer = PPOTrainer(cfg, out, episode_pool=pool, quiet=quiet, focus_pool=focus)
            out_dir = out
    except (ValueError, TypeError, FileExistsError, CheckpointError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    row = trainer.run()
    typer.echo(json.dumps({"run_dir": out_dir, **row}))


RESUME_SETTABLE = frozenset({"eval_every", "save_every", "log_every", "threads"})
"""DQNConfig fields `--set` may change on `--resume`: when to evaluate, snapshot and log, and CPU threads."""

backbone_app = typer.Typer(
    rich_markup_mode=None,  # plain help: no Rich markup eating [...] in help text, no '--help <bool>'
    no_args_is_help=True,
    add_completion=False,
    help="The paper network's thermal backbone.",
)


@backbone_app.command("train")
def backbone_train_cmd(
    out: str = typer.Option("firenav/agents/models/backbone.safetensors", "--out", help="Weights file to write."),
    frames: int = typer.Option(6000, "--frames", help="Simulated thermal frames to collect (10 % held out)."),
    epochs: int = typer.Option(3, "--epochs", help="Passes over the training frames."),
    resolution: int = typer.Option(224, "--resolution", help="Thermal frame side in pixels."),
    scenario: str = typer.Option("paper", "--scenario", help="paper | generated | tiny | PLAN_PATH."),
    seed: int = typer.Option(0, "--seed", help="Seed of the frame collection and of training."),
    device: str = typer.Option("auto", "--device", help="cpu | cuda | auto."),
) -> None:
    """Train the VGG-like backbone to recognise simulator-labelled classes in thermal frames."""
    from firenav.agents.dqn.backbone import train_backbone

    try:
        res = train_backbone(
            out=out, frames=frames, epochs=epochs, resolution=resolution, scenario=scenario, seed=seed, device=device
        )
    except ValueError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    typer.echo(json.dumps(res, indent=2))


def register(app: typer.Typer) -> None:
    """Add `train` and `backbone` to the firenav command line."""
    app.command("train")(train_cmd)
    app.add_typer(backbone_app, name="backbone")
