"""The navigation assistant's wire format: what a firefighter's system feeds it and what it says back.

These pydantic models are the one definition of the messages exchanged with `firenav.assist.Assistant` and
the `firenav assist` command (one JSON object per line each way); the incident commander's dashboard reads
the same models. Import them as ``from firenav.assist.schema import Observation, Guidance``.

Coordinates
    A cell is ``[floor, row, col]`` of the building plan (row 0 is the plan's top line). A position may
    instead be given in metres from the plan's north-west corner of its floor: ``x_m`` grows with the column
    (east), ``y_m`` with the row (south); cell = floor(metres / cell_m). Headings are compass degrees
    clockwise from north (up the plan: 0 N, 90 E, 180 S, 270 W) or one of ``"N" "E" "S" "W"``; the assistant
    rounds them to the four grid headings.

Position uncertainty
    Localisation inside a building is never exact (under 3 m at 95 % without beacons is the NIST PSCR
    target; ../shared/reference/firefighter-guidance.md, "Location and accountability"), so a position carries
    an uncertainty radius and the guidance reports how the fix was used (ok, snapped to the nearest
    walkable cell within that radius, off the map, inside a wall) and a confidence level.

Helmet frames (optional, issue 29)
    An observation may carry the helmet's camera frames (`frames`: a `depth` frame plus the `thermal` frame or
    the segmenter's `detections` of it); `firenav assist --plan none` builds its map from them. Each frame is
    raw pixels, not an image file: ``{"dtype": "uint16", "shape": [64, 64], "data": BASE64, "compression":
    "zlib"}``, the array's bytes little-endian in row-major order (row 0 at the top of the image), base64
    (RFC 4648, with padding), optionally zlib-compressed first. Depth is z-depth (along the view axis):
    uint16 in units of `scale_m` (default 0.001: millimetres, as depth cameras send it; 0 = no return) or
    float32 metres (non-finite = no return). Thermal is the camera's uint8 video grey levels (after its gain
    control: what the segmenter reads, not deg C); detections are uint8 `firenav.SEMANTIC_CLASSES` ids.

Validation errors are reported as `ErrorReport` objects naming the field (`error_report`), so a stream can
carry on after a bad line.

Why one file of about 500 lines: the whole wire format in one place: the assistant, the `firenav assist` command and
the dashboard read these models, and a message's fields, limits and error wording are reviewed together.
"""

from __future__ import annotations

import json
from enum import Enum
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

SCHEMA_VERSION = 1

#: a cell of the plan: (floor, row, col)
Cell = tuple[int, int, int]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=False)


# --- what comes in ----------------------------------------------------------------------------------------


class Position(_Model):
    """Where the firefighter is: a cell (floor, row, col) or metres (floor, x_m, y_m), with an uncertainty."""

    floor: int = Field(ge=0, description="Floor index (0 = ground floor of the plan).")
    row: Optional[int] = Field(None, description="Row of the cell (give row and col, or x_m and y_m).")
    col: Optional[int] = Field(None, description="Column of the cell.")
    x_m: Optional[float] = Field(None, description="Metres east of the floor's north-west corner.")
    y_m: Optional[float] = Field(None, description="Metres south of the floor's north-west corner.")
    uncertainty_m: float = Field(0.0, ge=0.0, description="Radius (m) within which the true position lies.")

    @model_validator(mode="after")
    def _one_form(self) -> Position:
        cell = self.row is not None or self.col is not None
        metres = self.x_m is not None or self.y_m is not None
        if cell and metres:
            raise ValueError("give either row and col, or x_m and y_m, not both")
        if cell and (self.row is None or self.col is None):
            raise ValueError("a cell position needs both row and col")
        if metres and (self.x_m is None or self.y_m is None):
            raise ValueError("a metric position needs both x_m and y_m")
        if not cell and not metres:
            raise ValueError("give row and col, or x_m and y_m")
        return self


#: a gas temperature measured or estimated at one cell: [floor, row, col, deg C] (a compact row: a command feed
#: may carry thousands per update)
CellTemperature = tuple[int, int, int, Annotated[float, Field(ge=-50.0, le=2000.0)]]


class ViewCone(_Model):
    """The camera's footprint: every cell in this cone (line of sight on the plan) not listed as burning was
    seen not burning. Mirrors `firenav.planners.visibility` (the 'observed' knowledge tier)."""

    fov_deg: float = Field(90.0, gt=0.0, le=360.0, description="Horizontal field of view, degrees.")
    range_m: float = Field(20.0, ge=0.0, le=200.0, description="How far the camera resolves fire, metres.")
    sense_radius_m: float = Field(1.0, ge=0.0, le=10.0, description="Radiant heat felt all around, metres.")


