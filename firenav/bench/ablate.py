"""What a learned agent looks at: certified episodes with some of its inputs zeroed or replaced (`firenav ablate`).

Each *condition* runs the agent greedily (no evaluation epsilon) on the same certified episodes, once as it is
(the first condition, nothing zeroed) and once per `--zero` group (those observation entries replaced by zeros
before the agent sees them) or `--replace` group (entries replaced by another source: a sensor of the same
layout, or a waypoint vector naming another agent's action). For every condition it records the success rate
and, given a reference, the *agreement*: the fraction of the agent's greedy steps whose action equals the
reference's action in the same state. The reference is an agent (stepped in lockstep on the states the ablated
agent reaches, fed the true observation) or a planner-output sensor (`seen_waypoint`, `fire_waypoint`,
`waypoint`: its action is `firenav.agents.expert.expert_actions` of the true vector, the rule the camera agents
imitated).

Only learned agents can be ablated: their action is a function of their observation entries, so zeroing one
measures what it contributes. A planner reads the live simulator state through its `EpisodeContext`, so zeroing
its observation would change nothing and say nothing; it is refused. An agent counts as learned when it sets
`learned = True` (`firenav.agents.base.Agent`); ablation sets its `epsilon` attribute (evaluation exploration),
when it has one, to 0.

Output (`write_ablation`): `ablation.json` in the schema of issue 24
(`{"agent", "reference", "conditions": [{"zeroed", "replaced", "episodes", "success", "agreement"}]}`),
`episodes.json` (per-episode records, the protocol and the command) and a one-table `summary.md`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from firenav.bench.harness import BenchError, Protocol, agent_env_kwargs, protocol_episodes, reset_to_spec, resolve

#: planner-output sensors in the route-vector layout (`firenav.sensors.route.WAYPOINT_FIELDS`, plus `cut_off` for
#: the fire-aware two): a reference or replacement source whose action is `expert_actions` of the vector
WAYPOINT_SENSORS = ("seen_waypoint", "fire_waypoint", "waypoint")


class AblationError(BenchError):
    """Bad ablation input (a planner, an input the agent does not read, a source of the wrong shape)."""


@dataclass(frozen=True)
class Condition:
    """One ablation condition: inputs zeroed and inputs replaced by another source (sensor -> source)."""

    zeroed: tuple[str, ...] = ()
    replaced: dict[str, str] = field(default_factory=dict)

    def label(self) -> str:
        parts = [f"zero {', '.join(self.zeroed)}"] if self.zeroed else []
        parts += [f"{k} <- {v}" for k, v in self.replaced.items()]
        return "; ".join(parts) or "as is"


def is_learned(agent: Any) -> bool:
    """Whether an agent is a learned policy (acts from its observation entries alone)."""
    return bool(getattr(agent, "learned", False))


def parse_zero(groups: Sequence[str]) -> list[Condition]:
    """`--zero A,B --zero C` -> conditions zeroing {A, B} and {C}."""
    out = []
    for g in groups:
        names = tuple(dict.fromkeys(s.strip() for s in g.split(",") if s.strip()))
        if not names:
            raise AblationError(f"--zero {g!r}: name at least one sensor")
        out.append(Condition(zeroed=names))
    return out


def parse_replace(groups: Sequence[str]) -> list[Condition]:
    """`--replace A=X,B=Y --replace C=Z` -> conditions replacing {A: X, B: Y} and {C: Z}."""
    out = []
    for g in groups:
        rep: dict[str, str] = {}
        for item in (s.strip() for s in g.split(",")):
            if not item:
                continue
            k, sep, v = item.partition("=")
            if not sep or not k.strip() or not v.strip():
                raise AblationError(f"--replace expects SENSOR=AGENT_OR_SENSOR, got {item!r}")
            rep[k.strip()] = v.strip()
        if not rep:
            raise AblationError(f"--replace {g!r}: name at least one SENSOR=SOURCE")
        out.append(Condition(replaced=rep))
    return out


def action_vector(action: int, like: np.ndarray) -> np.ndarray:
    """A route vector (layout of `like`) whose `expert_actions` is `action`: the replacement an agent source feeds
    into a waypoint input. Distance is kept from `like`; cut_off (if present) is 0."""
    from firenav.agents.expert import _AHEAD, _BEHIND, _FURN, _LEFT, _RIGHT
    from firenav.env.kernels import BACK, FORWARD, JUMP, TURN_LEFT, TURN_RIGHT

    v = np.zeros_like(like)
    v[6] = like[6]  # distance (WAYPOINT_FIELDS[6])
    if action == FORWARD:
        v[_AHEAD] = 1
    elif action == BACK:
        v[_BEHIND] = 1
    elif action == TURN_LEFT:
        v[_LEFT] = 1
    elif action == TURN_RIGHT:
        v[_RIGHT] = 1
    elif action == JUMP:
        v[_AHEAD] = v[_FURN] = 1
    return v


class _Source:
    """The reference or a replacement source: a planner-output sensor or an agent stepped in lockstep."""

    def __init__(self, name: str) -> None:
        from firenav.agents.base import make_agent

        self.name = name
        self.sensor = name if name in WAYPOINT_SENSORS else None
        self.agent = None
        if self.sensor is None:
            try:
                self.agent = make_agent(name)
            except ValueError as exc:
                raise AblationError(
                    f"{name!r} is neither an agent nor a planner-output sensor ({', '.join(WAYPOINT_SENSORS)}): {exc}"
                ) from None
            if hasattr(self.agent, "epsilon"):
                self.agent.epsilon = 0.0  # a learned reference acts greedily too

    def sensors(self) -> tuple[str, ...]:
        return (self.sensor,) if self.sensor else tuple(self.agent.required_sensors() or ())

    def env_kwargs(self) -> dict[str, Any]:
        return {} if self.agent is None else dict(self.agent.env_kwargs() or {})

    def reset(self, ctx: Any, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        if self.agent is not None:
            self.agent.reset(ctx, obs, info)

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> int:
        if self.agent is not None:
            return int(self.agent.act(obs, info))
        from firenav.agents.expert import expert_actions

        return int(expert_actions(np.asarray(obs[self.sensor])))


def _merge_env_kwargs(base: dict[str, Any], extra: dict[str, Any], who: str) -> None:
    for k, v in extra.items():
        if k == "sensors":
            continue
        if k in base and base[k] != v:
            raise AblationError(f"{who} needs env argument {k}={v!r}, the ablated agent {k}={base[k]!r}")
        base[k] = v


def check_conditions(agent: Any, conditions: Sequence[Condition], sources: dict[str, _Source], space: Any) -> None:
    """AblationError for an input the agent does not read, or a replacement of another shape or layout."""
    reads = tuple(agent.required_sensors() or ())
    for cond in conditions:
        for s in (*cond.zeroed, *cond.replaced):
            if s not in reads:
                raise AblationError(f"agent {agent.name!r} does not read {s!r} (it reads {', '.join(reads)})")
        for s, src in cond.replaced.items():
            source = sources[src]
            if source.sensor is not None:
                a, b = space[s].shape, space[source.sensor].shape
                same_layout = s in WAYPOINT_SENSORS and source.sensor in WAYPOINT_SENSORS
                if a != b and not same_layout:
                    raise AblationError(f"--replace {s}={src}: {src} has shape {b}, {s} has shape {a}")
            elif s not in WAYPOINT_SENSORS:
                raise AblationError(
                    f"--replace {s}={src}: an agent can stand in only for a route input "
                    f"({', '.join(WAYPOINT_SENSORS)}), as the vector naming its action"
                )


def _replacement(target: np.ndarray, src_value: np.ndarray) -> np.ndarray:
    """A sensor source's vector in the target's shape (route vectors: the shared entries, cut_off 0 if absent)."""
    if src_value.shape == target.shape:
        return np.asarray(src_value, dtype=target.dtype).copy()
    out = np.zeros_like(target)
    n = min(len(out), len(src_value))
    out[:n] = src_value[:n]
    return out


def run_ablation(
    agent_name: str,
    conditions: Sequence[Condition],
    protocol: Protocol,
    reference: str | None = None,
    echo: Callable[[str], None] | None = None,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Run every condition (the as-is one first) on the protocol's certified episodes.
    Returns (ablation.json's object, per-episode records)."""
    from firenav.agents.base import EpisodeContext, make_agent
    from firenav.bench.protocol import make_env

    if protocol.kind != "certified":
        raise AblationError("ablation runs certified episodes only")
    try:
        agent = make_agent(agent_name)
    except ValueError as exc:
        raise AblationError(str(exc)) from None
    if not is_learned(agent):
        raise AblationError(
            f"{agent_name!r} is a planner (tier {agent.knowledge!r}), not a learned agent: it reads the live "
            "simulator state, not only its observation inputs, so zeroing inputs tells nothing about it; "
            "ablate a learned agent (dqn-camera, dqn-full, dqn-paper, dqn:PATH, ...)"
        )
    if hasattr(agent, "epsilon"):
        agent.epsilon = 0.0  # ablation runs act greedily
    conds = [Condition()] + [c for c in conditions if c.zeroed or c.replaced]
    names = {reference} if reference else set()
    names |= {src for c in conds for src in c.replaced.values()}
    sources = {n: _Source(n) for n in sorted(names)}
    if not protocol.plan_sha256:
        protocol, building = resolve(protocol)
    else:
        from firenav.bench.harness import load_building

        building = load_building(protocol.scenario)
    kw = agent_env_kwargs(agent, protocol, building)
    sensors = list(kw["sensors"])
    for n, src in sources.items():
        _merge_env_kwargs(kw, src.env_kwargs(), f"{n!r}")
        sensors += [s for s in src.sensors() if s not in sensors]
    kw["sensors"] = tuple(sensors)
    env = make_env(protocol, **kw)
    check_conditions(agent, conds, sources, env.observation_space)
    ref = sources.get(reference) if reference else None
    levels = protocol_episodes(building, protocol)
    out_conds: list[dict[str, Any]] = []
    records: list[dict[str, Any]] = []
    for ci, cond in enumerate(conds):
        t0 = time.perf_counter()
        wins = steps = same = n_ep = 0
        for lvl in levels:
            for slot, spec, _ in lvl:
                obs, info = reset_to_spec(env, spec)
                ctx = EpisodeContext.from_env(env)
                used = set(cond.replaced.values()) | ({reference} if reference else set())
                for n in used:
                    sources[n].reset(ctx, obs, info)
                agent.reset(ctx, _ablated(obs, cond, sources, {}), info)
                ep_steps = ep_same = 0
                while True:
                    acts = {n: sources[n].act(obs, info) for n in used}  # each source acts once per step
                    a = int(agent.act(_ablated(obs, cond, sources, acts), info))
                    if ref is not None:
                        ep_same += int(acts[reference] == a)
                    ep_steps += 1
                    obs, _, term, trunc, info = env.step(a)
                    if term or trunc:
                        break
                win = info["outcome"] == "success"
                wins += int(win)
                steps += ep_steps
                same += ep_same
                n_ep += 1
                records.append(
                    {
                        "condition": ci,
                        "coverage": float(spec.coverage),
                        "slot": int(slot),
                        "seed": int(spec.seed),
                        "outcome": info["outcome"],
                        "success": bool(win),
                        "steps": ep_steps,
                        "agreeing_steps": ep_same if ref is not None else None,
                    }
                )
        row = {
            "zeroed": list(cond.zeroed),
            "replaced": dict(cond.replaced),
            "episodes": n_ep,
            "success": wins / n_ep if n_ep else 0.0,
            "agreement": (same / steps if steps else None) if ref is not None else None,
        }
        out_conds.append(row)
        if echo is not None:
            agr = "" if row["agreement"] is None else f", agreement {same}/{steps} = {row['agreement']:.4f}"
            echo(
                f"[{ci + 1}/{len(conds)}] {cond.label()}: success {wins}/{n_ep}{agr} ({time.perf_counter() - t0:.0f} s)"
            )
    return {"agent": agent_name, "reference": reference, "conditions": out_conds}, records


