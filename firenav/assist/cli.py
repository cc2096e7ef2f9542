"""`firenav assist`: guidance over standard input/output, narrated replays, the evaluation, the schemas.

firenav assist --plan paper --target 2,1,1 < observations.jsonl > guidance.jsonl
firenav assist --plan paper --replay results/bench/episodes.jsonl --episode 3 --agent dstar-lite
firenav assist evaluate --person unfamiliar --out out/assist/evaluation.json
firenav assist schema

Why one file of about 700 lines: the command's options and the checks of each, with clear errors, before any line is
read; the work itself lives in the modules it calls.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Optional

import typer

#: the best observed-tier route policy measured (docs/ASSIST.md, "Route policy and latency"): forecast-replan
#: beat dstar-lite by 2.1 points with observed knowledge for each person model (96 certified episodes)
DEFAULT_POLICY = "forecast-replan"

assist_app = typer.Typer(
    rich_markup_mode=None,  # plain help: no Rich markup eating [...] in help text, no '--help <bool>'
    add_completion=False,
    invoke_without_command=True,
    no_args_is_help=False,
    help="The navigation assistant: step-by-step directions for a firefighter.",
)


def _cell(text: Optional[str], what: str) -> Optional[tuple[int, int, int]]:
    if text is None:
        return None
    try:
        f, r, c = (int(x) for x in text.split(","))
    except ValueError:
        raise typer.BadParameter(f"{what} must be FLOOR,ROW,COL (three integers), got {text!r}") from None
    return f, r, c


def _building(plan: str) -> Any:
    from firenav.assist.evaluate import load_plan

    try:
        return load_plan(plan)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None


@assist_app.callback()
def assist(
    ctx: typer.Context,
    plan: Optional[str] = typer.Option(
        None, "--plan", help="Building: 'paper', 'tiny', 'office', 'generated-s5' or a plan file."
    ),
    policy: str = typer.Option(
        DEFAULT_POLICY,
        "--policy",
        help="forecast-replan (default) | dstar-lite | belief-replan[:K] (needs --coverage) | risk-astar "
        "| astar-replan | any registered agent.",
    ),
    knowledge: str = typer.Option("observed", "--knowledge", help="plan | initial | observed | full."),
    target: Optional[str] = typer.Option(None, "--target", help="FLOOR,ROW,COL to reach (default: exit only)."),
    speak: Optional[Path] = typer.Option(
        None, "--speak", help="Write each spoken cue as a WAV file in this folder (espeak-ng; a new or empty folder)."
    ),
    thermal_dir: Optional[Path] = typer.Option(
        None,
        "--thermal-dir",
        help="Folder whose .npy files an observation's fire.thermal_frame may name (paths elsewhere are refused; "
        "inline frames, data:application/x-npy;base64,..., need no folder).",
    ),
    replay: Optional[Path] = typer.Option(None, "--replay", help="Narrate an episode of a benchmark's episodes.jsonl."),
    episode: int = typer.Option(0, "--episode", help="With --replay: the episode number."),
    agent: Optional[str] = typer.Option(None, "--agent", help="With --replay: the agent (default: the first's)."),
    coverage: Optional[float] = typer.Option(
        None, "--coverage", help="Reported fire extent 0-1 (belief-replan's prior); with --replay: the coverage level."
    ),
    as_json: bool = typer.Option(False, "--json", help="With --replay: guidance JSON lines instead of narration."),
    assist_opts: str = typer.Option(
        "",
        "--assist",
        help="AssistConfig fields NAME=VALUE, e.g. watch_first=true (the evaluated configuration: confirm, then "
        "direct from the first wrong move).",
    ),
    grid: Optional[str] = typer.Option(
        None, "--grid", help="With --plan none: FLOORS,ROWS,COLS of the building's footprint (the size-up)."
    ),
    cell_m: float = typer.Option(1.0, "--cell-m", help="With --plan none: the grid's cell size, metres."),
    entry: Optional[str] = typer.Option(
        None, "--entry", help="With --plan none: FLOOR,ROW,COL of the way in (default: the first position sent)."
    ),
    camera_fov: float = typer.Option(90.0, "--camera-fov", help="With --plan none: the depth camera's FOV, degrees."),
    camera_resolution: int = typer.Option(
        64, "--camera-resolution", help="With --plan none: the frames' side in pixels (the segmenter reads 64)."
    ),
) -> None:
    """Read one observation JSON per line on stdin, write one guidance JSON per line on stdout.

    With --plan none there is no floor plan: every observation carries the helmet's frames (`frames`: depth and
    thermal or detections) and the assistant guides from the map it has built from them so far."""
    if ctx.invoked_subcommand is not None:
        return
    from firenav.assist.assistant import KNOWLEDGE

    if knowledge not in KNOWLEDGE:
        raise typer.BadParameter(f"--knowledge must be one of {', '.join(KNOWLEDGE)}, got {knowledge!r}")
    if speak is not None:
        from firenav.assist.speech import espeak_path

        _check_speak_dir(speak)
        if espeak_path() is None:
            typer.echo("error: --speak needs espeak-ng, which is not installed (apt-get install espeak-ng)", err=True)
            raise typer.Exit(2)
    if thermal_dir is not None and not thermal_dir.is_dir():
        raise typer.BadParameter(f"--thermal-dir {thermal_dir}: not a folder")
    if replay is not None:
        _replay(replay, plan, policy, knowledge, episode, agent, coverage, speak, as_json)
        return
    if plan is None:
        raise typer.BadParameter("--plan is required (or use a sub-command: evaluate, record, schema)")
    try:
        acfg = _assist_config(assist_opts)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    if plan == "none":
        factory, shape, camera = _no_plan(
            grid, cell_m, entry, target, camera_fov, camera_resolution, policy, knowledge, acfg
        )
        _stream(None, policy, knowledge, None, speak, thermal_dir, acfg, factory=factory, shape=shape, camera=camera)
        return
    if grid is not None or entry is not None:
        raise typer.BadParameter("--grid and --entry are for --plan none (a plan gives its own grid and exits)")
    _stream(_building(plan), policy, knowledge, _cell(target, "--target"), speak, thermal_dir, acfg, coverage=coverage)


def _no_plan(
    grid: Optional[str],
    cell_m: float,
    entry: Optional[str],
    target: Optional[str],
    fov: float,
    resolution: int,
    policy: str,
    knowledge: str,
    config: Any,
) -> tuple[Any, tuple[int, int, int], Any]:
    """(a factory of the `MapAssistant` from the first usable observation, the grid, the camera model) for --plan
    none; every argument is checked before any line is read."""
    import math

    import numpy as np

    from firenav.assist.policy import check_policy_name
    from firenav.perceive.mapping import CameraModel

    if grid is None:
        raise typer.BadParameter("--plan none needs --grid FLOORS,ROWS,COLS (the building's footprint and storeys)")
    shape = _cell(grid, "--grid")
    if min(shape) < 1:
        raise typer.BadParameter(f"--grid: every size must be >= 1, got {grid!r}")
    if target is None:
        raise typer.BadParameter("--plan none needs --target FLOOR,ROW,COL (the cell to reach)")
    if not (cell_m > 0 and math.isfinite(cell_m)):
        raise typer.BadParameter(f"--cell-m must be a positive number of metres, got {cell_m}")
    if not 0 < fov < 180:
        raise typer.BadParameter(f"--camera-fov must be between 0 and 180 degrees, got {fov}")
    if resolution < 16 or resolution % 16:
        raise typer.BadParameter(f"--camera-resolution must be a multiple of 16 (the segmenter), got {resolution}")
    tgt = _cell(target, "--target")
    ent = _cell(entry, "--entry")
    for name, cell in (("--target", tgt), ("--entry", ent)):
        if cell is not None and not all(0 <= v < n for v, n in zip(cell, shape, strict=True)):
            raise typer.BadParameter(f"{name} {list(cell)} is outside --grid {list(shape)}")
    try:
        check_policy_name(policy)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    # the simulator's depth camera: 'no return' is the grid's diagonal (firenav.sensors.caster)
    camera = CameraModel(resolution, resolution, float(fov), float(np.hypot(shape[1], shape[2]) * cell_m))

    def make(first: Any) -> Any:
        from firenav.assist.mapped import MapAssistant

        start = ent
        if start is None:
            p = first.position
            r, c = (p.row, p.col) if p.row is not None else (int(p.y_m // cell_m), int(p.x_m // cell_m))
            start = (int(p.floor), min(max(int(r), 0), shape[1] - 1), min(max(int(c), 0), shape[2] - 1))
        return MapAssistant(shape, cell_m, start, tgt, camera, policy=policy, knowledge=knowledge, config=config)

    return make, shape, camera


def _check_speak_dir(speak: Path) -> None:
    """--speak needs a new or empty folder: cue files are numbered by input line, so an earlier run's files would
    be overwritten in part and mixed with this run's."""
    if speak.exists() and not speak.is_dir():
        raise typer.BadParameter(f"--speak {speak}: is a file; give a folder for the WAV files")
    if speak.is_dir() and any(speak.iterdir()):
        raise typer.BadParameter(
            f"--speak {speak}: the folder is not empty (an earlier run's cues?); give a new or empty folder"
        )


