"""Replays: recorded live incidents and benchmark episodes, chosen by id from one configured folder.

Clients never name files. `ReplayCatalog(folder)` lists what the folder holds and gives each item an id made
of safe characters (`messages.REPLAY_ID_PATTERN`); a request names an id, the catalog looks it up in its own
listing, and the path it opens is re-checked to lie inside the folder (symlinks resolved). Anything else is
refused with `ReplayError`.

- A recording (``NAME.jsonl``, written by `Recorder` during `firenav serve --live N --record DIR`): a header
  line (``{"type": "recording", "layout": ...}``) then one `Frame` per line, each validated on load.
  Id: ``rec:NAME``.
- A benchmark run (a sub-folder holding `run.json` and `episodes.jsonl`, as `firenav bench --out` writes):
  every record is an episode; loading one re-runs it exactly (the fire is a pure function of the episode spec;
  the agent is rebuilt with `make_agent`) and narrates it with the assistant (knowledge 'observed').
  The replay notes whether the re-run reproduced the recorded outcome and steps. Id: ``bench:RUN:LINE``.
"""

from __future__ import annotations

import json
import math
import os
import re
import time
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import numpy as np
from pydantic import ValidationError

from firenav.dashboard.messages import (
    REPLAY_ID_PATTERN,
    CatalogEntry,
    FirefighterState,
    Frame,
    Layout,
    dumps,
    encode_layers,
    layout_of,
)

MAX_RECORDING_BYTES = 64 * 2**20
MAX_FRAMES = 5000
_ID = re.compile(REPLAY_ID_PATTERN)
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


class ReplayError(ValueError):
    """A replay that cannot be served (unknown id, outside the folder, damaged file)."""


@dataclass
class Replay:
    """A loaded replay: its layout and its frames, already serialised."""

    id: str
    title: str
    layout: Layout
    frames: list[str]
    note: str = ""


class Recorder:
    """Writes a live incident as it happens: to NAME.jsonl.part, renamed to NAME.jsonl when `close()`d."""

    def __init__(self, folder: Path, name: str, layout: Layout, meta: dict[str, Any]) -> None:
        if not _NAME.match(name):
            raise ReplayError(f"recording name {name!r} may hold only letters, digits and . _ -")
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / f"{name}.jsonl"
        self._part = folder / f"{name}.jsonl.part"
        self._fh = open(self._part, "w", encoding="utf-8")
        header = {
            "type": "recording",
            "version": 1,
            "title": meta.get("title", name),
            "meta": meta,
            "layout": json.loads(dumps(layout)),
        }
        self._fh.write(json.dumps(header) + "\n")
        self.frames = 0

    def write(self, frame_json: str) -> None:
        if self.frames < MAX_FRAMES:
            self._fh.write(frame_json + "\n")
            self.frames += 1

    def close(self) -> Path:
        self._fh.close()
        os.replace(self._part, self.path)
        return self.path


