"""`firenav play` and `firenav demos record|list|show|merge|split|keylog`."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional

import typer

demos_app = typer.Typer(
    rich_markup_mode=None,  # plain help: no Rich markup eating [...] in help text, no '--help <bool>'
    no_args_is_help=True,
    add_completion=False,
    help="Demonstration datasets (Minari): record agents, list, show, merge, split, key logs.",
)


def _fail(exc: Exception) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(2) from None


def _coverage_list(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise typer.BadParameter(f"--coverage must be a comma-separated list of numbers, got {text!r}") from None
    if not vals or any(not 0.0 <= v <= 1.0 for v in vals):
        raise typer.BadParameter(f"--coverage levels must lie in [0, 1], got {text!r}")
    return vals


def _sensors(text: Optional[str]) -> Optional[tuple[str, ...]]:
    return tuple(s.strip() for s in text.split(",") if s.strip()) if text else None


def make_play_env(scenario: str, seed: int, config: str, sensors: Optional[tuple[str, ...]], max_steps: Optional[int]):
    """(env, stored sensors, dataset metadata) of a play session."""
    from firenav.bench.harness import plan_fingerprint
    from firenav.dataset import firenav_metadata
    from firenav.demos.record import load_scenario, student_setup
    from firenav.env.fire_env import FireEnv

    keys, env_kw, steps = student_setup(config, sensors)
    steps = int(max_steps or steps)
    building = load_scenario(scenario, seed)
    env = FireEnv(plan=building, sensors=keys, max_steps=steps, **env_kw)
    meta = firenav_metadata(
        producer="human",
        scenario=scenario,
        plan_sha256=plan_fingerprint(building),
        sensors=keys,
        env_kwargs=env_kw,
        cell_m=building.cell_m,
        max_steps=steps,
        plan_text=building.to_text(),
        extra={"knowledge": "full (the play window's floor map shows the whole current fire)"},
    )
    return env, keys, meta, building


def play_cmd(
    out: str = typer.Option(..., "--out", help="Dataset directory (NAME-vN) to create or append to."),
    scenario: str = typer.Option("paper", "--scenario", help="paper | generated | tiny | PLAN_PATH."),
    coverage: str = typer.Option("0.3", "--coverage", help="Fire coverage C, or levels C1,C2,... played in turn."),
    seed: int = typer.Option(0, "--seed", help="Session seed: the harness's episodes under protocol seed 100 + SEED."),
    protocol: str = typer.Option("certified", "--protocol", help="certified (only episodes the oracle solves) | raw."),
    config: str = typer.Option("fast", "--config", help="DQN preset whose sensors (the student's) are stored."),
    sensors: Optional[str] = typer.Option(None, "--sensors", help="Comma-separated sensors to store instead."),
    max_steps: Optional[int] = typer.Option(None, "--max-steps", help="Episode step limit (default: the preset's)."),
    keys: Optional[str] = typer.Option(None, "--keys", help="Play this key log headless (SDL dummy driver)."),
    screenshot: Optional[str] = typer.Option(None, "--screenshot", help="Write the window's picture to this PNG."),
    screenshot_at: int = typer.Option(-1, "--screenshot-at", help="...after this many keys (-1: at the end)."),
    thermal_gain: str = typer.Option(
        "auto", "--thermal-gain", help="auto (each frame scaled to its scene, as real cameras do) | fixed (G switches)."
    ),
) -> None:
    """Play the burning building yourself; every episode is appended to the dataset as it ends.

    Keys: arrows or W/A/S/D forward / back / turn left / turn right, space jump (stairs, furniture);
    N new episode (new start and fire), R restart the same one, Q (or closing the window) save and quit;
    1 / 2 / 3 thermal / RGB / depth view, M floor map on or off, G thermal gain automatic or fixed (automatic by
    default, as real cameras do). An episode left midway is saved too, marked
    quit, restarted or skipped. Key logs (--keys): key names (up down left right w a s d space n r q 1 2 3 m,
    NAME*K repeats), whitespace separated, # comments."""
    from firenav.dataset import DatasetError, DemoWriter
    from firenav.demos.play import (
        EpisodeSource,
        KeyLogError,
        PlaySession,
        keylog_events,
        live_events,
        open_display,
        run,
        save_png,
        window_show,
    )

    try:
        cov = _coverage_list(coverage)
        key_list = None
        if keys is not None:
            from firenav.demos.play import parse_keylog

            key_list = parse_keylog(keys)
        if protocol not in ("certified", "raw"):
            raise ValueError(f"--protocol must be certified or raw, got {protocol!r}")
        if thermal_gain not in ("auto", "fixed"):
            raise ValueError(f"--thermal-gain must be auto or fixed, got {thermal_gain!r}")
        env, stored, meta, building = make_play_env(scenario, seed, config, _sensors(sensors), max_steps)
        meta["protocol"] = protocol
        source = EpisodeSource(building, cov, seed, protocol == "certified", int(env.config.max_steps))
        from gymnasium import spaces

        writer = DemoWriter(out, spaces.Dict({k: env.observation_space[k] for k in stored}), meta)
    except (ValueError, DatasetError, KeyLogError, OSError) as exc:
        _fail(exc)
    open_display(headless=key_list is not None)

    def saved(log) -> None:
        typer.echo(
            f"episode {log.index + 1} (seed {log.seed}): {log.outcome} after {log.steps} steps, saved as "
            f"episode {log.dataset_index} of {writer.root}"
        )

    from firenav._jit import CompileStage

    # the first episode and the first picture compile the env's and the camera's kernels on a first run (65 s of
    # silence before): say so, with progress
    with CompileStage(total=2, unit="step", echo=lambda m: typer.echo(m, err=True)) as stage:
        stage.set_label("first episode")
        session = PlaySession(
            env=env, writer=writer, sensors=stored, episodes=source, on_saved=saved, thermal_gain=thermal_gain
        )
        stage.advance("first picture")
        session.frame()
        stage.advance()
    shots = {"n": 0}

    if key_list is not None:
        events = keylog_events(key_list)

        def show(frame) -> None:
            if screenshot and shots["n"] == screenshot_at:
                save_png(frame, screenshot)
            shots["n"] += 1

        run(session, events, show if screenshot and screenshot_at >= 0 else None)
        if screenshot and screenshot_at < 0:
            save_png(session.frame(), screenshot)
    else:
        win = window_show()

        def show_live(frame) -> None:
            win(frame)
            if screenshot and shots["n"] == max(screenshot_at, 0):
                save_png(frame, screenshot)
            shots["n"] += 1

        try:
            run(session, live_events(), show_live)
        except KeyboardInterrupt:
            session.handle_command("quit")
    typer.echo(
        json.dumps(
            {
                "dataset": str(writer.root),
                "saved": len(session.saved),
                "total_in_dataset": writer.total_episodes,
                "outcomes": [s.outcome for s in session.saved],
            }
        )
    )