def _make_assistant(
    building: Any, policy: str, knowledge: str, target: Any, config: Any = None, coverage: Optional[float] = None
) -> Any:
    from firenav.assist.assistant import Assistant
    from firenav.assist.policy import stream_prior

    try:
        prior = stream_prior(policy, coverage)  # belief-replan: the entry is taken from the first located line
        return Assistant(building, policy=policy, knowledge=knowledge, target=target, config=config, prior=prior)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None


def _say(g: Any, speak: Optional[Path], n: int) -> Any:
    if speak is None or not g.spoken:
        return g
    from firenav.assist.speech import SpeechUnavailable, speak_to_wav

    try:
        g.audio = str(speak_to_wav(g.spoken, speak / f"cue_{n:05d}.wav"))
    except SpeechUnavailable as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    return g


class _StreamChecks:
    """What a line must also satisfy against this stream and building, past its schema: cells inside the plan, time
    that never goes back, and a thermal frame that is inline data or a file under --thermal-dir."""

    def __init__(self, shape: tuple[int, int, int], thermal_dir: Optional[Path], camera: Any = None) -> None:
        import tempfile

        self.shape = tuple(int(x) for x in shape)  # (floors, rows, cols)
        self.camera = camera  # --plan none: every line must carry frames of this camera's size
        self.thermal_dir = None if thermal_dir is None else thermal_dir.resolve()
        self.last_t: Optional[float] = None
        self._inline = tempfile.TemporaryDirectory(prefix="firenav-thermal-")  # inline frames, one file at a time
        self._frames = 0

    def _cell_error(self, cell: Any, field: str) -> Optional[str]:
        F, H, W = self.shape
        f, r, c = (int(v) for v in cell[:3])
        if 0 <= f < F and 0 <= r < H and 0 <= c < W:
            return None
        return (
            f"{field}: cell [{f}, {r}, {c}] is outside the plan (floors 0..{F - 1}, rows 0..{H - 1}, cols 0..{W - 1})"
        )

    def check(self, obs: Any, line: int) -> Any:
        """The observation ready for the assistant, or an ErrorReport."""
        from firenav.assist.schema import ErrorReport

        def bad(field: str, message: str) -> ErrorReport:
            return ErrorReport(error="invalid_observation", line=line, field=field, message=message)

        F = self.shape[0]
        if not 0 <= obs.position.floor < F:
            return bad("position.floor", f"floor {obs.position.floor} is outside the plan (floors 0..{F - 1})")
        if self.last_t is not None and obs.time_s < self.last_t:
            return bad("time_s", f"time went backwards: {obs.time_s:g} s after {self.last_t:g} s")
        fire = obs.fire
        if fire is not None:
            for name in ("burning", "clear", "temperatures"):
                for i, cell in enumerate(getattr(fire, name)):
                    msg = self._cell_error(cell, f"fire.{name}.{i}")
                    if msg is not None:
                        return bad(f"fire.{name}.{i}", msg)
            if fire.thermal_frame:
                path, why = self._thermal(fire.thermal_frame)
                if why is not None:
                    return bad("fire.thermal_frame", why)
                fire.thermal_frame = path
        if self.camera is not None:
            if obs.frames is None:
                return bad(
                    "frames.depth",
                    "--plan none maps from the helmet's frames: this observation has no frames.depth (send frames: "
                    "{depth, thermal or detections} on every line; `firenav assist schema` describes them)",
                )
            side = [self.camera.height, self.camera.width]
            if list(obs.frames.depth.shape) != side:
                return bad(
                    "frames.depth",
                    f"the frame is {list(obs.frames.depth.shape)} pixels (height, width); the camera is {side} "
                    "(--camera-resolution)",
                )
        self.last_t = obs.time_s
        return obs

    def _thermal(self, value: str) -> tuple[Optional[str], Optional[str]]:
        """(a path the assistant may read, None) or (None, why it is refused)."""
        import base64
        import binascii

        prefix = "data:application/x-npy;base64,"
        if value.startswith(prefix):
            try:
                data = base64.b64decode(value[len(prefix) :], validate=True)
            except (binascii.Error, ValueError):
                return None, "inline data is not valid base64"
            self._frames += 1
            path = Path(self._inline.name) / f"frame_{self._frames % 2}.npy"  # the assistant reads it at once
            path.write_bytes(data)
            return str(path), None
        if self.thermal_dir is None:
            return None, (
                f"{value!r}: a file path needs --thermal-dir DIR on the command line (or send the frame inline as "
                "data:application/x-npy;base64,...)"
            )
        p = Path(value) if Path(value).is_absolute() else self.thermal_dir / value
        p = p.resolve()  # symlinks and '..' resolved before the check
        if not p.is_relative_to(self.thermal_dir):
            return None, f"{value!r} is not under --thermal-dir {self.thermal_dir}"
        if not p.is_file():
            return None, f"{value!r}: file not found"
        return str(p), None


