"""Do the directions get a person through? The assistant's measurement on certified episodes.

Conditions, each on the same episodes (same start, target, heading and fire), for one person model
(`EvalConfig.person`: `expert`, `disoriented` or `unfamiliar`, `firenav.assist.person.PERSON_MODELS`):
- ``unaided``: the person model on its own (`person.Firefighter`, aided=False): it feels fire only when adjacent;
- ``assisted-observed``: the same person acting on the assistant's cues within its limits, the assistant fed
  what the person's own thermal camera sees (view cone, line of sight, 20 m; knowledge 'observed');
- ``assisted-full``: the same with an incident-command feed of the whole current fire (knowledge 'full');
- ``oracle``: the registry's oracle agent (knowledge 'future', no human limits): the best anyone could do.

With `position_noise_m` the assistant gets the position as metres with Gaussian noise and dropouts.
The summary adds, per assisted condition, the paired comparison with unaided (wins, losses, sign test) and
issue 25's goals for the person model (`goals`).

Episodes: the certified protocol (`firenav.bench.harness.protocol_episodes`): every episode is one the oracle
solves, so 100 % is reachable.

Air (not fed to the assistant here, so every condition is judged on navigation alone): each episode's person
enters with a cylinder already used for a seeded 0-6 minutes (staging, climbing to the floor; assumption),
breathes 100 L/min of a 1,700 L cylinder (Bernzweig) and the episode counts as "alarm before exit" when, after
the episode ends, the walk out to the nearest safe exit at the person's pace would take the cylinder to the
NFPA 1981 alarm (33 %) before the exit (../shared/reference/firefighter-guidance.md, "Air is a hard clock").
Burnt or incapacitated people are left out of that share.

`evaluate(...)` returns the summary and `firenav assist evaluate` writes out/assist/evaluation.json. The
statistics (`summarize`, `paired`, `sign_test`, `goals`) are in `eval_stats.py` and re-exported here.

Why one file of about 550 lines: the evaluation's episode loop and its conditions; its statistics are in
`eval_stats.py`.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from firenav.assist.air import AirModel
from firenav.assist.assistant import HEADINGS, Assistant, AssistConfig
from firenav.assist.eval_stats import HARM, HELP_GOALS, OUTCOMES, goals, paired, sign_test, summarize
from firenav.assist.lifeline import Lifeline
from firenav.assist.person import PERFECT, Firefighter, HumanLimits, person_model
from firenav.assist.policy import EpisodePrior
from firenav.assist.schema import CueKind, Mode
from firenav.env.kernels import BACK, FORWARD, JUMP
from firenav.fire.kernels import BURNING
from firenav.fire.scenario import EpisodeSpec
from firenav.io import atomic_write_text
from firenav.planners.graph import state_graph
from firenav.planners.searches import GraphSearch
from firenav.planners.visibility import mark_visible
from firenav.world.building import Building
from firenav.world.cells import CellKind

CONDITIONS = ("unaided", "assisted-observed", "assisted-full", "oracle")
#: what the assistant knows of the building: the floor plan, or only what the helmet cameras have mapped
PLAN_MODES = ("given", "none")
EXIT = np.uint8(CellKind.EXIT)
PLANS_DIR = Path(__file__).resolve().parent / "plans"
#: uncertainty_m of a dropped-out fix: the assistant takes it as no fix at all (firenav.assist.locate)
DROPOUT_M = 50.0


@dataclass(frozen=True)
class EvalConfig:
    """What the evaluation runs."""

    plans: tuple[str, ...] = ("paper", "office")
    """Buildings: built-in names, 'office' (hand-drawn, the same file as tests/plans/office.plan) or
    'generated-s5' (the generator's seed 5, 2 floors, 21 x 41), both in firenav/assist/plans/, or plan file paths
    (as `firenav bench --scenario`)."""
    coverages: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4)
    """Fire coverage levels."""
    episodes: int = 12
    """Certified protocol slots per plan and coverage (every one an episode the oracle solves)."""
    seed: int = 0
    """Protocol seed (fire seeds as in `firenav bench`)."""
    max_steps: int = 400
    """Steps (seconds) before an episode times out."""
    policy: str = "forecast-replan"
    """The assistant's route policy (the best measured observed-tier one; `Assistant`'s own default stays
    dstar-lite)."""
    conditions: tuple[str, ...] = CONDITIONS
    """Which conditions to run."""
    limits: HumanLimits = field(default_factory=HumanLimits)
    """The simulated firefighter's limits."""
    assist: AssistConfig = field(default_factory=lambda: AssistConfig(watch_first=True))
    """The assistant's thresholds and options (ablations: `firenav assist evaluate --assist NAME=VALUE`); the
    evaluation's assistant confirms and watches first (`AssistConfig.watch_first`)."""
    prior_air_min: tuple[float, float] = (0.0, 6.0)
    """Minutes of air used before entering, drawn uniformly per episode (assumption)."""
    camera_fov_deg: float = 90.0
    """The person's thermal camera field of view (the env's default)."""
    camera_range_m: float = 20.0
    """How far the camera resolves fire, as `firenav.planners.visibility` (20 cells)."""
    person: str = "expert"
    """The person model (`firenav.assist.person.PERSON_MODELS`: expert, disoriented, unfamiliar)."""
    drift: tuple[tuple[str, float], ...] = ()
    """Overrides of the person model's `Drift` fields (sensitivity runs), e.g. (('veer_per_m', 0.1),)."""
    position_noise_m: float = 0.0
    """Standard deviation (m, each axis) of the position fed to the assistant; 0: exact cells."""
    plan: str = "given"
    """'given': the assistant reads the floor plan; 'none': it plans on the map it builds from the person's helmet
    cameras (depth + the segmenter's detections at its pose estimate; `firenav.assist.mapped`)."""
    dropout: float = 0.1
    """With position noise: chance per update that the fix drops out (sent with `DROPOUT_M` of uncertainty;
    assumption: indoor trackers lose their fix now and then, ../shared/reference/learning-beyond-the-teacher.md)."""

    def __post_init__(self) -> None:
        bad = [c for c in self.conditions if c not in CONDITIONS]
        if bad:
            raise ValueError(f"unknown condition(s) {bad}; known: {', '.join(CONDITIONS)}")
        if not self.plans:
            raise ValueError("plans: give at least one building")
        if self.episodes < 1 or self.max_steps < 1:
            raise ValueError("episodes and max_steps must be >= 1")
        person_model(self.person, **dict(self.drift))  # ValueError naming an unknown model or field
        if self.plan not in PLAN_MODES:
            raise ValueError(f"plan must be one of {', '.join(PLAN_MODES)}, got {self.plan!r}")
        if not self.position_noise_m >= 0.0 or not 0.0 <= self.dropout < 1.0:
            raise ValueError(
                f"position_noise_m must be >= 0 and dropout in [0, 1), got {self.position_noise_m!r}, {self.dropout!r}"
            )


