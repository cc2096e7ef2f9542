"""How often a learned agent picks the `fire-waypoint` expert's action on the states it visits itself.

Runs the agent on certified episodes of the paper building and, at every step, compares its action with the
expert's action on the same observation (`firenav.agents.expert.expert_actions` of the `fire_waypoint`
vector, which the harness adds to the env for this). Prints JSON and writes it to --out.

    .venv/bin/python benchmarks/expert_agreement.py --agents dqn-full,dqn-full:generated --episodes 10 \
        --out results/expert_agreement.json
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from firenav.agents.base import EpisodeContext, make_agent
from firenav.agents.expert import expert_actions
from firenav.bench import harness as H
from firenav.env.fire_env import FireEnv
from firenav.io import atomic_write_json


def agreement(agent_name: str, protocol: H.Protocol, building) -> dict:
    agent = make_agent(agent_name)
    kw = H.agent_env_kwargs(agent, protocol, building)
    kw["sensors"] = tuple(dict.fromkeys(tuple(kw["sensors"]) + ("fire_waypoint",)))
    env = FireEnv(**kw)
    same = total = 0
    per_level = []
    for lvl in H.protocol_episodes(building, protocol):
        s_lvl = t_lvl = 0
        for _, spec, _ in lvl:
            obs, info = H.reset_to_spec(env, spec)
            ctx = EpisodeContext.from_env(env)
            agent.reset(ctx, obs, info)
            done = False
            while not done:
                a = agent.act(obs, info)
                s_lvl += int(a == int(expert_actions(np.asarray(obs["fire_waypoint"]))))
                t_lvl += 1
                obs, _, term, trunc, info = env.step(a)
                done = term or trunc
        per_level.append(
            {
                "coverage": lvl[0][1].coverage if lvl else None,
                "steps": t_lvl,
                "agreement": s_lvl / t_lvl if t_lvl else None,
            }
        )
        same += s_lvl
        total += t_lvl
    return {
        "agent": agent_name,
        "tier": agent.knowledge,
        "steps": total,
        "agreement": same / total,
        "levels": per_level,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", default="dqn-full,dqn-full:generated")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--out", default="results/expert_agreement.json")
    args = ap.parse_args()
    protocol, building = H.resolve(H.Protocol(episodes=args.episodes))
    t0 = time.perf_counter()
    out = {
        "protocol": "certified",
        "episodes_per_level": args.episodes,
        "agents": [agreement(a.strip(), protocol, building) for a in args.agents.split(",") if a.strip()],
    }
    out["seconds"] = time.perf_counter() - t0
    atomic_write_json(args.out, out)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
