"""What every learner's config dataclass shares (`DQNConfig`, `PPOConfig`): the JSON round trip of a run's
config.json with unknown fields named, `replace`, the checks of the fields they have in common, and preset lookup.

It sits in `agents` because a shipped agent rebuilds its DQNConfig from a checkpoint at play time; the PPO config
(in the training core, above) uses it from there.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from typing import Any, ClassVar, Self


class RunConfig:
    """Mixin for a learner's config dataclass with fields coverage, sensors, eval_coverages, train_episodes."""

    ALGO: ClassVar[str] = ""
    """Tag written as config.json's `algo` (and accepted back by from_dict); '' writes none (DQN runs never had
    one, so their folders are told apart from PPO's by its absence)."""

    def _normalise_shared(self) -> None:
        """Tuples of floats and names, whatever JSON or the command line gave."""
        self.coverage = tuple(float(x) for x in self.coverage)
        self.sensors = tuple(self.sensors)
        self.eval_coverages = tuple(float(x) for x in self.eval_coverages)

    def _check_coverage(self) -> None:
        if len(self.coverage) != 2 or not 0.0 <= self.coverage[0] <= self.coverage[1] <= 1.0:
            raise ValueError(f"coverage must be (lo, hi) with 0 <= lo <= hi <= 1, got {self.coverage!r}")

    def _check_train_episodes(self) -> None:
        if self.train_episodes not in ("random", "certified"):
            raise ValueError(f"train_episodes must be 'random' or 'certified', got {self.train_episodes!r}")

    def _check_at_least(self, low: int, names: tuple[str, ...]) -> None:
        """ValueError naming the first of `names` whose integer value is below `low`."""
        for name in names:
            if int(getattr(self, name)) < low:
                raise ValueError(f"{name} must be >= {low}, got {getattr(self, name)!r}")

    def to_json(self) -> str:
        d = dataclasses.asdict(self)
        return json.dumps({"algo": self.ALGO, **d} if self.ALGO else d, indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Self:
        """The config of a config.json; ValueError naming every unknown field."""
        if cls.ALGO:
            d = {k: v for k, v in d.items() if k != "algo"}
        bad = sorted(set(d) - {f.name for f in dataclasses.fields(cls)})
        if bad:
            raise ValueError(f"unknown {cls.__name__} field(s) {', '.join(bad)}")
        return cls(**d)

    def replace(self, **kw: Any) -> Self:
        return dataclasses.replace(self, **kw)


def pick_preset(presets: dict[str, Callable[..., Any]], name: str, what: str, **overrides: Any) -> Any:
    """presets[name](**overrides); ValueError naming `what` (e.g. 'config', 'PPO config') and the known names."""
    if name not in presets:
        raise ValueError(f"unknown {what} {name!r}; known: {', '.join(presets)}")
    return presets[name](**overrides)
