"""The assistant without a floor plan (`firenav assist evaluate --plan none`): it guides from the map it has built
so far from the person's helmet cameras.

Each update takes one `depth` frame and its `detections` (the thermal segmenter's labels, knowledge tier
`observed`) into a `firenav.perceive.mapping.SemanticMap`, placed at the assistant's own pose estimate (the
position it is sent and the heading), and plans on the map as D* Lite plans on unknown terrain (Koenig &
Likhachev, "D* Lite", AAAI 2002, its "freespace assumption"): a cell nothing has seen yet is free floor;
a cell the map shows as wall, window or furniture blocks routes as fire does (`Assistant.map_blocked`, replanned
at every update, so a route into a wall found on the way is dropped as soon as the wall is seen).

What it knows without a plan (assumptions, each stated):
- the grid: the building's footprint and storeys (`shape`, `cell_m`: an outside size-up gives them);
- the target cell, as the given-plan assistant has it (the radio report of where the person is);
- its way in: the entry cell (the episode's start) stands for an exit until the cameras see one (`exit` class);
- stairs: a cell the map shows as `stairs` is one end of a flight; its other end is taken on the storey towards
  the target's (optimistic: the semantic class does not say up or down). The state graph is rebuilt
  (`Assistant.set_plan`) only when the set of stairs or exits changes, not at every wall;
- while the map shows no way to the target at all (the target is on another storey and no flight is seen yet),
  the assistant leaves the person to their own search (`Assistant.release_reason`: "carry on your own way") and
  still calls fire, air and hazards.

It never reads the true plan or fire: the only inputs are the frames, the observation it is sent and the four
facts above (`tests/test_assist_mapped.py` changes the plan's walls outside what was seen and checks the cues
are identical).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from firenav.assist.assistant import HEADINGS, Assistant, AssistConfig
from firenav.assist.policy import EpisodePrior
from firenav.assist.schema import CueKind, Guidance, HelmetFrames, Observation
from firenav.perceive.mapping import UNSEEN, CameraModel, SemanticMap
from firenav.sensors.semantic_classes import SEMANTIC_CLASSES
from firenav.world.building import Building
from firenav.world.cells import CellKind

#: map classes that block walking (walls and window sills: occupancy; furniture: not walked through)
_SOLID = np.zeros(256, np.bool_)
_SOLID[[SEMANTIC_CLASSES["wall"], SEMANTIC_CLASSES["window"], SEMANTIC_CLASSES["furniture"]]] = True
_STAIRS = SEMANTIC_CLASSES["stairs"]
#: updates without moving after a move cue before the cell moved into counts as felt solid (assumption: the
#: person's reaction, about 1 s, plus two tries)
FELT_AFTER = 4
_EXIT = SEMANTIC_CLASSES["exit"]
#: what the assistant's line-of-sight kind holds per map class (unseen: floor)
_KIND = np.full(256, CellKind.FLOOR, np.uint8)
_KIND[[SEMANTIC_CLASSES["wall"], SEMANTIC_CLASSES["window"]]] = CellKind.WALL
_KIND[SEMANTIC_CLASSES["furniture"]] = CellKind.FURNITURE
_KIND[SEMANTIC_CLASSES["door"]] = CellKind.DOOR


class MapAssistant:
    """An `Assistant` planning on the helmet cameras' map instead of a floor plan (see the module docstring).

    Args:
        shape: the grid (floors, rows, cols); cell_m: its cell size.
        entry: the cell the person came in by (floor, row, col): the way out until an exit is seen.
        target: the cell to reach.
        camera: the depth camera's pinhole (`CameraModel`, as the env's depth sensor has it).
        policy, knowledge, config, prior: as `Assistant`.
    """

    def __init__(
        self,
        shape: tuple[int, int, int],
        cell_m: float,
        entry: tuple[int, int, int],
        target: tuple[int, int, int],
        camera: CameraModel,
        policy: str = "dstar-lite",
        knowledge: str = "observed",
        config: AssistConfig | None = None,
        prior: EpisodePrior | None = None,
    ) -> None:
        self.shape = tuple(int(x) for x in shape)
        if len(self.shape) != 3:
            raise ValueError(f"MapAssistant: shape must be (floors, rows, cols), got {shape!r}")
        self.cell_m = float(cell_m)
        self.entry = tuple(int(x) for x in entry)
        self.target = tuple(int(x) for x in target)
        for name, cell in (("entry", self.entry), ("target", self.target)):
            if len(cell) != 3 or not all(0 <= v < n for v, n in zip(cell, self.shape, strict=True)):
                raise ValueError(f"MapAssistant: {name} {cell!r} is outside the grid {self.shape}")
        self.map = SemanticMap(self.shape, self.cell_m, camera)
        self.frames = 0
        self._structure = b""
        self._walked: set[tuple[int, int, int]] = set()  # (lower floor, row, col) of flights the person took
        self._last_cell: tuple[int, int, int] | None = None
        self._felt: set[tuple[int, int, int]] = set()  # cells the person was told to enter and could not
        self._stair_cue: tuple[int, int, int] | None = None  # the cell a stairs cue was given on
        self._stair_still = 0
        self._stair_fails: dict[tuple[int, int, int], int] = {}
        self._no_flight: set[tuple[int, int, int]] = set()  # 'stairs' cells the person found no flight on
        self._move_to: tuple[int, int, int] | None = None
        self._last_moved: tuple[int, int, int] | None = None
        self._still = 0
        self.classes = np.full(self.shape, UNSEEN, np.uint8)
        building = self._plan(self._structure_kind())
        self.assistant = Assistant(
            building, policy=policy, knowledge=knowledge, target=self.target, config=config, prior=prior
        )
        self.rebuilds = 0
        self._sync()

    # --- the believed plan --------------------------------------------------------------------------------
    def _structure_kind(self) -> np.ndarray:
        """uint8 [F, H, W]: free floor everywhere, plus the stairs and exits the map shows (the state graph's
        input; walls are not in it: they block through `map_blocked`, so a new wall needs no new graph)."""
        cls = self.classes
        kind = np.full(self.shape, CellKind.FLOOR, np.uint8)
        seen_exit = cls == _EXIT
        kind[seen_exit] = CellKind.EXIT
        if not seen_exit.any():
            kind[self.entry] = CellKind.EXIT
        nf, tf = self.shape[0], self.target[0]
        for f, r, c in self._walked:  # flights walked: their direction is known
            kind[f, r, c], kind[f + 1, r, c] = CellKind.STAIRS_UP, CellKind.STAIRS_DOWN
        for f, r, c in np.argwhere(cls == _STAIRS):  # a flight's few cells, not a loop over the grid
            if kind[f, r, c] in (CellKind.STAIRS_UP, CellKind.STAIRS_DOWN) or (f, r, c) in self._no_flight:
                continue
            # optimistic: the other end is on the storey towards the target's
            up = f + 1 < nf and (tf >= f or f == 0)
            o = f + 1 if up else f - 1
            if (o, r, c) in self._no_flight:
                continue
            if 0 <= o < nf and kind[o, r, c] == CellKind.FLOOR and not _SOLID[cls[o, r, c]]:
                lo = min(f, o)
                kind[lo, r, c], kind[lo + 1, r, c] = CellKind.STAIRS_UP, CellKind.STAIRS_DOWN
        if kind[self.target] == CellKind.EXIT:
            kind[self.target] = CellKind.FLOOR
        return kind

    def _plan(self, kind: np.ndarray) -> Building:
        self._structure = kind.tobytes()
        return Building(
            kind=kind,
            targets=np.asarray([self.target], np.int32),
            starts=np.asarray([self.entry], np.int32),
            cell_m=self.cell_m,
            name="helmet-camera map",
        )

    def _sync(self, here: tuple[int, int, int] | None = None, heading: int | None = None) -> None:
        """The assistant's view of the map: blocked cells, line-of-sight kind, the graph when its structure
        changed, and whether the map shows any way to the target."""
        a = self.assistant
        kind = self._structure_kind()
        if kind.tobytes() != self._structure:
            a.set_plan(self._plan(kind))
            self.rebuilds += 1
        solid = _SOLID[self.classes]
        for x in self._felt:
            solid[x] = True
        solid[self.target] = False
        if here is not None:
            solid[here] = False  # the person stands there: it is open whatever the map says
        a.map_blocked = solid.reshape(-1)
        los = np.where(solid, _KIND[self.classes], np.asarray(a.building.kind))
        a.kind = np.ascontiguousarray(los, np.uint8)  # line of sight for the fire reports' view cone
        a.release_reason = None
        if here is not None and heading is not None:
            goal = a.graph.cell(*self.target)
            state = a.graph.state(*here, heading)
            if a.search.astar(state, goal, a.map_blocked, a._heuristic(goal)) is None:
                a.release_reason = "No way to the target on my map yet"

    # --- the stream ---------------------------------------------------------------------------------------
    def update(
        self,
        observation: Observation | dict[str, Any],
        depth: np.ndarray | None = None,
        detections: np.ndarray | None = None,
        frame_heading: int | None = None,
    ) -> Guidance:
        """Take one helmet frame (depth float32 [H, W] and detections uint8 [H, W], both or neither) into the map
        at the observation's position and the frame's heading (`frame_heading`, 0 N .. 3 W: the helmet
        compass's reading when the frame was taken; None: the observation's heading), then answer the
        observation as `Assistant.update`."""
        obs = observation if isinstance(observation, Observation) else Observation.model_validate(observation)
        if (depth is None) != (detections is None):
            raise ValueError("MapAssistant.update: give depth and detections together (or neither)")
        if depth is None and obs.frames is not None:  # the stream's frames (`firenav assist --plan none`)
            depth, detections, frame_heading = self.decode_frames(obs.frames)
        here = self._here(obs)
        if depth is not None and here is not None:
            heading = self._heading(obs) if frame_heading is None else int(frame_heading) % 4
            if heading is not None:
                f, r_m, c_m = here
                pose = np.array([[f, r_m, c_m, heading]], np.float64)
                self.map.integrate(np.asarray(depth, np.float32)[None], np.asarray(detections)[None], pose)
                self.classes = self.map.classes()
                self.frames += 1
        cell = None
        if here is not None:
            f, r_m, c_m = here
            cell = (f, int(r_m // self.cell_m), int(c_m // self.cell_m))
            if not all(0 <= v < n for v, n in zip(cell, self.shape, strict=True)):
                cell = None
        last = self._last_cell
        if cell is not None and last is not None and cell[1:] == last[1:] and abs(cell[0] - last[0]) == 1:
            self._walked.add((min(cell[0], last[0]), cell[1], cell[2]))  # took a flight: both ends are known
        if cell is not None:
            self._last_cell = cell
        self._feel(cell)
        self._feel_stairs(cell)
        self._sync(cell, self._heading(obs))
        g = self.assistant.update(obs)
        if g.cue in (CueKind.FORWARD, CueKind.BACK_OUT) and cell is not None:
            nxt = next((tuple(x) for x in g.route if tuple(x) != cell), None)
            if nxt != self._move_to:
                self._move_to, self._still = nxt, 0
        else:
            self._move_to = None
        if g.cue in (CueKind.STAIRS_UP, CueKind.STAIRS_DOWN) and cell is not None and self._stair_cue != cell:
            self._stair_cue, self._stair_still = cell, 0
        return g

    def _feel_stairs(self, cell: tuple[int, int, int] | None) -> None:
        """Stairs by touch: told to take a flight on a cell the map shows as `stairs`, the person either changed
        storey (it is a flight) or, on the same storey, walked off that cell or stood on it for `FELT_AFTER`
        updates: no flight there (the segmenter's stairs are its weakest class, IoU 0.17; a stray stairs cell
        beside the real flight otherwise kept the person backing on and off it, traced on the apartments plan).
        Twice so, the cell is no longer taken as a flight."""
        x = self._stair_cue
        if x is None or cell is None:
            return
        if cell[0] != x[0]:
            self._stair_cue = None  # took it
            return
        if cell == x:
            self._stair_still += 1
            if self._stair_still < FELT_AFTER:
                return
        self._stair_cue = None
        self._stair_fails[x] = self._stair_fails.get(x, 0) + 1
        if self._stair_fails[x] >= 2:
            self._no_flight.add(x)

    def decode_frames(self, frames: HelmetFrames) -> tuple[np.ndarray, np.ndarray, int | None]:
        """`decode_frames` for this assistant's camera."""
        return decode_frames(frames, self.map.camera)

    def _feel(self, cell: tuple[int, int, int] | None) -> None:
        """Wall contact: told to move into a cell and still not there after `FELT_AFTER` updates without moving,
        the person has met something solid (a wall the cameras never saw: behind them, say): the map takes the
        cell as solid from now on (the person's touch is a sensor; the freespace assumption's correction)."""
        if cell is None or self._move_to is None:
            return
        if cell != self._last_moved:
            self._last_moved, self._still = cell, 0
            return
        self._still += 1
        if self._still >= FELT_AFTER and self._move_to not in self._felt:
            self._felt.add(self._move_to)
            self._still = 0

    def _here(self, obs: Observation) -> tuple[int, float, float] | None:
        """(floor, row_m, col_m) of the position sent, or None without one."""
        p = obs.position
        if p.row is not None and p.col is not None:
            return int(p.floor), (int(p.row) + 0.5) * self.cell_m, (int(p.col) + 0.5) * self.cell_m
        if p.x_m is not None and p.y_m is not None:
            return int(p.floor), float(p.y_m), float(p.x_m)
        return None

    def _heading(self, obs: Observation) -> int | None:
        h = obs.heading
        if h is None:
            return self.assistant.heading
        if isinstance(h, str):
            return HEADINGS.index(h)
        return int(round(float(h) / 90.0)) % 4

    @property
    def mode(self) -> Any:
        return self.assistant.mode

    @property
    def knowledge(self) -> str:
        return self.assistant.knowledge


def decode_frames(frames: HelmetFrames, cam: CameraModel) -> tuple[np.ndarray, np.ndarray, int | None]:
    """(depth float32 m, detections uint8, frame heading 0..3 or None) of a stream's `HelmetFrames`: no-return
    depth pixels at the camera's `max_depth` (as the simulator's depth camera has them), a thermal frame labelled
    by the shipped segmenter (as the `detections` sensor labels it). ValueError when the frames are not the camera
    model's size."""
    if tuple(frames.depth.shape) != (cam.height, cam.width):
        raise ValueError(
            f"frames.depth: the frames are {list(frames.depth.shape)} (height, width), the camera model is "
            f"{[cam.height, cam.width]}"
        )
    depth = frames.depth_m(cam.max_depth)
    if frames.detections is not None:
        labels = frames.detections.array().copy()
    else:
        from firenav.perceive.detections import shared_segmenter

        labels = shared_segmenter().predict(frames.thermal.array()[None].copy())[0]
    h = frames.heading
    heading = None if h is None else (HEADINGS.index(h) if isinstance(h, str) else int(round(float(h) / 90.0)) % 4)
    return depth, labels, heading
