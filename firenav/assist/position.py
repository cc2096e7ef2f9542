"""Position handling and its uncertainty: a reported fix (a cell, or metres from the floor's north-west corner,
with an uncertainty) becomes the cell and heading the assistant decides from.

- exact fixes snap into the nearest walkable cell within their uncertainty radius, or are flagged off the map /
  inside a wall (the last good fix is kept);
- a fix with an uncertainty goes through the histogram filter of `locate.PositionFilter`; its spread sets the
  "uncertain" flag (cues by landmark) and, above `AssistConfig.release_uncertainty_m` at 95 %, the release
  (the assistant stops directing);
- the heading is the reported one, or taken from the last one-cell move.

`PositionMixin` is one part of `firenav.assist.assistant.Assistant` (it reads and sets the assistant's state:
`cell`, `heading`, `locator`, `_uncertain`, `_released`, ...); split out of `assistant.py` (issue 28).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from firenav.assist.config import HEADINGS
from firenav.assist.cues import metres
from firenav.assist.schema import Hazard, HazardKind, Observation, PositionFix, PositionStatus
from firenav.world.cells import WALKABLE


class PositionMixin:
    """Fixes, the position filter and the heading (a part of `Assistant`)."""

    def _locate(self, obs: Observation, now: float) -> tuple[PositionFix, float]:
        """Take the observation's position and heading into the assistant's state: (the fix as used, seconds
        since the previous update, capped at 10 s)."""
        cfg = self.config
        dt = 0.0 if self.time_s is None else min(max(now - self.time_s, 0.0), 10.0)
        self.time_s = now if self.time_s is None else max(self.time_s, now)
        fix = self._fix(obs)
        if cfg.position_filter and obs.position.uncertainty_m > 0.0:
            fix = self._filtered(obs, fix)
        else:
            # an exact fix: the filter starts afresh from the next
            self.locator.p, self._uncertain, self._released = None, False, False
        h = self._heading(obs.heading)
        if fix.status in (PositionStatus.OK, PositionStatus.SNAPPED):
            if self.cell is not None and fix.cell != self.cell and h is None:
                h = _motion_heading(self.cell, fix.cell, self.heading)
            if self.cell is not None and fix.cell != self.cell:
                self._total_moves += 1
            self.cell = tuple(fix.cell)  # type: ignore[assignment]
        if h is not None:
            self.heading = h
        fix.heading = self._hname()
        self._moves.append((now, self._total_moves))
        while self._moves and now - self._moves[0][0] > cfg.pace_window_s:
            self._moves.popleft()
        return fix, dt

    def _position_hazards(self, fix: PositionFix) -> dict[tuple, Hazard]:
        """The hazards dict of this update, opened with the position's own warning when the fix is not plainly
        good (snapped, off the map, in a wall, or uncertain beyond `low_confidence_m`)."""
        hazards: dict[tuple, Hazard] = {}
        if fix.status != PositionStatus.OK or fix.uncertainty_m > self.config.low_confidence_m:
            msg = {
                PositionStatus.OFF_MAP: "Position is off the map: hold until the fix recovers",
                PositionStatus.IN_WALL: "Position is inside a wall: hold until the fix recovers",
                PositionStatus.SNAPPED: "Position snapped to the nearest walkable cell",
                PositionStatus.OK: f"Position uncertain to {metres(fix.uncertainty_m)}: follow the landmarks",
            }[fix.status]
            hazards[(HazardKind.POSITION, fix.status.value)] = Hazard(kind=HazardKind.POSITION, message=msg + ".")
        return hazards

    def _fix(self, obs: Observation) -> PositionFix:
        p = obs.position
        F, H, W = self.building.shape
        if p.row is not None:
            f, r, c = int(p.floor), int(p.row), int(p.col)
        else:
            f, r, c = int(p.floor), int(math.floor(p.y_m / self.cell_m)), int(math.floor(p.x_m / self.cell_m))
        unc = float(p.uncertainty_m)
        if not (0 <= f < F and 0 <= r < H and 0 <= c < W):
            return PositionFix(status=PositionStatus.OFF_MAP, cell=self.cell, heading=self._hname(), uncertainty_m=unc)
        if WALKABLE[self.kind[f, r, c]]:
            return PositionFix(status=PositionStatus.OK, cell=(f, r, c), heading=None, uncertainty_m=unc)
        rad = int(math.floor(unc / self.cell_m))
        if rad >= 1:
            r0, r1, c0, c1 = max(r - rad, 0), min(r + rad + 1, H), max(c - rad, 0), min(c + rad + 1, W)
            ys, xs = np.nonzero(WALKABLE[self.kind[f, r0:r1, c0:c1]])
            if len(ys):
                d2 = (ys + r0 - r) ** 2 + (xs + c0 - c) ** 2
                k = int(np.argmin(d2))
                if d2[k] <= rad * rad:
                    return PositionFix(
                        status=PositionStatus.SNAPPED,
                        cell=(f, int(ys[k] + r0), int(xs[k] + c0)),
                        heading=None,
                        uncertainty_m=unc,
                    )
        return PositionFix(status=PositionStatus.IN_WALL, cell=self.cell, heading=self._hname(), uncertainty_m=unc)

    def _hname(self) -> str | None:
        return None if self.heading is None else HEADINGS[self.heading]

    @staticmethod
    def _heading(value: Any) -> int | None:
        if value is None:
            return None
        if isinstance(value, str):
            return HEADINGS.index(value)
        return int(round(float(value) / 90.0)) % 4

    def _filtered(self, obs: Observation, fix: PositionFix) -> PositionFix:
        """A noisy fix through the histogram filter (`locate.PositionFilter`); sets the 'uncertain' flag."""
        p = obs.position
        if p.row is not None:
            x, y = (p.col + 0.5) * self.cell_m, (p.row + 0.5) * self.cell_m
        else:
            x, y = float(p.x_m), float(p.y_m)
        F = self.building.shape[0]
        if not 0 <= int(p.floor) < F:
            return fix
        h = self._heading(obs.heading)
        est = self.locator.update(int(p.floor), x, y, float(p.uncertainty_m), self.heading if h is None else h)
        if est is None:
            return fix
        cell, spread = est
        cfg = self.config
        self._uncertain = spread > cfg.uncertain_spread_m
        unc = float(p.uncertainty_m)
        if unc < self.locator.dropout_m:
            self._fix_unc_m = unc  # a dropout says nothing about the tracker's accuracy
        self._spread_m = max(spread, 0.5 * self._fix_unc_m)
        self._released = 2.0 * self._spread_m > cfg.release_uncertainty_m
        status = PositionStatus.OK if fix.status == PositionStatus.OK else PositionStatus.SNAPPED
        return PositionFix(status=status, cell=cell, heading=None, uncertainty_m=round(2.0 * spread, 1))


def _motion_heading(a: tuple[int, int, int], b: tuple[int, int, int], old: int | None) -> int | None:
    """The heading of a one-cell move a -> b (None if not a straight move on one floor)."""
    if a[0] != b[0]:
        return old
    dr, dc = b[1] - a[1], b[2] - a[2]
    if dr == 0 and dc == 0:
        return old
    if abs(dr) >= abs(dc):
        return 0 if dr < 0 else 2
    return 1 if dc > 0 else 3
