"""sha256 of everything the env emits, for bit-identity checks across a refactor.

Every sensor (cameras included), shaped rewards (every shaping term non-zero), single envs on three plans and
vector envs of 3 and 9 envs (serial and threaded kernel) in both autoreset modes. Run it from each worktree's
root with PYTHONPATH set to that root:

    PYTHONPATH=. python benchmarks/guard/fingerprint.py
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
from gymnasium.vector import AutoresetMode

import firenav
from firenav.env import FireEnv

SENSORS = (
    "pose",
    "pointgoal",
    "local_map",
    "waypoint",
    "fire_waypoint",
    "thermal",
    "rgb",
    "depth",
    "semantic",
    "target_view",
)
SHAPING = {"step_cost": 0.01, "bump_cost": 0.02, "progress_coef": 0.1, "near_fire_coef": 0.05, "heat_dose_coef": 3.0}


class Digest:
    """A sha256 over nested dicts, arrays and scalars (keys sorted, dtypes included)."""

    def __init__(self) -> None:
        self.h = hashlib.sha256()

    def feed(self, x: object) -> None:
        if isinstance(x, dict):
            for k in sorted(x):
                self.h.update(k.encode())
                self.feed(x[k])
        elif isinstance(x, np.ndarray) and x.dtype != object:
            self.h.update(str(x.dtype).encode())
            self.h.update(np.ascontiguousarray(x).tobytes())
        elif isinstance(x, np.ndarray):
            self.h.update(repr(x.tolist()).encode())
        else:
            self.h.update(repr(x).encode())


def feed_episodes(d: Digest, env: FireEnv, episodes: int, rng: np.random.Generator, with_reset_info: bool) -> int:
    """Feed `episodes` episodes (seeds 0, 1, ...) of random actions from `rng` into d: each reset's
    observation (and info), then every step's observation, reward and info. Returns the steps taken."""
    n = 0
    for ep in range(episodes):
        obs, info = env.reset(seed=ep)
        d.feed(obs)
        if with_reset_info:
            d.feed(info)
        done = False
        while not done:
            obs, r, te, tr, info = env.step(int(rng.integers(5)))
            for x in (obs, r, info):
                d.feed(x)
            n += 1
            done = te or tr
    return n


def feed_vec_step(d: Digest, v, actions: np.ndarray) -> None:
    """Step vector env v and feed its observation, rewards, flags and info (the autoreset's final ones last)."""
    obs, r, te, tr, info = v.step(actions)
    for x in (obs, r, te, tr, {k: x for k, x in info.items() if k not in ("final_obs", "final_info")}):
        d.feed(x)
    if "final_info" in info:
        d.feed(info["final_info"])
        d.feed(info["final_obs"])


def main() -> None:
    d = Digest()
    n = 0
    for plan, cov in (("paper", 0.5), ("tiny", 0.3), (None, 0.4)):
        env = FireEnv(plan=plan, sensors=SENSORS, fire_coverage=cov, camera_resolution=24, max_steps=60, **SHAPING)
        n += feed_episodes(d, env, 3, np.random.default_rng(1), with_reset_info=True)
    for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        for nenv in (3, 9):
            v = firenav.make_vec(
                "firenav/PaperBuilding-v0",
                nenv,
                autoreset_mode=mode,
                camera_resolution=16,
                sensors=("pose", "pointgoal", "local_map", "waypoint", "thermal"),
                max_steps=40,
                fire_coverage=(0.2, 0.7),
                **SHAPING,
            )
            obs, info = v.reset(seed=5)
            d.feed(obs)
            d.feed(info)
            rng = np.random.default_rng(2)
            for _ in range(120):
                feed_vec_step(d, v, rng.integers(5, size=nenv))
                n += nenv
    out = {"sha256": d.h.hexdigest(), "steps": n}
    out.update(observed_tier_digest())
    out.update(terrain_camera_digest())
    print(json.dumps(out))


#: the sensors of the PPO presets (rl-residual; rl-camera's training env adds fire_waypoint)
OBSERVED = ("thermal", "seen_fire", "vitals", "pointgoal", "waypoint", "seen_waypoint", "fire_waypoint")