def load_plan(name: str) -> Building:
    """A building from an evaluation plan name (see `EvalConfig.plans`); ValueError naming it if unusable."""
    from firenav.world.builtin import builtin_names, resolve_scenario
    from firenav.world.plan_format import PlanError

    if name not in builtin_names() and (PLANS_DIR / f"{name}.plan").exists():
        name = str(PLANS_DIR / f"{name}.plan")
    try:
        return resolve_scenario(name)
    except PlanError as exc:
        msg = str(exc)  # a plan error already names its file: do not say the path twice
        raise ValueError(msg if msg.startswith(name) else f"plan {name!r}: {msg}") from None


def certified_specs(
    name: str, building: Building, coverages: tuple[float, ...], episodes: int, seed: int, max_steps: int
) -> list[tuple[int, EpisodeSpec, int]]:
    """(slot, spec, oracle length) of the certified protocol's first `episodes` slots at each coverage.

    `firenav.bench`'s certified protocol for this plan and these settings: every episode one the oracle solves;
    a slice of a shipped or cached larger list when there is one (certified lists are sliceable), else certified
    now by `firenav.bench.certify` and cached under ~/.cache/firenav/certified/."""
    from firenav.bench import harness as H

    scenario = (
        name
        if name in ("paper", "tiny") or not (PLANS_DIR / f"{name}.plan").exists()
        else str(PLANS_DIR / f"{name}.plan")
    )
    proto = H.Protocol(
        scenario=scenario, coverages=tuple(coverages), episodes=int(episodes), seed=int(seed), max_steps=int(max_steps)
    )
    proto, plan_building = H.resolve(proto)
    if plan_building.to_text() != building.to_text():
        raise ValueError(f"plan {name!r}: the protocol's building differs from the evaluated one")
    return [
        (slot, spec, int(info.optimal_length))
        for lvl in H.protocol_episodes(plan_building, proto)
        for slot, spec, info in lvl
    ]


