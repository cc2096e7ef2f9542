"""Certified benchmark of the planners (and the building-trained shipped models, zero-shot) on a wildfire terrain.

Episodes: the harness's placements (`episode_placements`: one target per episode, spread over the terrain, a
crew start each) at every coverage level; for each, fire seeds are drawn from a fixed sequence and the first
episode the oracle solves under the env's own rules is kept (at most --max-draws; a target with none is
counted and skipped). This is the certified protocol of issue 10 done by hand until the harness has it; the
episodes run through the harness's EpisodeRunner (`firenav.wildfire.bench.WildfireEpisodeRunner`), and the
summary through the harness's metrics and reports. Prints the summary JSON; writes episodes.jsonl,
certification.json, summary.json/.md/.png under --out.

    .venv/bin/python benchmarks/wildfire_bench.py [--scenario wildfire] [--coverage 0.1,0.3,0.5,0.7]
        [--episodes 25]
        [--agents random-walk,bfs,...] [--out results/wildfire/bench]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

DEFAULT_AGENTS = ("random-walk,bfs,dfs,dijkstra,astar,risk-astar-oneshot,astar-replan,astar-replan-observed,dstar-lite,"
                  "risk-astar,fire-waypoint,dqn,oracle")


def certified_specs(runner, protocol, max_draws: int) -> tuple[list[list], dict]:
    """specs[level] of certified episodes (with their episode index) and the certification statistics."""
    from firenav.bench.harness import episode_placements, fire_seed
    from firenav.fire.scenario import EpisodeSpec

    place = episode_placements(runner.building, protocol.seed, protocol.episodes)
    env = runner._label_env
    out, stats = [], {}
    for c in protocol.coverages:
        level, draws, skipped, cov_cert, cov_all = [], 0, 0, [], []
        t0 = time.perf_counter()
        for i, (s, t, h) in enumerate(place):
            for k in range(max_draws):
                spec = EpisodeSpec(start=s, target=t, heading=h, seed=fire_seed(protocol.seed, c, i) + 7919 * k,
                                   coverage=float(c))
                draws += 1
                _, info = env.reset(options={"start": s, "target": t, "heading": h, "fire_seed": spec.seed,
                                             "coverage": spec.coverage})
                cov_all.append(info["fire_coverage"])
                if runner.label(spec).solvable:
                    level.append((i, spec, k + 1))
                    cov_cert.append(info["fire_coverage"])
                    break
            else:
                skipped += 1
        out.append(level)
        stats[f"{c:g}"] = {
            "certified": len(level), "draws": draws, "rejection_rate": 1.0 - len(level) / max(draws, 1),
            "targets_without_solvable_draw": skipped,
            "mean_coverage_at_start_certified": float(np.mean(cov_cert)) if cov_cert else None,
            "mean_coverage_at_start_all_draws": float(np.mean(cov_all)) if cov_all else None,
            "certification_s": time.perf_counter() - t0,
        }
    return out, stats


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="wildfire")
    ap.add_argument("--coverage", default="0.1,0.3,0.5,0.7")
    ap.add_argument("--episodes", type=int, default=25)
    ap.add_argument("--max-draws", type=int, default=16)
    ap.add_argument("--agents", default=DEFAULT_AGENTS)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/wildfire/bench")
    a = ap.parse_args()
    from firenav.bench.harness import Protocol
    from firenav.bench.metrics import summarize
    from firenav.bench.report import write_reports
    from firenav.io import atomic_write_text
    from firenav.wildfire.bench import load_building, make_runner, terrain_fingerprint

    cov = tuple(float(x) for x in a.coverage.split(","))
    protocol = Protocol(scenario=a.scenario, coverages=cov, episodes=a.episodes, seed=a.seed)
    protocol.validate()
    building = load_building(a.scenario)
    runner = make_runner(protocol, building)
    agents = [x.strip() for x in a.agents.split(",") if x.strip()]
    t0 = time.perf_counter()
    specs, cert = certified_specs(runner, protocol, a.max_draws)
    t_cert = time.perf_counter() - t0
    records = []
    t1 = time.perf_counter()
    for level in specs:
        for i, spec, ndraw in level:
            label = runner.label(spec)
            for ag in agents:
                r = runner.run(ag, spec, i, label)
                r["draws"] = ndraw
                r["knowledge"] = getattr(runner.agent(ag), "knowledge", None)
                records.append(r)
    t_run = time.perf_counter() - t1
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "episodes.jsonl", "".join(json.dumps(r) + "\n" for r in records))
    summary = summarize(records, agents, list(cov))
    summary["protocol"] = {**protocol.to_json(), "certified": True, "max_draws": a.max_draws,
                           "terrain_sha256": terrain_fingerprint(a.scenario)}
    summary["building"] = a.scenario
    summary["complete"] = all(len(level) == a.episodes for level in specs)
    summary["certification"] = cert
    summary["knowledge"] = {ag: getattr(runner.agent(ag), "knowledge", None) for ag in agents}
    summary["timing_s"] = {"certification": t_cert, "episodes": t_run}
    write_reports(out, summary)
    atomic_write_text(out / "certification.json", json.dumps(cert, indent=1) + "\n")
    print(json.dumps({k: summary[k] for k in ("certification", "timing_s", "knowledge")}, indent=1))
    print((out / "summary.md").read_text())


if __name__ == "__main__":
    main()
