"""Numba kernels of the wildland fire: spread by arrival times on a 16-direction grid, heat and smoke drifting
downwind, and the agent's step on terrain.

Spread: states no fuel / unburnt / burning / burnt out (after Alexandridis et al. 2008, Applied Mathematics and
Computation 204:191), but instead of a per-step ignition probability the kernel keeps continuous arrival times,
a discrete Huygens construction (minimum travel time, as Finney's 2002 MTT, Can. J. For. Res. 32:1420): the fire
reaches cell i from its ignited neighbour j at t_ign(j) + tt(j -> i), with tt the travel time along the segment
between their centres at the rates of Behave's fire ellipse of each cell in that direction
(`scenario.travel_times`), and i ignites at the first fire step whose end passes its earliest arrival, keeping
that arrival time. The neighbours are the Moore 8 and the 8 knight moves (2, 1) (16 directions, 18-27 degrees
apart), so a point ignition grows into the ellipse sampled at 16 directions; a knight move passes only where
both cells it crosses can burn. A straight front advances at exactly the model's rate (arrival times carry
sub-step precision) as long as no rate exceeds one cell per fire step; the randomness (fuel heterogeneity,
ignition points, spot fires) comes from the episode seed, so an episode's fire is reproducible and never reads
the agent.

A burning cell burns for the time its front takes to cross it plus the fuel's flame residence time, then
burns out. Heat (an exposure temperature at head height) and smoke (extinction coefficient, 1/m) diffuse,
drift downwind by first-order upwind advection, and relax to ambient; every update is a convex combination
(checked in `WildfireParams`), so temperatures stay in [ambient, flame] and smoke in [0, smoke_max].
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from firenav._jit import batch_kernel
from firenav.env import kernels as AK
from firenav.env.kernels import AgentArrays, Layout  # by name: numba's parfor lowering looks them up here
from firenav.env.reward import RewardParams, step_reward
from firenav.fire.kernels import BURNING, BURNT_OUT, UNBURNT
from firenav.world.motion import transition

#: the 16 spread directions (row, col) from a burning cell to the neighbour it ignites: the Moore 8 (N, NE, E, SE,
#: S, SW, W, NW), then the 8 knight moves clockwise from NNE
OFF_R = np.array([-1, -1, 0, 1, 1, 1, 0, -1, -2, -1, 1, 2, 2, 1, -1, -2], dtype=np.int64)
OFF_C = np.array([0, 1, 1, 1, 0, -1, -1, -1, 1, 2, 2, 1, -1, -2, -2, -1], dtype=np.int64)
N_DIR = 16
N_MOORE = 8
DIST_CELLS = np.sqrt(OFF_R.astype(np.float64) ** 2 + OFF_C.astype(np.float64) ** 2)
# the two cells a knight move crosses (offsets from its source): both must be able to burn for fire to pass
_SR, _SC = np.sign(OFF_R), np.sign(OFF_C)
MID1_R = np.where(np.abs(OFF_R) == 2, _SR, 0).astype(np.int64)
MID1_C = np.where(np.abs(OFF_R) == 2, 0, _SC).astype(np.int64)
MID2_R = _SR.astype(np.int64)
MID2_C = _SC.astype(np.int64)

# indices into WildfireParams.kernel_array()
Q_DT_S = 0
Q_AMBIENT_C = 1
Q_FLAME_C = 2
Q_FLAME_HEATING = 3
Q_HEAT_DIFFUSION = 4
Q_HEAT_LOSS = 5
Q_SMOKE_DIFFUSION = 6
Q_SMOKE_DECAY = 7
Q_SMOKE_MAX = 8
Q_ADV_ROW = 9  # signed fraction of a cell the air moves per transport sub-step along rows (+: southwards)
Q_ADV_COL = 10  # ... along columns (+: eastwards)
Q_SUBSTEPS = 11
NUM_Q = 12

SMOKE_FLOOR_PER_M = 1e-6


@nb.njit(cache=True, nogil=True)
def _ignite(r, c, t_ign_val, cross_s, burn, t_ign, t_out, resid, newbuf, n_new):
    burn[r, c] = BURNING
    t_ign[r, c] = t_ign_val
    t_out[r, c] = t_ign_val + cross_s + resid[r, c]
    newbuf[n_new] = r * burn.shape[1] + c
    return n_new + 1


@nb.njit(cache=True, nogil=True, inline="always")
def _passes(d, r, c, allow):
    """Fire from (r, c) can take direction d: a Moore step, or a knight move whose two crossed cells can burn."""
    return d < N_MOORE or (allow[r + MID1_R[d], c + MID1_C[d]] and allow[r + MID2_R[d], c + MID2_C[d]])


@nb.njit(cache=True, nogil=True)
def push_arrivals(r, c, burn, t_ign, arr, arr_tt, tt, allow, t_from=-np.inf):
    """Offer the fire of ignited cell (r, c), from time max(t_ign, t_from), to its 16 neighbours (their earliest
    arrival time, and the time that front takes to cross one cell length)."""
    nh, nw = burn.shape
    t0 = max(t_ign[r, c], t_from)
    for d in range(N_DIR):
        r1 = r + OFF_R[d]
        c1 = c + OFF_C[d]
        if 0 <= r1 < nh and 0 <= c1 < nw and burn[r1, c1] == UNBURNT and allow[r1, c1] and _passes(d, r, c, allow):
            a = t0 + tt[d, r1, c1]
            if a < arr[r1, c1]:
                arr[r1, c1] = a
                arr_tt[r1, c1] = tt[d, r1, c1] / DIST_CELLS[d]


@nb.njit(cache=True, nogil=True)
def rearm(burn, t_ign, arr, arr_tt, tt, allow, cells, now):
    """Fire that reached the edge of `cells` (flat indices, now burnable again) arrives into them from `now` on:
    their arrivals are reset and every ignited cell in reach offers its fire again, no earlier than `now`."""
    nh, nw = burn.shape
    for i in cells:
        arr.flat[i] = np.inf
    for i in cells:
        r, c = i // nw, i % nw
        for d in range(N_DIR):
            r0 = r - OFF_R[d]
            c0 = c - OFF_C[d]
            if 0 <= r0 < nh and 0 <= c0 < nw and burn[r0, c0] != UNBURNT:
                push_arrivals(r0, c0, burn, t_ign, arr, arr_tt, tt, allow, now)


@nb.njit(cache=True, nogil=True)
def spread_step(burn, t_ign, arr, arr_tt, t_out, tt, resid, allow, newbuf, t, spread_ok, spots, n_spots, dt, n_reached):
    """Spot fires, ignitions and burn-outs of fire step t (2-D arrays of one env). Returns the new n_reached."""
    nh, nw = burn.shape
    t_start = t * dt
    t_end = t_start + dt
    n_new = 0
    for j in range(n_spots):
        if spots[j, 0] == t:
            rad = spots[j, 4]
            for r in range(max(spots[j, 2] - rad, 0), min(spots[j, 2] + rad + 1, nh)):
                for c in range(max(spots[j, 3] - rad, 0), min(spots[j, 3] + rad + 1, nw)):
                    if burn[r, c] == UNBURNT and allow[r, c]:
                        cross = np.inf
                        for d in range(N_DIR):
                            cross = min(cross, tt[d, r, c] / DIST_CELLS[d])
                        n_new = _ignite(r, c, t_start, cross, burn, t_ign, t_out, resid, newbuf, n_new)
    for r in range(nh):
        for c in range(nw):
            b = burn[r, c]
            if b == UNBURNT:
                if spread_ok and arr[r, c] < t_end and allow[r, c]:
                    n_new = _ignite(
                        r, c, max(arr[r, c], t_start), arr_tt[r, c], burn, t_ign, t_out, resid, newbuf, n_new
                    )
            elif b == BURNING and t_ign[r, c] < t_start and t_out[r, c] <= t_end:
                burn[r, c] = BURNT_OUT
    for k in range(n_new):
        i = newbuf[k]
        push_arrivals(i // nw, i % nw, burn, t_ign, arr, arr_tt, tt, allow)
    return n_reached + n_new


@nb.njit(cache=True, nogil=True, error_model="numpy")
def transport_step(burn, temp, smoke, st, ss, soot, q):
    """Heat and smoke of one fire step: diffusion, downwind drift, loss to ambient, sources in burning cells.

    st / ss are scratch copies with a one-cell ghost border ([H + 2, W + 2]) holding ambient air (ambient
    temperature, no smoke), so the inner loop reads its neighbours without bounds checks and vectorises."""
    nh, nw = burn.shape
    n_sub = int(q[Q_SUBSTEPS])
    amb = np.float32(q[Q_AMBIENT_C])
    flame = np.float32(q[Q_FLAME_C])
    dh = np.float32(q[Q_HEAT_DIFFUSION])
    lh = np.float32(q[Q_HEAT_LOSS])
    hf = np.float32(q[Q_FLAME_HEATING])
    ds = np.float32(q[Q_SMOKE_DIFFUSION])
    ls = np.float32(q[Q_SMOKE_DECAY])
    smax = np.float32(q[Q_SMOKE_MAX])
    ar = q[Q_ADV_ROW]
    ac = q[Q_ADV_COL]
    ur = 0 if ar >= 0.0 else 2  # padded row offset of the upwind neighbour (wind towards +row: the row above)
    uc = 0 if ac >= 0.0 else 2
    far = np.float32(abs(ar))
    fac = np.float32(abs(ac))
    keep_t = np.float32(1.0) - np.float32(4.0) * dh - far - fac - lh
    keep_s = np.float32(1.0) - np.float32(4.0) * ds - far - fac - ls
    dt_sub = np.float32(q[Q_DT_S] / n_sub)
    lhamb = lh * amb
    floor = np.float32(SMOKE_FLOOR_PER_M)
    for r in range(nh + 2):  # ghost border: ambient air
        st[r, 0] = amb
        st[r, nw + 1] = amb
        ss[r, 0] = 0.0
        ss[r, nw + 1] = 0.0
    for c in range(nw + 2):
        st[0, c] = amb
        st[nh + 1, c] = amb
        ss[0, c] = 0.0
        ss[nh + 1, c] = 0.0
    for _ in range(n_sub):
        for r in range(nh):
            for c in range(nw):
                st[r + 1, c + 1] = temp[r, c]
                ss[r + 1, c + 1] = smoke[r, c]
        for r in range(nh):
            for c in range(nw):
                t1 = (
                    keep_t * st[r + 1, c + 1]
                    + dh * (st[r, c + 1] + st[r + 2, c + 1] + st[r + 1, c] + st[r + 1, c + 2])
                    + far * st[r + ur, c + 1]
                    + fac * st[r + 1, c + uc]
                    + lhamb
                )
                s1 = (
                    keep_s * ss[r + 1, c + 1]
                    + ds * (ss[r, c + 1] + ss[r + 2, c + 1] + ss[r + 1, c] + ss[r + 1, c + 2])
                    + far * ss[r + ur, c + 1]
                    + fac * ss[r + 1, c + uc]
                )
                on = burn[r, c] == BURNING
                t1 = t1 + hf * (flame - t1) if on else t1
                s1 = s1 + soot[r, c] * dt_sub if on else s1
                s1 = smax if s1 > smax else s1
                temp[r, c] = t1
                smoke[r, c] = np.float32(0.0) if s1 < floor else s1


@nb.njit(cache=True, nogil=True)
def fire_advance(
    burn,
    temp,
    smoke,
    st,
    ss,
    newbuf,
    t_ign,
    arr,
    arr_tt,
    t_out,
    tt,
    resid,
    soot,
    allow,
    n_reached,
    n_burnable,
    t0,
    n_steps,
    coverage,
    spots,
    n_spots,
    q,
    stop_reached=-1,
    stop_when_out=False,
):
    """Run n_steps fire steps from fire step t0 (2-D arrays of one env). Spread is allowed while the reached
    fraction (burning or burnt out) of burnable area is below `coverage`. Returns (t, n_reached).

    The warm-up (`FireRun.develop`) runs the same loop with two early stops: before a step once `stop_reached`
    cells have been reached (>= 0), and after one once the fire can spread no further (`stop_when_out`)."""
    t = t0
    dt = q[Q_DT_S]
    for _ in range(n_steps):
        if stop_reached >= 0 and n_reached >= stop_reached:
            break
        ok = n_reached < coverage * n_burnable
        n_reached = spread_step(
            burn, t_ign, arr, arr_tt, t_out, tt, resid, allow, newbuf, t, ok, spots, n_spots, dt, n_reached
        )
        transport_step(burn, temp, smoke, st, ss, soot, q)
        t += 1
        if stop_when_out and not _alive(burn, arr, allow):
            break
    return t, n_reached


@nb.njit(cache=True, nogil=True)
def _alive(burn, arr, allow):
    """Burning somewhere, or fire still on its way into a cell."""
    for r in range(burn.shape[0]):
        for c in range(burn.shape[1]):
            if burn[r, c] == BURNING or (burn[r, c] == UNBURNT and allow[r, c] and arr[r, c] < np.inf):
                return True
    return False


@nb.njit(cache=True, nogil=True)
def burning_count(burn):
    n = 0
    for r in range(burn.shape[0]):
        for c in range(burn.shape[1]):
            if burn[r, c] == BURNING:
                n += 1
    return n


class WildfireArrays(NamedTuple):
    """The wildland fire of every env (what `fire_advance` steps), batch-first; the building core's `burn`,
    `temp`, `smoke`, `fire_t`, `coverage`, `flareups` (spot fires) and `coverage_now` plus the terrain fire's own
    arrival and travel times."""

    burn: np.ndarray
    temp: np.ndarray
    smoke: np.ndarray
    t_ign: np.ndarray
    arr: np.ndarray
    arr_tt: np.ndarray
    t_out: np.ndarray
    tt: np.ndarray
    resid: np.ndarray
    soot: np.ndarray
    allow: np.ndarray
    n_reached: np.ndarray
    n_burnable: np.ndarray
    fire_t: np.ndarray
    coverage: np.ndarray
    spots: np.ndarray
    n_spots: np.ndarray
    coverage_now: np.ndarray


class WildfireScratch(NamedTuple):
    """Per thread chunk (first axis): padded heat and smoke planes and the newly ignited cells of a step."""

    heat: np.ndarray
    smoke: np.ndarray
    newbuf: np.ndarray


class WildfireStepParams(NamedTuple):
    """Constants of a step."""

    k_fire: int
    """fire steps per agent step"""
    max_steps: int
    """the episode's step limit"""
    dose_min_per_step: float
    """minutes of exposure per agent step (for the FED)"""
    q: np.ndarray
    """the spread and transport constants (Q_* slots, `WildfireParams.kernel_array`)"""


