"""The dashboard's wire format: what the server pushes to a browser and what a browser may send.

Built from the navigation assistant's models (`firenav.assist.schema`): a firefighter's state carries the
assistant's own `Guidance` and the tracked `Position`, and errors are the assistant's `ErrorReport`
(``invalid_json`` / ``invalid_request``). Nothing here redefines what the assistant already defines.

Server -> client (one JSON text frame each; ``type`` tells them apart): `Hello`, `Layout`, `Frame`, `ParStatus`,
`ReplayState`, `Catalog`, `Pong`, `ErrorMessage`.
Client -> server: `ClientMessage` (a union on ``type``): ``par``, ``watch``, ``replay``, ``seek``, ``speed``,
``play``, ``pause``, ``ping``. Every message is validated; anything else gets an ``ErrorMessage`` and is ignored.

Fire layers travel as base64 of one byte per cell in C order (floor, row, col), so a 3 x 21 x 41 building
costs 3.4 kB per layer per frame:
- ``burn``: 0 unburnt, 1 burning, 2 burnt out (`firenav.fire.kernels`);
- ``heat``: gas temperature, byte = round((T - 20 degC) / 830 * 255), 20..850 degC (the simulator's range);
- ``smoke``: extinction coefficient K, byte = round(K / 20 * 255), 0..20 1/m.
"""

from __future__ import annotations

import base64
import json
from enum import Enum
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from firenav.assist.schema import Cell, ErrorReport, Guidance, Position, error_report
from firenav.io import JSONDepthError, loads_bounded

PROTOCOL_VERSION = 1
#: client messages longer than this (bytes of UTF-8) are refused with an error (the connection stays up)
MAX_CLIENT_MESSAGE_BYTES = 4096
#: replay ids: letters, digits and . _ - : only (never a path; see `replay.ReplayCatalog`)
REPLAY_ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.:-]{0,127}$"
HEAT_MIN_C, HEAT_MAX_C = 20.0, 850.0
SMOKE_MAX = 20.0


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


# --- server -> client --------------------------------------------------------------------------------------


class Layout(_Model):
    """The building: what never changes during an incident or a replay."""

    type: Literal["layout"] = "layout"
    name: str
    floors: int
    rows: int
    cols: int
    cell_m: float = Field(description="Metres per cell (scale bar).")
    grid: list[list[str]] = Field(description="Per floor, per row: the plan's symbols (# . D F ^ v E W).")
    exits: list[Cell] = Field(default_factory=list)
    targets: list[Cell] = Field(default_factory=list, description="Targets the firefighters were sent to.")


class FireLayers(_Model):
    """The fire now: three byte layers, base64 (see the module docstring for the scales)."""

    burn: str
    heat: str
    smoke: str
    coverage: float = Field(description="Burning fraction of the floor area.")


class Status(str, Enum):  # noqa: UP042  (StrEnum would change str()/f-string output from 'Cls.NAME' to the value)
    """A firefighter's accountability status, most urgent last."""

    OK = "ok"
    ARRIVED = "arrived"
    OUT = "out"
    """Back outside through an exit."""
    CAUTION = "caution"
    """Heat dose or air past its caution level (`DOSE_CAUTION`, `AIR_CAUTION`): watch, plan the way out."""
    LOW_AIR = "low air"
    """NFPA 1981 low-air alarm (33 %), or the air will not cover the way out plus the reserve."""
    NO_ROUTE = "no route"
    """Holding: the route to the target is cut; or no exit route known."""
    DANGER = "danger"
    """Heat dose past its danger level (`DOSE_DANGER`): get out now."""
    MAYDAY = "mayday"
    """The assistant called a mayday, or the person is down (burnt, incapacitated)."""


#: statuses that raise the page's visible and audible alert
ALERT_STATUSES = frozenset({Status.MAYDAY, Status.DANGER, Status.LOW_AIR, Status.NO_ROUTE})

