"""`firenav demo`: the main job on the built-in paper building, end to end."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def register(app: typer.Typer) -> None:
    app.command(name="demo")(demo)


def demo(
    out: Annotated[Path, typer.Option(help="Folder for the pictures, video and benchmark results.")] = Path("out/demo"),
    coverage: Annotated[
        str, typer.Option(help="Fire coverage levels of the short benchmark, comma separated.")
    ] = "0.3,0.5,0.7",
    episodes: Annotated[int, typer.Option(help="Certified episodes per coverage level in the short benchmark.")] = 10,
    agents: Annotated[
        str,
        typer.Option(
            help=(
                "Agents of the short benchmark "
                "(default: the planners by tier, the shipped learned agents and the oracle)."
            )
        ),
    ] = "",
    workers: Annotated[int, typer.Option(help="Worker processes for the benchmark.")] = 2,
) -> None:
    """Draw the paper building, run a short certified benchmark grouped by knowledge tier, then play the first
    certified episode at coverage 0.5 that one-shot A* loses, side by side with the best shipped agent."""
    from firenav.bench.demo import run_demo
    from firenav.bench.harness import BenchError

    try:
        covs = tuple(float(c) for c in coverage.split(",") if c.strip())
        names = tuple(a.strip() for a in agents.split(",") if a.strip()) or None
        run_demo(out, coverages=covs, episodes=episodes, agents=names, workers=workers, echo=typer.echo)
    except (BenchError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
