"""A live simulated incident: one building, one fire, N firefighters each guided by their own assistant.

Every firefighter is the assistant's simulated person (`firenav.assist.person.SimulatedFirefighter`: reaction
delay, missed and misheard cues, heading slips, walking pace) acting on the cues of their own
`firenav.assist.Assistant`. They enter at the building's entrances (its start cells), each sent to a target
(a search objective); on arrival they ask their assistant for the way out (`Request.EXIT`) and leave.

One fire for everybody: it is ignited and developed as the first firefighter's episode (`init_fire`, the
env's scenario) and advanced with the same kernel as the env (`advance_one`), so the fire is the simulator's
own. People move with the env's transition rule (`firenav.planners.graph.transition`) and the env's order of
checks (`firenav.env.kernels`): act, contact, fire advances, contact, heat dose (ISO 13571 convective FED).

Accountability (../shared/reference/firefighter-guidance.md, "Location and accountability"): positions are
shown with an uncertainty ring, and a roll call (PAR, NFPA 1561) asks each assistant for a status report
(`Request.STATUS`); the person answers by radio after a delay, or does not (missed call, or down). A new roll
call is recommended after a mayday and 15 minutes after the last one (NFPA 1561: every 15-30 minutes and after
a mayday).

Air: each person enters with a cylinder already used for a seeded 0-4 minutes (staging, climbing; an
assumption) and breathes 100 L/min of 1,700 L (Bernzweig, via `firenav.assist.air.AirModel`), so the NFPA 1981
low-air alarm (33 %) can sound during a long incident.

Why one file of about 550 lines: one live incident's state and its step (fire, people, their assistants, the roll
call); the step's order of checks mirrors the env's and reads best as one sequence.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np

from firenav.assist.air import AirModel
from firenav.assist.assistant import HEADINGS, Assistant
from firenav.assist.person import HumanLimits, SimulatedFirefighter
from firenav.assist.schema import CueKind, Guidance, HazardKind, Mode, Position, Request
from firenav.dashboard.messages import (
    AIR_CAUTION,
    ALERT_STATUSES,
    DOSE_CAUTION,
    DOSE_DANGER,
    FirefighterState,
    Frame,
    ParStatus,
    Status,
    encode_layers,
)
from firenav.env.kernels import convective_fed_per_min
from firenav.fire import kernels as FK
from firenav.fire.scenario import EpisodeSpec, init_fire
from firenav.planners.graph import state_graph, transition
from firenav.planners.visibility import FireMemory, mark_visible
from firenav.world.building import Building
from firenav.world.cells import WALKABLE, CellKind
from firenav.world.geodesic import UNREACHABLE, distance_field

NAMES = (
    "Adams",
    "Baker",
    "Chen",
    "Diaz",
    "Evans",
    "Fox",
    "Gray",
    "Hill",
    "Ibsen",
    "Jones",
    "Khan",
    "Lopez",
    "Moore",
    "Novak",
    "Owens",
    "Patel",
)
DOWN = ("burnt", "incapacitated")


@dataclass(frozen=True)
class IncidentConfig:
    """A live incident's settings."""

    plan: str = "paper"
    """Building: 'paper', 'tiny', 'office', generated:SEED or a plan file (as `firenav assist --plan`)."""
    firefighters: int = 4
    """How many simulated firefighters enter."""
    coverage: float = 0.2
    """Fire coverage the fire develops to (fraction of the floor area burning)."""
    seed: int = 0
    """Seed of the first incident (fire, targets, people); incident k uses seed + k."""
    policy: str = "dstar-lite"
    """Each assistant's route policy."""
    knowledge: str = "observed"
    """What each assistant knows of the fire: 'observed' (the person's camera) or 'full' (command feed)."""
    max_s: float = 600.0
    """An incident ends after this many simulated seconds (or when everybody is out or down)."""
    hold_s: float = 8.0
    """Simulated seconds the final picture stays up before the next incident starts."""
    uncertainty_m: float = 1.0
    """Radius of the position uncertainty ring (the FRST 1 m target; firefighter-guidance.md)."""
    track_len: int = 60
    """Cells of track kept per firefighter."""
    air_used_min: tuple[float, float] = (0.0, 4.0)
    """Minutes of air already used before entering, drawn uniformly (assumption: staging and climbing)."""
    par_delay_s: tuple[float, float] = (2.0, 6.0)
    """Seconds a person takes to answer a roll call by radio, drawn uniformly (assumption)."""
    par_interval_s: float = 900.0
    """Recommend a roll call this long after the last (NFPA 1561: every 15-30 minutes)."""
    limits: HumanLimits = field(default_factory=HumanLimits)
    """The simulated people's limits (see `firenav.assist.person`)."""
    detections: bool = False
    """Each firefighter's helmet camera runs the thermal segmenter and maps what it sees: the dashboard's
    "detected" layer (`firenav.dashboard.detected`; about 5-10 ms per firefighter per step)."""

    def __post_init__(self) -> None:
        if not 1 <= int(self.firefighters) <= len(NAMES):
            raise ValueError(f"firefighters must be in 1..{len(NAMES)}, got {self.firefighters!r}")
        if not 0.0 <= float(self.coverage) <= 0.8:
            raise ValueError(f"coverage must be in [0, 0.8], got {self.coverage!r}")
        if self.knowledge not in ("observed", "full"):
            raise ValueError(f"knowledge must be 'observed' or 'full', got {self.knowledge!r}")
        if self.uncertainty_m < 0 or self.max_s <= 0:
            raise ValueError("uncertainty_m must be >= 0 and max_s > 0")