class ReplayCatalog:
    """The replays of one folder, by id (see the module docstring); a small cache of loaded ones."""

    def __init__(self, folder: Optional[Path], cache: int = 4) -> None:
        self.folder = None if folder is None else Path(folder).resolve()
        self._cache: OrderedDict[str, Replay] = OrderedDict()
        self._cache_size = int(cache)

    def entries(self) -> list[CatalogEntry]:
        """Everything the folder offers now (recordings first, then benchmark episodes)."""
        if self.folder is None or not self.folder.is_dir():
            return []
        out: list[CatalogEntry] = []
        for p in sorted(self.folder.glob("*.jsonl")):
            if _NAME.match(p.stem) and p.is_file():
                out.append(CatalogEntry(id=f"rec:{p.stem}", kind="recording", title=f"recording {p.stem}"))
        for run in sorted(d for d in self.folder.iterdir() if d.is_dir() and _NAME.match(d.name)):
            eps = run / "episodes.jsonl"
            if not (eps.is_file() and (run / "run.json").is_file()):
                continue
            for i, rec in enumerate(_read_jsonl(eps)):
                if i >= 2000:
                    break
                out.append(
                    CatalogEntry(
                        id=f"bench:{run.name}:{i}",
                        kind="benchmark",
                        title=(
                            f"{run.name}: {rec.get('agent')} coverage {rec.get('coverage')} "
                            f"episode {rec.get('episode')} ({rec.get('outcome')})"
                        ),
                    )
                )
        return out

    def _inside(self, path: Path) -> Path:
        real = path.resolve()
        if self.folder is None or not real.is_relative_to(self.folder):
            raise ReplayError("replay lies outside the replay folder")
        return real

    def load(self, replay_id: str) -> Replay:
        """The replay with this id (ReplayError if there is none)."""
        if not isinstance(replay_id, str) or not _ID.match(replay_id):
            raise ReplayError(f"not a replay id: {str(replay_id)[:80]!r}")
        if self.folder is None:
            raise ReplayError("this server has no replay folder (firenav serve --replays DIR)")
        if replay_id in self._cache:
            self._cache.move_to_end(replay_id)
            return self._cache[replay_id]
        kind, _, rest = replay_id.partition(":")
        if kind == "rec" and _NAME.match(rest):
            rep = self._load_recording(replay_id, self._inside(self.folder / f"{rest}.jsonl"))
        elif kind == "bench":
            run, _, line = rest.partition(":")
            if not _NAME.match(run) or not line.isdigit():
                raise ReplayError(f"unknown replay {replay_id!r}")
            rep = self._load_bench(replay_id, self._inside(self.folder / run), int(line))
        else:
            raise ReplayError(f"unknown replay {replay_id!r}")
        self._cache[replay_id] = rep
        while len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return rep

    def _load_recording(self, replay_id: str, path: Path) -> Replay:
        if not path.is_file():
            raise ReplayError(f"unknown replay {replay_id!r}")
        if path.stat().st_size > MAX_RECORDING_BYTES:
            raise ReplayError(f"recording {replay_id!r} is over {MAX_RECORDING_BYTES >> 20} MiB")
        lines = path.read_text(encoding="utf-8").splitlines()
        n = 1
        try:
            head = json.loads(lines[0]) if lines else {}
            if head.get("type") != "recording":
                raise ValueError("the first line is not a recording header")
            layout = Layout.model_validate(head["layout"])
            frames = []
            for line_no, line in enumerate(lines[1 : MAX_FRAMES + 1], 2):
                n = line_no  # the line the except clause below names
                if not line.strip():
                    continue
                fr = Frame.model_validate_json(line)
                fr.source, fr.seq = replay_id, len(frames)
                frames.append(dumps(fr))
        except (ValueError, KeyError, ValidationError) as exc:
            raise ReplayError(f"recording {path.name} line {n} is damaged: {str(exc).splitlines()[0]}") from None
        if not frames:
            raise ReplayError(f"recording {path.name} holds no frames")
        return Replay(replay_id, str(head.get("title", path.stem)), layout, frames)

    def _load_bench(self, replay_id: str, run: Path, line: int) -> Replay:
        eps, run_json = run / "episodes.jsonl", run / "run.json"
        if not (eps.is_file() and run_json.is_file()):
            raise ReplayError(f"unknown replay {replay_id!r}")
        records = _read_jsonl(eps)
        if not 0 <= line < len(records):
            raise ReplayError(f"unknown replay {replay_id!r}")
        try:
            protocol = json.loads(run_json.read_text(encoding="utf-8"))["protocol"]
        except (OSError, ValueError, KeyError) as exc:
            raise ReplayError(f"{run.name}/run.json does not name the protocol ({exc})") from None
        return bench_replay(replay_id, protocol, records[line], run.name)


def _read_jsonl(path: Path) -> list[dict[str, Any]]:
    from firenav.bench.harness import BenchError, read_episodes

    try:
        return read_episodes(path)
    except (BenchError, OSError) as exc:
        raise ReplayError(str(exc)) from None


