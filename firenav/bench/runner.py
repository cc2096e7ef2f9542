"""Running episodes: the env an agent needs (`agent_env_kwargs`), resetting an env to one episode
(`reset_to_spec`), and `EpisodeRunner`, which owns a process's agents and envs and turns an episode into its
record. Each worker process of a sweep builds its own runner (`_init_worker`).

In the bench package's chain: `scenarios` < `protocol` < `certify` < `ray_backend` < `runner` < `records` <
`harness`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from firenav.bench.protocol import PROTOCOL_ENV_KEYS, BenchError, Protocol
from firenav.fire.scenario import EpisodeSpec
from firenav.world.building import Building


@dataclass(frozen=True)
class SlotInfo:
    """What the protocol knows of an episode before any agent runs it (certified episodes only)."""

    optimal_length: int
    draws: int
    replaced: int


def agent_env_kwargs(agent: Any, protocol: Protocol, building: Building) -> dict[str, Any]:
    """The env arguments for an agent: the protocol's, its sensors and its own extras (checked)."""
    extra = dict(agent.env_kwargs() or {})
    bad = sorted(set(extra) & PROTOCOL_ENV_KEYS)
    if bad:
        raise BenchError(f"agent {agent.name!r}: env_kwargs() may not change protocol argument(s) {', '.join(bad)}")
    sensors = tuple(agent.required_sensors() or ()) or ("pose",)
    kw = {"plan": building, "sensors": sensors, **protocol.env_kwargs()}
    kw.update(extra)
    return kw


def spec_options(spec: EpisodeSpec) -> dict[str, Any]:
    """The reset options that make an env run exactly this episode (start, target, heading, fire seed, coverage)."""
    return {
        "start": spec.start,
        "target": spec.target,
        "heading": spec.heading,
        "fire_seed": spec.seed,
        "coverage": spec.coverage,
    }


def reset_to_spec(env: Any, spec: EpisodeSpec) -> tuple[dict[str, Any], dict[str, Any]]:
    """Reset a single env to exactly this episode (start, target, heading, fire seed, coverage)."""
    return env.reset(seed=int(spec.seed), options=spec_options(spec))


def _certified_label(info: SlotInfo) -> Any:
    """The oracle's verdict on a certified episode, known since it was certified (solvable, optimal length)."""
    from firenav.planners.oracle import OracleResult

    return OracleResult(True, int(info.optimal_length), None, None, None)


FINAL_INFO = ("outcome", "steps", "moves", "bumps", "heat_dose", "distance_to_target")
"""The entries of an episode's last info that its record keeps."""


def episode_record(
    agent_name: str,
    tier: str,
    spec: EpisodeSpec,
    episode: int,
    label: Any,
    final: dict[str, Any],
    fire_contacts: int,
    min_fire_distance: float,
    think_s: float,
    decisions: list[float],
    wall_s: float,
) -> dict[str, Any]:
    """An episode's record (one line of episodes.jsonl), built in one place for the per-episode and the batched
    runs so that both write the same fields from the same values. `final`: the last info's FINAL_INFO entries."""
    return {
        "agent": agent_name,
        "tier": tier,
        "coverage": float(spec.coverage),
        "episode": int(episode),
        "seed": int(spec.seed),
        "start": list(spec.start),
        "target": list(spec.target),
        "heading": int(spec.heading),
        "outcome": str(final["outcome"]),
        "success": bool(final["outcome"] == "success"),
        "steps": int(final["steps"]),
        "path_length": int(final["moves"]),
        "bumps": int(final["bumps"]),
        "optimal_length": None if label.length is None else int(label.length),
        "solvable": bool(label.solvable),
        "fire_contacts": int(fire_contacts),
        "min_fire_distance_m": float(min_fire_distance),
        "heat_dose": float(final["heat_dose"]),
        "final_distance_to_target": int(final["distance_to_target"]),
        "agent_ms": 1e3 * think_s,
        "decision_ms": decisions,
        "wall_ms": 1e3 * wall_s,
    }