class FireReport(_Model):
    """Fire seen or reported this update."""

    burning: list[Cell] = Field(default_factory=list, description="Cells seen burning.")
    clear: list[Cell] = Field(default_factory=list, description="Cells seen not burning.")
    view: Optional[ViewCone] = Field(None, description="Cells inside this view cone and not in `burning` are clear.")
    complete: bool = Field(
        False,
        description="An incident-command feed of the whole fire: every cell not in "
        "`burning` is not burning (knowledge 'full').",
    )
    temperatures: list[CellTemperature] = Field(
        default_factory=list, description="Measured gas temperatures, [floor, row, col, celsius] each."
    )
    min_reported_c: float = Field(
        50.0,
        description="Cells seen (or, when complete, all cells) without a listed "
        "temperature are below this (taken as ambient).",
    )
    thermal_frame: Optional[str] = Field(
        None,
        description="Path of a .npy thermal frame (deg C per pixel) from "
        "the firefighter's camera; its centre gives the hot-gas-ahead warning.",
    )


#: largest frame side accepted (pixels): bounds what one line can make the assistant allocate
MAX_FRAME_SIDE = 1024
_DTYPES = {"uint8": "<u1", "uint16": "<u2", "float32": "<f4"}


class FrameData(_Model):
    """One camera frame as raw pixels: the array's bytes (little-endian, row-major), optionally zlib-compressed,
    in base64."""

    dtype: Literal["uint8", "uint16", "float32"] = Field(description="Pixel type.")
    shape: tuple[Annotated[int, Field(ge=1, le=MAX_FRAME_SIDE)], Annotated[int, Field(ge=1, le=MAX_FRAME_SIDE)]] = (
        Field(description="[height, width] in pixels.")
    )
    data: str = Field(
        description="Base64 (RFC 4648, padded) of the pixels' bytes, little-endian, row-major (row 0 at the top).",
        max_length=8 * MAX_FRAME_SIDE * MAX_FRAME_SIDE,
    )
    compression: Literal["none", "zlib"] = Field("none", description="zlib: the bytes were zlib-compressed first.")
    scale_m: Optional[float] = Field(
        None, gt=0.0, le=1.0, description="Depth in uint16 only: metres per unit (default 0.001, millimetres)."
    )
    _raw: bytes = PrivateAttr(b"")  # the decoded pixels' bytes (bytes, not an array: models compare with ==)

    @model_validator(mode="after")
    def _decode(self) -> FrameData:
        import base64
        import binascii
        import zlib

        h, w = self.shape
        need = h * w * np.dtype(_DTYPES[self.dtype]).itemsize
        try:
            raw = base64.b64decode(self.data, validate=True)
        except (binascii.Error, ValueError):
            raise ValueError("data is not valid base64") from None
        if self.compression == "zlib":
            d = zlib.decompressobj()
            try:
                out = d.decompress(raw, need + 1)  # bounded: a small line never inflates past the frame's size
            except zlib.error as exc:
                raise ValueError(f"data is not valid zlib ({exc})") from None
            if len(out) > need or d.unconsumed_tail or not d.eof:
                raise ValueError(f"data inflates to more than the {need} bytes of shape {[h, w]} {self.dtype}"
                                 if len(out) > need else "data: truncated zlib stream")  # fmt: skip
            raw = out
        if len(raw) != need:
            raise ValueError(f"data holds {len(raw)} bytes; shape {[h, w]} of {self.dtype} needs {need}")
        if self.scale_m is not None and self.dtype != "uint16":
            raise ValueError("scale_m applies to uint16 depth only")
        self._raw = raw
        return self

    def array(self) -> np.ndarray:
        """The pixels, [height, width], in native byte order (read-only)."""
        a = np.frombuffer(self._raw, _DTYPES[self.dtype]).reshape(self.shape)
        return a.astype(a.dtype.newbyteorder("="), copy=False)

    @classmethod
    def encode(cls, array: np.ndarray, compression: str = "zlib", scale_m: Optional[float] = None) -> FrameData:
        """A frame of `array` ([H, W] uint8, uint16 or float32), as a client would send it."""
        import base64
        import zlib

        a = np.asarray(array)
        name = a.dtype.name
        if name not in _DTYPES or a.ndim != 2:
            raise ValueError(f"FrameData.encode: need a 2-D uint8, uint16 or float32 array, got {a.dtype} {a.shape}")
        raw = np.ascontiguousarray(a, _DTYPES[name]).tobytes()
        if compression == "zlib":
            raw = zlib.compress(raw, 6)
        return cls(
            dtype=name,
            shape=a.shape,
            data=base64.b64encode(raw).decode("ascii"),
            compression=compression,
            scale_m=scale_m,
        )


