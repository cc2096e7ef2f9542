"""`firenav sweep train`: a training sweep over seeds and settings, locally or on Ray."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

sweep_app = typer.Typer(
    rich_markup_mode=None,  # plain help: no Rich markup eating [...] in help text, no '--help <bool>'
    no_args_is_help=True,
    add_completion=False,
    help="Sweeps: many training runs over seeds and settings, locally or on Ray.",
)


_SET_HELP = "KEY=V1,V2,... sweeps a DQNConfig field (JSON values; one value fixes it). Repeatable: a grid."
_BACKEND_HELP = "'local' (this machine's processes) or 'ray' (Ray tasks; see docs/RAY.md)."
_ADDRESS_HELP = (
    "Ray backend: HOST:PORT of a cluster's head, ray://HOST:PORT, 'auto' ($RAY_ADDRESS) or 'local' "
    "(a private instance with --workers CPUs). [default: local]"
)
_WORKERS_HELP = "Trials at once (local processes; Ray: the private instance's CPUs, or a cap on a cluster)."
_RESUME_HELP = "Continue the sweep in --out: skip complete trials, resume interrupted ones."


@sweep_app.command("train")
def train_sweep(
    out: Annotated[Path, typer.Option(help="Sweep folder: one run folder per (setting, seed), summary.*.")],
    seeds: Annotated[str, typer.Option(help="Seeds: LO:HI (HI excluded), N or a comma-separated list.")] = "0:8",
    set_: Annotated[Optional[list[str]], typer.Option("--set", help=_SET_HELP)] = None,
    config: Annotated[str, typer.Option(help="Preset every trial starts from: 'fast' or 'paper'.")] = "fast",
    backend: Annotated[str, typer.Option(help=_BACKEND_HELP)] = "local",
    address: Annotated[Optional[str], typer.Option(help=_ADDRESS_HELP)] = None,
    workers: Annotated[int, typer.Option(help=_WORKERS_HELP)] = 1,
    resume: Annotated[bool, typer.Option("--resume", help=_RESUME_HELP)] = False,
) -> None:
    """Train every (setting, seed) of a grid into its own run folder and tabulate final success per setting."""
    from firenav.bench.harness import BenchError
    from firenav.sweep.train import SweepError, parse_seeds, run_sweep

    try:
        summary = run_sweep(
            out,
            parse_seeds(seeds),
            list(set_ or []),
            config=config,
            backend=backend,
            workers=workers,
            address=address,
            resume=resume,
        )
    except (SweepError, BenchError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    typer.echo((out / "summary.md").read_text(encoding="utf-8"))
    typer.echo(f"{summary['trials']} trials in {summary['seconds']:.0f} s -> {out}", err=True)


def register(app: typer.Typer) -> None:
    """Add `sweep` to the firenav command line."""
    app.add_typer(sweep_app, name="sweep")