class EpisodeRunner:
    """Owns the agents and envs of one process and runs episodes (each worker builds its own)."""

    def __init__(self, protocol: Protocol, building: Building) -> None:
        from firenav.bench.protocol import make_env  # FireEnv, or WildfireEnv for a terrain scenario

        self.protocol = protocol
        self.building = building
        self._envs: dict[str, Any] = {}
        self._agents: dict[str, Any] = {}
        self._label_env = make_env(protocol, plan=building, sensors=("pose",), **protocol.env_kwargs())

    def agent(self, name: str) -> Any:
        from firenav.agents.base import make_agent

        if name not in self._agents:
            self._agents[name] = make_agent(name)
        return self._agents[name]

    def env_for(self, agent: Any) -> Any:
        from firenav.bench.protocol import make_env

        kw = agent_env_kwargs(agent, self.protocol, self.building)
        key = json.dumps({k: v for k, v in kw.items() if k != "plan"}, sort_keys=True, default=repr)
        if key not in self._envs:
            self._envs[key] = make_env(self.protocol, **kw)
        return self._envs[key]

    def vec_env_for(self, agent: Any, num_envs: int) -> Any:
        """A vector env of `num_envs` envs with the agent's settings (the batched runs; kept per size)."""
        from firenav.bench.protocol import make_vec_env

        kw = agent_env_kwargs(agent, self.protocol, self.building)
        key = json.dumps({k: v for k, v in kw.items() if k != "plan"}, sort_keys=True, default=repr) + f"#{num_envs}"
        if key not in self._envs:
            self._envs[key] = make_vec_env(self.protocol, int(num_envs), **kw)
        return self._envs[key]

    def label(self, spec: EpisodeSpec) -> Any:
        """The oracle's verdict on an episode (solvable, optimal length), shared by all agents."""
        from firenav.planners.oracle import solve_episode

        core = self._label_env.core
        return solve_episode(
            self.building,
            spec,
            core.scenario.with_coverage(spec.coverage),
            self.protocol.max_steps,
            core.step_seconds / 60.0,
        )

    def run(
        self,
        agent_name: str,
        spec: EpisodeSpec,
        episode: int,
        label: Any = None,
        env: Any = None,
        on_frame: Callable[[Any], None] | None = None,
    ) -> dict[str, Any]:
        """Run one episode; returns its record. `env` overrides the agent's env (e.g. one that renders);
        `on_frame(env.render())` is called after the reset and after every step when given."""
        from firenav.agents.base import EpisodeContext
        from firenav.env import kernels as AK

        t_wall = time.perf_counter()
        label = self.label(spec) if label is None else label
        agent = self.agent(agent_name)
        env = self.env_for(agent) if env is None else env
        obs, info = reset_to_spec(env, spec)
        if on_frame is not None:
            on_frame(env.render())
        core = env.core
        ctx = EpisodeContext.from_env(env)
        t0 = time.perf_counter()
        agent.reset(ctx, obs, info)
        think = time.perf_counter() - t0
        min_fd = float(info["fire_distance"])
        decisions: list[float] = []  # per-decision cost, ms (the p99 of a sweep: benchmarks/decision_cost.py)
        while True:
            t0 = time.perf_counter()
            a = agent.act(obs, info)
            dt = time.perf_counter() - t0
            think += dt
            decisions.append(round(1e3 * dt, 4))
            obs, _, term, trunc, info = env.step(a)
            if on_frame is not None:
                on_frame(env.render())
            min_fd = min(min_fd, float(info["fire_distance"]))
            if term or trunc:
                break
        return episode_record(
            agent_name,
            str(agent.knowledge),
            spec,
            episode,
            label,
            {k: info[k] for k in FINAL_INFO},
            int(core.stats[0, AK.S_CONTACTS]),
            min_fd,
            think,
            decisions,
            time.perf_counter() - t_wall,
        )

    def run_batch(
        self, agent_name: str, episodes: list[tuple[int, EpisodeSpec, SlotInfo | None]]
    ) -> list[dict[str, Any]]:
        """One agent on many episodes at once (its `batch_actor`): one vector env, one call of the actor (one
        batched network forward) per step. Records as `run_task` writes them; the timing fields share each
        step's cost among the episodes still running. ValueError if the agent cannot act in batches."""
        from firenav.env import kernels as AK

        t_wall = time.perf_counter()
        agent = self.agent(agent_name)
        specs = [spec for _, spec, _ in episodes]
        actor = agent.batch_actor(specs)
        if actor is None:
            raise ValueError(f"agent {agent_name!r} cannot act in batches (no batch_actor)")
        labels = [self.label(spec) if info is None else _certified_label(info) for _, spec, info in episodes]
        n = len(specs)
        env = self.vec_env_for(agent, n)
        obs, _ = env.reset(seed=[int(s.seed) for s in specs], options=[spec_options(s) for s in specs])
        core = env.core
        min_fd = [float(core.fire_dist[i]) * core.cell_m for i in range(n)]  # as FireEnv's info computes it
        live = np.ones(n, np.bool_)
        final: list[dict[str, Any] | None] = [None] * n
        contacts = [0] * n
        think = [0.0] * n
        decisions: list[list[float]] = [[] for _ in range(n)]
        while live.any():
            t0 = time.perf_counter()
            acts = np.asarray(actor(obs, live.copy()), np.int64)
            share = (time.perf_counter() - t0) / int(live.sum())
            running = np.flatnonzero(live)
            obs, _, term, trunc, info = env.step(acts)
            for i in running:
                think[i] += share
                decisions[i].append(round(1e3 * share, 4))
                min_fd[i] = min(min_fd[i], float(core.fire_dist[i]) * core.cell_m)
                if term[i] or trunc[i]:  # read now: the next step autoresets this env
                    final[i] = {k: info[k][i] for k in FINAL_INFO}
                    contacts[i] = int(core.stats[i, AK.S_CONTACTS])
                    live[i] = False
        wall = (time.perf_counter() - t_wall) / n
        recs = []
        for i, (slot, spec, slot_info) in enumerate(episodes):
            rec = episode_record(
                agent_name,
                str(agent.knowledge),
                spec,
                slot,
                labels[i],
                final[i],
                contacts[i],
                min_fd[i],
                think[i],
                decisions[i],
                wall,
            )
            recs.append(self._stamp(rec, slot_info))
        return recs

    def _stamp(self, rec: dict[str, Any], info: SlotInfo | None) -> dict[str, Any]:
        rec["protocol"] = self.protocol.kind
        if info is not None:
            rec["draws"] = int(info.draws)
            rec["replaced"] = int(info.replaced)
        return rec

    def run_task(self, task: Task, on_agent: Callable[[int, str], None] | None = None) -> list[dict[str, Any]]:
        """All requested agents on one episode (the oracle label is computed once, or taken from certification).
        on_agent(i, name) is called before each agent runs (the compile stage's progress)."""
        _, episode, spec, agents, info = task
        if on_agent is not None:
            on_agent(-1, "oracle label" if info is None else agents[0])
        label = self.label(spec) if info is None else _certified_label(info)
        recs = []
        for i, a in enumerate(agents):
            if on_agent is not None:
                on_agent(i, a)
            recs.append(self.run(a, spec, episode, label))
        return [self._stamp(r, info) for r in recs]


Task = tuple[int, int, EpisodeSpec, tuple[str, ...], "SlotInfo | None"]
"""(coverage index, slot, spec, agent names, certification info)."""


_RUNNER: EpisodeRunner | None = None


def _init_worker(protocol_json: dict[str, Any], building: Building) -> None:
    global _RUNNER
    _RUNNER = EpisodeRunner(Protocol.from_json(protocol_json), building)


def _worker_task(task: Task) -> list[dict[str, Any]]:
    assert _RUNNER is not None
    return _RUNNER.run_task(task)
