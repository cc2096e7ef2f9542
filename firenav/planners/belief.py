"""A belief over the fire the agent has not seen: K fire hypotheses drawn from the scenario's own prior.

Each hypothesis is a whole episode fire (`fire_rollout`) of an `EpisodeSpec` with the episode's start, target,
heading and coverage but a seed of its own, derived from those and never from the episode's seed: it has the
scenario's ignitions (about 10 x coverage, in furnished rooms, away from start and target), its development
to the coverage level, its gate, and its flare-ups (on the route that was shortest at step 0, inside the
flare-up window). The agent never sees the episode's true fire beyond its own camera.

Filtering (`HypothesisBelief.update`), every step, against the cells seen at that step:
- re-weighting: hypothesis k's weight is exp(-beta * (r_k - min_j r_j)), r_k the fraction of all cell
  observations so far (seen cells, every step) where its fire disagreed with what was seen (burning vs not);
- refutation: where hypothesis k has a cell burning that is seen clear, that cell's fire of hypothesis k is
  dropped from then on (`ok[k, cell] = False`); cells seen burning are the forecast's (probability 1).

The planner (`st_astar`) then charges each route step the probability that its cell is burning, combining the
forecast of the seen fire with the weighted hypotheses (1 - (1 - p_forecast)(1 - sum_k w_k [k burns it])),
and minimises the expected failure (summed probabilities) plus dose plus steps: a QMDP-style choice (the
belief is collapsed to per-step burning probabilities; information gathering is not planned for).
"""

from __future__ import annotations

import numpy as np

from firenav.fire import kernels as FK
from firenav.fire.scenario import EpisodeSpec, FireScenario, fire_rollout

#: salt of the hypotheses' seeds (a different stream from every seed the benchmark hands out)
HYPOTHESIS_SALT = 0xBE11EF


def hypothesis_seeds(spec: EpisodeSpec, k: int) -> list[int]:
    """K fire seeds for an episode, from its start, target, heading and coverage only (not its seed)."""
    words = [HYPOTHESIS_SALT, *map(int, spec.start), *map(int, spec.target), int(spec.heading)]
    words.append(int(round(float(spec.coverage) * 1e6)))
    ss = np.random.SeedSequence(words)
    return [int(x) for x in ss.generate_state(k, dtype=np.uint32)]


class HypothesisBelief:
    """K weighted fire hypotheses of one episode (see the module docstring)."""

    def __init__(
        self,
        kind: np.ndarray,
        cell_m: float,
        spec: EpisodeSpec,
        scenario: FireScenario,
        k: int,
        agent_steps: int,
        beta: float = 30.0,
    ) -> None:
        if int(k) < 1:
            raise ValueError(f"belief-replan needs K >= 1 fire hypotheses, got {k!r}")
        self.k = int(k)
        self.beta = float(beta)
        seeds = hypothesis_seeds(spec, self.k)
        n = int(np.asarray(kind).size)
        steps = max(1, int(agent_steps))
        self.burn = np.zeros((self.k, steps + 1, n), np.uint8)
        for j, seed in enumerate(seeds):
            hspec = EpisodeSpec(spec.start, spec.target, spec.heading, seed, spec.coverage)
            tl = fire_rollout(kind, cell_m, hspec, scenario, steps)
            self.burn[j] = (tl.burn == FK.BURNING).reshape(steps + 1, n)
        self.ok = np.ones((self.k, n), np.bool_)
        self.miss = np.zeros(self.k, np.float64)
        self.nobs = 0
        self.weights = np.full(self.k, 1.0 / self.k)

    def update(self, t: int, seen_now: np.ndarray, burning_now: np.ndarray) -> np.ndarray:
        """Filter on the cells seen at agent step t (flat bool masks); returns the weights (sum 1)."""
        idx = np.flatnonzero(seen_now)
        if idx.size:
            ti = min(int(t), self.burn.shape[1] - 1)
            h = self.burn[:, ti, idx].astype(np.bool_)  # [K, seen]
            obs = burning_now[idx]
            self.miss += (h != obs[None, :]).sum(axis=1)
            self.nobs += idx.size
            refuted = h & ~obs[None, :]
            kk, jj = np.nonzero(refuted)
            self.ok[kk, idx[jj]] = False
            r = self.miss / max(self.nobs, 1)
            w = np.exp(-self.beta * (r - r.min()))
            self.weights = w / w.sum()
        return self.weights