def observed_tier_digest() -> dict:
    """sha256 of the observed-tier sensors (seen_fire, seen_waypoint, vitals, fire_waypoint, 32^2 thermal) in
    vector envs of 3 and 9 envs, both autoreset modes, with a state saved and restored into a second env half
    way, and in a single env (its own digest key, so `sha256` stays comparable with older records)."""
    d = Digest()
    n = 0
    for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        for nenv in (3, 9):
            kw = dict(sensors=OBSERVED, camera_resolution=32, max_steps=30, fire_coverage=(0.2, 0.7), **SHAPING)
            v = firenav.make_vec("firenav/PaperBuilding-v0", nenv, autoreset_mode=mode, **kw)
            obs, info = v.reset(seed=7)
            d.feed(obs)
            d.feed(info)
            rng = np.random.default_rng(3)
            for t in range(90):
                if t == 45:  # continue in a twin restored from a saved state
                    twin = firenav.make_vec("firenav/PaperBuilding-v0", nenv, autoreset_mode=mode, **kw)
                    twin.reset(seed=123)
                    twin.load_state_dict(v.state_dict())
                    v = twin
                feed_vec_step(d, v, rng.integers(5, size=nenv))
                n += nenv
    env = FireEnv(plan="paper", sensors=OBSERVED, fire_coverage=0.5, camera_resolution=32, max_steps=40)
    n += feed_episodes(d, env, 2, np.random.default_rng(4), with_reset_info=False)
    return {"observed_sha256": d.h.hexdigest(), "observed_steps": n}


def terrain_camera_digest() -> dict:
    """sha256 of terrain frames in every mode (thermal with gain and hot fraction, RGB, depth, semantic) over a
    hilly ground with every surface class, fire, hot smoke and a person, for 3 and 9 envs (column blocks and
    whole envs per task), at two resolutions: the terrain camera's own key."""
    try:  # the camera's home before and after issue 28's one caster
        from firenav.sensors.caster import TerrainCamera
    except ImportError:
        from firenav.sensors.terrain_camera import TerrainCamera
    from firenav.fire.params import FireParams
    from firenav.sensors import raycast as RC
    from firenav.sensors.terrain_camera import NUM_SURFACES, TerrainGround
    from firenav.sensors.thermal import ThermalModel

    d = Digest()
    rng = np.random.default_rng(11)
    h, w = 30, 40
    yy, xx = np.mgrid[0:h, 0:w]
    elev = 6.0 * np.sin(yy / 5.0) * np.cos(xx / 7.0) + 0.3 * xx
    ground = TerrainGround(elev, rng.integers(0, NUM_SURFACES, (h, w)).astype(np.uint8))
    fp = FireParams()
    for nenv in (3, 9):
        burn = rng.choice(np.array([0, 0, 0, 1, 2], np.uint8), size=(nenv, 1, h, w))
        temp = (fp.ambient_c + 400.0 * rng.random((nenv, 1, h, w)) * (burn > 0)).astype(np.float32)
        smoke = (0.2 * rng.random((nenv, 1, h, w))).astype(np.float32)
        kind = np.zeros((nenv, 1, h, w), np.uint8)
        cam = np.stack([np.zeros(nenv, np.int64), rng.integers(2, h - 2, nenv), rng.integers(2, w - 2, nenv)], 1)
        heading = rng.integers(0, 4, nenv).astype(np.int64)
        person = np.stack([np.zeros(nenv, np.int64), cam[:, 1] + 2, cam[:, 2]], 1)
        active = np.ones(nenv, np.bool_)
        active[1] = False
        for res in (24, (20, 36)):
            tc = TerrainCamera(res, 90.0, (1, h, w), 5.0, fp, ThermalModel(), ground)
            H, W = tc.shape
            args = (kind, burn, temp, smoke, cam, heading, person, active)
            u8 = np.zeros((nenv, H, W), np.uint8)
            gain = np.zeros(nenv, np.int8)
            hot = np.zeros(nenv)
            keys = np.arange(nenv, dtype=np.uint64) * np.uint64(977)
            tick = np.arange(nenv, dtype=np.int64)
            sig = np.zeros((nenv, W, H), np.float32)
            tc.render(RC.MODE_THERMAL, *args, sig=sig, out_u8=u8, gain=gain, hot_frac=hot, keys=keys, tick=tick)
            d.feed({"thermal": u8, "gain": gain, "hot": hot, "sig": sig})
            sem = np.zeros((nenv, H, W), np.uint8)
            tc.render(RC.MODE_SEMANTIC, *args, out_u8=sem)
            dep = np.zeros((nenv, H, W), np.float32)
            tc.render(RC.MODE_DEPTH, *args, out_f32=dep)
            rgb = np.zeros((nenv, H, W, 3), np.uint8)
            tc.render(RC.MODE_RGB, *args, out_rgb=rgb)
            d.feed({"semantic": sem, "depth": dep, "rgb": rgb})
    return {"terrain_camera_sha256": d.h.hexdigest()}


if __name__ == "__main__":
    main()