@demos_app.command("record")
def record_cmd(
    agent: str = typer.Option(..., "--agent", help="Any registered agent: oracle, fire-waypoint, astar-replan, ..."),
    out: str = typer.Option(..., "--out", help="Dataset directory (NAME-vN) to create or append to."),
    episodes: int = typer.Option(10, "--episodes", help="Protocol episodes per coverage level."),
    protocol: str = typer.Option("certified", "--protocol", help="certified (oracle-solvable episodes only) | raw."),
    scenario: str = typer.Option("paper", "--scenario", help="paper | tiny | PLAN_PATH."),
    coverage: str = typer.Option("0.1,0.3,0.5", "--coverage", help="Comma-separated coverage levels."),
    seed: int = typer.Option(1, "--seed", help="Protocol seed (the benchmark uses 0: keep demos off it)."),
    config: str = typer.Option("fast", "--config", help="DQN preset whose sensors (the student's) are stored."),
    sensors: Optional[str] = typer.Option(None, "--sensors", help="Comma-separated sensors to store instead."),
) -> None:
    """Record an agent's episodes in the same dataset format as human play."""
    from firenav.demos.record import record_agent

    if protocol not in ("certified", "raw"):
        _fail(ValueError(f"--protocol must be certified or raw, got {protocol!r}"))
    try:
        res = record_agent(
            agent,
            out,
            scenario=scenario,
            coverages=_coverage_list(coverage),
            episodes=episodes,
            seed=seed,
            certified=protocol == "certified",
            config=config,
            sensors=_sensors(sensors),
            on_episode=lambda e: typer.echo(json.dumps(e), err=True),
        )
    except (ValueError, OSError) as exc:
        _fail(exc)
    typer.echo(json.dumps(res))