@dataclass
class _Person:
    id: str
    name: str
    target: tuple[int, int, int]
    assistant: Assistant
    person: SimulatedFirefighter
    felt: FireMemory
    state: int
    air: float
    offset: np.ndarray
    track: deque
    outcome: Optional[str] = None
    heat_dose: float = 0.0
    guidance: Optional[Guidance] = None
    request: Optional[Request] = None
    exit_asked: bool = False
    par_due: Optional[float] = None
    mayday_noted: bool = False


class LiveIncident:
    """The simulation behind `firenav serve --live N`: call `step()` once per simulated second; `frame()` is
    the picture now; `start_par()` begins a roll call. Deterministic in `config.seed` (wall clock aside)."""

    def __init__(self, config: IncidentConfig, building: Building | None = None) -> None:
        from firenav.assist.evaluate import load_plan
        from firenav.env.fire_env import FireEnv

        self.config = config
        self.building = building if building is not None else load_plan(config.plan)
        b = self.building
        if len(b.starts) == 0 or len(b.targets) == 0:
            raise ValueError(f"plan {b.name!r} needs start cells ('A', the entrances) and targets ('T')")
        env = FireEnv(plan=b, sensors=("pose",), fire_coverage=0.0)
        self.scenario = env.core.scenario.with_coverage(float(config.coverage))
        self.step_s = float(env.core.step_seconds)
        self.graph = state_graph(b)
        self.kind = np.ascontiguousarray(b.kind, np.uint8)
        self.nbr = FK.neighbour_masks(self.kind)
        self._p = self.scenario.params.as_array()
        self._air = AirModel()
        self._view = np.zeros(self.kind.shape, np.bool_)
        self._cos_half = math.cos(math.radians(45.0))
        self.incident = -1
        self.seq = 0
        self.par: Optional[ParStatus] = None
        self._par_seq = 0
        self._last_par_s: float = 0.0
        self._mayday_since_par: Optional[str] = None
        self.helmets = None
        if config.detections:
            from firenav.dashboard.detected import HelmetCameras

            self.helmets = HelmetCameras(b, self.scenario.params)
        self.start_incident()

    # --- incident lifecycle ------------------------------------------------------------------------------
    def start_incident(self) -> None:
        """Lay out the next incident: people at the entrances, targets, a developed fire."""
        cfg, b = self.config, self.building
        self.incident += 1
        seed = int(cfg.seed) + self.incident
        rng = np.random.default_rng([seed & (2**63 - 1), 0xDA5])
        starts = [tuple(int(x) for x in s) for s in b.starts]
        targets = [tuple(int(x) for x in t) for t in b.targets]
        floors = sorted({t[0] for t in targets})
        n = int(cfg.firefighters)
        # the fire is the lead firefighter's episode; draw until the lead's target can be reached around the
        # fire as it stands (with a cell of margin), so an incident starts as a rescue, not a recall
        for attempt in range(32):
            entry0 = starts[int(rng.integers(len(starts)))]
            fl0 = floors[0]
            cand0 = [t for t in targets if t[0] == fl0]
            lead = EpisodeSpec(
                start=entry0,
                target=cand0[int(rng.integers(len(cand0)))],
                heading=self._inward(entry0),
                seed=1_500_000 + 1000 * seed + attempt,
                coverage=float(cfg.coverage),
            )
            init = init_fire(self.kind, float(b.cell_m), lead, self.scenario)
            burning = init.burn == FK.BURNING
            if self._reach(entry0, burning)[lead.target] < UNREACHABLE:
                break
        self.lead_spec = lead
        """The episode whose fire this is (`fire_rollout(kind, cell_m, lead_spec, scenario, t)` replays it)."""
        self.fuel, self.burn, self.temp, self.smoke = init.fuel, init.burn, init.temp, init.smoke
        self._sb, self._st, self._ss = np.empty_like(self.burn), np.empty_like(self.temp), np.empty_like(self.smoke)
        self.key, self.fire_t, self.flareups, self.n_flareups = init.key, init.t0, init.flareups, init.n_flareups
        self.coverage_now = float(FK.burning_fraction(self.kind, self.burn))
        self.t = 0
        self.ended_at: Optional[int] = None
        self.people: list[_Person] = []
        clear = [s for s in starts if not burning[s]] or starts
        picks: list[tuple[int, int, int]] = [lead.target]
        entry = [entry0]
        for i in range(1, n):
            st = clear[int(rng.integers(len(clear)))]
            dist = self._reach(st, burning)
            fl = floors[i % len(floors)]  # spread the crew over the floors
            ok = [t for t in targets if dist[t] < UNREACHABLE and t not in picks]
            cand = [t for t in ok if t[0] == fl] or ok or [t for t in targets if t not in picks] or targets
            picks.append(cand[int(rng.integers(len(cand)))])
            entry.append(st)
        for i in range(n):
            st = entry[i]
            h = self._inward(st)
            assistant = Assistant(b, policy=cfg.policy, knowledge=cfg.knowledge, target=picks[i])
            used = float(rng.uniform(*cfg.air_used_min))
            p = _Person(
                id=f"FF{i + 1}",
                name=NAMES[i],
                target=picks[i],
                assistant=assistant,
                person=SimulatedFirefighter(self.graph, cfg.limits, seed * 131 + i, self.step_s),
                felt=FireMemory(self.kind, 90.0, view_range=0, sense_radius=1),
                state=self.graph.state(*st, h),
                air=1.0 - used * self._air.consumption_l_min / self._air.cylinder_l,
                offset=np.zeros(2),
                track=deque(maxlen=int(cfg.track_len)),
            )
            p.track.append(st)
            self.people.append(p)
        self._rng = rng
        if self.helmets is not None:
            self.helmets.reset()
        self.par = None
        self._last_par_s = 0.0
        self._mayday_since_par = None
        self._guide()

    def _reach(self, start: tuple[int, int, int], burning: np.ndarray) -> np.ndarray:
        """Moves from `start` to every cell around the fire burning now and the cells beside it."""
        near = burning.copy()
        near[:, 1:, :] |= burning[:, :-1, :]
        near[:, :-1, :] |= burning[:, 1:, :]
        near[:, :, 1:] |= burning[:, :, :-1]
        near[:, :, :-1] |= burning[:, :, 1:]
        near[start] = False
        return distance_field(self.kind, np.array([start]), near)

    def _inward(self, cell: tuple[int, int, int]) -> int:
        """A heading from an entrance into the building (the walkable neighbour with most open cells beyond)."""
        f, r, c = cell
        F, H, W = self.kind.shape
        best, best_h = -1, 0
        for h, (dr, dc) in enumerate(((-1, 0), (0, 1), (1, 0), (0, -1))):
            score = 0
            for k in range(1, 4):
                r1, c1 = r + k * dr, c + k * dc
                if not (0 <= r1 < H and 0 <= c1 < W) or not WALKABLE[self.kind[f, r1, c1]]:
                    break
                score += 1
            if score > best:
                best, best_h = score, h
        return best_h

    @property
    def finished(self) -> bool:
        return self.ended_at is not None

    # --- one simulated second ------------------------------------------------------------------------------
    def _report(self, p: _Person, pose: tuple[int, int, int, int]) -> dict[str, Any]:
        """The fire report fed to an assistant: the person's camera cone (observed) or the whole fire (full)."""
        burning = self.burn == FK.BURNING
        if self.config.knowledge == "full":
            hot = np.argwhere(self.temp >= 50.0)
            return {"burning": np.argwhere(burning).tolist(), "complete": True, "temperatures": _temps(hot, self.temp)}
        f, r, c, h = pose
        self._view[:] = False
        mark_visible(self.kind, f, r, c, h, self._cos_half, 20, 1, self._view)
        return {
            "burning": np.argwhere(self._view & burning).tolist(),
            "view": {"fov_deg": 90.0, "range_m": 20.0 * self.building.cell_m, "sense_radius_m": self.building.cell_m},
            "temperatures": _temps(np.argwhere(self._view & (self.temp >= 50.0)), self.temp),
        }

    def _guide(self) -> None:
        """Every person still inside reports to their assistant and hears its guidance."""
        now = self.t * self.step_s
        cm = float(self.building.cell_m)
        for p in self.people:
            if p.outcome is not None:
                continue
            f, r, c, h = self.graph.pose(p.state)
            h = p.person.body.standing_heading(h)
            # tracking noise inside the cell (the assistant gets the cell right; the ring shows the radius)
            p.offset = np.clip(0.8 * p.offset + self._rng.normal(0.0, 0.12, 2), -0.4, 0.4)
            req = p.request or p.person.request
            p.request = None
            obs = {
                "time_s": now,
                "position": {
                    "floor": f,
                    "x_m": (c + 0.5 + p.offset[0]) * cm,
                    "y_m": (r + 0.5 + p.offset[1]) * cm,
                    "uncertainty_m": self.config.uncertainty_m,
                },
                "heading": HEADINGS[h],
                "air_remaining": round(max(p.air, 0.0), 4),
                "fire": self._report(p, (f, r, c, h)),
                "request": None if req is None else req.value,
            }
            p.guidance = p.assistant.update(obs)
            p.person.hear(p.guidance, now)
            if self.helmets is not None:
                self.helmets.see(p.id, (f, r, c, h), p.target, self.burn, self.temp, self.smoke, self.t,
                                 int(self.config.seed) + self.incident)  # fmt: skip

    def step(self) -> None:
        """Advance one agent step (one simulated second): people act, the fire advances, doses and air."""
        if self.finished:
            self.t += 1
            if (self.t - self.ended_at) * self.step_s >= self.config.hold_s:
                self.start_incident()
            return
        now = self.t * self.step_s
        burning = self.burn == FK.BURNING
        flat = burning.reshape(-1)
        exit_kind = np.uint8(CellKind.EXIT)
        for p in self.people:
            if p.outcome is not None:
                continue
            f, r, c, h = self.graph.pose(p.state)
            felt = p.felt.observe((f, r, c, h), burning).reshape(-1)
            a = p.person.act(p.state, felt, now)
            f2, r2, c2, h2, via, _ = transition(self.kind, f, r, c, h, int(a))
            p.state = self.graph.state(f2, r2, c2, h2)
            if (f2, r2, c2) != p.track[-1]:
                p.track.append((f2, r2, c2))
            if flat[self.graph.cell(f2, r2, c2)] or (via >= 0 and flat[via]):
                p.outcome = "burnt"
            elif (f2, r2, c2) == p.target and not p.exit_asked:
                p.exit_asked, p.request = True, Request.EXIT  # search done: ask the assistant for the way out
            elif self.kind[f2, r2, c2] == exit_kind and p.assistant.mode == Mode.EXIT:
                p.outcome = "out"
        self.fire_t, self.coverage_now = FK.advance_one(
            self.kind,
            self.nbr,
            self.fuel,
            self.burn,
            self.temp,
            self.smoke,
            self._sb,
            self._st,
            self._ss,
            self.key,
            self.fire_t,
            int(self.scenario.fire_steps_per_agent_step),
            float(self.scenario.coverage),
            float(self.building.cell_m) ** 2,
            self._p,
            self.flareups,
            self.n_flareups,
            self.coverage_now,
        )
        self.t += 1
        dt_min = self.step_s / 60.0
        burning = self.burn == FK.BURNING
        for p in self.people:
            if p.outcome is not None and p.outcome != "out":
                continue
            if p.outcome is None:
                f, r, c, _ = self.graph.pose(p.state)
                if burning[f, r, c]:
                    p.outcome = "burnt"
                else:
                    p.heat_dose += convective_fed_per_min(float(self.temp[f, r, c])) * dt_min
                    if p.heat_dose >= 1.0:
                        p.outcome = "incapacitated"
                p.air -= self._air.consumption_l_min * dt_min / self._air.cylinder_l
        self._guide()
        for p in self.people:  # a new mayday (or a person down) calls for a roll call, once per person
            down = p.outcome in DOWN
            if not p.mayday_noted and (down or (p.guidance is not None and p.guidance.cue == CueKind.MAYDAY)):
                p.mayday_noted = True
                self._mayday_since_par = f"{p.name} is down ({p.outcome})" if down else f"mayday from {p.name}"
        self._par_tick()
        if all(p.outcome is not None for p in self.people) or self.t * self.step_s >= self.config.max_s:
            for p in self.people:
                if p.outcome is None:
                    p.outcome = "timeout"
            self.ended_at = self.t

    # --- roll call -----------------------------------------------------------------------------------------
    def start_par(self) -> ParStatus:
        """Begin a roll call: every assistant is asked for a status report; people answer after a delay."""
        now = self.t * self.step_s
        self._par_seq += 1
        lo, hi = self.config.par_delay_s
        for p in self.people:
            p.par_due = None
            if p.outcome in DOWN:
                continue  # down: no answer
            if p.outcome is None:
                p.request = Request.STATUS  # the assistant says time to exit and air to the person
            if self._rng.random() < self.config.limits.p_miss:
                continue  # did not hear the call (radio traffic, SCBA noise): shows as missing
            p.par_due = now + self.config.limits.reaction_s + float(self._rng.uniform(lo, hi))
        self.par = ParStatus(
            par_id=self._par_seq, started_s=now, asked=[p.id for p in self.people], missing=[p.id for p in self.people]
        )
        self._last_par_s = now
        self._mayday_since_par = None
        return self.par

    def _par_tick(self) -> None:
        if self.par is None or self.par.complete:
            return
        now = self.t * self.step_s
        for p in self.people:
            if p.par_due is not None and now >= p.par_due and p.id not in self.par.confirmed:
                if p.outcome in DOWN:
                    p.par_due = None
                    continue
                self.par.confirmed[p.id] = now
                p.par_due = None
        self.par.missing = [i for i in self.par.asked if i not in self.par.confirmed]
        pending = any(p.par_due is not None for p in self.people)
        self.par.complete = not self.par.missing or not pending

    def par_status(self) -> Optional[ParStatus]:
        """The current roll call, with the reason a new one is due (if it is)."""
        rec = None
        if self._mayday_since_par is not None:
            rec = f"{self._mayday_since_par}: roll call due (NFPA 1561)"
        elif self.t * self.step_s - self._last_par_s >= self.config.par_interval_s:
            rec = "15 minutes since the last roll call (NFPA 1561)"
        if self.par is None:
            return None if rec is None else ParStatus(par_id=0, started_s=0.0, asked=[], complete=True, recommended=rec)
        out = self.par.model_copy()
        out.recommended = rec
        return out

    # --- the picture -----------------------------------------------------------------------------------
    def status_of(self, p: _Person) -> Status:
        return person_status(p.outcome, p.guidance, self.graph.pose(p.state)[:3] == p.target)

    def frame(self, source: str = "live") -> Frame:
        self.seq += 1
        cm = float(self.building.cell_m)
        people = []
        for p in self.people:
            f, r, c, h = self.graph.pose(p.state)
            people.append(
                FirefighterState(
                    id=p.id,
                    name=p.name,
                    status=self.status_of(p),
                    heading=HEADINGS[h],
                    track=list(p.track),
                    position=Position(
                        floor=f,
                        x_m=round((c + 0.5 + p.offset[0]) * cm, 2),
                        y_m=round((r + 0.5 + p.offset[1]) * cm, 2),
                        uncertainty_m=self.config.uncertainty_m,
                    ),
                    guidance=p.guidance,
                    outcome=p.outcome,
                    target=p.target,
                    air_min=None if p.outcome else air_minutes(max(p.air, 0.0), self._air),
                    detected=None if self.helmets is None else self.helmets.layer(p.id),
                    detected_cue=None if self.helmets is None else self.helmets.last_cue.get(p.id),
                )
            )
        return Frame(
            source=source,
            seq=self.seq,
            step=self.t,
            time_s=self.t * self.step_s,
            made_at=time.time(),
            incident=self.incident,
            fire=encode_layers(self.burn, self.temp, self.smoke, self.coverage_now),
            firefighters=people,
            alerts=[s.id for s in people if s.status in ALERT_STATUSES],
        )


