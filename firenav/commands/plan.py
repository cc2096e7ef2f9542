"""`firenav plan ...`: check, generate and draw floor plans. Heavy imports happen inside the commands."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from firenav.io import atomic_write_bytes, atomic_write_text

plan_app = typer.Typer(
    rich_markup_mode=None,  # plain help: no Rich markup eating [...] in help text, no '--help <bool>'
    no_args_is_help=True,
    add_completion=False,
    help="Check, generate and draw floor plans.",
)


def _print_summary(summary: dict[str, object]) -> None:
    for key, value in summary.items():
        typer.echo(f"{key}: {value}")


@plan_app.command()
def check(path: Annotated[str, typer.Argument(help="Plan file, or a built-in name (paper, tiny).")]) -> None:
    """Parse and validate a plan; print its summary (exit 0) or the error (exit 1)."""
    from firenav.world.builtin import resolve_scenario
    from firenav.world.plan_format import PlanError

    try:
        b = resolve_scenario(path)
    except PlanError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1) from None
    typer.echo(f"ok: {path}")
    _print_summary(b.summary())


@plan_app.command()
def generate(
    seed: Annotated[int, typer.Option(help="Random seed (>= 0).")],
    out: Annotated[Path, typer.Option(help="Plan file to write.")],
    floors: Annotated[int, typer.Option(help="Number of floors (>= 1).")] = 3,
    height: Annotated[int, typer.Option(help="Rows per floor (>= 9).")] = 21,
    width: Annotated[int, typer.Option(help="Columns per floor (>= 13).")] = 41,
    furniture_density: Annotated[float, typer.Option(help="Fraction of room floor with furniture, [0, 0.5].")] = 0.08,
    name: Annotated[Optional[str], typer.Option(help="Building name (default: derived from the arguments).")] = None,
) -> None:
    """Generate a random valid building and write it as a plan file (atomically)."""
    from firenav.world.generator import generate_building

    try:
        b = generate_building(
            seed, floors=floors, height=height, width=width, furniture_density=furniture_density, name=name
        )
    except ValueError as exc:  # bad arguments (PlanError would be a generator bug and is a ValueError too)
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1) from None
    atomic_write_text(out, b.to_text())
    typer.echo(f"wrote {out}")
    _print_summary(b.summary())


@plan_app.command()
def show(
    path: Annotated[str, typer.Argument(help="Plan file, or a built-in name (paper, tiny).")],
    out: Annotated[Path, typer.Option(help="PNG file to write.")],
    title: Annotated[Optional[str], typer.Option(help="Figure title (default: name and size).")] = None,
    scale: Annotated[int, typer.Option(help="Pixels per cell.")] = 8,
    first_person: Annotated[
        bool,
        typer.Option(
            "--first-person",
            help="Also write OUT's stem + '_first_person.png': rgb, thermal, depth and semantic camera views from "
            "the first start cell (most open heading), with a fire of coverage 0.3 (seed 0).",
        ),
    ] = False,
) -> None:
    """Draw every floor of a plan into a PNG with a legend."""
    from firenav.world.builtin import resolve_scenario
    from firenav.world.plan_format import PlanError

    try:
        b = resolve_scenario(path)
    except PlanError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1) from None
    from firenav.world.draw import save_plan_png

    save_plan_png(b, out, title=title, scale=scale)
    typer.echo(f"wrote {out}")
    if first_person:
        fp_out = out.with_name(f"{out.stem}_first_person.png")
        try:
            _save_first_person(b, fp_out)
        except ValueError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(1) from None
        typer.echo(f"wrote {fp_out}")


def _save_first_person(building, path: Path, side: int = 192, coverage: float = 0.3, seed: int = 0) -> None:
    """Camera views (rgb, thermal, depth, semantic) from the first start cell, side by side, as a PNG."""
    import imageio.v3 as iio
    import numpy as np

    from firenav.env.fire_env import FireEnv
    from firenav.sensors.cameras import most_open_heading, render_views

    if len(building.starts) == 0 or len(building.targets) == 0:
        raise ValueError(f"plan {building.name!r} needs a start ('A') and a target ('T') cell for --first-person")
    start = tuple(int(x) for x in building.starts[0])
    heading = most_open_heading(building.kind, start)
    env = FireEnv(plan=building, sensors=("pose",), fire_coverage=coverage, flareups=0)
    env.reset(seed=seed, options={"start": start, "heading": heading})
    views = render_views(env.core, 0, env.config, side)
    gap = np.full((side, 4, 3), 255, np.uint8)
    row = np.concatenate([views["rgb"], gap, views["thermal"], gap, views["depth"], gap, views["semantic"]], axis=1)
    atomic_write_bytes(path, iio.imwrite("<bytes>", row, extension=".png"))