class HelmetFrames(_Model):
    """The helmet cameras' frames of this update (what `firenav assist --plan none` maps from): the depth frame and
    either the thermal frame (the assistant runs the shipped segmenter on it) or the segmenter's labels of it."""

    depth: FrameData = Field(
        description="Z-depth: uint16 in units of scale_m (default mm; 0 = no return) or float32 metres "
        "(non-finite = no return)."
    )
    thermal: Optional[FrameData] = Field(
        None,
        description="The thermal camera's uint8 grey levels (its video after gain control, the 'auto' camera the "
        "segmenter was trained on), same shape as depth. Give thermal or detections.",
    )
    detections: Optional[FrameData] = Field(
        None,
        description="uint8 class ids (firenav.SEMANTIC_CLASSES) of each pixel, from a segmenter run on the helmet; "
        "same shape as depth. Give thermal or detections.",
    )
    heading: Optional[Union[Literal["N", "E", "S", "W"], float]] = Field(
        None,
        description="Compass heading of the camera when the frames were taken (degrees or N/E/S/W); None: the "
        "observation's heading.",
    )

    @field_validator("depth")
    @classmethod
    def _depth(cls, v: FrameData) -> FrameData:
        if v.dtype == "uint8":
            raise ValueError("depth must be uint16 (units of scale_m) or float32 (metres), got uint8")
        if v.dtype == "float32" and (v.array() < 0).any():
            raise ValueError("depth has negative values (metres along the view axis are >= 0)")
        return v

    @field_validator("thermal", "detections")
    @classmethod
    def _uint8(cls, v: Optional[FrameData]) -> Optional[FrameData]:
        if v is not None and v.dtype != "uint8":
            raise ValueError(f"must be uint8, got {v.dtype}")
        return v

    @field_validator("detections")
    @classmethod
    def _classes(cls, v: Optional[FrameData]) -> Optional[FrameData]:
        from firenav.sensors.semantic_classes import NUM_SEMANTIC_CLASSES

        if v is not None and int(v.array().max()) >= NUM_SEMANTIC_CLASSES:
            raise ValueError(f"class id {int(v.array().max())} is not one of 0..{NUM_SEMANTIC_CLASSES - 1}")
        return v

    @field_validator("heading")
    @classmethod
    def _finite_heading(cls, v: Any) -> Any:
        if isinstance(v, float) and v != v:
            raise ValueError("heading must be a number of degrees or N/E/S/W, got NaN")
        return v

    @model_validator(mode="after")
    def _pair(self) -> HelmetFrames:
        if (self.thermal is None) == (self.detections is None):
            raise ValueError("give frames.thermal (the segmenter's input) or frames.detections, one of the two")
        labels = self.thermal if self.thermal is not None else self.detections
        if tuple(labels.shape) != tuple(self.depth.shape):
            which = "thermal" if self.thermal is not None else "detections"
            raise ValueError(f"{which} is {list(labels.shape)} but depth is {list(self.depth.shape)}")
        return self

    def depth_m(self, max_depth: float) -> np.ndarray:
        """float32 [H, W] z-depth in metres, no-return pixels (and anything past `max_depth`) at `max_depth`, as the
        simulator's depth camera has them."""
        d = self.depth
        a = d.array()
        if d.dtype == "uint16":
            m = a.astype(np.float64) * (0.001 if d.scale_m is None else d.scale_m)
            m[a == 0] = max_depth
        else:
            m = a.astype(np.float64)
            m[~np.isfinite(m)] = max_depth
        return np.minimum(m, max_depth).astype(np.float32)


class Request(str, Enum):  # noqa: UP042  (StrEnum would change str()/f-string output from 'Cls.NAME' to the value)
    """What the firefighter asks for (a button press or a voice command)."""

    REPEAT = "repeat"
    """Say the current cue again."""
    EXIT = "exit"
    """Switch to the lifeline: the way out to the nearest safe exit (retracing the way in when safe)."""
    TARGET = "target"
    """Resume guidance to the target."""
    STATUS = "status"
    """Say the time to the exit and the air margin."""


