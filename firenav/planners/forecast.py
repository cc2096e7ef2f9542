"""Planning on a forecast of the fire: the deterministic expected-rate rollout and a dose-aware space-time A*.

The forecast (`forecast_rollout`) runs the env's own fire model (`firenav.fire.kernels.fire_step_one`) with
its random draws replaced by their expectations (a mean-field rollout): every cell carries P, the probability
that it is burning, and B, that it has burnt out, instead of one burn state.

- ignition: a candidate cell (open to gas, fuelled, spread not gated off) ignites with probability
  min(1, (1 - q) * ignitability), q = prod over open 4-neighbours of (1 - spread_prob * P_n), times
  (1 - spread_{up,down}_prob * P_partner) across a stairwell and (1 - heat_ignition_prob) in gas above
  ignition_c: the kernel's rule with each burning neighbour's indicator replaced by its probability, so
  P_new = P + (1 - P - B) * that probability;
- heat: the kernel's heat exchange with a burning cell's flame heating weighted by P (the same float32
  operations in the same order), stairwell exchange and heat loss as in the kernel;
- fuel: a burning cell consumes P * hrr * area * dt per step and burns out (P moves to B) with no fuel left;
- the coverage gate: spread stops while the expected burning fraction (sum of P over open cells) is at or above
  the coverage target, as the kernel's gate on the burning fraction; smoke is left out (no dose from it).

With every P in {0, 1} and rates that make each draw certain (spread_prob = heat_ignition_prob = 1, no doors,
stairwells or circulation cells), this is exactly the kernel's rollout: `tests/test_forecast_planners.py`
checks it against `fire_rollout`, and against a plain numpy version of the same expected-rate update.

`st_astar` is the space-time search the forecast planners run every step: A* over (state, arrival step) with
the env's step semantics as in the oracle (`firenav.planners.oracle`): a move fails into a cell burning at
step t, the agent is burnt if its cell burns at t + 1, the dose grows by the env's ISO 13571 convective FED
term at the temperature of step t + 1, and a route whose dose would reach 1 (incapacitation) is refused.
Each label keeps its arrival step, so every step of a route reads the forecast slice of the step it happens
in. The cost of a step is 1 + w_dose * dFED + w_fail * p, p the probability that the cell is burning then
(forecast and, for the belief planner, the mixture of fire hypotheses), so the summed p bounds the route's
failure probability (union bound); cells forecast to burn with P >= p_block are refused outright. Standing
still (the bump action, as the oracle's waiting) is in the action set; with one label per state it is kept
only where it is the cheapest way to reach that state, so under a forecast whose fire only grows (burning
cells keep burning for minutes: fuel lasts longer than the episodes) the search never waits, and the agent
waits (`PlannerAgent.safe_wait`) when no route is open.

The forecast is this building fire model's. A scenario with a fire model of its own (the wildfire terrain,
`firenav.wildfire`, Rothermel spread) gets no forecast of its spread: `Forecaster.persistence` holds the seen
fire and temperatures over the horizon (the search is then dose-aware on the seen fire only).

Why one file of about 700 lines: the forecast rollout, the space-time search that reads it and the classes that
carry both between decisions (`Forecaster`, `SpaceTimeSearch`) share the forecast's arrays and its horizon.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from firenav.env.kernels import convective_fed_per_min
from firenav.fire import kernels as FK
from firenav.fire.params import FireParams
from firenav.planners.graph import StateGraph, n_options, option
from firenav.planners.searches import Plan, heap_pop, heap_push
from firenav.world.cells import CIRCULATION_IGNITABILITY


def ignitability_map(nbr: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """float32 [cells]: the kernel's ignitability of each cell (by kind, times CIRCULATION_IGNITABILITY in
    circulation zones)."""
    ign = FK.IGNITABILITY[np.asarray(kind, np.uint8)].astype(np.float64)
    circ = (nbr & FK.M_CIRCULATION) != 0
    ign = np.where(circ, ign * CIRCULATION_IGNITABILITY, ign)
    return np.ascontiguousarray(ign.reshape(-1), dtype=np.float32)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def forecast_rollout(
    kind: np.ndarray,
    nbr: np.ndarray,
    ign: np.ndarray,
    p0: np.ndarray,
    b0: np.ndarray,
    f0: np.ndarray,
    t0: np.ndarray,
    p: np.ndarray,
    cell_area_m2: float,
    coverage_target: float,
    out_p: np.ndarray,
    out_t: np.ndarray,
) -> None:
    """Mean-field rollout of the fire kernel (see the module docstring) for out_p.shape[0] - 1 fire steps.

    kind uint8 [F, H, W] and nbr uint16 [F, H, W] (`neighbour_masks`); ign float32 [cells]
    (`ignitability_map`); the state at step 0 as flat float32 [cells] arrays: p0 probability burning,
    b0 probability burnt out, f0 fuel (MJ), t0 gas temperature (deg C). Writes out_p / out_t float32
    [S, cells] (slice 0 = the state given). One fire step per slice (the env's default). Float32 throughout
    (the kernel's heat update is float32 too); indices unsigned so the loops vectorise, as in the kernel.
    """
    nf, nh, nw = kind.shape
    size = nf * nh * nw
    B = b0.copy()
    F = f0.copy()
    for i in range(size):
        out_p[0, i] = p0[i]
        out_t[0, i] = t0[i]
    rollout_slices(kind, nbr, ign, B, F, p, cell_area_m2, coverage_target, out_p, out_t, 1, out_p.shape[0])


@nb.njit(cache=True, nogil=True, error_model="numpy")
def rollout_slices(
    kind: np.ndarray,
    nbr: np.ndarray,
    ign: np.ndarray,
    B: np.ndarray,
    F: np.ndarray,
    p: np.ndarray,
    cell_area_m2: float,
    coverage_target: float,
    out_p: np.ndarray,
    out_t: np.ndarray,
    s_from: int,
    s_to: int,
) -> None:
    """Slices s_from .. s_to - 1 of `forecast_rollout`, from slice s_from - 1 of out_p / out_t and the burnt-out
    probability B and fuel F it left (flat float32 [cells], updated in place): a forecast computed so far can be
    carried on later (`Forecaster.start` / `extend`) with the same float32 operations in the same order, so the
    slices are bit-identical to one `forecast_rollout` call's."""
    nf, nh, nw = kind.shape
    size = nf * nh * nw
    m_f = nbr.ravel()
    ns = s_to
    dt = p[FK.P_DT_S]
    amb = p[FK.P_AMBIENT_C]
    d_t64 = p[FK.P_HEAT_DIFFUSION]
    buoy = p[FK.P_BUOYANCY]
    flame64 = p[FK.P_FLAME_C]
    consts = (
        np.float32(amb),
        np.float32(d_t64),
        np.float32(1.0 - (1.0 - p[FK.P_HEAT_LOSS]) ** dt),
        np.float32(p[FK.P_WALL_HEATING]),
        np.float32(1.0 - (1.0 - p[FK.P_FLAME_HEATING]) ** dt),
        np.float32(flame64),
    )
    bm32 = np.float32(p[FK.P_HRR_MW_PER_M2] * cell_area_m2 * dt)
    t_ign = p[FK.P_IGNITION_C]
    lam = np.float32(p[FK.P_SPREAD_PROB])
    lam_up = p[FK.P_SPREAD_UP_PROB]
    lam_down = p[FK.P_SPREAD_DOWN_PROB]
    q_heat = np.float32(1.0 - p[FK.P_HEAT_IGNITION_PROB])
    n_area = 0
    n_stairs = 0
    for i in range(size):
        if m_f[i] & FK.M_SELF_OPEN:
            n_area += 1
        if m_f[i] & FK.M_STAIR_PAIR:
            n_stairs += 1
    stairs = np.empty(n_stairs, np.int64)
    j = 0
    for i in range(size):
        if m_f[i] & FK.M_STAIR_PAIR:
            stairs[j] = i
            j += 1
    P = out_p[s_from - 1].copy()
    T = out_t[s_from - 1].copy()
    Pn = np.empty(size, np.float32)
    Tn = np.empty(size, np.float32)
    n = np.uint64(size)
    unw = np.uint64(nw)
    one_u = np.uint64(1)
    last = n - one_u
    floor_n = nh * nw
    zero = np.float32(0.0)
    one = np.float32(1.0)
    # Only the active span is updated: a cell with P = 0 and ambient gas whose neighbours are the same stays
    # so (no exchange, no flame, no ignition), so each step covers the flat index range of the cells with
    # P > 0 or gas above ambient, widened by one row (a step's reach), plus both cells of any stairwell pair
    # with activity on either side (its exchange crosses floors). Unflushed float32 heat dies out about ten
    # cells beyond the fire, so the span follows the fire instead of filling the building.
    amb_c = np.float32(amb)
    lo = size
    hi = -1
    for i in range(size):
        if P[i] > zero or T[i] != amb_c:
            lo = min(lo, i)
            hi = max(hi, i)
    for s in range(s_from, ns):
        if hi < lo:  # nothing burns or is warm: the rest of the forecast is this slice
            for k in range(s, ns):
                for i in range(size):
                    out_p[k, i] = P[i]
                    out_t[k, i] = T[i]
            break
        lo2 = max(0, lo - nw - 1)
        hi2 = min(size - 1, hi + nw + 1)
        for j in range(n_stairs):
            i = stairs[j]
            if m_f[i] & FK.M_STAIR_LOW:
                iu = i + floor_n
                if P[i] > zero or P[iu] > zero or T[i] != amb_c or T[iu] != amb_c:
                    lo2 = min(lo2, i)
                    hi2 = max(hi2, iu)
        cov = np.float32(0.0)
        for i in range(lo2, hi2 + 1):
            cov += P[i] if (m_f[i] & FK.M_SELF_OPEN) else np.float32(0.0)
        spread = cov / max(n_area, 1) < coverage_target
        # one pass over the old state (P, T, B, F): the kernel's heat update (pass 1) with flame heating
        # weighted by P, expected-rate ignition (passes 0 and 3), fuel and burn-out (pass 2). Neighbour
        # indices are clamped (a closed side has a zero mask bit, so its value is selected away) and the
        # body is written out here: as a helper function it was not inlined and cost 50x.
        amb32, d_t, heat_loss, wall_w, flame_w, flame = consts
        # The cells between the grid's first and last rows need no clamp on their neighbours' indices: that loop
        # (the second below) vectorises and runs 2.5x faster than the clamped one (measured on the paper
        # building, docs/ASSIST.md). The two loops' bodies are the same statements, written out twice on purpose: one
        # body in an `inline='always'` helper called from both loops gave bit-identical slices but a 6x slower
        # rollout (paper building: 9.0-10.7 ms against 1.5-1.7 ms, measured side by side). Keep them the same (the
        # slices are checked bit-identical in tests/test_assist_forecast_fast.py and against fire_rollout).
        a1 = min(hi2, nw - 1)
        b1 = max(min(hi2, size - 1 - nw), a1)  # (a grid of one row has no cells between)
        for seg in range(2):  # the first and the last row of the grid: clamped neighbours
            s0, s1 = (lo2, a1) if seg == 0 else (max(b1 + 1, lo2), hi2)
            for ii in range(s0, s1 + 1):
                i = np.uint64(ii)
                iu = i - unw if i >= unw else i
                isd = i + unw if i + unw <= last else i
                ie = i + one_u if i < last else i
                iw = i - one_u if i >= one_u else i
                m = m_f[i]
                on = (m & 1) != 0
                oe = (m & 2) != 0
                os_ = (m & 4) != 0
                ow = (m & 8) != 0
                is_open = (m & FK.M_SELF_OPEN) != 0
                n_open = (one if on else zero) + (one if oe else zero) + (one if os_ else zero) + (one if ow else zero)
                Ti = T[i]
                Pi = P[i]
                # the neighbours' values loaded unconditionally (clamped indices are always inside), so the choices
                # below are selects, not branches
                t_u, t_e, t_s, t_w = T[iu], T[ie], T[isd], T[iw]
                p_u, p_e, p_s, p_w = P[iu], P[ie], P[isd], P[iw]
                exchange = (
                    (t_u if on else zero) + (t_e if oe else zero) + (t_s if os_ else zero) + (t_w if ow else zero)
                ) - n_open * Ti
                flame_gain = flame_w * (flame - Ti)
                t_open = Ti + (d_t * exchange + Pi * flame_gain)
                t_wall = Ti + wall_w * exchange
                t_new = t_open if is_open else t_wall
                t_new = t_new - heat_loss * (t_new - amb32)
                Tn[i] = min(max(t_new, amb32), flame)
                q = (
                    (one - lam * (p_u if on else zero))
                    * (one - lam * (p_e if oe else zero))
                    * (one - lam * (p_s if os_ else zero))
                    * (one - lam * (p_w if ow else zero))
                )
                q = q * (q_heat if Ti > t_ign else one)
                Bi = B[i]
                Fi = F[i]
                u = one - Pi - Bi
                ok = spread & is_open & (Fi > zero) & (u > zero)
                hz = min(one, (one - q) * ign[i]) * u
                hz = hz if ok else zero
                burning = is_open & (Pi > zero)
                left = Fi - Pi * bm32
                out = burning & (left <= zero)
                F[i] = zero if out else (left if burning else Fi)
                B[i] = Bi + Pi if out else Bi
                # flush probabilities below 1e-6 to 0: the mean-field front otherwise leaves float32 denormals
                pn = (zero if out else Pi) + hz
                Pn[i] = pn if pn >= np.float32(1e-6) else zero
        for ii in range(max(a1 + 1, lo2), b1 + 1):  # every other cell of the span
            i = np.uint64(ii)
            iu = i - unw
            isd = i + unw
            ie = i + one_u
            iw = i - one_u
            m = m_f[i]
            on = (m & 1) != 0
            oe = (m & 2) != 0
            os_ = (m & 4) != 0
            ow = (m & 8) != 0
            is_open = (m & FK.M_SELF_OPEN) != 0
            n_open = (one if on else zero) + (one if oe else zero) + (one if os_ else zero) + (one if ow else zero)
            Ti = T[i]
            Pi = P[i]
            # the neighbours' values loaded unconditionally (clamped indices are always inside), so the choices
            # below are selects, not branches
            t_u, t_e, t_s, t_w = T[iu], T[ie], T[isd], T[iw]
            p_u, p_e, p_s, p_w = P[iu], P[ie], P[isd], P[iw]
            exchange = (
                (t_u if on else zero) + (t_e if oe else zero) + (t_s if os_ else zero) + (t_w if ow else zero)
            ) - n_open * Ti
            flame_gain = flame_w * (flame - Ti)
            t_open = Ti + (d_t * exchange + Pi * flame_gain)
            t_wall = Ti + wall_w * exchange
            t_new = t_open if is_open else t_wall
            t_new = t_new - heat_loss * (t_new - amb32)
            Tn[i] = min(max(t_new, amb32), flame)
            q = (
                (one - lam * (p_u if on else zero))
                * (one - lam * (p_e if oe else zero))
                * (one - lam * (p_s if os_ else zero))
                * (one - lam * (p_w if ow else zero))
            )
            q = q * (q_heat if Ti > t_ign else one)
            Bi = B[i]
            Fi = F[i]
            u = one - Pi - Bi
            ok = spread & is_open & (Fi > zero) & (u > zero)
            hz = min(one, (one - q) * ign[i]) * u
            hz = hz if ok else zero
            burning = is_open & (Pi > zero)
            left = Fi - Pi * bm32
            out = burning & (left <= zero)
            F[i] = zero if out else (left if burning else Fi)
            B[i] = Bi + Pi if out else Bi
            # flush probabilities below 1e-6 to 0: the mean-field front otherwise leaves float32 denormals
            pn = (zero if out else Pi) + hz
            Pn[i] = pn if pn >= np.float32(1e-6) else zero
        # stairwells (the kernel's pass 3): heat exchange from the old temperatures, fire across the pair
        for j in range(n_stairs):
            i = stairs[j]
            if i < lo2 or i > hi2:
                continue  # an idle pair (an active one was put inside the span above)
            m = m_f[i]
            if m & FK.M_STAIR_LOW:
                iu = i + floor_n
                Tl = T[i]
                Tu = T[iu]
                q = d_t64 * (Tu - Tl) - buoy * max(Tl - Tu, 0.0)
                Tn[i] = min(max(Tn[i] + q, amb), flame64)
                Tn[iu] = min(max(Tn[iu] - q, amb), flame64)
                partner = P[iu]
                lam_s = lam_down
            else:
                partner = P[i - floor_n]
                lam_s = lam_up
            if partner > 0.0 and spread and F[i] > 0.0 and (m & FK.M_SELF_OPEN):
                # the neighbours' factor again (recomputed: one more factor for the stairwell partner)
                u = 1.0 - P[i] - B[i]
                if u > 0.0:
                    q = 1.0
                    if m & 1:
                        q *= 1.0 - lam * P[i - nw]
                    if m & 2:
                        q *= 1.0 - lam * P[i + 1]
                    if m & 4:
                        q *= 1.0 - lam * P[i + nw]
                    if m & 8:
                        q *= 1.0 - lam * P[i - 1]
                    if T[i] > t_ign:
                        q *= q_heat
                    before = min(1.0, (1.0 - q) * ign[i])
                    after = min(1.0, (1.0 - q * (1.0 - lam_s * partner)) * ign[i])
                    Pn[i] = np.float32(Pn[i] + (after - before) * u)
        lo = size
        hi = -1
        for i in range(lo2, hi2 + 1):
            P[i] = Pn[i]
            T[i] = Tn[i]
            if P[i] > zero or T[i] != amb_c:
                lo = min(lo, i)
                hi = max(hi, i)
        for i in range(size):
            out_p[s, i] = P[i]
            out_t[s, i] = T[i]


@nb.njit(cache=True, nogil=True)
def st_astar(
    indptr,
    dst,
    via,
    act,
    bump,
    h,
    start,
    goal_cell,
    fc_p,
    fc_t,
    hyp,
    hyp_t0,
    hyp_w,
    hyp_ok,
    w_dose,
    w_fail,
    w_belief,
    p_block,
    dose0,
    dose_per_step,
    max_t,
    hk1,
    hk2,
    hv,
):
    """Space-time A* (see the module docstring). fc_p / fc_t float32 [S, cells]: forecast burning probability
    and temperature, slice k = k steps from now (later steps read the last slice); hyp uint8 [K, T, cells]
    fire hypotheses (1 burning) indexed from hyp_t0, hyp_w float64 [K] their weights, hyp_ok bool [K, cells]
    where each may still be believed (K = 0: none). Returns (L, actions int8 [L] (L = -1: no route, empty),
    cost, dose, t_read): t_read is the latest step whose slice the search asked for (it read slice
    min(t, S - 1) for every t <= t_read), so a forecast of at least t_read + 1 slices gives the same search."""
    n = indptr.shape[0] - 1
    ns = fc_p.shape[0]
    K = hyp.shape[0]
    nth = hyp.shape[1]
    g = np.full(n, np.inf)
    tt = np.zeros(n, np.int32)
    dd = np.zeros(n, np.float64)
    parent = np.full(n, -1, np.int64)
    pact = np.zeros(n, np.int8)
    closed = np.zeros(n, np.bool_)
    empty = np.zeros(0, np.int8)
    t_read = 0
    if start >> 2 == goal_cell:
        return 0, empty, 0.0, 0.0, t_read
    g[start] = 0.0
    size = heap_push(hk1, hk2, hv, 0, h[start >> 2], 0.0, start)
    found = -1
    while size > 0:
        f_, negg, s, size = heap_pop(hk1, hk2, hv, size)
        if closed[s]:
            continue
        closed[s] = True
        if s >> 2 == goal_cell:
            found = s
            break
        t = tt[s]
        if t >= max_t:
            continue
        t_read = max(t_read, t + 1)
        gs = g[s]
        d = dd[s]
        k0 = min(t, ns - 1)
        k1 = min(t + 1, ns - 1)
        lo, hi, nopt = n_options(s, indptr, bump)
        for j in range(nopt):
            s2, w, a = option(s, j, lo, hi, dst, via, act, bump)
            if closed[s2]:
                continue
            c2 = s2 >> 2
            # a move fails into fire of step t (the cell entered, the furniture jumped over)
            if fc_p[k0, c2] >= p_block or (w >= 0 and fc_p[k0, w] >= p_block):
                continue
            risk = fc_p[k0, c2]
            if w >= 0:
                risk = max(risk, fc_p[k0, w])
            if c2 == goal_cell:
                cost = 1.0 + w_fail * risk
                d2 = d
            else:
                if fc_p[k1, c2] >= p_block:
                    continue
                pf = fc_p[k1, c2]
                ph = 0.0
                if K > 0:
                    ti = min(hyp_t0 + t + 1, nth - 1)
                    for k in range(K):
                        if hyp_ok[k, c2] and hyp[k, ti, c2]:
                            ph += hyp_w[k]
                    ph = min(1.0, w_belief * ph)
                pr = 1.0 - (1.0 - max(pf, risk)) * (1.0 - ph)
                dfed = convective_fed_per_min(fc_t[k1, c2]) * dose_per_step
                d2 = d + dfed
                if dose0 + d2 >= 1.0:
                    continue  # this route would incapacitate
                cost = 1.0 + w_fail * pr + w_dose * dfed
            g2 = gs + cost
            if g2 < g[s2]:
                g[s2] = g2
                tt[s2] = t + 1
                dd[s2] = d2
                parent[s2] = s
                pact[s2] = a
                size = heap_push(hk1, hk2, hv, size, g2 + h[c2], -g2, s2)
    if found < 0:
        return -1, empty, 0.0, 0.0, t_read
    L = 0
    x = found
    while x != start:
        L += 1
        x = parent[x]
    acts = np.empty(L, np.int8)
    x = found
    for i in range(L - 1, -1, -1):
        acts[i] = pact[x]
        x = parent[x]
    return L, acts, g[found], dd[found], t_read


@dataclass(frozen=True)
class ForecastWeights:
    """Tunables of the forecast planners (defaults: tuned on certified episodes, docs/RESULTS.md)."""

    horizon: int = 64
    """Forecast slices computed ahead (later steps of a route read the last slice)."""
    w_dose: float = 20.0
    """Cost, in steps, of a whole incapacitating dose (FED 1)."""
    w_fail: float = 60.0
    """Cost, in steps, of a certain burn (summed burning probabilities along the route)."""
    p_block: float = 0.5
    """Forecast burning probability at which a cell is refused outright."""
    w_belief: float = 0.3
    """Scale of the fire hypotheses' burning probability in the failure cost (belief-replan only)."""
    gate_on_coverage: bool = True
    """Gate spread on the scenario's coverage as the env does (expected seen fraction); False: never gate."""


class SeenFire:
    """What the agent's camera has shown of the fire: last seen burn state and gas temperature of every seen
    cell (unseen cells: unburnt, ambient). The same view cone and line of sight as D* Lite's `FireMemory`."""

    def __init__(self, kind: np.ndarray, fov_deg: float, ambient_c: float) -> None:
        from firenav.planners.visibility import FireMemory

        self.memory = FireMemory(kind, fov_deg)
        self.state = np.zeros(kind.shape, np.uint8)
        self.temp = np.full(kind.shape, ambient_c, np.float32)

    @property
    def seen(self) -> np.ndarray:
        return self.memory.seen

    @property
    def now(self) -> np.ndarray:
        """bool [F, H, W]: the cells seen at the last `observe`."""
        return self.memory._now

    def observe(self, pose: tuple[int, int, int, int], burn: np.ndarray, temp: np.ndarray) -> np.ndarray:
        """Look from `pose` at the true burn state (uint8 [F, H, W]) and temperature; returns the seen-burning
        mask (bool [F, H, W], D* Lite's belief)."""
        belief = self.memory.observe(pose, burn == FK.BURNING)
        now = self.memory._now
        self.state[now] = burn[now]
        self.temp[now] = temp[now]
        return belief


class Forecaster:
    """The expected-rate forecast of one building's fire from what has been seen (scratch reused per call)."""

    def __init__(self, kind: np.ndarray, cell_m: float, params: FireParams, horizon: int) -> None:
        self.kind = np.ascontiguousarray(kind, np.uint8)
        self.nbr = FK.neighbour_masks(self.kind)
        self.ign = ignitability_map(self.nbr, self.kind)
        self.fuel0 = np.ascontiguousarray(FK.fuel_map(self.kind, cell_m, self.nbr).reshape(-1))
        self.params = params.as_array()
        self.area = float(cell_m) ** 2
        self.ambient = float(params.ambient_c)
        self.horizon = int(horizon)
        n = self.kind.size
        self.out_p = np.zeros((self.horizon + 1, n), np.float32)
        self.out_t = np.zeros((self.horizon + 1, n), np.float32)
        self._b = np.zeros(n, np.float32)  # burnt-out probability and fuel where `start` / `extend` left them
        self._f = np.zeros(n, np.float32)
        self._cov = 1.0
        self.done = 0
        """Slices of the last `start` computed so far."""
        self.persistence = False
        """True: hold the state given over the horizon instead of forecasting (a scenario with a fire model of
        its own, e.g. wildfire, whose spread this kernel does not model)."""

    def run(
        self, state: np.ndarray, temp: np.ndarray, coverage_target: float, slices: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Forecast from burn states (uint8 [F, H, W]: unseen cells UNBURNT) and temperatures; returns views
        (burning probability, temperature) float32 [S, cells], S = slices (default horizon + 1)."""
        s = self.horizon + 1 if slices is None else max(1, min(int(slices), self.horizon + 1))
        st = state.reshape(-1)
        p0 = (st == FK.BURNING).astype(np.float32)
        b0 = (st == FK.BURNT_OUT).astype(np.float32)
        f0 = np.where(st == FK.BURNT_OUT, np.float32(0.0), self.fuel0).astype(np.float32)
        t0 = np.ascontiguousarray(temp.reshape(-1), dtype=np.float32)
        out_p, out_t = self.out_p[:s], self.out_t[:s]
        self.done = 0  # the scratch no longer holds a forecast `extend` may carry on
        if self.persistence:
            out_p[:] = p0
            out_t[:] = t0
            return out_p, out_t
        forecast_rollout(
            self.kind, self.nbr, self.ign, p0, b0, f0, t0, self.params, self.area, float(coverage_target), out_p, out_t
        )
        return out_p, out_t

    def start(
        self, state: np.ndarray, temp: np.ndarray, coverage_target: float, slices: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """As `run` for `slices` slices, keeping what the rollout needs to carry on (`extend`): a caller that
        reads only the first slices of a long forecast computes only those, and the rest when it needs them."""
        s = max(1, min(int(slices), self.horizon + 1))
        st = state.reshape(-1)
        t0 = np.ascontiguousarray(temp.reshape(-1), dtype=np.float32)
        self.out_p[0] = st == FK.BURNING
        self.out_t[0] = t0
        self._b[:] = st == FK.BURNT_OUT
        np.copyto(self._f, np.where(st == FK.BURNT_OUT, np.float32(0.0), self.fuel0).astype(np.float32))
        self._cov = float(coverage_target)
        self.done = 1
        return self.extend(s)

    def extend(self, slices: int) -> tuple[np.ndarray, np.ndarray]:
        """Carry the forecast of the last `start` on to `slices` slices (bit-identical to `run` with as many)."""
        if self.done == 0:
            raise RuntimeError("Forecaster.extend: no forecast to carry on (call start first)")
        s = max(1, min(int(slices), self.horizon + 1))
        if s > self.done:
            if self.persistence:
                self.out_p[self.done : s] = self.out_p[0]
                self.out_t[self.done : s] = self.out_t[0]
            else:
                rollout_slices(
                    self.kind, self.nbr, self.ign, self._b, self._f, self.params, self.area, self._cov,
                    self.out_p, self.out_t, self.done, s,
                )  # fmt: skip
            self.done = s
        return self.out_p[:s], self.out_t[:s]


class SpaceTimeSearch:
    """`st_astar` over one state graph with its heap scratch."""

    _NO_HYP = np.zeros((0, 1, 1), np.uint8)
    _NO_W = np.zeros(0, np.float64)
    _NO_OK = np.zeros((0, 1), np.bool_)

    def __init__(self, graph: StateGraph, heuristic: np.ndarray) -> None:
        self.graph = graph
        self.h = np.ascontiguousarray(heuristic, np.float64)
        cap = graph.num_edges + graph.num_states + 1
        self.hk1 = np.zeros(cap, np.float64)
        self.hk2 = np.zeros(cap, np.float64)
        self.hv = np.zeros(cap, np.int64)
        self.last_t_read = 0
        """The latest step whose forecast slice the last `plan` read (`st_astar`'s t_read)."""

    def plan(
        self,
        start: int,
        goal_cell: int,
        fc_p: np.ndarray,
        fc_t: np.ndarray,
        weights: ForecastWeights,
        dose0: float,
        dose_per_step: float,
        max_t: int,
        hyp: np.ndarray | None = None,
        hyp_t0: int = 0,
        hyp_w: np.ndarray | None = None,
        hyp_ok: np.ndarray | None = None,
    ) -> tuple[Plan, float] | None:
        """(route, its forecast dose) or None when the forecast leaves no route that neither burns nor
        incapacitates."""
        g = self.graph
        if hyp is None:
            hyp, hyp_w, hyp_ok = self._NO_HYP, self._NO_W, self._NO_OK
        L, acts, cost, dose, self.last_t_read = st_astar(
            g.indptr,
            g.dst,
            g.via,
            g.act,
            g.bump_action,
            self.h,
            int(start),
            int(goal_cell),
            fc_p,
            fc_t,
            hyp,
            int(hyp_t0),
            hyp_w,
            hyp_ok,
            float(weights.w_dose),
            float(weights.w_fail),
            float(weights.w_belief),
            float(weights.p_block),
            float(dose0),
            float(dose_per_step),
            int(max_t),
            self.hk1,
            self.hk2,
            self.hv,
        )
        if L < 0:
            return None
        states = np.empty(L + 1, np.int64)
        states[0] = start
        for i in range(L):
            states[i + 1] = g.step(int(states[i]), int(acts[i]))
        return Plan(states, acts.astype(np.int8), float(cost)), float(dose)
