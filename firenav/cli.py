"""The `firenav` command line. Each subsystem owns its sub-commands; this file only wires them together."""

from __future__ import annotations

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False, help="firenav: DQN navigation in burning buildings.")


def _register() -> None:
    from firenav.world.cli import plan_app

    app.add_typer(plan_app, name="plan", help="Check, generate and draw floor plans.")
    try:  # sub-commands of later subsystems register themselves here once they exist
        from firenav.env.cli import register as register_env
    except ImportError:
        register_env = None
    if register_env is not None:
        register_env(app)
    for module in ("firenav.bench.cli", "firenav.agents.cli"):
        try:
            mod = __import__(module, fromlist=["register"])
        except ImportError as exc:
            if exc.name is not None and exc.name.startswith("firenav"):
                continue
            raise
        mod.register(app)
    __import__("firenav.assist.cli", fromlist=["register"]).register(app)  # issue 14: the navigation assistant
    __import__("firenav.dashboard.cli", fromlist=["register"]).register(app)  # issue 15: the commander's dashboard


_register()


def main() -> None:
    app()


if __name__ == "__main__":
    main()
