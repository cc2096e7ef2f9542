"""Recording any registered agent (`firenav demos record`) into the same dataset format as human play.

Episodes come from the benchmark harness (`firenav.bench.harness.protocol_episodes`); with the certified
protocol (the default) every one is an episode the oracle solves. The default protocol seed is 1, not the
benchmark's 0, so recorded demonstrations never share a start, target or fire with the default benchmark.
The env has the student's sensors (what the network reads, from a DQN preset or `--sensors`) plus whatever
the agent needs; only the student's sensors are stored.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from gymnasium import spaces

RECORD_SEED = 1
"""Default protocol seed of recorded demonstrations (the benchmark's default is 0)."""


def student_setup(config: str = "fast", sensors: Sequence[str] | None = None) -> tuple[tuple[str, ...], dict, int]:
    """(sensors, env kwargs, max_steps) of a DQN preset, with `sensors` overriding the preset's."""
    from firenav.agents.dqn.config import preset

    cfg = preset(config)
    chosen = tuple(sensors) if sensors else tuple(cfg.sensors)
    from firenav.sensors import available_sensors

    bad = [s for s in chosen if s not in available_sensors()]
    if bad:
        raise ValueError(f"unknown sensor(s) {', '.join(bad)}; known: {', '.join(available_sensors())}")
    return chosen, dict(cfg.env_kwargs), int(cfg.max_steps)


def load_scenario(scenario: str, seed: int = 0):
    """A Building for 'paper', 'tiny', 'generated' (one procedural building from `seed`) or a plan path."""
    if scenario == "generated":
        from firenav.world.generator import generate_building

        return generate_building(seed=int(seed), floors=3, height=21, width=41)
    from firenav.bench.harness import load_building

    return load_building(scenario)


def certified_specs(building: Any, protocol: Any, certified: bool) -> list[tuple[int, Any]]:
    """(slot, EpisodeSpec) of a protocol, coverage by coverage: the harness's certified episodes (every one solved
    by the oracle; `firenav.bench.certify`) or its raw ones."""
    from dataclasses import replace

    from firenav.bench.harness import protocol_episodes

    p = replace(protocol, kind="certified" if certified else "raw")
    return [(slot, spec) for lvl in protocol_episodes(building, p) for slot, spec, _ in lvl]


def record_agent(
    agent_name: str,
    out: str,
    *,
    scenario: str = "paper",
    coverages: Sequence[float] = (0.1, 0.3, 0.5),
    episodes: int = 10,
    seed: int = RECORD_SEED,
    certified: bool = True,
    config: str = "fast",
    sensors: Sequence[str] | None = None,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Record `agent_name` on the protocol's episodes into dataset `out` (appending if it exists and matches)."""
    from firenav.agents.base import EpisodeContext, make_agent
    from firenav.bench.harness import Protocol, agent_env_kwargs, plan_fingerprint, resolve
    from firenav.dataset import DemoWriter, EpisodeRecorder, firenav_metadata
    from firenav.env.fire_env import FireEnv

    keys, student_kw, max_steps = student_setup(config, sensors)
    protocol, building = resolve(
        Protocol(
            scenario=scenario,
            coverages=tuple(float(c) for c in coverages),
            episodes=int(episodes),
            seed=int(seed),
            max_steps=max_steps,
        )
    )
    agent = make_agent(agent_name)
    kw = agent_env_kwargs(agent, protocol, building)
    for k, v in student_kw.items():
        if k in kw and kw[k] != v:
            raise ValueError(f"agent {agent_name!r} needs env argument {k}={kw[k]!r}, the student {k}={v!r}")
        kw[k] = v
    kw["sensors"] = tuple(dict.fromkeys(tuple(keys) + tuple(kw["sensors"])))
    env = FireEnv(**kw)
    obs_space = spaces.Dict({k: env.observation_space[k] for k in keys})
    meta = firenav_metadata(
        producer=agent_name,
        scenario=scenario,
        plan_sha256=plan_fingerprint(building),
        sensors=keys,
        env_kwargs=student_kw,
        cell_m=building.cell_m,
        max_steps=max_steps,
        plan_text=building.to_text(),
        extra={
            "knowledge": getattr(agent, "knowledge", ""),
            "protocol": protocol.to_json(),
            "certified": bool(certified),
        },
    )
    writer = DemoWriter(out, obs_space, meta)
    t0 = time.perf_counter()
    n = 0
    succ = 0
    for i, spec in certified_specs(building, protocol, certified):
        options = {
            "start": spec.start,
            "target": spec.target,
            "heading": spec.heading,
            "fire_seed": spec.seed,
            "coverage": spec.coverage,
        }
        obs, info = env.reset(seed=int(spec.seed), options=options)
        rec = EpisodeRecorder(
            keys,
            obs,
            info,
            seed=int(spec.seed),
            options={**{k: list(v) if isinstance(v, tuple) else v for k, v in options.items()}, "protocol_slot": i},
        )
        core = env.core
        ep = env.spec_episode
        ctx = EpisodeContext(
            building=env.building,
            spec=ep,
            scenario=core.scenario.with_coverage(ep.coverage),
            max_steps=int(env.config.max_steps),
            core=core,
            env_index=0,
            camera_fov_deg=float(env.config.camera_fov_deg),
        )
        agent.reset(ctx, obs, info)
        while True:
            a = int(agent.act(obs, info))
            obs, r, term, trunc, info = env.step(a)
            rec.add(a, obs, r, term, trunc, info)
            if term or trunc:
                break
        episode = rec.finish()
        writer.append(episode)
        n += 1
        succ += episode.outcome == "success"
        if on_episode is not None:
            on_episode({"slot": i, "coverage": spec.coverage, "outcome": episode.outcome, "steps": episode.steps})
    return {
        "dataset": str(writer.root),
        "agent": agent_name,
        "episodes": n,
        "success_rate": succ / max(n, 1),
        "wall_s": round(time.perf_counter() - t0, 2),
        "total_in_dataset": writer.total_episodes,
    }
