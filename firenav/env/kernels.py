"""The agent's step kernel: move, check fire contact, advance the fire, check again, dose, reward.

Update order inside one agent step (every env of the batch at once, `prange` over envs):
  1. the agent acts (move / turn / jump; a blocked move is a bump and the agent stays);
  2. contact check: standing on, or jumping over, a burning cell ends the episode as "burnt";
     otherwise reaching the target ends it as "success" (the fire does not advance on that step);
  3. the fire advances `fire_steps_per_agent_step` fire steps (flare-ups included);
  4. contact check again (fire spreading onto the agent is "burnt");
  5. the heat dose (ISO 13571 convective FED) grows by the step's exposure at the agent's cell;
     FED >= 1 ends the episode as "incapacitated";
  6. the step counter grows; reaching max_steps truncates the episode as "timeout".
"""

from __future__ import annotations

import numba as nb
import numpy as np

from firenav._jit import batch_kernel
from firenav.fire import kernels as FK
from firenav.world.cells import WALKABLE, CellKind

RUNNING = np.int8(0)
SUCCESS = np.int8(1)
BURNT = np.int8(2)
INCAPACITATED = np.int8(3)
TIMEOUT = np.int8(4)
OUTCOME_NAMES = (None, "success", "burnt", "incapacitated", "timeout")

FORWARD, BACK, TURN_LEFT, TURN_RIGHT, JUMP = 0, 1, 2, 3, 4
ACTION_NAMES = ("forward", "back", "turn_left", "turn_right", "jump")
HEADING_NAMES = ("N", "E", "S", "W")

# reward parameter indices (EnvConfig.reward_array)
R_TARGET = 0
R_FIRE = 1
R_INCAP = 2
R_STEP = 3
R_BUMP = 4
R_PROGRESS = 5
R_NEAR_FIRE = 6
R_NEAR_RADIUS = 7
R_DOSE = 8

# stats columns
S_MOVES = 0
S_BUMPS = 1
S_CONTACTS = 2

FIRE_DISTANCE_CAP_CELLS = 10