# Thresholds of the status (firenav.dashboard.incident.person_status). Heat dose is the ISO 13571 convective FED
# (1 incapacitates an average adult; ../shared/reference/fire-and-safety.md):
DOSE_CAUTION = 0.3
"""ISO 13571's FED threshold for protecting sensitive people (fire-and-safety.md: "0.3 for sensitive people")."""
DOSE_DANGER = 0.5
"""Half the incapacitating dose: walking back out the way in can take about as long as coming in did, so past 0.5
the way out alone may bring the FED to 1 (a rule of this dashboard, derived from FED = 1, not a published level)."""
AIR_CAUTION = 0.5
"""Half a cylinder: the common "half-air" turn-around point (an assumption of this dashboard; the low-air status
itself is NFPA 1981's 33 % alarm, firenav.assist.air)."""


class FirefighterState(_Model):
    """One firefighter as the commander sees them."""

    id: str
    name: str
    status: Status
    position: Position = Field(
        description="The tracked position in metres with its uncertainty radius (the "
        "assistant's schema); a ring, never an exact dot."
    )
    heading: Literal["N", "E", "S", "W"]
    track: list[Cell] = Field(default_factory=list, description="Recent cells, oldest first.")
    guidance: Optional[Guidance] = Field(
        None, description="The assistant's latest guidance (route, exit route, cue, air, heat dose)."
    )
    outcome: Optional[str] = Field(
        None, description="Set when the person is out of play: out, burnt, incapacitated, success (replays), timeout."
    )
    target: Optional[Cell] = None
    air_min: Optional[float] = Field(
        None,
        description="Minutes of air left at the working rate (firenav.assist.air.AirModel: 1,700 L at 100 L/min), "
        "to the empty cylinder.",
    )
    detected: Optional[str] = Field(
        None,
        description="What this firefighter's helmet camera has mapped (firenav.dashboard.detected): base64, one "
        "byte per cell in (floor, row, col) order, a firenav.SEMANTIC_CLASSES id or 255 for unseen; only when the "
        "incident runs with detections.",
    )
    detected_cue: Optional[str] = Field(
        None,
        description="What the helmet camera names in view now (firenav.perceive.cues), e.g. 'Door on your left, "
        "2 metres.'; only when the incident runs with detections.",
    )


class Frame(_Model):
    """One update of the whole picture."""

    type: Literal["frame"] = "frame"
    source: str = Field(description="'live' or the replay id.")
    seq: int = Field(description="Frame number of this source (gaps: superseded frames a slow link skipped).")
    step: int
    time_s: float
    made_at: float = Field(description="Server wall clock (Unix seconds) when the frame was made.")
    incident: int = 0
    fire: FireLayers
    firefighters: list[FirefighterState]
    alerts: list[str] = Field(default_factory=list, description="Ids of firefighters needing attention now.")


class ParStatus(_Model):
    """A personnel accountability report (roll call): who was asked, who confirmed (NFPA 1561)."""

    type: Literal["par"] = "par"
    par_id: int
    started_s: float = Field(description="Incident time when the roll call began.")
    asked: list[str]
    confirmed: dict[str, float] = Field(
        default_factory=dict, description="Firefighter id -> incident time of the confirmation."
    )
    missing: list[str] = Field(default_factory=list)
    complete: bool = False
    recommended: Optional[str] = Field(None, description="Why a new roll call is due (mayday, 15 minutes), if so.")


class ReplayState(_Model):
    type: Literal["replay"] = "replay"
    id: str
    title: str
    steps: int = Field(description="Frames in the replay; seek takes 0 .. steps - 1.")
    step: int
    speed: float
    playing: bool
    note: str = ""


class CatalogEntry(_Model):
    id: str
    kind: Literal["recording", "benchmark"]
    title: str


class Catalog(_Model):
    type: Literal["catalog"] = "catalog"
    live: bool
    replays: list[CatalogEntry]


class Hello(_Model):
    type: Literal["hello"] = "hello"
    version: int = PROTOCOL_VERSION
    client: int
    max_message_bytes: int = MAX_CLIENT_MESSAGE_BYTES
    speeds: list[int] = Field(default_factory=lambda: [1, 2, 4, 8, 16, 32])


class Pong(_Model):
    type: Literal["pong"] = "pong"
    id: int
    server_time: float


class ErrorMessage(_Model):
    type: Literal["error"] = "error"
    report: ErrorReport


# --- client -> server --------------------------------------------------------------------------------------


class ParRequest(_Model):
    type: Literal["par"]


class Watch(_Model):
    type: Literal["watch"]
    source: Literal["live"] = "live"