def _stream(
    building: Any,
    policy: str,
    knowledge: str,
    target: Any,
    speak: Optional[Path],
    thermal_dir: Optional[Path] = None,
    config: Any = None,
    factory: Any = None,
    shape: Optional[tuple[int, int, int]] = None,
    camera: Any = None,
    coverage: Optional[float] = None,
) -> None:
    """The stream: on a plan (`building`), or with `factory` (--plan none) a `MapAssistant` made at the first
    usable observation, on the grid `shape`."""
    from firenav.assist.schema import ErrorReport, parse_observation_line

    if factory is None:
        assistant = _make_assistant(building, policy, knowledge, target, config, coverage)
        checks = _StreamChecks(building.kind.shape, thermal_dir)
    else:
        assistant = None
        checks = _StreamChecks(shape, thermal_dir, camera=camera)
    out = sys.stdout
    for n, line in enumerate(sys.stdin, 1):
        if not line.strip():
            continue
        obs = parse_observation_line(line, n)
        if not isinstance(obs, ErrorReport):
            obs = checks.check(obs, n)
        if isinstance(obs, ErrorReport):
            out.write(obs.model_dump_json() + "\n")
        else:
            try:
                if assistant is None:
                    assistant = factory(obs)
                g = _say(assistant.update(obs), speak, n)
                out.write(g.model_dump_json() + "\n")
            except typer.Exit:
                raise
            except Exception as exc:  # one bad update must not end a firefighter's guidance
                err = ErrorReport(error="internal", line=n, message=f"{type(exc).__name__}: {exc}")
                out.write(err.model_dump_json() + "\n")
        out.flush()