def bench_replay(replay_id: str, protocol: dict[str, Any], rec: dict[str, Any], run_name: str = "") -> Replay:
    """Re-run one benchmark episode exactly and narrate it with the assistant (one frame per step)."""
    from firenav.agents.base import EpisodeContext, make_agent
    from firenav.assist.assistant import HEADINGS, Assistant
    from firenav.assist.schema import Position
    from firenav.bench.harness import BenchError, Protocol, agent_env_kwargs, load_building
    from firenav.dashboard.incident import person_status
    from firenav.env.fire_env import FireEnv
    from firenav.fire.kernels import BURNING
    from firenav.fire.scenario import EpisodeSpec
    from firenav.planners.visibility import mark_visible

    try:
        proto = Protocol.from_json(protocol)
        building = load_building(proto.scenario)
        spec = EpisodeSpec(
            start=tuple(rec["start"]),
            target=tuple(rec["target"]),
            heading=int(rec["heading"]),
            seed=int(rec["seed"]),
            coverage=float(rec["coverage"]),
        )
        agent = make_agent(str(rec["agent"]))
        env = FireEnv(**agent_env_kwargs(agent, proto, building))
    except (BenchError, KeyError, TypeError, ValueError) as exc:
        raise ReplayError(f"benchmark episode {replay_id!r} cannot be rebuilt: {exc}") from None
    from firenav.bench.harness import reset_to_spec

    obs, info = reset_to_spec(env, spec)
    core = env.core
    ctx = EpisodeContext.from_env(env)
    agent.reset(ctx, obs, info)
    assistant = Assistant(building, policy="dstar-lite", knowledge="observed", target=spec.target)
    kind = np.ascontiguousarray(building.kind, np.uint8)
    view = np.zeros(kind.shape, np.bool_)
    cos_half = math.cos(math.radians(45.0))
    cm = float(building.cell_m)
    frames: list[str] = []
    track: list[tuple[int, int, int]] = []
    outcome = None
    made = time.time()
    while True:
        f, r, c = (int(x) for x in core.pos[0])
        h = int(core.heading[0])
        if not track or track[-1] != (f, r, c):
            track.append((f, r, c))
        burning = core.burn[0] == BURNING
        view[:] = False
        mark_visible(kind, f, r, c, h, cos_half, 20, 1, view)
        g = assistant.update(
            {
                "time_s": float(core.t[0]) * core.step_seconds,
                "position": {"floor": f, "row": r, "col": c},
                "heading": HEADINGS[h],
                "fire": {
                    "burning": np.argwhere(view & burning).tolist(),
                    "view": {"fov_deg": 90.0, "range_m": 20.0 * cm, "sense_radius_m": cm},
                },
            }
        )
        ff = FirefighterState(
            id="A1",
            name=str(rec["agent"]),
            status=person_status(outcome, g, (f, r, c) == spec.target),
            heading=HEADINGS[h],
            track=track[-60:],
            outcome=outcome,
            target=spec.target,
            guidance=g,
            position=Position(floor=f, x_m=(c + 0.5) * cm, y_m=(r + 0.5) * cm, uncertainty_m=0.5 * cm),
        )
        frames.append(
            dumps(
                Frame(
                    source=replay_id,
                    seq=len(frames),
                    step=int(core.t[0]),
                    time_s=float(core.t[0]) * core.step_seconds,
                    made_at=made,
                    fire=encode_layers(core.burn[0], core.temp[0], core.smoke[0], float(core.coverage_now[0])),
                    firefighters=[ff],
                    alerts=["A1"] if ff.status.value in ("mayday", "no route", "low air") else [],
                )
            )
        )
        if outcome is not None:
            break
        obs, _, term, trunc, info = env.step(agent.act(obs, info))
        if term or trunc:
            outcome = str(info["outcome"])
    same = outcome == rec.get("outcome") and int(info["steps"]) == int(rec.get("steps", -1))
    note = (
        f"re-run reproduced the recorded outcome ({outcome} after {info['steps']} steps)"
        if same
        else f"re-run differs from the record: {outcome} after {info['steps']} steps, recorded {rec.get('outcome')} "
        f"after {rec.get('steps')}"
    )
    title = f"{run_name}: {rec['agent']} on {building.name}, coverage {spec.coverage}, episode {rec.get('episode')}"
    return Replay(replay_id, title, layout_of(building, [spec.target]), frames, note)
