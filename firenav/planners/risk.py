"""Risk-aware entry costs: hotter cells and cells near fire cost more than one step.

cost(cell) = dose_weight * dFED(T) + near_weight * (R + 1 - d) / R   for fire distance d in 1..R, else 0 for
the second term, added to the unit step cost. dFED(T) is the ISO 13571 convective fractional effective dose
one agent step at gas temperature T adds (t_conv = 4.1e8 T^-3.61 min, clothed: ../shared/reference/
fire-and-safety.md, "Heat exposure and tenability"), the same dose the env accumulates. d is the number of
gas-open 4-neighbour steps (stairs links included) to the nearest burning cell: fire spreads to neighbours
with probability about 0.08 per burning neighbour per second (`FireParams.spread_prob`), so cells next to
the front are likely to be burning by the time the agent gets there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from firenav.env.kernels import convective_fed_per_min
from firenav.world.cells import OPEN_TO_GAS
from firenav.world.motion import DC as _DC
from firenav.world.motion import DR as _DR
from firenav.world.motion import stairs_partner

_OPEN = OPEN_TO_GAS.copy()


@nb.njit(cache=True, nogil=True)
def fire_distance(kind: np.ndarray, burning: np.ndarray, radius: int) -> np.ndarray:
    """int32 [F, H, W]: gas-open steps to the nearest burning cell, capped at radius + 1."""
    nf, nh, nw = kind.shape
    out = np.full(kind.shape, radius + 1, np.int32)
    queue = np.empty(kind.size, np.int64)
    tail = 0
    for f in range(nf):
        for r in range(nh):
            for c in range(nw):
                if burning[f, r, c]:
                    out[f, r, c] = 0
                    queue[tail] = (f * nh + r) * nw + c
                    tail += 1
    head = 0
    while head < tail:
        idx = queue[head]
        head += 1
        f = idx // (nh * nw)
        r = (idx // nw) % nh
        c = idx % nw
        d = out[f, r, c] + 1
        if d > radius:
            continue
        for h in range(5):
            f1, r1, c1 = f, r, c
            if h < 4:
                r1 = r + _DR[h]
                c1 = c + _DC[h]
                if r1 < 0 or r1 >= nh or c1 < 0 or c1 >= nw:
                    continue
            else:
                f1 = stairs_partner(kind, f, r, c)
                if f1 < 0:
                    continue
            if _OPEN[kind[f1, r1, c1]] and out[f1, r1, c1] > d:
                out[f1, r1, c1] = d
                queue[tail] = (f1 * nh + r1) * nw + c1
                tail += 1
    return out


@nb.njit(cache=True, nogil=True)
def _risk(
    temp: np.ndarray,
    fdist: np.ndarray,
    dose_w: float,
    dose_min_per_step: float,
    near_w: float,
    radius: int,
    out: np.ndarray,
) -> None:
    t = temp.reshape(-1)
    d = fdist.reshape(-1)
    for i in range(out.shape[0]):
        x = dose_w * convective_fed_per_min(t[i]) * dose_min_per_step
        di = d[i]
        if 1 <= di <= radius:
            x += near_w * (radius + 1 - di) / radius
        out[i] = x


@dataclass(frozen=True)
class RiskWeights:
    """Weights of the risk-aware entry cost."""

    dose_weight: float = 400.0
    """Extra steps per unit of heat dose (FED 1 incapacitates: a full dose costs as much as a long episode)."""
    near_weight: float = 4.0
    """Extra steps for entering a cell right next to fire, falling linearly to near_weight / radius at radius."""
    radius: int = 3
    """Cells (gas-open steps) within which nearness to fire costs."""


def risk_costs(
    kind: np.ndarray,
    burning: np.ndarray,
    temp: np.ndarray,
    dose_min_per_step: float,
    weights: RiskWeights = RiskWeights(),
) -> np.ndarray:
    """float64 [cells]: extra entry cost per cell (>= 0) from temperature and nearness to fire."""
    fd = fire_distance(
        np.ascontiguousarray(kind, np.uint8), np.ascontiguousarray(burning, np.bool_), int(weights.radius)
    )
    out = np.empty(kind.size, np.float64)
    _risk(
        np.ascontiguousarray(temp),
        fd,
        float(weights.dose_weight),
        float(dose_min_per_step),
        float(weights.near_weight),
        int(weights.radius),
        out,
    )
    return out