def _replay(
    path: Path,
    plan: Optional[str],
    policy: str,
    knowledge: str,
    episode: int,
    agent: Optional[str],
    coverage: Optional[float],
    speak: Optional[Path],
    as_json: bool,
) -> None:
    import math

    import numpy as np

    from firenav.agents.base import EpisodeContext, make_agent
    from firenav.assist.assistant import HEADINGS
    from firenav.assist.evaluate import EvalConfig, _report
    from firenav.bench.harness import BenchError, read_episodes
    from firenav.env.fire_env import FireEnv
    from firenav.fire.kernels import BURNING
    from firenav.fire.scenario import EpisodeSpec

    if not path.is_file():
        raise typer.BadParameter(f"--replay {path}: file not found")
    try:
        records = read_episodes(path)
    except (BenchError, OSError) as exc:
        raise typer.BadParameter(f"--replay {path}: {exc}") from None
    pick = [
        r
        for r in records
        if int(r.get("episode", -1)) == episode
        and (agent is None or r.get("agent") == agent)
        and (coverage is None or abs(float(r.get("coverage", -1)) - coverage) < 1e-6)
    ]
    if not pick:
        raise typer.BadParameter(
            f"--replay {path}: no record with episode {episode}"
            + (f", agent {agent!r}" if agent else "")
            + (f", coverage {coverage}" if coverage else "")
        )
    rec = pick[0]
    if plan is None:
        run = path.parent / "run.json"
        try:
            plan = json.loads(run.read_text(encoding="utf-8"))["protocol"]["scenario"]
        except (OSError, ValueError, KeyError) as exc:
            raise typer.BadParameter(f"--plan not given and {run} does not name the building ({exc})") from None
    building = _building(plan)
    spec = EpisodeSpec(
        start=tuple(rec["start"]),
        target=tuple(rec["target"]),
        heading=int(rec["heading"]),
        seed=int(rec["seed"]),
        coverage=float(rec["coverage"]),
    )
    try:
        who = make_agent(rec["agent"])
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    from firenav.bench.harness import Protocol, agent_env_kwargs

    kw = agent_env_kwargs(who, Protocol(max_steps=int(rec.get("steps", 400)) + 1), building)
    env = FireEnv(**kw)
    from firenav.bench.harness import reset_to_spec

    obs, info = reset_to_spec(env, spec)
    core = env.core
    ctx = EpisodeContext.from_env(env)
    who.reset(ctx, obs, info)
    assistant = _make_assistant(building, policy, knowledge, spec.target)
    cfg = EvalConfig(plans=(plan,))
    kind = np.ascontiguousarray(building.kind, np.uint8)
    view = np.zeros(kind.shape, np.bool_)
    cos_half = math.cos(math.radians(cfg.camera_fov_deg / 2.0))
    if not as_json:
        typer.echo(
            f"replay: {rec['agent']} on {building.name}, coverage {spec.coverage}, episode {episode} "
            f"(recorded outcome {rec.get('outcome')}); assistant {policy}, knowledge {knowledge}"
        )
    n = 0
    while True:
        f, r, c = (int(x) for x in core.pos[0])
        h = int(core.heading[0])
        burning = core.burn[0] == BURNING
        fire = _report(
            knowledge, burning, core.temp[0], (f, r, c, h), kind, view, cos_half, cfg, float(building.cell_m)
        )
        g = assistant.update(
            {
                "time_s": float(core.t[0]) * core.step_seconds,
                "position": {"floor": f, "row": r, "col": c},
                "heading": HEADINGS[h],
                "fire": fire if knowledge != "plan" else None,
            }
        )
        n += 1
        g = _say(g, speak, n)
        if as_json:
            typer.echo(g.model_dump_json())
        elif g.spoken:
            typer.echo(f"{g.time_s:6.0f} s  floor {f} ({r:2d},{c:2d}) {HEADINGS[h]}  {g.spoken}")
        obs, _, term, trunc, info = env.step(who.act(obs, info))
        if term or trunc:
            break
    if not as_json:
        typer.echo(f"outcome: {info['outcome']} after {info['steps']} s, heat dose {info['heat_dose']:.3f}")


