"""The agent's step kernel: move, check fire contact, advance the fire, check again, dose, reward.

Update order inside one agent step (every env of the batch at once, `prange` over envs):
  1. the agent acts (`firenav.world.motion.transition`; a blocked move is a bump and the agent stays);
  2. contact check: standing on, or jumping over, a burning cell ends the episode as "burnt";
     otherwise reaching the target ends it as "success" (the fire does not advance on that step);
  3. the fire advances `fire_steps_per_agent_step` fire steps (flare-ups included);
  4. contact check again (fire spreading onto the agent is "burnt");
  5. the heat dose (ISO 13571 convective FED) grows by the step's exposure at the agent's cell;
     FED >= 1 ends the episode as "incapacitated";
  6. the reward (`firenav.env.reward.step_reward`), then the step counter grows; reaching max_steps truncates
     the episode as "timeout".

The kernel reads and writes `BatchCore`'s arrays through a few named records (`Layout`, `FireArrays`,
`FireScratch`, `AgentArrays`, `StepParams`, `RewardParams`): typed tuples of arrays and scalars numba
passes by field name, built once per core over the same arrays.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from firenav._jit import batch_kernel
from firenav.env.outcomes import BURNT, INCAPACITATED, OUTCOME_NAMES, RUNNING, SUCCESS, TIMEOUT
from firenav.env.reward import RewardParams, step_reward
from firenav.fire import kernels as FK
from firenav.world.motion import (
    ACTION_NAMES,
    BACK,
    DC,
    DR,
    FORWARD,
    HEADING_NAMES,
    JUMP,
    TURN_LEFT,
    TURN_RIGHT,
    transition,
)

__all__ = [
    "ACTION_NAMES",
    "BACK",
    "BURNT",
    "DC",
    "DR",
    "FIRE_DISTANCE_CAP_CELLS",
    "FORWARD",
    "HEADING_NAMES",
    "INCAPACITATED",
    "JUMP",
    "OUTCOME_NAMES",
    "RUNNING",
    "SUCCESS",
    "S_BUMPS",
    "S_CONTACTS",
    "S_MOVES",
    "TIMEOUT",
    "TURN_LEFT",
    "TURN_RIGHT",
    "AgentArrays",
    "FireArrays",
    "FireScratch",
    "Layout",
    "RewardParams",
    "StepParams",
    "convective_fed_per_min",
    "nearest_fire_cells",
    "step_batch",
]

# stats columns (AgentArrays.stats)
S_MOVES = 0
S_BUMPS = 1
S_CONTACTS = 2

FIRE_DISTANCE_CAP_CELLS = 10


class Layout(NamedTuple):
    """Static per episode, [B, F, H, W] each."""

    kind: np.ndarray
    """uint8 cell kinds."""
    nbr: np.ndarray
    """uint16 neighbour masks (`fire.kernels.neighbour_masks`)."""
    dist: np.ndarray
    """int32 geodesic moves to the target, ignoring fire (`UNREACHABLE` where unreachable)."""


class FireArrays(NamedTuple):
    """The fire of every env (what `fire.kernels.advance_one` steps)."""

    fuel: np.ndarray
    """float32 [B, F, H, W] MJ left."""
    burn: np.ndarray
    """uint8 [B, F, H, W] UNBURNT / BURNING / BURNT_OUT."""
    temp: np.ndarray
    """float32 [B, F, H, W] gas temperature, deg C."""
    smoke: np.ndarray
    """float32 [B, F, H, W] extinction coefficient, 1/m."""
    keys: np.ndarray
    """uint64 [B] episode keys of the counter-based draws."""
    fire_t: np.ndarray
    """int64 [B] fire steps run so far (warm-up included)."""
    coverage: np.ndarray
    """float64 [B] requested coverage (spread stops at it)."""
    flareups: np.ndarray
    """int64 [B, K, 5] flare-up rows (fire step, floor, row, col, radius)."""
    n_flareups: np.ndarray
    """int64 [B] rows of `flareups` in use."""
    coverage_now: np.ndarray
    """float64 [B] burning fraction of floor area now."""


class FireScratch(NamedTuple):
    """Old-state copies of one fire step, one [F, H, W] slice per thread chunk (not per env)."""

    burn: np.ndarray
    temp: np.ndarray
    smoke: np.ndarray


class AgentArrays(NamedTuple):
    """The agent of every env and what its last step produced."""

    pos: np.ndarray
    """int64 [B, 3] floor, row, col."""
    heading: np.ndarray
    """int64 [B] 0 N, 1 E, 2 S, 3 W."""
    target: np.ndarray
    """int64 [B, 3] the target cell."""
    t: np.ndarray
    """int64 [B] agent steps taken."""
    heat_dose: np.ndarray
    """float64 [B] accumulated convective FED."""
    outcome: np.ndarray
    """int8 [B] outcome code (`env.outcomes`)."""
    reward: np.ndarray
    """float64 [B] reward of the last step."""
    stats: np.ndarray
    """int64 [B, 3] moves, bumps, fire contacts (S_* columns)."""
    fire_dist: np.ndarray
    """float64 [B] cells to the nearest burning cell (capped at FIRE_DISTANCE_CAP_CELLS)."""
    trail: np.ndarray
    """bool [B, F, H, W] cells visited this episode."""


class StepParams(NamedTuple):
    """Constants of the step, the same for every env of a core."""

    fire_steps: int
    """Fire steps per agent step."""
    max_steps: int
    """Agent steps before truncation."""
    cell_area_m2: float
    """Floor area of one cell."""
    dose_min_per_step: float
    """Minutes of exposure per agent step (the FED rate is per minute)."""
    fire: np.ndarray
    """float64 `FireParams.as_array()` (read through `fire.kernels.P_*`)."""


@nb.njit(cache=True, nogil=True, inline="always")
def convective_fed_per_min(temp_c: float) -> float:
    """1 / t_conv, per minute: ISO 13571 convective heat, t_conv = 4.1e8 T^-3.61 min (clothed)."""
    if temp_c <= 20.0:
        temp_c = 20.0
    return temp_c**3.61 / 4.1e8


@nb.njit(cache=True, nogil=True)
def nearest_fire_cells(burn: np.ndarray, f: int, r: int, c: int, cap: int) -> float:
    """Euclidean distance in cells to the nearest burning cell on floor f within `cap`, else cap."""
    nh, nw = burn.shape[1], burn.shape[2]
    best = float(cap) * float(cap)
    for r1 in range(max(r - cap, 0), min(r + cap + 1, nh)):
        for c1 in range(max(c - cap, 0), min(c + cap + 1, nw)):
            if burn[f, r1, c1] == FK.BURNING:
                d = float((r1 - r) * (r1 - r) + (c1 - c) * (c1 - c))
                if d < best:
                    best = d
    return np.sqrt(best)


@nb.njit(cache=True, nogil=True, inline="always")
def _geo(dist: np.ndarray, f: int, r: int, c: int) -> float:
    d = dist[f, r, c]
    return float(d) if d < 2**30 else -1.0


def _step_batch_py(
    actions: np.ndarray,
    active: np.ndarray,
    layout: Layout,
    fire: FireArrays,
    scratch: FireScratch,
    agent: AgentArrays,
    params: StepParams,
    rp: RewardParams,
) -> None:
    """Advance every env with active[b] by one agent step (see the module docstring for the order).

    scratch holds one fire scratch per chunk (`scratch.burn.shape[0]` chunks, as many as numba threads): chunk
    w steps the contiguous block of envs [w B / chunks, (w + 1) B / chunks) with scratch w, so no two threads
    ever share one. Contiguous, not interleaved: with envs w, w + chunks, ... neighbouring envs' per-env
    fields (pos, reward, t, ...) share cache lines across threads, and that false sharing made the threaded
    kernel only 1.3x faster than the serial one on 2 cores (2.1x with blocks).
    """
    # The records cross into numba as plain tuples and get their names back here: numba's dispatcher types a
    # plain tuple in C but a named tuple in Python, about 4 us more per call (measured), i.e. 7 % of a step.
    layout = Layout(*layout)
    fire = FireArrays(*fire)
    scratch = FireScratch(*scratch)
    agent = AgentArrays(*agent)
    params = StepParams(*params)
    rp = RewardParams(*rp)
    nchunk = scratch.burn.shape[0]
    for w in nb.prange(nchunk):
        for b in range(w * actions.shape[0] // nchunk, (w + 1) * actions.shape[0] // nchunk):
            if active[b]:
                _step_one(b, w, actions[b], layout, fire, scratch, agent, params, rp)


@nb.njit(cache=True, nogil=True)
def _step_one(
    b: int,
    w: int,
    a: int,
    layout: Layout,
    fire: FireArrays,
    scratch: FireScratch,
    agent: AgentArrays,
    params: StepParams,
    rp: RewardParams,
) -> None:
    """One agent step of env b (with thread chunk w's scratch)."""
    kb = layout.kind[b]
    pos = agent.pos
    f0, r0, c0 = pos[b, 0], pos[b, 1], pos[b, 2]
    d_prev = _geo(layout.dist[b], f0, r0, c0)
    # 1. act
    f, r, c, h, jr, jc, ok = transition(kb, f0, r0, c0, agent.heading[b], a)
    bumped = not ok
    if ok and a != TURN_LEFT and a != TURN_RIGHT:
        agent.stats[b, S_MOVES] += 1
    pos[b, 0], pos[b, 1], pos[b, 2] = f, r, c
    agent.heading[b] = h
    agent.trail[b, f, r, c] = True
    if bumped:
        agent.stats[b, S_BUMPS] += 1
    # 2. contact / target; 3. the fire advances; 4. contact; 5. dose
    burn = fire.burn
    res = RUNNING
    dose_gain = 0.0
    if burn[b, f, r, c] == FK.BURNING or (jr >= 0 and burn[b, f, jr, jc] == FK.BURNING):
        res = BURNT
    elif f == agent.target[b, 0] and r == agent.target[b, 1] and c == agent.target[b, 2]:
        res = SUCCESS
    else:
        fire.fire_t[b], fire.coverage_now[b] = FK.advance_one(
            kb,
            layout.nbr[b],
            fire.fuel[b],
            burn[b],
            fire.temp[b],
            fire.smoke[b],
            scratch.burn[w],
            scratch.temp[w],
            scratch.smoke[w],
            fire.keys[b],
            fire.fire_t[b],
            params.fire_steps,
            fire.coverage[b],
            params.cell_area_m2,
            params.fire,
            fire.flareups[b],
            fire.n_flareups[b],
            fire.coverage_now[b],
        )
        if burn[b, f, r, c] == FK.BURNING:
            res = BURNT
        else:
            dose_gain = convective_fed_per_min(fire.temp[b, f, r, c]) * params.dose_min_per_step
            agent.heat_dose[b] += dose_gain
            if agent.heat_dose[b] >= 1.0:
                res = INCAPACITATED
    if res == BURNT:
        agent.stats[b, S_CONTACTS] += 1
    # 6. reward, step counter, truncation
    fd = nearest_fire_cells(burn[b], f, r, c, FIRE_DISTANCE_CAP_CELLS)
    agent.fire_dist[b] = fd
    agent.reward[b] = step_reward(rp, res, bumped, dose_gain, d_prev, _geo(layout.dist[b], f, r, c), fd)
    agent.t[b] += 1
    if res == RUNNING and agent.t[b] >= params.max_steps:
        res = TIMEOUT
    agent.outcome[b] = res


#: call as step_batch(B, actions, active, layout, fire, scratch, agent, params, reward_params), each record as a
#: plain tuple in its field order (`BatchCore.step` does): threads for large batches, the calling thread for
#: small ones
step_batch = batch_kernel(_step_batch_py)