def _temps(cells: np.ndarray, temp: np.ndarray) -> list[list[float]]:
    """[[floor, row, col, celsius], ...] rows for the listed cells (temperatures to 0.1 deg C)."""
    t = np.round(temp[cells[:, 0], cells[:, 1], cells[:, 2]].astype(np.float64), 1)
    return np.concatenate([cells.astype(np.float64), t[:, None]], axis=1).tolist()


def _position(f: int, r: int, c: int, cfg: EvalConfig, cell_m: float, rng: np.random.Generator) -> dict[str, Any]:
    """The position fed to the assistant: the cell, or with `position_noise_m` metres with Gaussian noise (the
    floor is known: a barometric altimeter; assumption) and dropouts sent as a fix of `DROPOUT_M` uncertainty."""
    sigma = cfg.position_noise_m
    if sigma <= 0.0:
        return {"floor": f, "row": r, "col": c}
    x, y = (c + 0.5) * cell_m, (r + 0.5) * cell_m
    dx, dy = rng.normal(0.0, sigma, 2)
    unc = DROPOUT_M if rng.random() < cfg.dropout else 2.0 * sigma  # 2 sigma: about the 95 % radius per axis
    return {"floor": f, "x_m": max(x + dx, 0.0), "y_m": max(y + dy, 0.0), "uncertainty_m": unc}


def _report(
    knowledge: str,
    burning: np.ndarray,
    temp: np.ndarray,
    pose: tuple[int, int, int, int],
    kind: np.ndarray,
    view: np.ndarray,
    cos_half: float,
    cfg: EvalConfig,
    cell_m: float,
) -> dict[str, Any]:
    """What the feed says this step: the person's camera (observed) or the whole fire (full)."""
    if knowledge == "full":
        hot = np.argwhere(temp >= 50.0)
        return {"burning": np.argwhere(burning).tolist(), "complete": True, "temperatures": _temps(hot, temp)}
    f, r, c, h = pose
    view[:] = False
    mark_visible(kind, f, r, c, h, cos_half, int(cfg.camera_range_m / cell_m), 1, view)
    seen_hot = np.argwhere(view & (temp >= 50.0))
    return {
        "burning": np.argwhere(view & burning).tolist(),
        "view": {"fov_deg": cfg.camera_fov_deg, "range_m": cfg.camera_range_m, "sense_radius_m": cell_m},
        "temperatures": _temps(seen_hot, temp),
    }


def _egress_s(
    graph: Any, lifeline: Lifeline, state: int, burning: np.ndarray, pace: float, cell_m: float
) -> float | None:
    """Seconds to walk from `state` to the nearest exit around the fire burning now (None: no way out)."""
    blocked = np.ascontiguousarray(burning.reshape(-1))
    near = lifeline.nearest_exit(state >> 2, blocked)
    if near is None:
        return None
    plan = lifeline.search.astar(state, near, blocked, lifeline._h(near))
    if plan is None:
        return None
    a = plan.actions
    moves = int(np.count_nonzero((a == FORWARD) | (a == BACK) | (a == JUMP)))
    return moves * cell_m / min(pace, 1.0) + (len(a) - moves) * 1.0


