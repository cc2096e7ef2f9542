"""Figures of the wildfire scenario: the env's top-down render and the first-person thermal and RGB views of a
crew member standing 4 cells south of the fire front, facing it (generated terrain, episode seed 4).

    .venv/bin/python benchmarks/wildfire_figures.py [--out results/wildfire]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/wildfire")
    ap.add_argument("--seed", type=int, default=4)
    a = ap.parse_args()
    import imageio.v3 as iio

    from firenav.fire.kernels import BURNING
    from firenav.wildfire.env import WildfireEnv

    env = WildfireEnv(
        plan="wildfire",
        fire_coverage=0.5,
        render_mode="rgb_array",
        camera_resolution=96,
        sensors=("pose", "thermal", "rgb"),
    )
    env.reset(seed=a.seed)
    burn = env.core.burn[0, 0]
    walk = env.building.walkable[0]
    h = burn.shape[0]
    spot = None
    for r, c in zip(*np.nonzero(burn == BURNING), strict=True):
        r2 = r + 4
        if r2 < h and walk[r2, c] and (burn[r + 1 : r2 + 1, c] == 0).all():
            spot = (int(r), int(c), int(r2))
            break
    if spot is None:
        raise SystemExit("no burning cell with open ground 4 cells south of it in this episode: try another --seed")
    r, c, r2 = spot
    # a viewpoint for the figure, not an episode: place the camera by hand (the fire does not read the agent)
    env.core.pos[0] = (0, r2, c)
    env.core.heading[0] = 0
    obs = env._obs()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    iio.imwrite(out / "frame.png", env.render())
    th = np.repeat(obs["thermal"][..., None], 3, axis=2)
    iio.imwrite(out / "camera.png", np.kron(np.concatenate([th, obs["rgb"]], axis=1), np.ones((3, 3, 1), np.uint8)))
    print(
        json.dumps(
            {
                "viewpoint": [0, r2, c],
                "fire_cell": [0, r, c],
                "thermal_max": int(obs["thermal"].max()),
                "smoke_on_the_line_of_sight_per_m": env.core.smoke[0, 0, r : r2 + 1, c].round(3).tolist(),
            }
        )
    )


if __name__ == "__main__":
    main()
