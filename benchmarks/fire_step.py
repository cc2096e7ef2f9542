"""Fire-step cost: microseconds per fire step of one env on the paper building, on young fires (the first
100 agent steps of episodes) and on developed ones (agent steps 300-400). Prints JSON.

    .venv/bin/python benchmarks/fire_step.py [--episodes 8] [--coverage 0.5]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--coverage", type=float, default=0.5)
    args = ap.parse_args()
    from firenav.fire import kernels as K
    from firenav.fire.scenario import EpisodeSpec, FireScenario, init_fire
    from firenav.world.builtin import paper_building

    b = paper_building()
    sc = FireScenario(coverage=args.coverage)
    nbr = K.neighbour_masks(b.kind)
    p = sc.params.as_array()
    young, developed, warmup_ms, warmup_steps = [], [], [], []
    for seed in range(args.episodes):
        spec = EpisodeSpec(
            start=tuple(b.starts[0]),
            target=tuple(b.targets[(37 * seed) % len(b.targets)]),
            heading=0,
            seed=seed,
            coverage=args.coverage,
        )
        warm = init_fire(b.kind, b.cell_m, spec, sc)  # compile / load both kernels outside the timing
        K.advance_one(
            b.kind,
            nbr,
            warm.fuel,
            warm.burn,
            warm.temp,
            warm.smoke,
            np.empty_like(warm.burn),
            np.empty_like(warm.temp),
            np.empty_like(warm.smoke),
            warm.key,
            warm.t0,
            1,
            args.coverage,
            b.cell_m**2,
            p,
            warm.flareups,
            warm.n_flareups,
            0.0,
        )
        t0 = time.perf_counter()
        init = init_fire(b.kind, b.cell_m, spec, sc)
        warmup_ms.append((time.perf_counter() - t0) * 1e3)
        warmup_steps.append(init.t0)
        fuel, burn, temp, smoke = init.fuel, init.burn, init.temp, init.smoke
        sb, st, ss = np.empty_like(burn), np.empty_like(temp), np.empty_like(smoke)
        t, cov = init.t0, K.burning_fraction(b.kind, burn)
        for n_steps, out in ((100, young), (200, None), (100, developed)):
            t_start = time.perf_counter()
            t, cov = K.advance_one(
                b.kind,
                nbr,
                fuel,
                burn,
                temp,
                smoke,
                sb,
                st,
                ss,
                init.key,
                t,
                n_steps,
                args.coverage,
                b.cell_m**2,
                p,
                init.flareups,
                init.n_flareups,
                cov,
            )
            if out is not None:
                out.append((time.perf_counter() - t_start) / n_steps * 1e6)
    print(
        json.dumps(
            {
                "building": "paper (3 x 21 x 41)",
                "cells": int(b.kind.size),
                "coverage": args.coverage,
                "episodes": args.episodes,
                "us_per_fire_step_young": round(float(np.mean(young)), 2),
                "us_per_fire_step_developed": round(float(np.mean(developed)), 2),
                "reset_fire_ms": round(float(np.mean(warmup_ms)), 2),
                "reset_warmup_fire_steps": round(float(np.mean(warmup_steps)), 1),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
