"""The reward stage: what one agent step earns, from what happened in it.

The step kernel (`firenav.env.kernels`) decides what happened (bump, outcome, heat dose gained, distances)
and calls `step_reward` once per env and step; change the reward here. The weights come from
`firenav.env.config.RewardConfig` as a `RewardParams` record (numba reads it by field name).

The paper's reward is sparse: +10 at the target, -10 on fire (reference: the seed paper, section on rewards).
The shaping terms are all 0 by default:
- `step_cost` every step and `bump_cost` for a blocked move or jump;
- `heat_dose_coef` x the ISO 13571 convective FED gained in the step (reference: fire-and-safety.md);
- `progress_coef` x (geodesic distance before - after): potential-based shaping, which leaves the optimal
  policy unchanged (Ng, Harada & Russell 1999, with gamma = 1);
- up to `near_fire_coef` when fire is closer than `near_fire_radius` cells, growing linearly towards it.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb

from firenav.env.outcomes import BURNT, INCAPACITATED, SUCCESS


class RewardParams(NamedTuple):
    """The reward weights as the kernel reads them (fields and order as `RewardConfig`'s)."""

    target_reward: float
    fire_reward: float
    incapacitated_reward: float
    step_cost: float
    bump_cost: float
    progress_coef: float
    near_fire_coef: float
    near_fire_radius: float
    heat_dose_coef: float


@nb.njit(cache=True, nogil=True)
def step_reward(
    rp: RewardParams,
    outcome: int,
    bumped: bool,
    dose_gain: float,
    dist_before: float,
    dist_after: float,
    fire_cells: float,
) -> float:
    """The reward of one agent step.

    outcome: the step's outcome code before truncation (RUNNING, SUCCESS, BURNT or INCAPACITATED; a timeout
    earns nothing of its own). dose_gain: FED gained in the step (0 when the step ended before the dose).
    dist_before / dist_after: geodesic moves to the target before / after the step (-1: unreachable).
    fire_cells: distance in cells to the nearest burning cell (capped).
    The terms are summed in this order (the float64 sum is part of what the tests compare bit for bit).
    """
    rew = 0.0
    if bumped:
        rew -= rp.bump_cost
    rew -= rp.step_cost
    rew -= rp.heat_dose_coef * dose_gain
    if outcome == BURNT:
        rew += rp.fire_reward
    elif outcome == SUCCESS:
        rew += rp.target_reward
    elif outcome == INCAPACITATED:
        rew += rp.incapacitated_reward
    if rp.progress_coef != 0.0 and dist_before >= 0.0 and dist_after >= 0.0:
        rew += rp.progress_coef * (dist_before - dist_after)
    if rp.near_fire_coef != 0.0 and fire_cells < rp.near_fire_radius:
        rew -= rp.near_fire_coef * (rp.near_fire_radius - fire_cells) / rp.near_fire_radius
    return rew
