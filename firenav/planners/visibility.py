"""What an agent can see: a camera view cone with line of sight on the grid, plus a small sensing radius.

Used by the 'observed' knowledge mode: the agent's fire map holds, for every cell it has seen, the fire as it
was when last seen (cells never seen count as not burning; the floor plan itself is known).

Seen cells (on the agent's floor only; floors and ceilings block the view):
- camera: cells whose centre lies within `view_range` cells and within half the horizontal field of view
  (`camera_fov_deg`, the env's camera setting) of the heading, and whose line of sight from the agent's cell
  centre (Bresenham cells in between) crosses no wall or window (glass is opaque to a thermal camera at
  8-14 um: ../shared/reference/fire-and-safety.md); furniture and smoke do not block it (a thermal camera
  sees through smoke);
- sensing radius: every cell within Chebyshev distance `sense_radius` (radiant heat is felt all around).
"""

from __future__ import annotations

import math

import numpy as np

from firenav.world.visibility import mark_visible  # noqa: F401  (re-exported: the rule FireMemory applies)


class FireMemory:
    """The 'observed' fire map: last seen burn state of every cell (unseen cells: not burning)."""

    def __init__(self, kind: np.ndarray, fov_deg: float = 90.0, view_range: int = 20, sense_radius: int = 1) -> None:
        if not 0.0 < float(fov_deg) <= 360.0:
            raise ValueError(f"camera_fov_deg must be in (0, 360], got {fov_deg!r}")
        self.kind = np.ascontiguousarray(kind, np.uint8)
        self.cos_half = math.cos(math.radians(min(float(fov_deg), 359.999) / 2.0))
        self.view_range = int(view_range)
        self.sense_radius = int(sense_radius)
        self.belief = np.zeros(self.kind.shape, np.bool_)
        self.seen = np.zeros(self.kind.shape, np.bool_)
        self._now = np.zeros(self.kind.shape, np.bool_)

    def observe(self, pose: tuple[int, int, int, int], burning: np.ndarray) -> np.ndarray:
        """Look from `pose` at the true fire `burning` (bool [F, H, W]); returns the updated belief (a view)."""
        f, r, c, h = pose
        self._now[:] = False
        mark_visible(
            self.kind, int(f), int(r), int(c), int(h), self.cos_half, self.view_range, self.sense_radius, self._now
        )
        self.seen |= self._now
        self.belief[self._now] = burning[self._now]
        return self.belief
