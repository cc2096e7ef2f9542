"""The `firenav` command line. Each subsystem owns its sub-commands; this file only wires them together.

Command-line modules sit on top of every other package (tests/test_import_stack.py checks it): the plan
tools, the demo, `firenav ablate` and `firenav train` / `firenav backbone` (`commands/train.py`) live in
`firenav/commands/`; each package's own cli.py (bench, assist, dashboard, demos, sweep, perceive) registers its
sub-commands and imports nothing above its package.
"""

from __future__ import annotations

import typer

from firenav.commands.errors import FirenavGroup

app = typer.Typer(
    cls=FirenavGroup,  # one error style: `error: WHAT` on stderr, exit 2 (firenav/commands/errors.py)
    rich_markup_mode=None,  # plain help: Rich markup ate `[...]` in help text and showed `--help <bool>`
    no_args_is_help=True,
    add_completion=False,
    help="firenav: DQN navigation in burning buildings.",
)


def _register() -> None:
    from firenav.commands.ablate import register as register_ablate
    from firenav.commands.demo import register as register_demo
    from firenav.commands.plan import plan_app

    app.add_typer(plan_app, name="plan", help="Check, generate and draw floor plans.")
    register_demo(app)
    register_ablate(app)  # issue 24: what a learned agent looks at
    for module in ("firenav.bench.cli", "firenav.commands.train", "firenav.demos.cli", "firenav.sweep.cli"):
        try:
            mod = __import__(module, fromlist=["register"])
        except ImportError as exc:
            if exc.name is not None and exc.name.startswith("firenav"):
                continue
            raise
        mod.register(app)
    __import__("firenav.assist.cli", fromlist=["register"]).register(app)  # issue 14: the navigation assistant
    __import__("firenav.dashboard.cli", fromlist=["register"]).register(app)  # issue 15: the commander's dashboard
    __import__("firenav.perceive.cli", fromlist=["register"]).register(app)  # issue 29: seeing through smoke


_register()


def main() -> None:
    app()


if __name__ == "__main__":
    main()