def _wf_step_batch_py(
    actions: np.ndarray,
    active: np.ndarray,
    layout: Layout,
    fire: WildfireArrays,
    scratch: WildfireScratch,
    agent: AgentArrays,
    params: WildfireStepParams,
    rp: RewardParams,
) -> None:
    """One agent step of every active env, in FireEnv's order (see `firenav.env.kernels`): act; contact or
    target; the fire advances k_fire steps; contact; heat dose; timeout. Scratch per chunk of envs, as there."""
    # plain tuples across the dispatcher, named inside (as env.kernels._step_batch_py)
    layout = Layout(*layout)
    fire = WildfireArrays(*fire)
    scratch = WildfireScratch(*scratch)
    agent = AgentArrays(*agent)
    params = WildfireStepParams(*params)
    rp = RewardParams(*rp)
    nchunk = scratch.heat.shape[0]
    for w in nb.prange(nchunk):
        for b in range(w * actions.shape[0] // nchunk, (w + 1) * actions.shape[0] // nchunk):
            if active[b]:
                _wf_step_one(b, w, actions[b], layout, fire, scratch, agent, params, rp)


@nb.njit(cache=True, nogil=True)
def _wf_step_one(
    b: int,
    w: int,
    a: int,
    layout: Layout,
    fire: WildfireArrays,
    scratch: WildfireScratch,
    agent: AgentArrays,
    params: WildfireStepParams,
    rp: RewardParams,
) -> None:
    """One agent step of env b (with thread chunk w's scratch)."""
    # the motion rules and the reward are the building env's (world.motion.transition, env.reward.step_reward);
    # only the fire differs. Jump: push through dense vegetation, or cross a fire break / ditch / fence.
    kb = layout.kind[b]
    f0, r0, c0 = agent.pos[b, 0], agent.pos[b, 1], agent.pos[b, 2]
    d_prev = AK._geo(layout.dist[b], f0, r0, c0)
    f, r, c, h, jr, jc, ok = transition(kb, f0, r0, c0, agent.heading[b], a)
    bumped = not ok
    if ok and a != AK.TURN_LEFT and a != AK.TURN_RIGHT:
        agent.stats[b, AK.S_MOVES] += 1
    agent.pos[b, 0], agent.pos[b, 1], agent.pos[b, 2] = f, r, c
    agent.heading[b] = h
    agent.trail[b, f, r, c] = True
    if bumped:
        agent.stats[b, AK.S_BUMPS] += 1
    res = AK.RUNNING
    dose_gain = 0.0
    if fire.burn[b, f, r, c] == BURNING or (jr >= 0 and fire.burn[b, f, jr, jc] == BURNING):
        res = AK.BURNT
    elif f == agent.target[b, 0] and r == agent.target[b, 1] and c == agent.target[b, 2]:
        res = AK.SUCCESS
    else:
        fire.fire_t[b], fire.n_reached[b] = fire_advance(
            fire.burn[b, 0],
            fire.temp[b, 0],
            fire.smoke[b, 0],
            scratch.heat[w],
            scratch.smoke[w],
            scratch.newbuf[w],
            fire.t_ign[b],
            fire.arr[b],
            fire.arr_tt[b],
            fire.t_out[b],
            fire.tt[b],
            fire.resid[b],
            fire.soot[b],
            fire.allow[b],
            fire.n_reached[b],
            fire.n_burnable[b],
            fire.fire_t[b],
            params.k_fire,
            fire.coverage[b],
            fire.spots[b],
            fire.n_spots[b],
            params.q,
        )
        fire.coverage_now[b] = fire.n_reached[b] / max(fire.n_burnable[b], 1)
        if fire.burn[b, f, r, c] == BURNING:
            res = AK.BURNT
        else:
            dose_gain = AK.convective_fed_per_min(fire.temp[b, f, r, c]) * params.dose_min_per_step
            agent.heat_dose[b] += dose_gain
            if agent.heat_dose[b] >= 1.0:
                res = AK.INCAPACITATED
    if res == AK.BURNT:
        agent.stats[b, AK.S_CONTACTS] += 1
    fd = AK.nearest_fire_cells(fire.burn[b], f, r, c, AK.FIRE_DISTANCE_CAP_CELLS)
    agent.fire_dist[b] = fd
    agent.reward[b] = step_reward(rp, res, bumped, dose_gain, d_prev, AK._geo(layout.dist[b], f, r, c), fd)
    agent.t[b] += 1
    if res == AK.RUNNING and agent.t[b] >= params.max_steps:
        res = AK.TIMEOUT
    agent.outcome[b] = res


#: call as wf_step_batch(B, actions, active, layout, fire, scratch, agent, params, reward_params), each record a
#: plain tuple (`WildfireCore._wf_records`)
wf_step_batch = batch_kernel(_wf_step_batch_py)