@demos_app.command("list")
def list_cmd(dirs: list[str] = typer.Argument(None, help="Folders to search (default: . and Minari's root).")) -> None:
    """Every firenav dataset under the folders: episodes, steps, success rate, producer."""
    from firenav.dataset import DatasetError, summary

    roots = (
        [Path(d) for d in dirs]
        if dirs
        else [Path("."), Path(os.environ.get("MINARI_DATASETS_PATH") or Path.home() / ".minari" / "datasets")]
    )
    rows = []
    for r in roots:
        if not r.is_dir():
            continue
        for meta in sorted(r.glob("**/data/metadata.json")):
            root = meta.parent.parent
            try:
                s = summary(root)
            except DatasetError as exc:
                typer.echo(f"{root}: BROKEN: {exc}")
                continue
            rows.append(s)
            typer.echo(
                f"{root}: {s['episodes']} episodes, {s['steps']} steps, "
                f"success {100 * s['success_rate']:.0f} %, "
                f"by {s['producer']} on {s['scenario']}, sensors {','.join(s['sensors'])}"
            )
    if not rows:
        typer.echo("no firenav datasets found")


@demos_app.command("show")
def show_cmd(
    dataset: str = typer.Argument(..., help="Dataset directory or Minari id."),
    episode: int = typer.Option(0, "--episode", help="Episode to picture."),
    gif: Optional[str] = typer.Option(None, "--gif", help="Write the episode, replayed, as a GIF."),
    strip: Optional[str] = typer.Option(None, "--strip", help="Write a thumbnail strip (PNG) of the episode."),
    frames: int = typer.Option(8, "--frames", help="Thumbnails in the strip."),
) -> None:
    """Counts, outcomes, success rate and steps; optionally a thumbnail strip or a GIF of one episode."""
    from firenav.dataset import DatasetError, summary
    from firenav.demos.show import episode_frames, write_gif, write_strip

    try:
        s = summary(dataset)
        if gif or strip:
            pics = episode_frames(dataset, episode)
            if gif:
                write_gif(pics, gif)
                s["gif"] = gif
            if strip:
                write_strip(pics, strip, frames)
                s["strip"] = strip
    except (DatasetError, ValueError, OSError) as exc:
        _fail(exc)
    typer.echo(json.dumps(s, indent=2))


@demos_app.command("merge")
def merge_cmd(
    sources: list[str] = typer.Argument(..., help="Datasets to concatenate."),
    out: str = typer.Option(..., "--out", help="New dataset directory (NAME-vN)."),
) -> None:
    """Concatenate datasets recorded with the same plan, sensors and env settings."""
    from firenav.dataset import DatasetError, merge

    try:
        typer.echo(json.dumps(merge(sources, out)))
    except (DatasetError, ValueError, OSError) as exc:
        _fail(exc)