def _assist_config(text: str, base: Any = None):
    """AssistConfig (`base`, default AssistConfig()) with NAME=VALUE overrides (numbers, true/false); ValueError
    naming a bad item."""
    from dataclasses import fields, replace

    from firenav.assist.assistant import AssistConfig

    cfg = base if base is not None else AssistConfig()
    types = {f.name: type(getattr(cfg, f.name)) for f in fields(AssistConfig)}
    allowed = sorted(k for k, t in types.items() if t in (bool, int, float))
    over: dict = {}
    for item in (x for x in text.split(",") if x.strip()):
        k, sep, v = item.partition("=")
        k, v = k.strip(), v.strip()
        if not sep or k not in allowed:
            raise ValueError(f"--assist: expected NAME=VALUE with NAME in {', '.join(allowed)}, got {item!r}")
        t = types[k]
        if t is bool:
            if v.lower() not in ("true", "false", "1", "0"):
                raise ValueError(f"--assist {k}: expected true or false, got {v!r}")
            over[k] = v.lower() in ("true", "1")
        else:
            try:
                over[k] = t(float(v)) if t is int else float(v)
            except ValueError:
                raise ValueError(f"--assist {k}: expected a number, got {v!r}") from None
    return replace(cfg, **over)


@assist_app.command("evaluate")
def evaluate_cmd(
    plans: str = typer.Option(
        "paper,office",
        "--plans",
        help="Comma-separated buildings: built-in names, 'office', 'generated-s5' or plan files (as bench --scenario).",
    ),
    person: str = typer.Option("expert", "--person", help="Person model: expert | disoriented | unfamiliar."),
    drift: str = typer.Option(
        "", "--drift", help="Override the person model's drift, e.g. veer_per_m=0.1,miscount_per_m=0 (sensitivity)."
    ),
    position_noise: float = typer.Option(
        0.0, "--position-noise", help="SIGMA_M: the assistant gets the position with this noise (m) and dropouts."
    ),
    coverage: str = typer.Option("0.1,0.2,0.3,0.4", "--coverage", help="Comma-separated fire coverage levels."),
    episodes: int = typer.Option(12, "--episodes", help="Certified protocol slots per plan and coverage."),
    policy: str = typer.Option(
        DEFAULT_POLICY, "--policy", help="The assistant's route policy (default: the best measured observed-tier one)."
    ),
    seed: int = typer.Option(0, "--seed", help="Protocol seed."),
    perfect: bool = typer.Option(False, "--perfect-listener", help="Diagnostic: a person with no human limits."),
    limits: str = typer.Option("", "--limits", help="Override human limits, e.g. reaction_s=0,p_miss=0 (ablations)."),
    assist: str = typer.Option(
        "",
        "--assist",
        help="Override AssistConfig fields, e.g. watch_first=false,dose_limit=inf,settle_s=0 (ablations; the "
        "evaluation's default watches first).",
    ),
    out: Path = typer.Option(
        Path("out/assist/evaluation.json"), "--out", help="Summary and records (JSON; out/ is git-ignored)."
    ),
    plan_mode: str = typer.Option(
        "given",
        "--plan",
        help="given: the assistant reads the floor plan; none: it guides from the map it builds from the person's "
        "helmet cameras (depth + the segmenter's detections), unseen cells taken as free.",
    ),
    conditions: str = typer.Option(
        "unaided,assisted-observed,assisted-full,oracle", "--conditions", help="Comma-separated conditions to run."
    ),
    progress: bool = typer.Option(True, help="Progress bars."),
) -> None:
    """Unaided vs assisted (observed, full) vs the oracle on certified episodes; writes --out."""
    from firenav.assist.evaluate import EvalConfig, evaluate, strip_private, write_json_atomic
    from firenav.assist.person import PERFECT, HumanLimits
    from firenav.assist.policy import check_policy_name

    try:
        covs = tuple(float(x) for x in coverage.split(",") if x.strip())
        check_policy_name(policy)
        lim = PERFECT if perfect else HumanLimits()
        if limits.strip():
            from dataclasses import fields, replace

            names = {f.name for f in fields(HumanLimits)}
            over = {}
            for item in limits.split(","):
                k, sep, v = item.partition("=")
                if not sep or k.strip() not in names:
                    raise ValueError(
                        f"--limits: expected NAME=NUMBER with NAME in {', '.join(sorted(names))}, got {item!r}"
                    )
                over[k.strip()] = float(v)
            lim = replace(lim, **over)
        acfg = _assist_config(assist, EvalConfig().assist)  # the evaluation's own default (watch first)
        over_drift = []
        for item in (x for x in drift.split(",") if x.strip()):
            k, sep, v = item.partition("=")
            try:
                over_drift.append((k.strip(), float(v)))
            except ValueError:
                raise ValueError(f"--drift: expected NAME=NUMBER, got {item!r}") from None
            if not sep:
                raise ValueError(f"--drift: expected NAME=NUMBER, got {item!r}")
        from firenav.assist.person import Drift

        bad = [k for k, _ in over_drift if k not in Drift.__dataclass_fields__]
        if bad:
            raise ValueError(f"--drift: unknown field(s) {bad}; known: {', '.join(Drift.__dataclass_fields__)}")
        cfg = EvalConfig(
            person=person,
            drift=tuple(over_drift),
            position_noise_m=position_noise,
            plans=tuple(p.strip() for p in plans.split(",") if p.strip()),
            coverages=covs,
            episodes=episodes,
            seed=seed,
            policy=policy,
            limits=lim,
            assist=acfg,
            plan=plan_mode,
            conditions=tuple(c.strip() for c in conditions.split(",") if c.strip()),
        )
        for p in cfg.plans:
            _building(p)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    res = evaluate(cfg, progress=progress, log=lambda m: typer.echo(m, err=True))
    res["records"] = strip_private(res["records"])
    res["command"] = "firenav assist evaluate " + " ".join(sys.argv[3:])
    write_json_atomic(out, res)
    s = res["summary"]
    typer.echo(
        f"{'condition':<20}{'episodes':>9}{'success %':>10}{'time s':>8}{'dose':>8}{'alarm %':>8}{'cues/min':>9}"
        f"{'p99 ms':>8}"
    )
    for c, b in s["overall"].items():
        typer.echo(
            f"{c:<20}{b['episodes']:>9}{b['success_pct']!s:>10}{b['time_s_mean_success']!s:>8}"
            f"{b['heat_dose_mean']!s:>8}{b['alarm_before_exit_pct']!s:>8}{b.get('cues_per_min_mean', '-')!s:>9}"
            f"{b.get('decision_ms_p99', '-')!s:>8}"
        )
    if "goals" in s:
        typer.echo(json.dumps(s["goals"]))
    typer.echo(f"wrote {out} ({s['wall_s']} s)")


