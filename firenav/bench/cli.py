"""`firenav bench` (the success-vs-coverage sweep) and `firenav episode` (watch one episode as a video)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer


def _coverages(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise typer.BadParameter(f"coverage must be comma-separated numbers in [0, 1], got {text!r}") from None
    if not vals:
        raise typer.BadParameter("coverage: give at least one level")
    for v in vals:
        if not 0.0 <= v <= 1.0:
            raise typer.BadParameter(f"coverage must be in [0, 1], got {v:g}")
    return vals


def _default_agents() -> str:
    return "random-walk,bfs,dfs,dijkstra,astar,astar-replan,dstar-lite,risk-astar,oracle"


def bench(
    scenario: Annotated[str, typer.Option(help="Building: 'paper', 'tiny' or a plan file path; terrain: 'wildfire[:SEED|:PATH]'.")] = "paper",
    agents: Annotated[str, typer.Option(help="Comma-separated agent names (see --list-agents).")] = _default_agents(),
    coverage: Annotated[str, typer.Option(help="Comma-separated fire coverage levels in [0, 1].")] = "0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8",
    episodes: Annotated[int, typer.Option(help="Episodes per coverage level (one per target).")] = 100,
    seed: Annotated[int, typer.Option(help="Protocol seed (fire seeds are 1_000_000 + 100_000_000 * seed + ...; keep training seeds below 1_000_000).")] = 0,
    max_steps: Annotated[int, typer.Option(help="Steps before an episode times out.")] = 400,
    flareups: Annotated[Optional[int], typer.Option(help="Flare-ups per episode (default: the env's default).")] = None,
    workers: Annotated[int, typer.Option(help="Worker processes.")] = 1,
    out: Annotated[Path, typer.Option(help="Output folder (episodes.jsonl, run.json, summary.*).")] = Path("results/bench"),
    resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted run in --out (or add agents to it).")] = False,
    progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
    report_only: Annotated[bool, typer.Option("--report-only", help="Only rebuild the summary files of --out.")] = False,
    list_agents: Annotated[bool, typer.Option("--list-agents", help="Print the known agent names and exit.")] = False,
) -> None:
    """Success rate versus fire coverage for any agents (the paper's experiment); resumable, parallel."""
    from firenav.bench import harness as H

    if list_agents:
        from firenav.agents.base import agent_names

        typer.echo("\n".join(agent_names()))
        return
    try:
        if report_only:
            summary = H.report_only(out)
        else:
            proto = H.Protocol(scenario=scenario, coverages=_coverages(coverage), episodes=episodes, seed=seed,
                               max_steps=max_steps, flareups=flareups)
            names = [a.strip() for a in agents.split(",") if a.strip()]
            t0 = time.perf_counter()
            summary = H.run_bench(proto, names, out, workers=workers, resume=resume, progress=progress)
            typer.echo(f"{summary['_written']} episodes in {time.perf_counter() - t0:.1f} s -> {out}", err=True)
    except (H.BenchError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    typer.echo((out / "summary.md").read_text(encoding="utf-8"))


def _save_video(frames: list, path: Path, fps: int) -> None:
    try:
        from firenav.env.video import save_video  # written by another engineer; used when present
    except ImportError:
        save_video = None
    if save_video is not None:
        save_video(frames, str(path), fps)
        return
    import os

    import imageio.v2 as imageio

    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix.lower()
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{suffix}")
    try:
        if suffix == ".gif":
            imageio.mimsave(tmp, frames, duration=1000.0 / fps, loop=0)
        else:
            with imageio.get_writer(tmp, fps=fps, codec="libx264", macro_block_size=1, quality=7) as w:
                for f in frames:
                    w.append_data(f)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def episode(
    out: Annotated[Path, typer.Option(help="Video file to write: .gif or .mp4.")],
    scenario: Annotated[str, typer.Option(help="Building: 'paper', 'tiny' or a plan file path; terrain: 'wildfire[:SEED|:PATH]'.")] = "paper",
    agent: Annotated[str, typer.Option(help="Agent name (see firenav bench --list-agents).")] = "astar",
    coverage: Annotated[float, typer.Option(help="Fire coverage in [0, 1].")] = 0.3,
    seed: Annotated[int, typer.Option(help="Protocol seed, as for firenav bench.")] = 0,
    index: Annotated[int, typer.Option("--episode", help="Episode index of the protocol (0-based).")] = 0,
    max_steps: Annotated[int, typer.Option(help="Steps before the episode times out.")] = 400,
    flareups: Annotated[Optional[int], typer.Option(help="Flare-ups per episode (default: the env's default).")] = None,
    fps: Annotated[int, typer.Option(help="Frames per second.")] = 8,
    scale: Annotated[int, typer.Option(help="Pixels per cell.")] = 8,
) -> None:
    """Run one benchmark episode (the same spec as `firenav bench`) and write a top-down video of it."""
    from firenav.bench import harness as H

    suffix = out.suffix.lower()
    try:
        if suffix not in (".gif", ".mp4"):
            raise H.BenchError(f"out must end in .gif or .mp4, got {str(out)!r}")
        if fps < 1 or scale < 1:
            raise H.BenchError("fps and scale must be >= 1")
        if not 0 <= index < H.MAX_EPISODES:
            raise H.BenchError(f"episode must be in 0..{H.MAX_EPISODES - 1}, got {index}")
        proto, building = H.resolve(H.Protocol(scenario=scenario, coverages=(float(coverage),), episodes=index + 1,
                                               seed=seed, max_steps=max_steps, flareups=flareups))
        H.validate_agents([agent], proto, building)
    except (H.BenchError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    spec = H.episode_specs(building, proto)[0][index]
    frames = []
    record = _run_recorded(proto, building, agent, spec, index, scale, frames)
    _save_video(frames, out, fps)
    typer.echo(f"{agent}: {record['outcome']} after {record['steps']} steps (oracle: "
               f"{'solvable in ' + str(record['optimal_length']) if record['solvable'] else 'unsolvable'}) -> {out}")


def _run_recorded(proto, building, agent_name: str, spec, index: int, scale: int, frames: list) -> dict:
    """Run the episode through the harness's runner with a rendering env, collecting frames."""
    from firenav.bench import harness as H
    from firenav.wildfire.bench import make_env, make_runner

    runner = make_runner(proto, building)
    kw = H.agent_env_kwargs(runner.agent(agent_name), proto, building)
    kw.update(render_mode="rgb_array", render_scale=scale)
    return runner.run(agent_name, spec, index, env=make_env(proto, **kw), on_frame=frames.append)


def register(app: typer.Typer) -> None:
    """Add `bench` and `episode` to the root app."""
    app.command("bench")(bench)
    app.command("episode")(episode)
