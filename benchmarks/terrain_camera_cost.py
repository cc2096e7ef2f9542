"""Cost of the terrain camera against the building camera, side by side in one run (prints JSON).

    python benchmarks/terrain_camera_cost.py [--seconds 1.0] [--repeats 5] [--resolution 64] [--out F.json]

Three scenes, rendered by the sensors the agents use (`ThermalSensor.observe`, `RgbSensor.observe`):
the building camera on the paper building (2,583 cells), the terrain camera on the generated terrain (seed 0,
3,072 cells), and, for reference, the building camera on that terrain's cells (what Wildfire-v0 drew before
the terrain camera: a flat floor). Each scene's envs are reset and walked 20 random steps first, so fire and
smoke are in view. Repeats go round robin over the scenes, so a busy machine slows all of them alike; the
medians and the ratios to the building camera are what to read.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

import firenav


def _scene(env_id: str, num_envs: int, resolution: int, **kw):
    env = firenav.make_vec(env_id, num_envs, sensors=("thermal", "rgb"), camera_resolution=resolution, **kw)
    env.reset(seed=list(range(num_envs)))
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(rng.integers(0, 4, num_envs))
    return env


def _per_frame_us(env, name: str, seconds: float, flat: bool = False) -> float:
    sensor = next(s for s in env.sensors if s.name == name)
    core = env.core
    ground = getattr(core, "ground", None)
    if flat:
        core.ground = None  # the building raycaster over the terrain's cells
    try:
        sensor.observe(core)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            sensor.observe(core)
            n += 1
        dt = time.perf_counter() - t0
    finally:
        if flat:
            core.ground = ground
    return 1e6 * dt / (n * core.num_envs)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--envs", default="1,16")
    ap.add_argument("--out", default="")
    args = ap.parse_args(argv)
    res: dict = {"resolution": args.resolution, "repeats": args.repeats, "seconds": args.seconds, "rows": []}
    for num_envs in (int(x) for x in args.envs.split(",")):
        bld = _scene("firenav/Building-v0", num_envs, args.resolution, plan="paper", fire_coverage=0.3)
        wf = _scene("firenav/Wildfire-v0", num_envs, args.resolution, plan="wildfire", fire_coverage=0.3)
        for name in ("thermal", "rgb"):
            runs: dict[str, list[float]] = {"building": [], "terrain": [], "flat_on_terrain": []}
            for _ in range(args.repeats):
                runs["building"].append(_per_frame_us(bld, name, args.seconds))
                runs["terrain"].append(_per_frame_us(wf, name, args.seconds))
                runs["flat_on_terrain"].append(_per_frame_us(wf, name, args.seconds, flat=True))
            med = {k: statistics.median(v) for k, v in runs.items()}
            res["rows"].append(
                {
                    "sensor": name,
                    "num_envs": num_envs,
                    "us_per_frame": {k: round(v, 1) for k, v in med.items()},
                    "terrain_over_building": round(med["terrain"] / med["building"], 2),
                    "terrain_over_flat_on_terrain": round(med["terrain"] / med["flat_on_terrain"], 2),
                }
            )
    text = json.dumps(res, indent=1)
    if args.out:
        from firenav.io import atomic_write_text

        atomic_write_text(args.out, text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