def person_status(outcome: Optional[str], g: Optional[Guidance], at_target: bool) -> Status:
    """The accountability status from the outcome and the assistant's latest guidance (most urgent wins)."""
    if outcome in DOWN:
        return Status.MAYDAY
    if outcome == "out":
        return Status.OUT
    if outcome == "success":
        return Status.ARRIVED
    if g is None:
        return Status.OK
    kinds = {h.kind for h in g.hazards}
    if g.cue == CueKind.MAYDAY:
        return Status.MAYDAY
    if g.heat_dose >= DOSE_DANGER:  # most urgent after a mayday: the dose only grows while inside
        return Status.DANGER
    if g.alarm or HazardKind.AIR_LOW in kinds or HazardKind.AIR_ALARM in kinds:
        return Status.LOW_AIR
    if HazardKind.NO_EXIT in kinds or (not g.route and g.cue == CueKind.STOP and not at_target):
        return Status.NO_ROUTE
    if g.heat_dose >= DOSE_CAUTION or (g.air_remaining is not None and g.air_remaining <= AIR_CAUTION):
        return Status.CAUTION
    if at_target or g.cue == CueKind.ARRIVED:
        return Status.ARRIVED
    return Status.OK


def air_minutes(fraction: Optional[float], model: AirModel = AirModel()) -> Optional[float]:
    """Minutes of air left at the model's working rate (to the empty cylinder), one decimal."""
    if fraction is None:
        return None
    return round(max(float(fraction), 0.0) * model.cylinder_l / model.consumption_l_min, 1)


def _temps(cells: np.ndarray, temp: np.ndarray) -> list[list[float]]:
    """[[floor, row, col, celsius], ...] rows (the assistant's compact temperature rows)."""
    if len(cells) == 0:
        return []
    t = np.round(temp[cells[:, 0], cells[:, 1], cells[:, 2]].astype(np.float64), 1)
    return np.concatenate([cells.astype(np.float64), t[:, None]], axis=1).tolist()
