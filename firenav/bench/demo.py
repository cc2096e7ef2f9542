"""`firenav demo`, the main job: the paper building, one certified episode that defeats one-shot A*, played
one above the other by one-shot A* (the paper's baseline), the planner of the best shipped learned agent's own
knowledge tier, and that learned agent; then a short certified benchmark grouped by tier.

The episode is picked by a stated rule, never by hand: the first certified episode (in slot order) of the
default protocol at coverage 0.5 in which one-shot A* does not reach the target. The best shipped agent is
the shipped learned model (`SHIPPED_LEARNED`, in that order of preference) with the highest success on the
short benchmark's certified episodes; its tier is printed beside its name. A learned agent is shown beside the
planner of its own tier (`TIER_PLANNER`: D* Lite for `observed`), because comparing it only with one-shot A*,
which knows less, would credit the learning with what the knowledge gives (the guide's "compare like with like").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from firenav.bench import harness as H

DEMO_COVERAGE = 0.5
BASELINE = "astar"
SHIPPED_LEARNED = ("rl-residual", "dqn-camera", "dqn-full")
"""Shipped learned agents the demo may show, most preferred first (only those that exist are used)."""
TIER_PLANNER = {"plan": "random-walk", "initial": "astar", "observed": "dstar-lite", "full": "astar-replan"}
"""The planner a learned agent of each knowledge tier is shown beside (the strongest plain planner of that tier)."""
DEFAULT_AGENTS = ("random-walk", "astar", "dstar-lite", "astar-replan", "oracle")


def shipped_learned_agents() -> list[str]:
    """The shipped learned agents that load on this install."""
    from firenav.agents.base import make_agent

    out = []
    for name in SHIPPED_LEARNED:
        try:
            make_agent(name)
        except ValueError:
            continue
        out.append(name)
    return out


def pick_episode(building: Any, protocol: H.Protocol, baseline: str = BASELINE) -> tuple[int, Any, dict[str, Any]]:
    """(slot, spec, baseline's record) of the first certified episode at the protocol's only level in which the
    baseline fails; BenchError when it wins them all."""
    runner = H.EpisodeRunner(protocol, building)
    for slot, spec, info in H.protocol_episodes(building, protocol)[0]:
        rec = runner.run_task((0, slot, spec, (baseline,), info))[0]
        if not rec["success"]:
            return slot, spec, rec
    raise H.BenchError(f"{baseline} wins every certified episode at coverage {protocol.coverages[0]:g}")


def play(
    protocol: H.Protocol, building: Any, agent: str, slot: int, spec: Any, scale: int = 6
) -> tuple[dict[str, Any], list[np.ndarray]]:
    """Run one episode with a rendering env through the harness's runner; (record, frames)."""
    from firenav.env.fire_env import FireEnv

    runner = H.EpisodeRunner(protocol, building)
    kw = H.agent_env_kwargs(runner.agent(agent), protocol, building)
    kw.update(render_mode="rgb_array", render_scale=scale)
    frames: list[np.ndarray] = []
    label = runner.label(spec)
    rec = runner.run(agent, spec, slot, label=label, env=FireEnv(**kw), on_frame=frames.append)
    rec["tier"] = runner.agent(agent).knowledge
    return rec, frames


def side_by_side(
    panels: Sequence[tuple[str, dict[str, Any], list[np.ndarray]]],
    floors: int,
    width: int,
    scale: int,
) -> list[np.ndarray]:
    """Episodes' frames in panels (one above the other), step by step, with floor titles, each panel's step or
    outcome, and one legend under them all; a panel whose episode ended holds its last frame and outcome."""
    from firenav.bench.pictures import legend_strip, panel, status_line

    if len(panels) < 2:
        raise ValueError(f"side_by_side needs at least two episodes, got {len(panels)}")
    n = max(len(p[2]) for p in panels)
    out = []
    legend = None
    for i in range(n):
        drawn = []
        for name, rec, frames in panels:
            k = min(i, len(frames) - 1)
            text, colour = status_line(name, rec["tier"], rec, k, len(frames))
            drawn.append(panel(frames[k], text, colour, floors, width, scale))
        w = max(p.shape[1] for p in drawn)
        padded = [np.pad(p, ((0, 0), (0, w - p.shape[1]), (0, 0)), constant_values=255) for p in drawn]
        if legend is None:
            legend = legend_strip(w)
        gap = np.full((6, w, 3), 255, np.uint8)  # one panel above the other: the floors already run across
        rows: list[np.ndarray] = []
        for p in padded:
            rows += [p, gap]
        out.append(np.concatenate(rows[:-1] + [legend], axis=0))
    return out


def run_demo(
    out: Path,
    coverages: tuple[float, ...] = (0.3, 0.5, 0.7),
    episodes: int = 10,
    agents: tuple[str, ...] | None = None,
    workers: int = 2,
    echo: Callable[[str], None] = print,
    progress: bool = True,
) -> dict[str, Any]:
    """The whole main job into `out`; returns what it showed (for tests)."""
    import imageio.v3 as iio

    from firenav.io import atomic_write_bytes
    from firenav.world.builtin import paper_building
    from firenav.world.draw import save_plan_png

    out.mkdir(parents=True, exist_ok=True)
    b = paper_building()
    save_plan_png(b, out / "paper_plan.png", title="paper building")
    echo(
        f"paper building: {b.num_floors} floors x {b.height} x {b.width}, {len(b.targets)} targets "
        f"-> {out / 'paper_plan.png'}"
    )

    # the short benchmark first: it names the best shipped agent
    learned = shipped_learned_agents()
    names = list(agents) if agents else list(DEFAULT_AGENTS[:-1]) + learned + [DEFAULT_AGENTS[-1]]
    bench_dir = out / "bench"
    echo(
        f"short certified benchmark: {', '.join(names)}; coverage {', '.join(f'{c:g}' for c in coverages)}; "
        f"{episodes} episodes per level -> {bench_dir}"
    )
    proto = H.Protocol(coverages=tuple(coverages), episodes=episodes)
    summary = H.run_bench(
        proto, names, bench_dir, workers=workers, resume=(bench_dir / H.RUN_FILE).exists(), progress=progress
    )
    text = (bench_dir / "summary.md").read_text(encoding="utf-8")
    n_total = episodes * len(coverages)
    echo(
        f"\nThis is a {n_total}-episode subset ({episodes} certified episodes per level x {len(coverages)} levels), "
        "not the headline sweep (100 per level x 8 levels, README): with so few episodes a rate moves 10 points per "
        "episode, so read the 95 % intervals in brackets before comparing agents."
    )
    echo("\n\n".join(text.split("\n\n")[:4]))
    scored = [a for a in learned if a in summary["overall"]]
    best = max(scored, key=lambda a: (summary["overall"][a]["success_rate"], -scored.index(a)), default=None)
    best = best or "astar-replan"

    # the story episode: the first certified episode at 0.5 that one-shot A* loses
    story = H.Protocol(coverages=(DEMO_COVERAGE,), episodes=H.DEFAULT_EPISODES)
    story, _ = H.resolve(story)
    echo(f"story episode: the first certified one at coverage {DEMO_COVERAGE:g} that {BASELINE} loses, with pictures")
    slot, spec, _ = pick_episode(b, story)
    scale = 8
    from firenav._jit import CompileStage
    from firenav.agents.base import make_agent

    tier = make_agent(best).knowledge
    peer = TIER_PLANNER.get(tier)
    shown = [BASELINE] + ([peer] if peer and peer != BASELINE else []) + [best]
    played: dict[str, tuple[dict[str, Any], list[np.ndarray]]] = {}
    with CompileStage(total=len(shown), unit="episode", echo=echo, enabled=progress) as stage:  # camera kernels
        for name in shown:
            stage.set_label(f"{name}, with pictures")
            played[name] = play(story, b, name, slot, spec, scale=scale)
            stage.advance()
    frames = side_by_side([(n, *played[n]) for n in shown], b.num_floors, int(b.width), scale)
    echo(f"writing side_by_side.gif ({len(frames)} frames)")
    atomic_write_bytes(
        out / "side_by_side.gif", iio.imwrite("<bytes>", np.stack(frames), extension=".gif", duration=125, loop=0)
    )
    rec_a, rec_b = played[BASELINE][0], played[best][0]
    pick = len(played[BASELINE][1]) - 1  # the step one-shot A* loses: the moment the story is about
    atomic_write_bytes(out / "side_by_side.png", iio.imwrite("<bytes>", frames[pick], extension=".png"))
    told = "; ".join(
        f"{n} ({played[n][0]['tier']}): {played[n][0]['outcome']} after {played[n][0]['steps']} steps" for n in shown
    )
    echo(
        f"episode: certified slot {slot} at coverage {DEMO_COVERAGE:g} (the first in which one-shot A* fails; "
        f"the oracle needs {rec_a['optimal_length']} steps); {told} "
        f"-> {out / 'side_by_side.gif'}, {out / 'side_by_side.png'}"
    )
    return {
        "slot": slot,
        "spec": spec,
        "baseline": rec_a,
        "peer": peer,
        "peer_record": played[peer][0] if peer in played else None,
        "best": best,
        "best_record": rec_b,
        "frames": len(frames),
        "summary": summary,
    }
