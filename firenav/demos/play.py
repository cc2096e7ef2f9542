"""`firenav play`: a person walks the burning building in a pygame window and every episode is recorded.

The window shows the first-person view large (thermal by default, the camera the paper's participants saw;
RGB and depth on keys 2 and 3), a small map of the current floor (M), a status line (target bearing and
distance, heat dose, steps, outcome) and the key map. Every episode that ends (success, burnt, incapacitated,
timeout) or that the player leaves (Q: quit, R: restarted, N: skipped) is appended to the dataset at once, so a
crash loses at most the episode being played.

Live and headless play share one loop (`run`): it takes pygame events from a source and hands each to
`PlaySession.handle_event`. Live, the source is pygame's event queue; with `--keys FILE` a key log is posted
into that queue one key at a time (SDL's dummy video driver, no window), so a key log replays exactly what the
same key presses would do live.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from firenav.io import atomic_path

#: key-log names -> commands (the same keys as live play); the name is what `--keys` files contain
KEY_COMMANDS: dict[str, str] = {
    "up": "forward",
    "w": "forward",
    "down": "back",
    "s": "back",
    "left": "turn_left",
    "a": "turn_left",
    "right": "turn_right",
    "d": "turn_right",
    "space": "jump",
    "n": "new",
    "r": "restart",
    "q": "quit",
    "escape": "quit",
    "1": "view_thermal",
    "2": "view_rgb",
    "3": "view_depth",
    "m": "toggle_map",
    "g": "toggle_gain",
}
ACTION_OF = {"forward": 0, "back": 1, "turn_left": 2, "turn_right": 3, "jump": 4}
KEY_HELP = (
    "arrows / W A S D: forward, back, turn left, turn right   space: jump",
    "N: new episode   R: restart it   Q / close: save and quit   1 2 3: thermal, RGB, depth   M: map   G: gain",
)
#: play sessions use the harness's episode placements and fire seeds under protocol seed PLAY_PROTOCOL_SEED + seed
#: (the benchmark's default protocol seed is 0, recorded agents' 1: a session never replays a benchmark episode)
PLAY_PROTOCOL_SEED = 100
VIEW_SIDE = 480
SIDE_W = 300
STATUS_H = 76
_TOKEN = re.compile(r"^([a-z0-9]+)(?:\*(\d+))?$")


class KeyLogError(ValueError):
    """A bad key log, with file, line and column."""


def parse_keylog(path: str | os.PathLike[str]) -> list[str]:
    """Key names from a key log: whitespace-separated names (`up`, `w`, `space`, `n`, ...; `NAME*K` repeats K
    times), `#` starts a comment. KeyLogError names file, line and column of an unknown name."""
    out: list[str] = []
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise KeyLogError(f"{path}: cannot read key log ({exc})") from None
    for ln, line in enumerate(text.splitlines(), 1):
        body = line.split("#", 1)[0]
        for m in re.finditer(r"\S+", body):
            tok = m.group(0).lower()
            mm = _TOKEN.match(tok)
            if mm is None or mm.group(1) not in KEY_COMMANDS:
                raise KeyLogError(
                    f"{path}:{ln}:{m.start() + 1}: unknown key {m.group(0)!r}; known: "
                    f"{', '.join(sorted(KEY_COMMANDS))} (NAME*K repeats)"
                )
            out.extend([mm.group(1)] * int(mm.group(2) or 1))
    return out


def _pygame():
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    return pygame


def key_codes() -> dict[str, int]:
    """pygame key code of every key-log name."""
    pg = _pygame()
    return {name: pg.key.key_code(name) for name in KEY_COMMANDS}


@dataclass
class EpisodeLog:
    """What `PlaySession` reports about each saved episode."""

    index: int
    seed: int
    outcome: str
    steps: int
    dataset_index: int


class EpisodeSource:
    """The episodes of a play session: the harness's protocol (starts at the entrances, targets spread over all
    floors) with protocol seed PLAY_PROTOCOL_SEED + seed. Episode k plays coverage level k mod L of `coverages`,
    slot k div L; certified (default): the harness's certification of that slot (`firenav.bench.certify`: fire
    draws until the oracle solves one), so a player is never handed an impossible episode; a slot that stays
    empty is passed over."""

    def __init__(
        self, building: Any, coverages: Sequence[float], seed: int = 0, certified: bool = True, max_steps: int = 400
    ) -> None:
        from firenav.bench.harness import Protocol

        self.building = building
        self.coverages = tuple(float(c) for c in coverages)
        if not self.coverages:
            raise ValueError("give at least one coverage level")
        self.seed = int(seed)
        self.protocol = Protocol(
            scenario="play",
            coverages=self.coverages,
            episodes=1,
            seed=PLAY_PROTOCOL_SEED + int(seed),
            max_steps=int(max_steps),
            kind="certified" if certified else "raw",
        )
        self.protocol.validate()
        self._certifier: Any = None
        self._accepted: list[Any] = []
        self._next = 0

    def _slot(self, j: int) -> Any:
        from firenav.bench.harness import slot_spec

        L = len(self.coverages)
        ci, slot = j % L, j // L
        if self.protocol.kind == "raw":
            return slot_spec(self.building, self.protocol, ci, slot)
        if self._certifier is None:
            from firenav.bench.certify import SlotCertifier

            self._certifier = SlotCertifier(self.protocol, self.building)
        res = self._certifier.certify_slot(ci, slot)
        return None if res.episode is None else res.episode.spec

    def spec(self, k: int) -> Any:
        """The k-th episode of the session."""
        while len(self._accepted) <= k:
            if self._next > 10_000:
                raise ValueError("no solvable episode in 10,000 slots: is the coverage too high for this building?")
            sp = self._slot(self._next)
            self._next += 1
            if sp is not None:
                self._accepted.append(sp)
        return self._accepted[k]


@dataclass
class PlaySession:
    """The game state of `firenav play`: the env, the episode being played, the recorder and the dataset.

    `handle_command` is the whole game logic (live and headless alike); `frame` draws the window's picture."""

    env: Any
    writer: Any
    sensors: tuple[str, ...]
    episodes: EpisodeSource
    on_saved: Callable[[EpisodeLog], None] | None = None
    view: str = "thermal"
    thermal_gain: str = "auto"
    """'auto': each thermal frame stretched to its own range (real cameras' automatic gain control), so a cold
    corridor shows its walls; 'fixed': the camera sensor's fixed-range gain, as the agents see it."""
    show_map: bool = True
    episode: int = 0
    running: bool = True
    saved: list[EpisodeLog] = field(default_factory=list)
    _rec: Any = None
    _done: bool = False
    _gain: int | None = None
    _flat: bool = False
    _last_info: dict[str, Any] = field(default_factory=dict)
    _last_reward: float = 0.0
    _font: Any = None

    def __post_init__(self) -> None:
        self.start_episode(0)

    # --- episodes ---------------------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """The current episode has ended (only N, R and Q do anything now)."""
        return self._done

    def episode_seed(self, k: int) -> int:
        return int(self.episodes.spec(k).seed)

    def start_episode(self, k: int) -> None:
        from firenav.dataset import EpisodeRecorder

        self.episode = int(k)
        sp = self.episodes.spec(k)
        options = {
            "start": tuple(sp.start),
            "target": tuple(sp.target),
            "heading": int(sp.heading),
            "fire_seed": int(sp.seed),
            "coverage": float(sp.coverage),
        }
        obs, info = self.env.reset(seed=int(sp.seed), options=options)
        full = {k2: list(v) if isinstance(v, tuple) else v for k2, v in options.items()}
        self._rec = EpisodeRecorder(self.sensors, obs, info, seed=int(sp.seed), options=full)
        self._done = False
        self._gain = None
        self._last_info = info
        self._last_reward = 0.0

    def _save(self, outcome: str | None) -> None:
        rec = self._rec
        if rec is None or rec.steps == 0:
            return
        ep = rec.finish(outcome)
        idx = self.writer.append(ep)
        log = EpisodeLog(self.episode, int(rec.seed), ep.outcome, ep.steps, idx)
        self.saved.append(log)
        self._rec = None
        if self.on_saved is not None:
            self.on_saved(log)

    def handle_command(self, cmd: str) -> None:
        """One key press's effect (a KEY_COMMANDS value)."""
        if not self.running:
            return
        if cmd in ACTION_OF:
            if self._done:
                return  # the episode is over: N, R or Q
            obs, r, term, trunc, info = self.env.step(ACTION_OF[cmd])
            self._rec.add(ACTION_OF[cmd], obs, r, term, trunc, info)
            self._last_info, self._last_reward = info, float(r)
            if term or trunc:
                self._done = True
                self._save(None)
        elif cmd == "new":
            if not self._done:
                self._save("skipped")
            self.start_episode(self.episode + 1)
        elif cmd == "restart":
            if not self._done:
                self._save("restarted")
            self.start_episode(self.episode)
        elif cmd == "quit":
            if not self._done:
                self._save("quit")
            self.running = False
        elif cmd.startswith("view_"):
            self.view = cmd[5:]
        elif cmd == "toggle_map":
            self.show_map = not self.show_map
        elif cmd == "toggle_gain":
            self.thermal_gain = "fixed" if self.thermal_gain == "auto" else "auto"
        else:
            raise ValueError(f"unknown command {cmd!r}")

    def handle_event(self, event: Any, codes: dict[int, str]) -> None:
        """A pygame event: window close quits, a key press runs its command, anything else is ignored."""
        pg = _pygame()
        if event.type == pg.QUIT:
            self.handle_command("quit")
        elif event.type == pg.KEYDOWN and event.key in codes:
            self.handle_command(KEY_COMMANDS[codes[event.key]])

    # --- drawing ----------------------------------------------------------------------------------------
    def status_text(self) -> str:
        """Target bearing and distance, floor, heat dose, steps and outcome."""
        info = self._last_info
        f, r, c = info["position"]
        tf, tr, tc = info["target"]
        h = int(info["heading"])
        compass = math.degrees(math.atan2(tc - c, -(tr - r))) if (tr, tc) != (r, c) else 0.0
        rel = (compass - 90.0 * h + 180.0) % 360.0 - 180.0
        side = "ahead" if abs(rel) < 1 else (f"{abs(rel):.0f} deg {'right' if rel > 0 else 'left'}")
        cell = float(self.env.building.cell_m)
        straight = math.hypot(tr - r, tc - c) * cell
        floor = "" if tf == f else f", floor {'+' if tf > f else ''}{tf - f}"
        d = int(info["distance_to_target"])
        route = f"{d} steps by the plan" if d >= 0 else "no route"
        outcome = info["outcome"] or "running"
        if self._done:
            outcome = f"{outcome.upper()} (saved)  N: new  R: retry  Q: quit"
        return (
            f"episode {self.episode + 1}  target {side}, {straight:.0f} m ({route}){floor}   "
            f"heat dose {100 * float(info['heat_dose']):.0f}%   step {int(info['steps'])}/"
            f"{int(self.env.config.max_steps)}   {outcome}"
        )

    def _views(self) -> np.ndarray:
        from firenav.sensors.cameras import auto_gain, colourise_thermal, render_thermal_view, render_views

        core, cfg = self.env.core, self.env.config
        if self.view == "thermal":
            grey, sig, self._gain = render_thermal_view(core, 0, VIEW_SIDE, float(cfg.camera_fov_deg), self._gain)
            self._flat = False
            if self.thermal_gain == "auto":
                shown = auto_gain(grey, sig)
                if shown is grey:
                    # no thermal contrast at all (every surface at ambient: the start of an episode in a cold
                    # corridor), so no gain can show anything: the room's outline from the depth camera instead,
                    # dim, and said so in the label
                    self._flat = True
                    depth = render_views(core, 0, cfg, VIEW_SIDE)["depth"][..., 0].astype(np.float32)
                    shown = np.clip(30.0 + 0.55 * depth, 0, 255).astype(np.uint8)
                grey = shown
            return colourise_thermal(grey, sig)  # fire above 260 C keeps its colour either way
        return render_views(core, 0, cfg, VIEW_SIDE)[self.view]

    def _floor_map(self) -> np.ndarray:
        from firenav.env.render import core_topdown

        core = self.env.core
        F, H, W = core.shape
        scale = max(2, min(SIDE_W // W, 240 // H))
        top = core_topdown(core, 0, scale)
        f = int(core.pos[0, 0])
        return top[:, f * (W + 1) * scale : (f * (W + 1) + W) * scale]

    def frame(self) -> np.ndarray:
        """uint8 [H, W, 3]: the window's picture."""
        pg = _pygame()
        if not pg.font.get_init():
            pg.font.init()
        if self._font is None:
            self._font = (pg.font.Font(None, 22), pg.font.Font(None, 19))
        big, small = self._font
        W, H = VIEW_SIDE + SIDE_W + 12, VIEW_SIDE + STATUS_H + 8
        surf = pg.Surface((W, H))
        surf.fill((24, 24, 28))
        view = self._views()
        surf.blit(pg.surfarray.make_surface(np.ascontiguousarray(view.swapaxes(0, 1))), (4, 4))
        label = {
            "thermal": f"thermal camera ({self.thermal_gain} gain, G switches)"
            + (": no heat contrast yet, outline from depth" if self._flat else ""),
            "rgb": "RGB (visible light)",
            "depth": "depth",
        }[self.view]
        surf.blit(big.render(label, True, (120, 230, 120)), (10, 8))
        x0 = VIEW_SIDE + 8
        y = 4
        if self.show_map:
            m = self._floor_map()
            surf.blit(pg.surfarray.make_surface(np.ascontiguousarray(m.swapaxes(0, 1))), (x0, y))
            f = int(self.env.core.pos[0, 0])
            surf.blit(
                small.render(f"floor {f}: you cyan, target magenta ring", True, (220, 220, 220)),
                (x0, y + m.shape[0] + 4),
            )
            y += m.shape[0] + 26
        lines = [
            "keys:",
            "up / W  forward",
            "down / S  back",
            "left / A  turn left",
            "right / D  turn right",
            "space  jump (stairs, furniture)",
            "N  new episode",
            "R  restart episode",
            "Q  save and quit",
            "1 2 3  thermal / RGB / depth",
            "M  floor map on/off",
            "G  thermal gain auto / fixed",
            "",
            f"saved episodes: {len(self.saved)}",
        ]
        for ln in lines:
            surf.blit(small.render(ln, True, (200, 200, 200)), (x0, y))
            y += 18
        ys = VIEW_SIDE + 10
        colour = (255, 210, 80) if self._done else (240, 240, 240)
        surf.blit(big.render(self.status_text(), True, colour), (8, ys))
        for i, ln in enumerate(KEY_HELP):
            surf.blit(small.render(ln, True, (170, 170, 170)), (8, ys + 26 + 18 * i))
        return pg.surfarray.array3d(surf).swapaxes(0, 1).copy()


# --- the loop: live and headless -------------------------------------------------------------------------------
def run(session: PlaySession, events: Iterator[list[Any]], show: Callable[[np.ndarray], None] | None = None) -> None:
    """Hand every event batch from `events` to the session until it stops (quit) or the events run out; `show`
    gets a fresh frame after each batch. At the end an episode still in progress is saved as quit."""
    codes = {v: k for k, v in key_codes().items()}
    if show is not None:
        show(session.frame())
    for batch in events:
        for ev in batch:
            session.handle_event(ev, codes)
        if not session.running:
            break
        if show is not None and batch:
            show(session.frame())
    if session.running:
        session.handle_command("quit")


def live_events() -> Iterator[list[Any]]:
    """pygame's event queue (blocking until something happens)."""
    pg = _pygame()
    while True:
        yield [pg.event.wait()] + pg.event.get()


def keylog_events(keys: Sequence[str]) -> Iterator[list[Any]]:
    """A key log posted into pygame's event queue one key at a time, then read back from it like live input."""
    pg = _pygame()
    codes = key_codes()
    for name in keys:
        pg.event.post(pg.event.Event(pg.KEYDOWN, key=codes[name], mod=0, unicode="", scancode=0))
        yield [e for e in pg.event.get() if e.type in (pg.KEYDOWN, pg.QUIT)]


def open_display(headless: bool) -> Any:
    """Initialise pygame's display (SDL's dummy driver when headless) and return the module."""
    if headless:
        os.environ["SDL_VIDEODRIVER"] = "dummy"
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    pg = _pygame()
    pg.display.init()
    pg.font.init()
    if headless:
        pg.display.set_mode((1, 1))
    return pg


def window_show(title: str = "firenav play") -> Callable[[np.ndarray], None]:
    """A `show` callback drawing frames into a pygame window."""
    pg = _pygame()
    pg.display.set_caption(title)
    state: dict[str, Any] = {}

    def show(frame: np.ndarray) -> None:
        h, w = frame.shape[:2]
        if state.get("size") != (w, h):
            state["screen"] = pg.display.set_mode((w, h))
            state["size"] = (w, h)
        state["screen"].blit(pg.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1))), (0, 0))
        pg.display.flip()

    return show


def save_png(frame: np.ndarray, path: str | os.PathLike[str]) -> None:
    """Write a frame to PNG atomically."""
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        iio.imwrite(tmp, frame)