def _ablated(
    obs: dict[str, np.ndarray], cond: Condition, sources: dict[str, _Source], acts: dict[str, int]
) -> dict[str, np.ndarray]:
    """What the agent sees under a condition (the true observation is left untouched); `acts`: this step's
    action of each source on the true observation (an agent source missing from it feeds zeros, as at reset)."""
    if not cond.zeroed and not cond.replaced:
        return obs
    seen = dict(obs)
    for s in cond.zeroed:
        seen[s] = np.zeros_like(obs[s])
    for s, name in cond.replaced.items():
        src = sources[name]
        if src.sensor is not None:
            seen[s] = _replacement(obs[s], np.asarray(obs[src.sensor]))
        elif name in acts:
            seen[s] = action_vector(acts[name], np.asarray(obs[s]))
        else:
            seen[s] = np.zeros_like(obs[s])
    return seen


def summary_markdown(result: dict[str, Any], command: str, protocol: Protocol) -> str:
    """The one-table summary.md."""
    ref = result["reference"]
    lines = [
        f"# Ablation of `{result['agent']}`",
        "",
        f"Certified episodes of `{protocol.scenario}` (coverage {', '.join(f'{c:g}' for c in protocol.coverages)}; "
        f"{protocol.episodes} per level; protocol seed {protocol.seed}), greedy (no evaluation epsilon). "
        + (
            f"Agreement: share of the agent's steps whose action equals `{ref}`'s in the same state."
            if ref
            else "No reference: no agreement."
        ),
        "",
        f"    {command}",
        "",
        "| zeroed | replaced | episodes | success | agreement |",
        "|---|---|---:|---:|---:|",
    ]
    for c in result["conditions"]:
        z = ", ".join(c["zeroed"]) or "—"
        r = ", ".join(f"{k} ← {v}" for k, v in c["replaced"].items()) or "—"
        a = "—" if c["agreement"] is None else f"{100 * c['agreement']:.1f} %"
        lines.append(f"| {z} | {r} | {c['episodes']} | {100 * c['success']:.1f} % | {a} |")
    return "\n".join(lines) + "\n"


def write_ablation(
    out: str | Path, result: dict[str, Any], records: list[dict[str, Any]], command: str, protocol: Protocol
) -> None:
    """ablation.json, episodes.json and summary.md into `out`, each written atomically."""
    from firenav.io import atomic_write_json, atomic_write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "ablation.json", result, indent=2)
    atomic_write_json(
        out / "episodes.json", {"command": command, "protocol": protocol.to_json(), "episodes": records}, indent=1
    )
    atomic_write_text(out / "summary.md", summary_markdown(result, command, protocol))
