"""`firenav demo`: the main job on the built-in paper building, end to end."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer) -> None:
    app.command(name="demo")(demo)


def _best_agent_name() -> str:
    from firenav.agents.base import agent_names

    names = agent_names()
    for cand in ("dqn", "astar-replan", "random-walk"):
        if cand in names or f"{cand}[:ARG]" in names:
            return cand
    return ""


def demo(
    out: Annotated[Path, typer.Option(help="Folder for the pictures, video and benchmark results.")] = Path("out/demo"),
    coverage: Annotated[str, typer.Option(help="Fire coverage levels of the short benchmark, comma separated.")] = "0.3,0.5,0.7",
    episodes: Annotated[int, typer.Option(help="Episodes per coverage level in the short benchmark.")] = 10,
    agents: Annotated[str, typer.Option(help="Agents of the short benchmark (see `firenav bench --help`).")] = "dqn,astar,astar-replan,dstar-lite,oracle",
    workers: Annotated[int, typer.Option(help="Worker processes for the benchmark.")] = 2,
    seed: Annotated[int, typer.Option(help="Seed of the demo episode.")] = 0,
) -> None:
    """Draw the paper building, run one burning episode with the shipped agent (picture + GIF), then a short
    benchmark of it against the planners, and print the table."""
    import numpy as np

    from firenav.env import FireEnv
    from firenav.world.builtin import paper_building
    from firenav.world.draw import save_plan_png

    out.mkdir(parents=True, exist_ok=True)
    b = paper_building()
    save_plan_png(b, out / "paper_plan.png", title="paper building")
    typer.echo(f"paper building: {b.num_floors} floors x {b.height} x {b.width}, {len(b.targets)} targets -> {out / 'paper_plan.png'}")

    name = _best_agent_name()
    env_kwargs: dict = {"plan": "paper", "fire_coverage": 0.5, "render_mode": "rgb_array"}
    agent = None
    if name:
        from firenav.agents.base import make_agent

        agent = make_agent(name)
        sensors = tuple(dict.fromkeys(("pose", "pointgoal", "local_map") + tuple(agent.required_sensors())))
        env_kwargs.update(agent.env_kwargs(), sensors=sensors)
    env = FireEnv(**env_kwargs)
    obs, info = env.reset(seed=seed)
    if agent is not None:
        from firenav.agents.base import EpisodeContext

        ctx = EpisodeContext(env.building, env.spec_episode, env.core.scenario.with_coverage(env.spec_episode.coverage), env.config.max_steps, env.core, 0, env.config.camera_fov_deg)
        agent.reset(ctx, obs, info)
    frames = [env.render()]
    rng = np.random.default_rng(seed)
    done = False
    while not done:
        action = agent.act(obs, info) if agent is not None else int(rng.integers(5))
        obs, _, term, trunc, info = env.step(action)
        frames.append(env.render())
        done = term or trunc
    import imageio.v3 as iio

    from firenav.io import atomic_write_bytes

    atomic_write_bytes(out / "episode_final.png", iio.imwrite("<bytes>", frames[-1], extension=".png"))
    atomic_write_bytes(out / "episode.gif", iio.imwrite("<bytes>", np.stack(frames), extension=".gif", duration=125, loop=0))
    typer.echo(
        f"episode (agent {name or 'random'}, coverage 0.5, seed {seed}): {info['outcome']} after {info['steps']} steps, "
        f"heat dose {info['heat_dose']:.3f} -> {out / 'episode.gif'}, {out / 'episode_final.png'}"
    )
    try:
        from firenav.bench.harness import run_benchmark  # noqa: F401
    except ImportError:
        typer.echo("(benchmark harness not installed yet: skipping the short benchmark)")
        return
    _short_benchmark(out / "bench", agents, coverage, episodes, workers)


def _short_benchmark(out: Path, agents: str, coverage: str, episodes: int, workers: int) -> None:
    """Run (or finish, or reuse) the short benchmark in `out` and print its success table."""
    from firenav.bench.harness import run_benchmark

    typer.echo(f"short benchmark: agents {agents}, coverage {coverage}, {episodes} episodes per level -> {out}")
    run_benchmark(out, agents=agents, coverages=coverage, episodes=episodes, workers=workers,
                  resume=(out / "run.json").exists(), progress=True)
    text = (out / "summary.md").read_text(encoding="utf-8")
    blocks = text.split("\n\n")
    typer.echo("\n\n".join(b for b in blocks[:6]))
