"""One error style for the whole command line: a single line `error: WHAT` on standard error, exit status 2.

Click's own usage errors (a bad option value, an unknown option) are printed the same way as the commands' own
errors (`fail(...)`, or `typer.echo(f"error: {exc}", err=True); raise typer.Exit(2)`), instead of Rich boxes or
click's multi-line form, so a bad coverage reads the same in `bench`, `episode` and `certify`.
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Iterable, Sequence
from typing import Any, NoReturn

import typer
from typer.core import TyperGroup


def fail(message: str, code: int = 2) -> NoReturn:
    """Print `error: message` on stderr and exit with `code` (the commands' own errors)."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """' (did you mean X?)' for the closest known name, or ''."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def format_click_error(exc: typer.TyperException) -> str:
    """The one-line form of a click error; a usage error says where to look for help."""
    msg = exc.format_message().strip().removeprefix("Invalid value: ")  # a BadParameter naming no option
    ctx = getattr(exc, "ctx", None)  # usage errors carry their command's context
    if ctx is not None:
        msg += f" (see '{ctx.command_path} --help')"
    return f"error: {msg}"


class FirenavGroup(TyperGroup):
    """The root command group: every click error is reported as one `error: ...` line, exit status 2."""

    def main(
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        windows_expand_args: bool = True,
        **extra: Any,
    ) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, False, windows_expand_args, **extra)
        try:
            rv = super().main(args, prog_name, complete_var, False, windows_expand_args, **extra)
        except typer.TyperException as exc:  # click's (vendored by typer) exceptions derive from it
            if type(exc).__name__ == "NoArgsIsHelpError":  # `firenav` alone: the help, as before
                exc.show()
            else:
                typer.echo(format_click_error(exc), err=True)
            sys.exit(getattr(exc, "exit_code", 2))
        except typer.Abort:
            typer.echo("aborted", err=True)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)
