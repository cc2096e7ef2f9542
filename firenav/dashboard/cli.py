"""`firenav serve`: the incident commander's dashboard in a browser.

firenav serve --plan paper --live 4                      # live simulated incident on http://127.0.0.1:8765
firenav serve --replays results/dashboard/replays        # replays only (recordings, benchmark runs)
firenav serve --live 4 --record results/dashboard/replays --replays results/dashboard/replays
firenav serve --host 0.0.0.0 --token "$(openssl rand -hex 16)" --live 4   # off loopback: token required
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

import typer


def serve(
    plan: str = typer.Option(
        "paper",
        "--plan",
        "--scenario",
        help="Building of the live incident: 'paper', 'tiny', 'office', generated:SEED or a plan file.",
    ),
    live: int = typer.Option(0, "--live", help="Simulated firefighters in a live incident (0: replays only)."),
    coverage: float = typer.Option(0.2, "--coverage", help="Fire coverage of the live incident."),
    seed: int = typer.Option(0, "--seed", help="Seed of the first live incident."),
    policy: str = typer.Option("dstar-lite", "--policy", help="The assistants' route policy."),
    knowledge: str = typer.Option("observed", "--knowledge", help="The assistants' fire knowledge: observed | full."),
    rate: float = typer.Option(2.0, "--rate", help="Live updates (simulated seconds) per wall-clock second."),
    detections: bool = typer.Option(
        False, "--detections", help="Helmet cameras + thermal segmenter per firefighter: the 'detected' map layer."
    ),
    replays: Optional[Path] = typer.Option(None, "--replays", help="Folder of recordings and benchmark runs to offer."),
    record: Optional[Path] = typer.Option(None, "--record", help="Record each live incident into this folder."),
    host: str = typer.Option("127.0.0.1", "--host", help="Address to bind (anything but loopback needs a token)."),
    port: int = typer.Option(8765, "--port", help="TCP port."),
    token: Optional[str] = typer.Option(
        None, "--token", help="Shared secret for every request (default: $FIRENAV_DASHBOARD_TOKEN)."
    ),
    allowed_host: list[str] = typer.Option(
        [],
        "--allowed-host",
        help="A host name the browser may use besides localhost, 127.0.0.1, [::1] and --host (repeatable; "
        "requests naming any other host are refused: DNS rebinding).",
    ),
) -> None:
    """Serve the incident commander's live dashboard (FastAPI + uvicorn, one page, one WebSocket)."""
    try:
        import fastapi  # noqa: F401
        import uvicorn
    except ImportError as exc:
        typer.echo(
            f"error: firenav serve needs the dashboard extra ({exc.name} is missing): pip install 'firenav[dashboard]'",
            err=True,
        )
        raise typer.Exit(2) from None
    from firenav.dashboard.app import TOKEN_ENV, UVICORN_WS, ServerConfig, check_bind, create_app
    from firenav.dashboard.incident import IncidentConfig, LiveIncident

    token = token or os.environ.get(TOKEN_ENV) or None
    try:
        check_bind(host, token)
        if live < 0 or not 0 < rate <= 50:
            raise ValueError("--live must be >= 0 and --rate in (0, 50]")
        if live == 0 and replays is None:
            raise ValueError("nothing to show: give --live N and/or --replays DIR")
        if replays is not None and not replays.is_dir():
            raise ValueError(f"--replays {replays}: not a folder")
        incident = None
        if live:
            from firenav.assist.policy import check_policy_name

            check_policy_name(policy)
            incident = LiveIncident(
                IncidentConfig(
                    plan=plan,
                    firefighters=live,
                    coverage=coverage,
                    seed=seed,
                    policy=policy,
                    knowledge=knowledge,
                    detections=detections,
                )
            )
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    app = create_app(
        ServerConfig(
            incident=incident,
            rate_hz=rate,
            replays=replays,
            record=record,
            token=token,
            bind_host=host,
            allowed_hosts=tuple(allowed_host),
        )
    )
    shown = f"http://{host}:{port}/" + ("?token=…" if token else "")
    typer.echo(f"firenav dashboard on {shown}", err=True)
    uvicorn.run(app, host=host, port=port, log_level="warning", **UVICORN_WS)


def register(app: typer.Typer) -> None:
    app.command("serve")(serve)
