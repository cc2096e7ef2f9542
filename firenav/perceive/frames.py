"""Camera frames along the routes agents walk: training data from generated buildings, evaluation data from the
certified episodes of a plan.

Every step of an episode driven by a route agent (the oracle's winning route, the one-shot A*, D* Lite) records
the first-person `thermal` frame, its `semantic` labels (smoke ignored: the ground truth), and on request the
`rgb` and `depth` frames and the pose. Labels therefore cost nothing and need no download.

This module drives envs, agents and the harness's certified episodes: it sits above them in the import stack
(tests/test_import_stack.py places it with `demos`), while the network, the sensor and the mapper sit with
`sensors`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from firenav.fire.scenario import EpisodeSpec
from firenav.world.building import Building

TRAIN_COVERAGES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
"""Every coverage level the benchmark uses, and a fire-free one."""
EVAL_COVERAGES = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
"""The benchmark's coverage levels."""
ROUTE_AGENTS = ("oracle", "dstar-lite", "astar")
"""Agents whose routes the frames follow: the optimum through the real fire, a replanner that sees, a one-shot."""
TRAIN_SEED_BASE = 50_000
"""Generated training buildings use generator seeds from here (the shipped plans use small seeds)."""


@dataclass
class FrameSet:
    """Frames of many episodes, stacked (N frames)."""

    thermal: np.ndarray  # uint8 [N, H, W]
    semantic: np.ndarray  # uint8 [N, H, W]
    coverage: np.ndarray  # float32 [N], the episode's requested coverage
    episode: np.ndarray  # int32 [N], index of the episode the frame belongs to
    pose: np.ndarray  # int32 [N, 4]: floor, row, col, heading
    rgb: np.ndarray | None = None  # uint8 [N, H, W, 3]
    depth: np.ndarray | None = None  # float32 [N, H, W]
    buildings: list[str] = field(default_factory=list)  # fingerprints of the buildings the frames come from

    def __len__(self) -> int:
        return int(self.thermal.shape[0])

    def select(self, mask: np.ndarray) -> FrameSet:
        return FrameSet(
            self.thermal[mask],
            self.semantic[mask],
            self.coverage[mask],
            self.episode[mask],
            self.pose[mask],
            None if self.rgb is None else self.rgb[mask],
            None if self.depth is None else self.depth[mask],
            list(self.buildings),
        )

    @staticmethod
    def concat(parts: Sequence[FrameSet]) -> FrameSet:
        if not parts:
            raise ValueError("FrameSet.concat: no frames")

        def cat(name: str) -> np.ndarray | None:
            arrs = [getattr(p, name) for p in parts]
            return None if any(a is None for a in arrs) else np.concatenate(arrs)

        eps, off = [], 0
        for p in parts:
            eps.append(p.episode + off)
            off += int(p.episode.max()) + 1 if len(p) else 0
        fps: list[str] = []
        for p in parts:
            fps.extend(x for x in p.buildings if x not in fps)
        return FrameSet(
            cat("thermal"), cat("semantic"), cat("coverage"), np.concatenate(eps), cat("pose"),
            cat("rgb"), cat("depth"), fps,
        )  # fmt: skip


def episode_frames(
    building: Building,
    specs: Iterable[EpisodeSpec],
    agents: Sequence[str] = ROUTE_AGENTS,
    rgb: bool = False,
    depth: bool = False,
    max_steps: int = 400,
    resolution: int = 64,
    max_frames: int | None = None,
    env_kwargs: dict | None = None,
) -> FrameSet:
    """Frames of each spec walked by each agent in turn (agent i of the list takes episodes i, i + len, ...)."""
    from firenav.agents.base import EpisodeContext, make_agent
    from firenav.bench.harness import reset_to_spec
    from firenav.env.fire_env import FireEnv
    from firenav.perceive.segmenter import building_fingerprint

    sensors = ["thermal", "semantic", "pose"] + (["rgb"] if rgb else []) + (["depth"] if depth else [])
    kw = {"fire_coverage": 0.0, "max_steps": int(max_steps), "camera_resolution": int(resolution)}
    kw.update(env_kwargs or {})
    env = FireEnv(plan=building, sensors=tuple(sensors), **kw)
    made = {name: make_agent(name) for name in agents}
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("thermal", "semantic", "pose", "rgb", "depth")}
    cov: list[float] = []
    epi: list[int] = []
    n = 0
    for i, spec in enumerate(specs):
        agent = made[agents[i % len(agents)]]
        obs, info = reset_to_spec(env, spec)
        agent.reset(EpisodeContext.from_env(env), obs, info)
        while True:
            for k in cols:
                if k in obs:
                    cols[k].append(np.asarray(obs[k]).copy())
            cov.append(float(spec.coverage))
            epi.append(i)
            n += 1
            if max_frames is not None and n >= max_frames:
                break
            obs, _, term, trunc, info = env.step(agent.act(obs, info))
            if term or trunc:
                break
        if max_frames is not None and n >= max_frames:
            break
    if not n:
        raise ValueError(f"no frames from building {building.name!r}: no episode was given")
    return FrameSet(
        thermal=np.stack(cols["thermal"]),
        semantic=np.stack(cols["semantic"]),
        coverage=np.asarray(cov, np.float32),
        episode=np.asarray(epi, np.int32),
        pose=np.stack(cols["pose"]).astype(np.int32),
        rgb=np.stack(cols["rgb"]) if rgb else None,
        depth=np.stack(cols["depth"]) if depth else None,
        buildings=[building_fingerprint(building)],
    )


def training_building(index: int) -> Building:
    """Generated training building `index`: generator seed TRAIN_SEED_BASE + index, 1-3 floors, 15-25 x 25-45
    cells, furniture density 0.04-0.14 (drawn from the index, so the set is reproducible)."""
    from firenav.world.generator import generate_building

    rng = np.random.default_rng(TRAIN_SEED_BASE + int(index))
    return generate_building(
        TRAIN_SEED_BASE + int(index),
        floors=int(rng.integers(1, 4)),
        height=int(rng.integers(15, 26)),
        width=int(rng.integers(25, 46)),
        furniture_density=float(rng.uniform(0.04, 0.14)),
    )


def random_specs(
    building: Building, n: int, seed: int, coverages: Sequence[float] = TRAIN_COVERAGES
) -> list[EpisodeSpec]:
    """n episodes of a building drawn like the env draws them (start, target, heading, fire seed), cycling
    through `coverages`; fire seeds stay below the benchmark's 1_000_000."""
    from firenav.env.fire_env import FireEnv

    env = FireEnv(plan=building, sensors=("pose",), fire_coverage=0.0)
    rng = np.random.default_rng(seed)
    out = []
    for i in range(int(n)):
        opts = {"coverage": float(coverages[i % len(coverages)]), "fire_seed": int(rng.integers(0, 900_000))}
        spec, _, _ = env.core.draw_episode(0, rng, opts)
        out.append(spec)
    return out


def certified_specs(
    scenario: str, episodes: int, seed: int, coverages: Sequence[float] = EVAL_COVERAGES, max_steps: int = 400
) -> tuple[Building, list[EpisodeSpec]]:
    """The building of `scenario` and its certified benchmark episodes (the oracle solves each), level by level."""
    from firenav.bench.certify import load_or_certify
    from firenav.bench.harness import Protocol, resolve

    proto, building = resolve(
        Protocol(scenario=scenario, coverages=tuple(float(c) for c in coverages), episodes=int(episodes),
                 seed=int(seed), max_steps=int(max_steps))
    )  # fmt: skip
    cs = load_or_certify(proto, building)
    return building, [e.spec for level in cs.levels for e in level]
