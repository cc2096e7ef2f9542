"""Turn a state-graph path into the env's five actions and hand them out one step at a time."""

from __future__ import annotations

import numpy as np

from firenav.planners.graph import StateGraph


def path_actions(graph: StateGraph, states: np.ndarray) -> np.ndarray:
    """int8 [L]: the action leading from states[i] to states[i + 1] (a repeated state: a bumping action)."""
    states = np.asarray(states, dtype=np.int64)
    out = np.empty(max(len(states) - 1, 0), np.int8)
    for i in range(len(out)):  # one lookup per path step, not per cell
        out[i] = graph.edge_action(int(states[i]), int(states[i + 1]))
    return out


class PathFollower:
    """Follows a planned path; `action(state)` gives the next action while the agent is on the path."""

    def __init__(self, graph: StateGraph, states: np.ndarray, actions: np.ndarray | None = None) -> None:
        self.graph = graph
        self.states = np.asarray(states, dtype=np.int64)
        self.actions = path_actions(graph, self.states) if actions is None else np.asarray(actions, dtype=np.int8)
        if len(self.actions) != max(len(self.states) - 1, 0):
            raise ValueError("a path of L + 1 states needs L actions")
        self.i = 0

    @property
    def done(self) -> bool:
        return self.i >= len(self.actions)

    def on_path(self, state: int) -> bool:
        """Whether `state` is where the path expects the agent now."""
        return self.i < len(self.states) and int(self.states[self.i]) == int(state)

    def action(self, state: int) -> int | None:
        """The next action from `state`, or None when the path is finished or the agent is off it."""
        if self.done or not self.on_path(state):
            return None
        a = int(self.actions[self.i])
        self.i += 1
        return a