def map_env(building: Building, max_steps: int, thermal: bool = False) -> Any:
    """The env of a `--plan none` assisted episode: pose plus the helmet's depth camera and the segmenter's
    detections (64 x 64, the segmenter's resolution); with `thermal`, also the segmenter's thermal camera's own
    frames (the 'auto' camera: the frame the detections are labels of; `firenav assist record --frames thermal`)."""
    from firenav.env.fire_env import FireEnv

    extra: dict[str, Any] = {}
    if thermal:
        from firenav.perceive.detections import shared_segmenter

        extra["thermal_gain"] = shared_segmenter().thermal_gain
    return FireEnv(
        plan=building,
        sensors=("pose", "depth", "detections") + (("thermal",) if thermal else ()),
        max_steps=max_steps,
        fire_coverage=0.0,
        camera_resolution=64,
        **extra,
    )


def _camera(env: Any) -> Any:
    """The depth camera's pinhole (`firenav.perceive.mapping.CameraModel`) of `env`."""
    from firenav.perceive.mapping import CameraModel
    from firenav.sensors.cameras import DepthSensor

    dep = next(s for s in env.sensors if isinstance(s, DepthSensor))
    return CameraModel(int(dep.width), int(dep.height), float(env.config.camera_fov_deg), float(dep.camera.max_depth))


def make_assistant(
    building: Building,
    env: Any,
    obs: dict[str, Any],
    spec: EpisodeSpec,
    knowledge: str,
    cfg: EvalConfig,
    prior: EpisodePrior | None,
) -> Any:
    """The episode's assistant: `Assistant` on the floor plan, or with `cfg.plan` 'none' a `MapAssistant` that
    gets only the grid's shape and cell size, the entry and the target from `building` (never its cells)."""
    if cfg.plan == "none":
        from firenav.assist.mapped import MapAssistant

        if "depth" not in obs or "detections" not in obs:
            raise ValueError("plan 'none' needs an env with the depth and detections sensors (map_env)")
        return MapAssistant(
            building.shape,
            float(building.cell_m),
            tuple(spec.start),
            tuple(spec.target),
            _camera(env),
            policy=cfg.policy,
            knowledge=knowledge,
            config=cfg.assist,
            prior=prior,
        )
    return Assistant(
        building, policy=cfg.policy, knowledge=knowledge, target=spec.target, config=cfg.assist, prior=prior
    )


def assistant_update(
    assistant: Any, observation: dict[str, Any], obs: dict[str, Any], frame_heading: int | None = None
) -> Any:
    """One decision: the observation, plus this step's helmet frames (and the helmet compass's heading when
    they were taken) for a `MapAssistant`."""
    if hasattr(assistant, "map"):
        return assistant.update(observation, obs["depth"], obs["detections"], frame_heading)
    return assistant.update(observation)