_WALK = WALKABLE.copy()
_UP = np.uint8(CellKind.STAIRS_UP)
_DOWN = np.uint8(CellKind.STAIRS_DOWN)
_FURN = np.uint8(CellKind.FURNITURE)
DR = np.array([-1, 0, 1, 0], dtype=np.int64)
DC = np.array([0, 1, 0, -1], dtype=np.int64)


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
    actions, active, kind, nbr, dist, fuel, burn, temp, smoke, sb, st, ss, keys, fire_t, coverage, flareups, n_flareups,
    pos, heading, target, t, heat_dose, outcome, reward, stats, fire_dist, coverage_now, trail,
    k_fire, max_steps, cell_area_m2, fire_p, rp, dose_min_per_step,
):
    """Advance every active env by one agent step (see module docstring for the order).

    sb / st / ss hold one fire scratch per chunk (`sb.shape[0]` chunks, as many as numba threads): chunk w
    steps the contiguous block of envs [w B / chunks, (w + 1) B / chunks) with scratch w, so no two threads
    ever share one. Contiguous, not interleaved: with envs w, w + chunks, ... neighbouring envs' per-env
    fields (pos, reward, t, ...) share cache lines across threads, and that false sharing made the threaded
    kernel only 1.3x faster than the serial one on 2 cores (2.1x with blocks).
    """
    nchunk = sb.shape[0]
    for w in nb.prange(nchunk):
        for b in range(w * actions.shape[0] // nchunk, (w + 1) * actions.shape[0] // nchunk):
            if not active[b]:
                continue
            _step_one(
                b, w, actions, kind, nbr, dist, fuel, burn, temp, smoke, sb, st, ss, keys, fire_t, coverage, flareups,
                n_flareups, pos, heading, target, t, heat_dose, outcome, reward, stats, fire_dist, coverage_now, trail,
                k_fire, max_steps, cell_area_m2, fire_p, rp, dose_min_per_step,
            )


@nb.njit(cache=True, nogil=True)
def _step_one(
    b, w, actions, kind, nbr, dist, fuel, burn, temp, smoke, sb, st, ss, keys, fire_t, coverage, flareups, n_flareups,
    pos, heading, target, t, heat_dose, outcome, reward, stats, fire_dist, coverage_now, trail,
    k_fire, max_steps, cell_area_m2, fire_p, rp, dose_min_per_step,
):
    if True:
        kb = kind[b]
        a = actions[b]
        f, r, c = pos[b, 0], pos[b, 1], pos[b, 2]
        h = heading[b]
        d_prev = _geo(dist[b], f, r, c)
        rew = 0.0
        bumped = False
        jr, jc = -1, -1
        nh, nw = kb.shape[1], kb.shape[2]
        if a == FORWARD or a == BACK:
            s = 1 if a == FORWARD else -1
            r1 = r + s * DR[h]
            c1 = c + s * DC[h]
            if 0 <= r1 < nh and 0 <= c1 < nw and _WALK[kb[f, r1, c1]]:
                r, c = r1, c1
                stats[b, S_MOVES] += 1
            else:
                bumped = True
        elif a == TURN_LEFT:
            h = (h + 3) % 4
        elif a == TURN_RIGHT:
            h = (h + 1) % 4
        else:  # JUMP
            k = kb[f, r, c]
            r1 = r + DR[h]
            c1 = c + DC[h]
            r2 = r1 + DR[h]
            c2 = c1 + DC[h]
            if k == _UP and f + 1 < kb.shape[0] and kb[f + 1, r, c] == _DOWN:
                f += 1
                stats[b, S_MOVES] += 1
            elif k == _DOWN and f >= 1 and kb[f - 1, r, c] == _UP:
                f -= 1
                stats[b, S_MOVES] += 1
            elif (
                0 <= r2 < nh and 0 <= c2 < nw and kb[f, r1, c1] == _FURN and _WALK[kb[f, r2, c2]]
            ):
                jr, jc = r1, c1
                r, c = r2, c2
                stats[b, S_MOVES] += 1
            else:
                bumped = True
        pos[b, 0], pos[b, 1], pos[b, 2] = f, r, c
        heading[b] = h
        trail[b, f, r, c] = True
        if bumped:
            stats[b, S_BUMPS] += 1
            rew -= rp[R_BUMP]
        rew -= rp[R_STEP]
        res = RUNNING
        if burn[b, f, r, c] == FK.BURNING or (jr >= 0 and burn[b, f, jr, jc] == FK.BURNING):
            res = BURNT
        elif f == target[b, 0] and r == target[b, 1] and c == target[b, 2]:
            res = SUCCESS
        else:
            fire_t[b], coverage_now[b] = FK.advance_one(
                kb, nbr[b], fuel[b], burn[b], temp[b], smoke[b], sb[w], st[w], ss[w], keys[b], fire_t[b], k_fire,
                coverage[b], cell_area_m2, fire_p, flareups[b], n_flareups[b], coverage_now[b],
            )
            if burn[b, f, r, c] == FK.BURNING:
                res = BURNT
            else:
                inc = convective_fed_per_min(temp[b, f, r, c]) * dose_min_per_step
                heat_dose[b] += inc
                rew -= rp[R_DOSE] * inc
                if heat_dose[b] >= 1.0:
                    res = INCAPACITATED
        if res == BURNT:
            stats[b, S_CONTACTS] += 1
            rew += rp[R_FIRE]
        elif res == SUCCESS:
            rew += rp[R_TARGET]
        elif res == INCAPACITATED:
            rew += rp[R_INCAP]
        d_new = _geo(dist[b], f, r, c)
        if rp[R_PROGRESS] != 0.0 and d_prev >= 0.0 and d_new >= 0.0:
            rew += rp[R_PROGRESS] * (d_prev - d_new)  # potential-based (Ng et al. 1999) with gamma = 1
        fd = nearest_fire_cells(burn[b], f, r, c, FIRE_DISTANCE_CAP_CELLS)
        fire_dist[b] = fd
        if rp[R_NEAR_FIRE] != 0.0 and fd < rp[R_NEAR_RADIUS]:
            rew -= rp[R_NEAR_FIRE] * (rp[R_NEAR_RADIUS] - fd) / rp[R_NEAR_RADIUS]
        t[b] += 1
        if res == RUNNING and t[b] >= max_steps:
            res = TIMEOUT
        outcome[b] = res
        reward[b] = rew


#: call as step_batch(B, *args): threads for large batches, the calling thread for small ones
step_batch = batch_kernel(_step_batch_py)