class Observation(_Model):
    """One update from the firefighter's system (one JSON line on `firenav assist`'s standard input)."""

    time_s: float = Field(ge=0.0, description="Seconds since the firefighter entered (non-decreasing).")
    position: Position
    heading: Optional[Union[Literal["N", "E", "S", "W"], float]] = Field(
        None, description="Compass degrees (0 N, 90 E) or N/E/S/W; None: keep the last known heading."
    )
    air_remaining: Optional[float] = Field(
        None, ge=0.0, le=1.0, description="Breathing-apparatus air left, as a fraction of the full cylinder (gauge)."
    )
    fire: Optional[FireReport] = None
    request: Optional[Request] = None
    frames: Optional[HelmetFrames] = Field(
        None,
        description="The helmet cameras' frames (depth + thermal or detections): `firenav assist --plan none` needs "
        "them on every line; a plan-given stream ignores them.",
    )

    @field_validator("heading")
    @classmethod
    def _finite_heading(cls, v: Any) -> Any:
        if isinstance(v, float) and v != v:
            raise ValueError("heading must be a number of degrees or N/E/S/W, got NaN")
        return v


# --- what goes out ----------------------------------------------------------------------------------------


class CueKind(str, Enum):  # noqa: UP042  (StrEnum would change str()/f-string output from 'Cls.NAME' to the value)
    """The headline of a guidance message: one short instruction."""

    FORWARD = "forward"
    BACK_OUT = "back out"
    """Step backwards N metres (the way just come), keeping the heading."""
    TURN_LEFT = "turn left"
    TURN_RIGHT = "turn right"
    TURN_AROUND = "turn around"
    STAIRS_UP = "stairs up"
    STAIRS_DOWN = "stairs down"
    CLIMB_OVER = "climb over"
    STOP = "stop"
    ARRIVED = "arrived"
    TURN_BACK = "turn back"
    """Abandon the target and head out: air alarm, air short for the way out, or route to the target cut."""
    MAYDAY = "mayday"
    """No safe route to the target or to an exit remains."""
    OWN_WAY = "own way"
    """The assistant's position fix is too uncertain to direct: carry on by your own plan or search (hazards are
    still called); directions resume when the fix is good again."""


#: cue kinds that are directions the firefighter executes (the others are alerts carrying a `step`)
DIRECTIONS = frozenset(
    {
        CueKind.FORWARD,
        CueKind.BACK_OUT,
        CueKind.TURN_LEFT,
        CueKind.TURN_RIGHT,
        CueKind.TURN_AROUND,
        CueKind.STAIRS_UP,
        CueKind.STAIRS_DOWN,
        CueKind.CLIMB_OVER,
        CueKind.STOP,
        CueKind.ARRIVED,
    }
)


class Step(_Model):
    """One executable direction: what to do now."""

    kind: CueKind
    distance_m: Optional[float] = Field(None, description="Metres to walk (forward, back out), else None.")
    moves: int = Field(0, description="Grid moves the direction covers (metres / cell size; 0 for turns).")
    until: Optional[str] = Field(
        None,
        description="With the position uncertain: walk on until this landmark (door, stairs, exit, target); "
        "distance_m is then approximate.",
    )


class HazardKind(str, Enum):  # noqa: UP042  (StrEnum would change str()/f-string output from 'Cls.NAME' to the value)
    FIRE_AHEAD = "fire ahead"
    HOT_GAS = "hot gas"
    ROUTE_CUT = "route cut"
    HEAT_DOSE = "heat dose"
    AIR_LOW = "air low"
    AIR_ALARM = "air alarm"
    NO_EXIT = "no exit"
    POSITION = "position"


class Hazard(_Model):
    """A warning with its reason."""

    kind: HazardKind
    message: str
    new: bool = Field(True, description="First report of this hazard (spoken); False: still standing.")
    distance_m: Optional[float] = None
    temperature_c: Optional[float] = None
    cell: Optional[Cell] = None


class PositionStatus(str, Enum):  # noqa: UP042  (StrEnum would change str()/f-string output from 'Cls.NAME' to the value)
    OK = "ok"
    SNAPPED = "snapped"
    """Reported inside a wall or furniture: moved to the nearest walkable cell within the uncertainty radius."""
    OFF_MAP = "off_map"
    IN_WALL = "in_wall"
    """Inside a wall with no walkable cell within the uncertainty radius: ignored, last fix kept."""


class PositionFix(_Model):
    """How the reported position was used."""

    status: PositionStatus
    cell: Optional[Cell] = Field(
        None, description="The cell guidance is computed from (the last good one if this report was unusable)."
    )
    heading: Optional[Literal["N", "E", "S", "W"]] = None
    uncertainty_m: float = 0.0


class Mode(str, Enum):  # noqa: UP042  (StrEnum would change str()/f-string output from 'Cls.NAME' to the value)
    TARGET = "target"
    EXIT = "exit"


