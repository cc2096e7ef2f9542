"""`firenav ablate`: what a learned agent looks at (certified episodes with inputs zeroed or replaced).

The work is `firenav.bench.ablate`; this module only parses the command line and writes the folder.
"""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Annotated, Optional

import typer


def register(app: typer.Typer) -> None:
    app.command(name="ablate")(ablate)


def ablate(
    agent: Annotated[str, typer.Option("--agent", help="Learned agent to ablate (dqn-camera, dqn-full, dqn:PATH...).")],
    out: Annotated[Path, typer.Option("--out", help="Folder for ablation.json, episodes.json and summary.md.")],
    zero: Annotated[
        Optional[list[str]],
        typer.Option("--zero", help="SENSOR[,SENSOR]: one condition with these inputs zeroed (repeatable)."),
    ] = None,
    replace: Annotated[
        Optional[list[str]],
        typer.Option(
            "--replace",
            help="SENSOR=SOURCE[,SENSOR=SOURCE]: one condition with these inputs fed from another sensor of the "
            "same layout, or from an agent's action as a route vector (repeatable).",
        ),
    ] = None,
    reference: Annotated[
        Optional[str],
        typer.Option(
            "--reference",
            help="Agent or planner-output sensor (seen_waypoint, fire_waypoint, waypoint) whose action in the same "
            "state the agreement compares with.",
        ),
    ] = None,
    scenario: Annotated[str, typer.Option(help="paper | tiny | PLAN_PATH | wildfire[:SEED|:PATH].")] = "paper",
    coverage: Annotated[
        str, typer.Option(help="Fire coverage levels, comma separated.")
    ] = "0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8",
    episodes: Annotated[int, typer.Option(help="Certified episodes per coverage level (slots 0..N-1).")] = 5,
    seed: Annotated[int, typer.Option(help="Protocol seed of the certified episodes.")] = 0,
    max_steps: Annotated[int, typer.Option("--max-steps", help="Episode step limit.")] = 400,
    threads: Annotated[int, typer.Option(help="torch CPU threads (1 is fastest for one small network per step).")] = 1,
) -> None:
    """Run a learned agent greedily on certified episodes as it is and once per --zero / --replace group; write
    success and agreement with --reference per condition."""
    import torch

    from firenav.bench.ablate import (
        parse_replace,
        parse_zero,
        run_ablation,
        write_ablation,
    )
    from firenav.bench.harness import BenchError, Protocol

    torch.set_num_threads(max(1, int(threads)))
    # the command as a user would retype it (from the parsed options, so it is the same however it was invoked)
    argv = ["firenav", "ablate", "--agent", agent]
    argv += [x for z in zero or [] for x in ("--zero", z)] + [x for r in replace or [] for x in ("--replace", r)]
    argv += ["--reference", reference] if reference else []
    argv += ["--scenario", scenario] if scenario != "paper" else []
    argv += ["--coverage", coverage, "--episodes", str(episodes), "--seed", str(seed)]
    argv += ["--max-steps", str(max_steps)] if max_steps != 400 else []
    command = " ".join(shlex.quote(a) for a in [*argv, "--out", str(out)])
    try:
        covs = tuple(float(c) for c in coverage.split(",") if c.strip())
        protocol = Protocol(scenario=scenario, coverages=covs, episodes=episodes, seed=seed, max_steps=max_steps)
        protocol.validate()
        conditions = parse_zero(zero or []) + parse_replace(replace or [])
        result, records = run_ablation(agent, conditions, protocol, reference=reference, echo=typer.echo)
    except (BenchError, ValueError) as exc:  # AblationError and CheckpointError are ValueErrors
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    write_ablation(out, result, records, command, protocol)
    typer.echo(f"wrote {out / 'ablation.json'} and {out / 'summary.md'}")