class ReplayRequest(_Model):
    type: Literal["replay"]
    id: str = Field(pattern=REPLAY_ID_PATTERN, description="A replay id from the catalog (never a path).")


class Seek(_Model):
    type: Literal["seek"]
    step: int = Field(ge=0, le=10_000_000)


class Speed(_Model):
    type: Literal["speed"]
    value: int = Field(ge=1, le=32, description="Replay speed, 1x to 32x.")


class Play(_Model):
    type: Literal["play"]


class Pause(_Model):
    type: Literal["pause"]


class Ping(_Model):
    type: Literal["ping"]
    id: int = Field(ge=0, le=2**53)


ClientMessage = Annotated[
    Union[ParRequest, Watch, ReplayRequest, Seek, Speed, Play, Pause, Ping], Field(discriminator="type")
]
_CLIENT = TypeAdapter(ClientMessage)


def parse_client_message(text: Any) -> Union[BaseModel, ErrorReport]:
    """A browser's text frame -> a validated message, or an ErrorReport naming what is wrong."""
    if not isinstance(text, str):
        return ErrorReport(error="invalid_request", message="binary frames are not accepted; send JSON text")
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_CLIENT_MESSAGE_BYTES:
        return ErrorReport(
            error="invalid_request",
            field=None,
            message=f"message of {size} bytes is over the limit of {MAX_CLIENT_MESSAGE_BYTES}",
        )
    try:
        data = loads_bounded(text)
    except json.JSONDecodeError as exc:
        return ErrorReport(error="invalid_json", message=f"not valid JSON: {exc.msg} at column {exc.colno}")
    except JSONDepthError as exc:  # a deep message once raised RecursionError and dropped the socket unannounced
        return ErrorReport(error="invalid_json", message=f"not accepted: JSON {exc}")
    if not isinstance(data, dict):
        return ErrorReport(error="invalid_request", message=f"expected a JSON object, got {type(data).__name__}")
    try:
        return _CLIENT.validate_python(data)
    except ValidationError as exc:
        rep = error_report(exc)
        return ErrorReport(error="invalid_request", field=rep.field, message=rep.message)


def encode_layers(burn: np.ndarray, temp: np.ndarray, smoke: np.ndarray, coverage: float) -> FireLayers:
    """Quantise the simulator's fire arrays [F, H, W] to the byte layers (vectorised)."""
    heat = np.clip(np.rint((temp - HEAT_MIN_C) * (255.0 / (HEAT_MAX_C - HEAT_MIN_C))), 0, 255).astype(np.uint8)
    sm = np.clip(np.rint(smoke * (255.0 / SMOKE_MAX)), 0, 255).astype(np.uint8)
    b64 = base64.b64encode
    return FireLayers(
        burn=b64(np.ascontiguousarray(burn, np.uint8).tobytes()).decode("ascii"),
        heat=b64(heat.tobytes()).decode("ascii"),
        smoke=b64(sm.tobytes()).decode("ascii"),
        coverage=round(float(coverage), 4),
    )


def decode_burn(layers: FireLayers, shape: tuple[int, int, int]) -> np.ndarray:
    """The burn layer back as uint8 [F, H, W]."""
    return np.frombuffer(base64.b64decode(layers.burn), np.uint8).reshape(shape)


def layout_of(building: Any, targets: list[Cell] | None = None) -> Layout:
    """A Layout message for a `firenav.world.Building`."""
    from firenav.world.cells import KIND_TO_SYMBOL, CellKind

    sym = np.array([KIND_TO_SYMBOL[CellKind(k)] for k in range(len(CellKind))])
    grid = [["".join(row) for row in sym[building.kind[f]]] for f in range(building.num_floors)]
    exits = [tuple(int(x) for x in e) for e in np.argwhere(building.kind == CellKind.EXIT)]
    F, H, W = building.shape
    return Layout(
        name=building.name,
        floors=F,
        rows=H,
        cols=W,
        cell_m=float(building.cell_m),
        grid=grid,
        exits=exits,
        targets=list(targets or []),
    )


def dumps(msg: BaseModel) -> str:
    """Serialise a server message once (the same text goes to every client)."""
    return msg.model_dump_json(exclude_none=False)
