"""Human-style key logs for `firenav play --keys` (`firenav demos keylog`).

A scripted player stands in for a person: it drives a `PlaySession` (the very game `firenav play` runs, on the
same episode seeds) and writes down the keys it presses. It does what the paper asked its participants to do,
reach the target avoiding fire (Bhattarai & Martinez-Ramon, experience replay paragraph), but not like an
optimal planner: it steers by the fire-free route a person reads off the floor map and the thermal view (the
`fire_waypoint` direction, which is what the play window's map shows: the whole current fire), and it

- looks around now and then (a turn and the turn back: two wasted steps),
- takes a wrong turn sometimes and corrects it a few steps later,
- uses the arrow keys in some episodes and W/A/S/D in others.

These are scripted mistakes, not measured human behaviour; the point is a recording made through the play path
whose actions differ from the expert's, so training from it is not just imitation of the expert.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from firenav.demos.play import EpisodeSource, PlaySession  # noqa: F401 - EpisodeSource: the source type

ARROWS = {0: "up", 1: "down", 2: "left", 3: "right", 4: "space"}
WASD = {0: "w", 1: "s", 2: "a", 3: "d", 4: "space"}


class _NullWriter:
    """Counts episodes instead of writing them (the key log's own dry run)."""

    def __init__(self) -> None:
        self.n = 0

    def append(self, ep: Any) -> int:
        self.n += 1
        return self.n - 1


def human_style_keys(
    env: Any,
    sensors: tuple[str, ...],
    source: Any,
    episodes: int,
    style_seed: int = 0,
    look_prob: float = 0.05,
    wrong_turn_prob: float = 0.06,
) -> tuple[list[str], list[dict]]:
    """(key lines, per-episode summaries) of `episodes` finished episodes played human-style from the play
    session's first episode on (each line: one key, or a '# ...' comment)."""
    from firenav.agents.expert import expert_actions
    from firenav.sensors import make_sensor

    waypoint = make_sensor("fire_waypoint", env.config, env.building)
    session = PlaySession(env=env, writer=_NullWriter(), sensors=sensors, episodes=source)
    rng = np.random.default_rng([int(style_seed), 0x4B3])
    lines: list[str] = []
    summaries: list[dict] = []
    for k in range(episodes):
        keys = ARROWS if rng.random() < 0.5 else WASD
        lines.append(
            f"# episode {k + 1}: seed {session.episode_seed(session.episode)}, keys "
            f"{'arrows' if keys is ARROWS else 'WASD'}"
        )
        pending: list[int] = []
        while not session.done:
            if not pending:
                if rng.random() < look_prob:
                    turn = int(rng.integers(2, 4))
                    pending = [turn, 5 - turn]  # look one way, then back
                elif rng.random() < wrong_turn_prob:
                    turn = int(rng.integers(2, 4))
                    # a turn the wrong way, maybe a step and back, then (sometimes) the turn back
                    pending = [turn, 0, 1, 5 - turn][: int(rng.integers(1, 5))]
                    pending += [5 - turn] if rng.random() < 0.5 else []
                else:
                    obs = {"fire_waypoint": waypoint.observe(env.core)}
                    pending = [int(expert_actions(obs["fire_waypoint"])[0])]
            a = pending.pop(0)
            lines.append(keys[a])
            session.handle_command({0: "forward", 1: "back", 2: "turn_left", 3: "turn_right", 4: "jump"}[a])
        summaries.append({"episode": k, "outcome": session.saved[-1].outcome, "steps": session.saved[-1].steps})
        lines.append(f"# -> {session.saved[-1].outcome} after {session.saved[-1].steps} steps")
        lines.append("n" if k + 1 < episodes else "q")
        session.handle_command("new" if k + 1 < episodes else "quit")
    return lines, summaries
