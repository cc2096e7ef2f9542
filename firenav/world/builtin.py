"""Built-in buildings shipped as plan files in `firenav/world/plans/`."""

from __future__ import annotations

import functools
import os
from importlib import resources

from firenav.world.building import Building
from firenav.world.plan_format import PlanError, parse_plan

#: builtin name -> plan file in firenav/world/plans/
_BUILTINS: dict[str, str] = {
    "paper": "paper.plan",  # stands in for the paper's virtual building (3 floors, generated once)
    "tiny": "tiny.plan",  # one small floor for fast learning tests
}


def builtin_names() -> list[str]:
    """Names accepted by `builtin_building` and `resolve_scenario`."""
    return sorted(_BUILTINS)


@functools.cache
def builtin_building(name: str) -> Building:
    """The shipped building `name` (cached; the arrays are read-only)."""
    if name not in _BUILTINS:
        raise PlanError(name, None, None, f"unknown built-in building (known: {', '.join(builtin_names())})")
    res = resources.files("firenav.world").joinpath("plans", _BUILTINS[name])
    try:
        text = res.read_text(encoding="utf-8")
    except OSError as exc:
        raise PlanError(
            f"firenav/world/plans/{_BUILTINS[name]}", None, None, f"cannot read built-in plan: {exc}"
        ) from None
    return parse_plan(text, source=f"firenav/world/plans/{_BUILTINS[name]}")


def paper_building() -> Building:
    """The built-in 'paper' building: 3 floors x 21 x 41, rooms, corridors, furniture, two stairwells."""
    return builtin_building("paper")


def tiny_building() -> Building:
    """The built-in 'tiny' one-floor building (7 x 12) used by quick learning tests."""
    return builtin_building("tiny")


def resolve_scenario(name_or_path: str | os.PathLike[str]) -> Building:
    """A built-in name ('paper', 'tiny') or a path to a plan file -> Building; PlanError otherwise."""
    s = os.fspath(name_or_path)
    if s in _BUILTINS:
        return builtin_building(s)
    if os.path.exists(s):
        from firenav.world.plan_format import load_plan

        return load_plan(s)
    raise PlanError(
        s, None, None, f"unknown scenario: no such plan file, and not a built-in name ({', '.join(builtin_names())})"
    )