@demos_app.command("split")
def split_cmd(
    source: str = typer.Argument(..., help="Dataset to split."),
    out: str = typer.Option(..., "--out", help="Comma-separated new datasets, e.g. train-v0,val-v0."),
    fractions: str = typer.Option("0.8,0.2", "--fractions", help="Share of the episodes each gets."),
    seed: int = typer.Option(0, "--seed", help="Shuffle seed."),
) -> None:
    """Shuffle a dataset's episodes and cut them into new datasets (e.g. train / validation)."""
    from firenav.dataset import DatasetError, split

    try:
        fr = [float(x) for x in fractions.split(",")]
        res = split(source, [o for o in out.split(",") if o], fr, seed)
    except (DatasetError, ValueError, OSError) as exc:
        _fail(exc)
    typer.echo(json.dumps(res))


@demos_app.command("keylog")
def keylog_cmd(
    out: str = typer.Option(..., "--out", help="Key log file to write."),
    episodes: int = typer.Option(20, "--episodes", help="Finished episodes to play."),
    scenario: str = typer.Option("paper", "--scenario", help="paper | generated | tiny | PLAN_PATH."),
    coverage: str = typer.Option("0.3", "--coverage", help="Fire coverage C, or levels C1,C2,... (as for play)."),
    seed: int = typer.Option(0, "--seed", help="Session seed (give the same to firenav play --keys)."),
    protocol: str = typer.Option("certified", "--protocol", help="certified | raw (as for firenav play)."),
    style_seed: int = typer.Option(0, "--style-seed", help="Seed of the scripted player's mistakes."),
    config: str = typer.Option("fast", "--config", help="DQN preset (as for firenav play)."),
    sensors: Optional[str] = typer.Option(None, "--sensors", help="Comma-separated sensors (as for firenav play)."),
    max_steps: Optional[int] = typer.Option(None, "--max-steps", help="Episode step limit (as for firenav play)."),
    look_prob: float = typer.Option(0.05, "--look-prob", help="Chance per step of looking around (turn and back)."),
    wrong_turn_prob: float = typer.Option(0.06, "--wrong-turn-prob", help="Chance per step of a wrong turn."),
) -> None:
    """Write a human-style key log (a scripted player with look-arounds and wrong turns) for `firenav play --keys`."""
    from firenav.demos.keylog import human_style_keys

    try:
        cov = _coverage_list(coverage)
        env, stored, _, building = make_play_env(scenario, seed, config, _sensors(sensors), max_steps)
        from firenav.demos.play import EpisodeSource

        source = EpisodeSource(building, cov, seed, protocol == "certified", int(env.config.max_steps))
        if not (0 <= look_prob <= 1 and 0 <= wrong_turn_prob <= 1):
            raise ValueError("--look-prob and --wrong-turn-prob must lie in [0, 1]")
        lines, summ = human_style_keys(env, stored, source, episodes, style_seed, look_prob, wrong_turn_prob)
        path = Path(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        head = [
            f"# firenav play key log: {episodes} episodes, scenario {scenario}, coverage {coverage}, seed {seed}, "
            f"scripted player: look-around {look_prob}, wrong turn {wrong_turn_prob} per step, "
            f"style seed {style_seed}",
            f"# replay: firenav play --keys {out} --scenario {scenario} --coverage {coverage} --seed {seed} "
            f"--protocol {protocol} --config {config}"
            + (f" --sensors {sensors}" if sensors else "")
            + (f" --max-steps {max_steps}" if max_steps else "")
            + " --out DATASET",
        ]
        from firenav.io import atomic_write_text

        atomic_write_text(path, "\n".join(head + lines) + "\n")
    except (ValueError, OSError) as exc:
        _fail(exc)
    succ = sum(s["outcome"] == "success" for s in summ)
    typer.echo(
        json.dumps(
            {
                "keylog": out,
                "episodes": len(summ),
                "success": succ,
                "keys": sum(1 for ln in lines if not ln.startswith("#")),
            }
        )
    )


def register(app: typer.Typer) -> None:
    """Add `play` and `demos` to the firenav command line."""
    app.command("play")(play_cmd)
    app.add_typer(demos_app, name="demos")
