"""Demonstration dataset speed: appending a 400-step episode, loading 100 of them (prints JSON).

Goals (issue 13): writing a 400-step episode under 50 ms; loading 100 episodes under 2 s. Measured on the paper
building with the `fast` preset's sensors (local_map 7 x 11 x 11, pointgoal, fire_waypoint) and, as a heavier
case, with a 64 x 64 thermal camera added. Loading is firenav's validated path (`load_episodes`: every Arrow file
opened and checked, then decoded through Minari) and Minari's own `iterate_episodes` beside it.

    python benchmarks/demos_io.py [--episodes 100] [--out results/demos/demos_io.json]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _episode(env, keys, seed: int):
    from firenav.dataset import EpisodeRecorder

    rng = np.random.default_rng(seed)
    for s in range(seed, seed + 50):
        obs, info = env.reset(seed=s, options={"coverage": 0.0})
        rec = EpisodeRecorder(keys, obs, info, seed=s, options={"coverage": 0.0})
        while True:
            a = int(rng.integers(5))
            obs, r, term, trunc, info = env.step(a)
            rec.add(a, obs, r, term, trunc, info)
            if term or trunc:
                break
        if rec.steps == 400:
            return rec.finish()
    raise RuntimeError("no 400-step episode found")


def measure(keys: tuple[str, ...], episodes: int, tmp: Path) -> dict:
    import minari
    from gymnasium import spaces

    from firenav.dataset import DemoWriter, firenav_metadata, load_episodes
    from firenav.env.fire_env import FireEnv

    env = FireEnv(plan="paper", sensors=keys, max_steps=400)
    ep = _episode(env, keys, 7)
    meta = firenav_metadata(
        producer="benchmark", scenario="paper", plan_sha256="", sensors=keys, env_kwargs={}, cell_m=1.0, max_steps=400
    )
    root = tmp / f"io-{'-'.join(keys)}-v0"
    shutil.rmtree(root, ignore_errors=True)
    w = DemoWriter(root, spaces.Dict({k: env.observation_space[k] for k in keys}), meta)
    times = []
    for _ in range(episodes):
        t0 = time.perf_counter()
        w.append(ep)
        times.append(time.perf_counter() - t0)
    size = sum(f.stat().st_size for f in root.rglob("*") if f.is_file())
    loads, raws = [], []
    for _ in range(3):  # the first load is the cold one (first use of Arrow's dataset reader in the process)
        t0 = time.perf_counter()
        eps = load_episodes(root)
        loads.append(time.perf_counter() - t0)
        assert len(eps) == episodes and all(e.steps == 400 for e in eps)
        t0 = time.perf_counter()
        n = sum(1 for _ in minari.MinariDataset(root / "data").iterate_episodes())
        raws.append(time.perf_counter() - t0)
        assert n == episodes
    obs_bytes = sum(v[0].nbytes for v in ep.observations.values())
    return {
        "sensors": list(keys),
        "observation_bytes_per_step": int(obs_bytes),
        "episodes": episodes,
        "write_ms_median": round(1e3 * float(np.median(times)), 2),
        "write_ms_p90": round(1e3 * float(np.percentile(times, 90)), 2),
        "write_ms_max": round(1e3 * float(np.max(times)), 2),
        "load_s": round(float(np.median(loads)), 3),
        "load_s_each": [round(x, 3) for x in loads],
        "minari_iterate_s": round(float(np.median(raws)), 3),
        "dataset_mb": round(size / 2**20, 2),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="firenav-demos-io-"))
    try:
        rows = [
            measure(("local_map", "pointgoal", "fire_waypoint"), args.episodes, tmp),
            measure(("thermal", "pointgoal"), args.episodes, tmp),
        ]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    res = {
        "benchmark": "demos_io",
        "goals": {"write_ms_400_steps": 50, "load_s_100_episodes": 2.0},
        "runs": rows,
        "met": all(r["write_ms_median"] < 50 and r["load_s"] < 2.0 for r in rows),
        "note": "2-core machine shared with other engineers' jobs: timings are indicative; load_s is the median of "
        "3 loads (load_s_each, the first one cold), write_ms over every append of the 100",
    }
    text = json.dumps(res, indent=2)
    print(text)
    if args.out:
        os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
        tmpf = args.out + ".tmp"
        with open(tmpf, "w", encoding="utf-8") as f:
            f.write(text + "\n")
        os.replace(tmpf, args.out)


if __name__ == "__main__":
    main()