@assist_app.command("record")
def record_cmd(
    plan: str = typer.Option(..., "--plan", help="Building to simulate: 'paper', 'office', ... or a plan file."),
    out: Path = typer.Option(
        ..., "--out", help="The observation stream to write (JSON lines, helmet frames included)."
    ),
    person: str = typer.Option("unfamiliar", "--person", help="Person model: expert | disoriented | unfamiliar."),
    coverage: float = typer.Option(0.1, "--coverage", help="Fire coverage level of the certified episode."),
    episode: int = typer.Option(0, "--episode", help="Certified protocol slot at that coverage."),
    seed: int = typer.Option(0, "--seed", help="Protocol seed."),
    policy: str = typer.Option(
        DEFAULT_POLICY, "--policy", help="The in-loop assistant's route policy (as the stream)."
    ),
    knowledge: str = typer.Option("observed", "--knowledge", help="observed | full (the fire feed the lines carry)."),
    assist_opts: str = typer.Option("", "--assist", help="AssistConfig NAME=VALUE overrides (as the stream)."),
    labels: str = typer.Option(
        "thermal", "--frames", help="thermal: send the thermal frames (the assistant segments them) | detections."
    ),
    depth: str = typer.Option("uint16", "--depth", help="uint16 (millimetres, 0 = no return) | float32 (metres)."),
    compression: str = typer.Option("zlib", "--compression", help="zlib | none."),
    max_steps: int = typer.Option(400, "--max-steps", help="Steps (seconds) before the episode times out."),
    guidance: Optional[Path] = typer.Option(
        None, "--guidance", help="Also write the guidance the person got while recording (JSON lines)."
    ),
) -> None:
    """Simulate one certified episode with the no-plan assistant in the loop and write its observation stream (with
    helmet frames) for `firenav assist --plan none`; prints the command that guides it live."""
    from firenav.assist.evaluate import EvalConfig
    from firenav.assist.policy import check_policy_name
    from firenav.assist.record import record_episode
    from firenav.io import atomic_write_text

    try:
        check_policy_name(policy)
        acfg = _assist_config(assist_opts)
        cfg = EvalConfig(person=person, policy=policy, assist=acfg, seed=seed, max_steps=max_steps, plans=(plan,))
        _building(plan)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    lines: list[str] = []
    said: list[str] = []
    try:
        rec = record_episode(
            plan,
            lines.append,
            coverage=coverage,
            episode=episode,
            cfg=cfg,
            knowledge=knowledge,
            labels=labels,
            depth=depth,
            compression=compression,
            on_guidance=lambda g: said.append(g.model_dump_json()),
        )
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    atomic_write_text(out, "".join(x + "\n" for x in lines))
    if guidance is not None:
        atomic_write_text(guidance, "".join(x + "\n" for x in said))
    g = ",".join(str(x) for x in rec["grid"])
    cmd = (
        f"firenav assist --plan none --grid {g} --cell-m {rec['cell_m']:g} --entry "
        f"{','.join(str(x) for x in rec['entry'])} --target {','.join(str(x) for x in rec['target'])} --policy {policy}"
        f" --knowledge {knowledge}" + (f" --assist {assist_opts}" if assist_opts.strip() else "") + f" < {out}"
    )
    typer.echo(
        f"wrote {out}: {rec['lines']} observations ({out.stat().st_size / 1e6:.1f} MB), {rec['building']} coverage "
        f"{rec['coverage']}, person {person}: {rec['outcome']} after {rec['steps']} s"
        + (
            f"; {rec['label_mismatch_frames']} frames' labels differ from the detections sensor's"
            if labels == "thermal" and rec["label_mismatch_frames"]
            else ""
        )  # fmt: skip
    )
    if guidance is not None:
        typer.echo(f"wrote {guidance}: the guidance given while recording")
    typer.echo(f"guide it live: {cmd}")


@assist_app.command("schema")
def schema_cmd() -> None:
    """Print the JSON Schema of the observation, guidance and error messages."""
    from firenav.assist.schema import json_schemas

    typer.echo(json.dumps(json_schemas(), indent=1))


def register(app: typer.Typer) -> None:
    app.add_typer(assist_app, name="assist")
