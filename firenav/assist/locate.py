"""Where is the person when the position is noisy? A histogram filter over the plan's walkable cells.

Indoor positioning has no GPS: trackers drift and drop out (NIST PSCR: under 3 m at 95 % without beacons is the
target; ../shared/reference/firefighter-guidance.md, learning-beyond-the-teacher.md). The assistant therefore
does not take a noisy fix as the cell: it keeps a probability per walkable cell of the reported floor (the floor
is taken as known, e.g. from a barometric altimeter: an assumption), moves it with what a person can do in one
update (stay, or one cell, most likely ahead; walls stop it), weighs it by the fix's Gaussian likelihood
(sigma = uncertainty_m / 2, the reported radius read as 2 sigma), and answers the most likely cell with the
spread of the belief. A fix whose uncertainty is `dropout_m` or more is a dropout: prediction only.
All array work is vectorised numpy over one floor (no per-cell Python).
"""

from __future__ import annotations

import math

import numpy as np

from firenav.world.building import Building
from firenav.world.cells import WALKABLE
from firenav.world.motion import DC, DR

#: move probabilities per update for a person facing a known heading (assumption: a walking pace of about
#: 0.8 m/s, one update per second, mostly forwards)
P_STAY, P_AHEAD, P_OTHER = 0.2, 0.65, 0.05


def _shift(a: np.ndarray, dr: int, dc: int) -> np.ndarray:
    """a [H, W] moved by (dr, dc) cells, zero-filled (out[r + dr, c + dc] = a[r, c])."""
    out = np.zeros_like(a)
    H, W = a.shape
    out[max(dr, 0) : H + min(dr, 0), max(dc, 0) : W + min(dc, 0)] = a[
        max(-dr, 0) : H + min(-dr, 0), max(-dc, 0) : W + min(-dc, 0)
    ]
    return out


class PositionFilter:
    """`update(floor, x_m, y_m, uncertainty_m, heading)` -> ((floor, row, col), spread_m) or None (no fix yet)."""

    def __init__(self, building: Building, dropout_m: float = 25.0) -> None:
        self.walk = WALKABLE[np.asarray(building.kind)].astype(np.float64)  # [F, H, W]
        self.cell_m = float(building.cell_m)
        self.dropout_m = float(dropout_m)
        _, H, W = self.walk.shape
        self.rr, self.cc = np.meshgrid(
            (np.arange(H) + 0.5) * self.cell_m, (np.arange(W) + 0.5) * self.cell_m, indexing="ij"
        )
        # can_move[f][d]: walkable cells whose neighbour at heading d is walkable
        self.can_move = [
            [self.walk[f] * _shift(self.walk[f], -int(DR[d]), -int(DC[d])) for d in range(4)]
            for f in range(self.walk.shape[0])
        ]
        self.floor: int | None = None
        self.p: np.ndarray | None = None

    def _likelihood(self, f: int, x: float, y: float, unc: float) -> np.ndarray:
        sigma = max(unc / 2.0, 0.5 * self.cell_m)
        d2 = (self.rr - y) ** 2 + (self.cc - x) ** 2
        return np.exp(-d2 / (2.0 * sigma * sigma)) * self.walk[f]

    def _predict(self, f: int, heading: int | None) -> None:
        p = self.p
        q = P_STAY * p
        for d in range(4):
            if heading is None:
                w = (1.0 - P_STAY) / 4.0
            else:
                w = P_AHEAD if d == heading else P_OTHER
            mv = p * self.can_move[f][d]
            q += w * _shift(mv, int(DR[d]), int(DC[d])) + w * (p - mv)  # a wall stops the move
        self.p = q

    def update(
        self, floor: int, x_m: float, y_m: float, uncertainty_m: float, heading: int | None
    ) -> tuple[tuple[int, int, int], float] | None:
        f = int(floor)
        fix = uncertainty_m < self.dropout_m
        if self.p is None or self.floor != f:
            if not fix:
                return None
            self.floor, self.p = f, self._likelihood(f, x_m, y_m, uncertainty_m)
        else:
            self._predict(f, heading)
            if fix:
                self.p = self.p * self._likelihood(f, x_m, y_m, uncertainty_m)
        total = float(self.p.sum())
        if not total > 1e-300:
            if not fix:
                return None
            self.p = self._likelihood(f, x_m, y_m, uncertainty_m)
            total = float(self.p.sum())
            if not total > 1e-300:
                return None
        self.p /= total
        k = int(np.argmax(self.p))
        r, c = divmod(k, self.p.shape[1])
        d2 = (self.rr - self.rr[r, c]) ** 2 + (self.cc - self.cc[r, c]) ** 2
        spread = math.sqrt(float((self.p * d2).sum()))
        return (f, r, c), spread
