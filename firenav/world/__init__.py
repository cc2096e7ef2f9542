"""Static world: cell kinds, buildings, the plan format, the generator and built-in plans."""

from __future__ import annotations

import importlib
from typing import Any

from firenav.world.building import Building
from firenav.world.cells import CellKind

# Lazy exports (PEP 562): `import firenav.world` stays light (no numba / matplotlib until used).
_LAZY: dict[str, str] = {
    "PlanError": "firenav.world.plan_format",
    "parse_plan": "firenav.world.plan_format",
    "load_plan": "firenav.world.plan_format",
    "validate_building": "firenav.world.validate",
    "generate_building": "firenav.world.generator",
    "paper_building": "firenav.world.builtin",
    "tiny_building": "firenav.world.builtin",
    "builtin_building": "firenav.world.builtin",
    "builtin_names": "firenav.world.builtin",
    "resolve_scenario": "firenav.world.builtin",
    "plan_image": "firenav.world.draw",
    "save_plan_png": "firenav.world.draw",
}

__all__ = ["Building", "CellKind", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'firenav.world' has no attribute {name!r}")