class Guidance(_Model):
    """The assistant's answer to one observation (one JSON line on `firenav assist`'s standard output)."""

    version: int = SCHEMA_VERSION
    time_s: float
    cue: CueKind = Field(description="The headline: a direction, or an alert (turn back, mayday).")
    step: Step = Field(description="The direction to execute now (equals the cue for directions).")
    then: list[Step] = Field(
        default_factory=list,
        description="The look-ahead said with this cue, to do after "
        "`step`: 'Turn left, then 6 metres' or 'In 2 metres, turn left, then 6 metres'.",
    )
    new: bool = Field(
        description="Speak this now: the next action changed, the route changed, the person went off "
        "route, a new hazard, or a repeat was asked for. False: nothing new to say."
    )
    spoken: str = Field(description="What to say (empty when `new` is False and no hazard is new).")
    reason: str = Field(description="Why this cue, in words.")
    mode: Mode
    hazards: list[Hazard] = Field(default_factory=list)
    route: list[Cell] = Field(default_factory=list, description="Cells from here to the goal of the current mode.")
    exit_route: list[Cell] = Field(default_factory=list, description="The lifeline: cells from here to the exit.")
    exit_route_kind: Optional[Literal["retrace", "nearest_exit"]] = Field(
        None, description="retrace: back along the way in; nearest_exit: the shortest safe way to any exit."
    )
    distance_to_goal_m: Optional[float] = None
    time_to_exit_s: Optional[float] = Field(None, description="At the firefighter's pace along the exit route.")
    air_remaining: Optional[float] = Field(None, description="Fraction of the cylinder left (last reading).")
    air_margin_s: Optional[float] = Field(
        None,
        description="Seconds of air above the reserve left after walking out now; negative: turn back already overdue.",
    )
    alarm: bool = Field(False, description="NFPA 1981 low-air alarm: air at or below 33 % of the cylinder.")
    heat_dose: float = Field(0.0, description="Estimated ISO 13571 convective FED so far (1 incapacitates).")
    position: PositionFix
    confidence: Literal["good", "low", "lost"] = Field(
        description="How far to trust this guidance: lost when the position is unusable, low when uncertain > 3 m."
    )
    policy: str
    knowledge: str
    audio: Optional[str] = Field(None, description="WAV file of `spoken` (firenav assist --speak).")


class ErrorReport(_Model):
    """A line that could not be used; the stream carries on."""

    version: int = SCHEMA_VERSION
    error: Literal["invalid_json", "invalid_observation", "invalid_request", "internal"]
    line: Optional[int] = Field(None, description="1-based input line number.")
    field: Optional[str] = Field(None, description="Dotted path of the offending field, e.g. 'position.row'.")
    message: str


def error_report(exc: ValidationError, line: Optional[int] = None) -> ErrorReport:
    """An ErrorReport naming the first invalid field of a pydantic ValidationError (all errors in the message)."""
    errs = exc.errors(include_url=False)
    first = errs[0] if errs else {"loc": (), "msg": str(exc)}
    path = ".".join(str(p) for p in first.get("loc", ()))
    msgs = "; ".join(f"{'.'.join(str(p) for p in e.get('loc', ())) or '(root)'}: {e.get('msg', '')}" for e in errs)
    return ErrorReport(error="invalid_observation", line=line, field=path or None, message=msgs or str(exc))


def parse_observation_line(text: str, line: Optional[int] = None) -> Union[Observation, ErrorReport]:
    """One JSON line -> Observation, or an ErrorReport (bad JSON, or the invalid field named)."""
    from firenav.io import JSONDepthError, loads_bounded

    try:
        data = loads_bounded(text)
    except json.JSONDecodeError as exc:
        return ErrorReport(
            error="invalid_json", line=line, field=None, message=f"not valid JSON: {exc.msg} at column {exc.colno}"
        )
    except JSONDepthError as exc:  # a 6 KB nested line once raised RecursionError and ended the whole stream
        return ErrorReport(error="invalid_json", line=line, field=None, message=f"not accepted: JSON {exc}")
    if not isinstance(data, dict):
        return ErrorReport(
            error="invalid_observation",
            line=line,
            field=None,
            message=f"expected a JSON object, got {type(data).__name__}",
        )
    try:
        return Observation.model_validate(data)
    except ValidationError as exc:
        return error_report(exc, line)


def json_schemas() -> dict[str, Any]:
    """JSON Schema of the input (Observation) and output (Guidance, ErrorReport) messages."""
    return {
        "version": SCHEMA_VERSION,
        "observation": Observation.model_json_schema(),
        "guidance": Guidance.model_json_schema(),
        "error": ErrorReport.model_json_schema(),
    }
