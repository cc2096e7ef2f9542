"""`firenav bench` (the success-vs-coverage sweep) and `firenav episode` (watch one episode as a video)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer


def _coverages(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"coverage must be comma-separated numbers in [0, 1], got {text!r}") from None
    if not vals:
        raise ValueError("coverage: give at least one level")
    for v in vals:
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"coverage must be in [0, 1], got {v:g}")
    return vals


def _default_agents() -> str:
    return "random-walk,bfs,dfs,dijkstra,astar,astar-replan,dstar-lite,risk-astar,oracle"


def bench(
    scenario: Annotated[
        Optional[str],
        typer.Option(
            help="Building: 'paper', 'tiny' or a plan file path; terrain: 'wildfire[:SEED|:PATH]'. [default: paper]"
        ),
    ] = None,
    agents: Annotated[str, typer.Option(help="Comma-separated agent names (see --list-agents).")] = _default_agents(),
    coverage: Annotated[
        Optional[str], typer.Option(help="Comma-separated fire coverage levels in [0, 1]. [default: 0.1,...,0.8]")
    ] = None,
    episodes: Annotated[
        Optional[int], typer.Option(help="Episodes per coverage level (one per target). [default: 100]")
    ] = None,
    seed: Annotated[
        Optional[int],
        typer.Option(help="Protocol seed (fire seeds are >= 1_000_000; keep training seeds below). [default: 0]"),
    ] = None,
    max_steps: Annotated[Optional[int], typer.Option(help="Steps before an episode times out. [default: 400]")] = None,
    flareups: Annotated[Optional[int], typer.Option(help="Flare-ups per episode (default: the env's default).")] = None,
    protocol: Annotated[
        Optional[str],
        typer.Option(
            help=(
                "'certified': only episodes the oracle solves (draws fire seeds per target until one is); "
                "'raw': one fire seed per slot, solvable or not. [default: certified]"
            )
        ),
    ] = None,
    max_draws: Annotated[
        Optional[int],
        typer.Option(help="Certified: fire draws per target before moving to the next target. [default: 64]"),
    ] = None,
    protocol_file: Annotated[
        Optional[Path],
        typer.Option(
            help=(
                "Use this certified episode list (a run's certified.json or `firenav certify` output); "
                "the protocol is the file's, so protocol options may not be given."
            )
        ),
    ] = None,
    workers: Annotated[int, typer.Option(help="Worker processes.")] = 1,
    backend: Annotated[
        str,
        typer.Option(
            help="'local': this machine's processes; 'ray': Ray tasks (pip install 'firenav[ray]'; see docs/RAY.md)."
        ),
    ] = "local",
    address: Annotated[
        Optional[str],
        typer.Option(
            help=(
                "Ray backend: HOST:PORT of a cluster's head, ray://HOST:PORT, 'auto' ($RAY_ADDRESS) "
                "or 'local' (a private instance with --workers CPUs). [default: local]"
            )
        ),
    ] = None,
    out: Annotated[
        Path, typer.Option(help="Output folder (episodes.jsonl, run.json, certified.json, summary.*).")
    ] = Path("out/bench"),  # git-ignored: results/ holds what is committed
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue an interrupted run in --out (or add agents to it).")
    ] = False,
    reuse: Annotated[
        Optional[Path],
        typer.Option(
            help=(
                "Another run's folder (or episodes.jsonl[.gz]): its records of these agents on the same episodes "
                "are taken instead of running them again."
            )
        ),
    ] = None,
    batch: Annotated[
        int,
        typer.Option(
            help=(
                "Run the learned agents that can act in batches (the DQN checkpoints) on this many episodes at once: "
                "one vector env, one batched network forward per step; records equal the episode-by-episode run's. "
                "0: every agent episode by episode."
            )
        ),
    ] = 0,
    progress: Annotated[bool, typer.Option(help="Show a progress bar.")] = True,
    report_only: Annotated[
        bool, typer.Option("--report-only", help="Only rebuild the summary files of --out.")
    ] = False,
    list_agents: Annotated[
        bool, typer.Option("--list-agents", help="Print the known agent names and their tiers, and exit.")
    ] = False,
) -> None:
    """Success rate versus fire coverage for any agents (the paper's experiment); resumable, parallel.

    By default every episode is certified: the oracle, which knows the whole future fire, reaches its target,
    so a score says how often an agent wins what can be won. `--protocol raw` runs the first release's
    protocol (one fire seed per slot, most of them unwinnable at high coverage)."""
    from firenav.bench import harness as H

    if list_agents:
        typer.echo("\n".join(_agent_lines()))
        return
    try:
        if report_only:
            summary = H.report_only(out)
        else:
            given = {
                "scenario": scenario,
                "coverages": coverage,
                "episodes": episodes,
                "seed": seed,
                "max_steps": max_steps,
                "flareups": flareups,
                "kind": protocol,
                "max_draws": max_draws,
            }
            proto = _protocol(given, protocol_file)
            names = [a.strip() for a in agents.split(",") if a.strip()]
            t0 = time.perf_counter()
            summary = H.run_bench(
                proto,
                names,
                out,
                workers=workers,
                resume=resume,
                progress=progress,
                protocol_file=protocol_file,
                backend=backend,
                address=address,
                reuse=reuse,
                batch=batch,
            )
            cert = summary.get("timing", {}).get("certification_s", 0.0)
            typer.echo(
                f"{summary['_written']} episodes in {time.perf_counter() - t0:.1f} s (certification "
                f"{cert:.1f} s) -> {out}",
                err=True,
            )
    except (H.BenchError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    typer.echo((out / "summary.md").read_text(encoding="utf-8"))


def _agent_lines() -> list[str]:
    from firenav.agents.base import agent_names, make_agent

    lines = []
    for n in agent_names():
        try:
            tier = make_agent(n.replace("[:ARG]", "")).knowledge
        except ValueError:
            tier = "?"
        lines.append(f"{n}\t{tier}")
    return lines


def _protocol(given: dict, protocol_file: Optional[Path]):
    """The protocol from the options given (None: not given), or from a certified episode list."""
    from firenav.bench import harness as H

    if protocol_file is not None:
        clash = sorted(k for k, v in given.items() if v is not None)
        if clash:
            flags = ", ".join(
                "--" + {"coverages": "coverage", "kind": "protocol"}.get(k, k).replace("_", "-") for k in clash
            )
            raise H.BenchError(f"--protocol-file fixes the protocol; drop {flags}")
        return H.protocol_from_file(protocol_file)
    kw = {k: v for k, v in given.items() if v is not None}
    if "coverages" in kw:
        kw["coverages"] = _coverages(kw["coverages"])
    return H.Protocol(**kw)


def certify(
    out: Annotated[Path, typer.Option(help="JSON file to write the certified episode list to.")],
    scenario: Annotated[
        str, typer.Option(help="Building: 'paper', 'tiny' or a plan file path; terrain: 'wildfire[:SEED|:PATH]'.")
    ] = "paper",
    coverage: Annotated[
        str, typer.Option(help="Comma-separated fire coverage levels in [0, 1].")
    ] = "0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8",
    episodes: Annotated[int, typer.Option(help="Episodes per coverage level.")] = 100,
    seed: Annotated[int, typer.Option(help="Protocol seed.")] = 0,
    max_steps: Annotated[int, typer.Option(help="Steps before an episode times out.")] = 400,
    flareups: Annotated[Optional[int], typer.Option(help="Flare-ups per episode (default: the env's default).")] = None,
    max_draws: Annotated[int, typer.Option(help="Fire draws per target before moving to the next target.")] = 64,
    workers: Annotated[int, typer.Option(help="Worker processes.")] = 1,
    backend: Annotated[str, typer.Option(help="'local' or 'ray' (as for firenav bench).")] = "local",
    address: Annotated[
        Optional[str], typer.Option(help="Ray backend: the cluster's address (as for firenav bench).")
    ] = None,
) -> None:
    """Certify a protocol's episodes (the oracle solves every one) and write the list, for `--protocol-file`."""
    from firenav.bench import harness as H
    from firenav.bench.certify import certify as run_certify

    try:
        proto, building = H.resolve(
            H.Protocol(
                scenario=scenario,
                coverages=_coverages(coverage),
                episodes=episodes,
                seed=seed,
                max_steps=max_steps,
                flareups=flareups,
                max_draws=max_draws,
            )
        )
        if backend not in H.BACKENDS:
            raise H.BenchError(f"backend must be one of {', '.join(H.BACKENDS)}, got {backend!r}")
        cs = run_certify(proto, building, workers=workers, progress=True, backend=backend, address=address)
    except (H.BenchError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    cs.save(out)
    for st in cs.level_stats():
        typer.echo(
            f"coverage {st['coverage']:g}: {st['episodes']} episodes, {st['draws']} draws (rejection "
            f"{100 * (st['rejection_rate'] or 0):.0f} %), {st['targets_replaced']} targets replaced, "
            f"{st['unfilled']} unfilled; developed coverage {st['mean_coverage_developed_certified']:.3f} "
            f"certified vs {st['mean_coverage_developed_all_draws']:.3f} all draws"
        )
    typer.echo(f"{cs.seconds:.1f} s -> {out} (fingerprint {cs.fingerprint[:16]})")


def _save_video(frames: list, path: Path, fps: int) -> None:
    from firenav.env.video import save_video

    save_video(frames, str(path), fps)


def episode(
    out: Annotated[Path, typer.Option(help="Video file to write: .gif or .mp4.")],
    scenario: Annotated[
        str, typer.Option(help="Building: 'paper', 'tiny' or a plan file path; terrain: 'wildfire[:SEED|:PATH]'.")
    ] = "paper",
    agent: Annotated[str, typer.Option(help="Agent name (see firenav bench --list-agents).")] = "astar",
    coverage: Annotated[float, typer.Option(help="Fire coverage in [0, 1].")] = 0.3,
    seed: Annotated[int, typer.Option(help="Protocol seed, as for firenav bench.")] = 0,
    index: Annotated[int, typer.Option("--episode", help="Episode index of the protocol (0-based).")] = 0,
    max_steps: Annotated[int, typer.Option(help="Steps before the episode times out.")] = 400,
    flareups: Annotated[Optional[int], typer.Option(help="Flare-ups per episode (default: the env's default).")] = None,
    protocol: Annotated[
        str, typer.Option(help="'certified' (the oracle solves it) or 'raw', as for firenav bench.")
    ] = "certified",
    fps: Annotated[int, typer.Option(help="Frames per second.")] = 8,
    scale: Annotated[int, typer.Option(help="Pixels per cell.")] = 8,
) -> None:
    """Run one benchmark episode (the same spec as `firenav bench` with the default 100 episodes per level)
    and write a top-down video of it."""
    from firenav.bench import harness as H

    suffix = out.suffix.lower()
    try:
        if suffix not in (".gif", ".mp4"):
            raise H.BenchError(f"out must end in .gif or .mp4, got {str(out)!r}")
        if fps < 1 or scale < 1:
            raise H.BenchError("fps and scale must be >= 1")
        if not 0 <= index < H.MAX_EPISODES:
            raise H.BenchError(f"episode must be in 0..{H.MAX_EPISODES - 1}, got {index}")
        proto, building = H.resolve(
            H.Protocol(
                scenario=scenario,
                coverages=(float(coverage),),
                episodes=max(index + 1, H.DEFAULT_EPISODES),
                seed=seed,
                max_steps=max_steps,
                flareups=flareups,
                kind=protocol,
            )
        )
        H.validate_agents([agent], proto, building)
        spec = H.slot_spec(building, proto, 0, index)
    except (H.BenchError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    frames = []
    record = _run_recorded(proto, building, agent, spec, index, scale, frames)
    from firenav.bench.pictures import labelled_episode

    tier = H.EpisodeRunner(proto, building).agent(agent).knowledge
    frames = labelled_episode(frames, agent, tier, record, building.num_floors, int(building.width), scale)
    _save_video(frames, out, fps)
    typer.echo(
        f"{agent}: {record['outcome']} after {record['steps']} steps (oracle: "
        f"{'solvable in ' + str(record['optimal_length']) if record['solvable'] else 'unsolvable'}) -> {out}"
    )


def _run_recorded(proto, building, agent_name: str, spec, index: int, scale: int, frames: list) -> dict:
    """Run the episode through the harness's runner with a rendering env, collecting frames."""
    from firenav.bench import harness as H
    from firenav.bench.protocol import make_env

    runner = H.EpisodeRunner(proto, building)
    kw = H.agent_env_kwargs(runner.agent(agent_name), proto, building)
    kw.update(render_mode="rgb_array", render_scale=scale)
    return runner.run(agent_name, spec, index, env=make_env(proto, **kw), on_frame=frames.append)


def register(app: typer.Typer) -> None:
    """Add `bench` and `episode` to the root app."""
    app.command("bench")(bench)
    app.command("certify")(certify)
    app.command("episode")(episode)