def run_episode(
    building: Building,
    env: Any,
    spec: EpisodeSpec,
    condition: str,
    cfg: EvalConfig,
    on_guidance: Callable[[Any, int], None] | None = None,
    frames_tap: Callable[[dict[str, Any], dict[str, Any], int], dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """One episode of one condition; returns its record. `frames_tap(observation, env obs, helmet heading)`, when
    given, is called before each decision and returns the frames the assistant gets (`firenav assist record`
    writes the observation and its frames as a stream line and hands back the frames as the stream decodes them)."""
    from firenav.agents.base import EpisodeContext, make_agent

    graph = state_graph(building)
    kind = np.ascontiguousarray(building.kind, np.uint8)
    cell_m = float(building.cell_m)
    options = {
        "start": spec.start,
        "target": spec.target,
        "heading": spec.heading,
        "fire_seed": spec.seed,
        "coverage": spec.coverage,
    }
    obs, info = env.reset(seed=int(spec.seed), options=options)
    core = env.core
    step_s = float(core.step_seconds)
    limits = PERFECT if condition == "oracle" else cfg.limits
    person_seed = int(spec.seed) * 7 + 11
    assistant = None
    person: Any = None
    agent = None
    model = person_model(cfg.person, **dict(cfg.drift))
    start_state = graph.state(*spec.start, spec.heading)
    noise_rng = np.random.default_rng([int(spec.seed) & (2**63 - 1), 0x90E])
    if condition.startswith("assisted"):
        knowledge = condition.split("-", 1)[1]
        # what an incident commander knows before entry (belief-replan reads it): never the fire seed
        ctx = EpisodeContext.from_env(env)
        prior = EpisodePrior(tuple(spec.start), int(spec.heading), float(spec.coverage), ctx.scenario)
        assistant = make_assistant(building, env, obs, spec, knowledge, cfg, prior)
        person = Firefighter(model, graph, limits, person_seed, spec.target, start_state, step_s, aided=True)
    elif condition == "unaided":
        person = Firefighter(model, graph, limits, person_seed, spec.target, start_state, step_s, aided=False)
    else:
        agent = make_agent("oracle")
        agent.reset(EpisodeContext.from_env(env), obs, info)
    view = np.zeros(kind.shape, np.bool_)
    cos_half = math.cos(math.radians(cfg.camera_fov_deg / 2.0))
    cues = utterances = off_route = 0
    lat: list[float] = []
    cpu: list[float] = []  # CPU time of the decision: what the wall time would be on an idle core
    while True:
        f, r, c = (int(x) for x in core.pos[0])
        h = int(core.heading[0])
        state = graph.state(f, r, c, h)
        now = int(core.t[0]) * step_s
        burning = core.burn[0] == BURNING
        if assistant is not None:
            h = person.body.standing_heading(h)
            o = {
                "time_s": now,
                "position": _position(f, r, c, cfg, cell_m, noise_rng),
                "heading": HEADINGS[h],
                "fire": _report(
                    assistant.knowledge, burning, core.temp[0], (f, r, c, h), kind, view, cos_half, cfg, cell_m
                ),
                "request": None if person.request is None else person.request.value,
            }
            frames = obs if frames_tap is None else frames_tap(o, obs, int(core.heading[0]))
            t0, c0 = time.perf_counter(), time.thread_time()
            g = assistant_update(assistant, o, frames, int(core.heading[0]))
            lat.append(1e3 * (time.perf_counter() - t0))
            cpu.append(1e3 * (time.thread_time() - c0))
            if on_guidance is not None:
                on_guidance(g, int(core.t[0]))
            cues += int(g.new)
            utterances += int(bool(g.spoken))
            off_route += int(g.new and g.reason.startswith("off route"))
            person.hear(g, now)
            a = person.act(state, burning, now)
        elif agent is not None:
            a = agent.act(obs, info)
        else:
            a = person.act(state, burning, now)
        obs, _, term, trunc, info = env.step(int(a))
        if term or trunc:
            break
        if (
            assistant is not None
            and assistant.mode == Mode.EXIT
            and g.cue != CueKind.OWN_WAY  # told to turn back, not left to their own way
            and kind[tuple(int(x) for x in core.pos[0])] == EXIT
        ):
            info = dict(info, outcome="exited")  # turned back and out: safe, but the target was not reached
            break
    steps = int(info["steps"])
    t_end = steps * step_s
    rng = np.random.default_rng([int(spec.seed) & (2**63 - 1), 0xA1F])
    air_model = AirModel()
    prior = float(rng.uniform(*cfg.prior_air_min))
    air0 = 1.0 - prior * air_model.consumption_l_min / air_model.cylinder_l
    alarm_before_exit = None
    egress = None
    if info["outcome"] in ("success", "timeout", "exited"):
        lifeline = Lifeline(graph, GraphSearch(graph))
        f, r, c = (int(x) for x in core.pos[0])
        egress = _egress_s(
            graph,
            lifeline,
            graph.state(f, r, c, int(core.heading[0])),
            core.burn[0] == BURNING,
            limits.pace_m_s,
            cell_m,
        )
        total_min = (t_end + (egress if egress is not None else math.inf)) / 60.0
        air_at_exit = air0 - total_min * air_model.consumption_l_min / air_model.cylinder_l
        alarm_before_exit = bool(air_at_exit <= air_model.alarm_fraction)
    minutes = max(t_end / 60.0, 1e-9)
    rec = {
        "condition": condition,
        "building": building.name,
        "coverage": float(spec.coverage),
        "seed": int(spec.seed),
        "start": list(spec.start),
        "target": list(spec.target),
        "outcome": info["outcome"],
        "success": info["outcome"] == "success",
        "steps": steps,
        "time_s": t_end,
        "heat_dose": float(info["heat_dose"]),
        "air_start": round(air0, 4),
        "egress_s": None if egress is None else round(egress, 1),
        "alarm_before_exit": alarm_before_exit,
    }
    if isinstance(person, Firefighter):
        rec.update({"veers": person.veers, "replans": person.replans, "reanchors": person.resets})
    if cfg.plan == "none" and assistant is not None:
        rec.update({"map_rebuilds": assistant.rebuilds, "map_cells_seen": int(assistant.map.seen().sum())})
    if assistant is not None:
        rec.update(
            {
                "cues": cues,
                "utterances": utterances,
                "cues_per_min": cues / minutes,
                "utterances_per_min": utterances / minutes,
                "off_route_corrections": off_route,
                "missed": person.cues.missed,
                "misheard": person.cues.misheard,
                "final_mode": assistant.mode.value,
                "decision_ms_max": max(lat) if lat else None,
                "plan": cfg.plan,
                "_lat": lat,
                "_cpu": cpu,
            }
        )
    return rec


def evaluate(cfg: EvalConfig, progress: bool = True, log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run every condition on the certified episodes of every plan; returns {'config', 'summary', 'records'}."""
    from firenav.env.fire_env import FireEnv

    t_start = time.perf_counter()
    records: list[dict[str, Any]] = []
    certified: dict[str, Any] = {}
    for name in cfg.plans:
        building = load_plan(name)
        env = FireEnv(plan=building, sensors=("pose",), max_steps=cfg.max_steps, fire_coverage=0.0)
        # --plan none: the assisted person wears helmet cameras (same episodes: sensors do not change the world)
        envs = {c: env for c in cfg.conditions}
        if cfg.plan == "none":
            cam_env = map_env(building, cfg.max_steps)
            envs.update({c: cam_env for c in cfg.conditions if c.startswith("assisted")})
        specs = certified_specs(name, building, cfg.coverages, cfg.episodes, cfg.seed, cfg.max_steps)
        certified[building.name] = {"slots": cfg.episodes * len(cfg.coverages), "certified": len(specs)}
        if log is not None:
            log(
                f"{building.name}: {len(specs)} certified episodes ({cfg.episodes} slots x {len(cfg.coverages)} levels)"
            )
        it: Any = specs
        if progress:
            from tqdm import tqdm

            it = tqdm(specs, desc=building.name, unit="ep")
        for i, spec, opt in it:
            for cond in cfg.conditions:
                rec = run_episode(building, envs[cond], spec, cond, cfg)
                rec["episode"] = i
                rec["optimal_length"] = opt
                records.append(rec)
    summary = summarize(records, cfg.conditions, cfg.person)
    summary["certified"] = certified
    summary["wall_s"] = round(time.perf_counter() - t_start, 1)
    conf = asdict(cfg)
    return {"config": conf, "summary": summary, "records": records}


def write_json_atomic(path: str | os.PathLike[str], obj: Any) -> None:
    """Write JSON atomically (firenav.io: never a torn file)."""
    atomic_write_text(path, json.dumps(obj, indent=1) + "\n")


def strip_private(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Records without their per-decision lists (keys starting with '_')."""
    return [{k: v for k, v in r.items() if not k.startswith("_")} for r in records]


__all__ = [
    "CONDITIONS",
    "HARM",
    "HELP_GOALS",
    "OUTCOMES",
    "PLAN_MODES",
    "EvalConfig",
    "assistant_update",
    "certified_specs",
    "evaluate",
    "goals",
    "load_plan",
    "make_assistant",
    "map_env",
    "paired",
    "run_episode",
    "sign_test",
    "strip_private",
    "summarize",
    "write_json_atomic",
]
