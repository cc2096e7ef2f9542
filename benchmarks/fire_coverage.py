"""How closely the measured fire coverage tracks the requested `fire_coverage` on the paper building.

Prints JSON: for each requested level, the burning fraction of floor area at agent steps 0, 25, 50, 100, 150
and 200 (mean, min and max over seeds), with and without the default flare-ups.

    .venv/bin/python benchmarks/fire_coverage.py [--seeds 10]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from firenav.fire import BURNING, EpisodeSpec, FireScenario, fire_rollout
from firenav.world.builtin import paper_building

STEPS = (0, 25, 50, 100, 150, 200)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    args = ap.parse_args()
    b = paper_building()
    area = b.floor_area
    out: dict[str, object] = {"building": "paper", "steps": STEPS, "levels": {}}
    for cov in (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8):
        row = {}
        for label, flareups in (("no_flareups", 0), ("default_flareups", 2)):
            curves = []
            for seed in range(args.seeds):
                spec = EpisodeSpec(
                    start=tuple(int(x) for x in b.starts[seed % len(b.starts)]),
                    target=tuple(int(x) for x in b.targets[(seed * 37) % len(b.targets)]),
                    heading=0,
                    seed=seed,
                    coverage=cov,
                )
                tl = fire_rollout(b.kind, b.cell_m, spec, FireScenario(coverage=cov, flareups=flareups), max(STEPS))
                curves.append((tl.burn[list(STEPS)][:, area] == BURNING).mean(axis=1))
            c = np.array(curves)
            row[label] = {
                "mean": [round(float(x), 3) for x in c.mean(0)],
                "min": [round(float(x), 3) for x in c.min(0)],
                "max": [round(float(x), 3) for x in c.max(0)],
            }
        out["levels"][str(cov)] = row
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
