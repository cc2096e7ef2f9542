"""Top-down pictures of the simulator state for people (vectorised numpy, no per-cell loops)."""

from __future__ import annotations

import numpy as np

from firenav.fire.kernels import BURNING, BURNT_OUT
from firenav.world.cells import CellKind
from firenav.world.draw import PALETTE as PLAN_PALETTE

#: one colour scheme for every picture: the plan's (firenav.world.draw.PALETTE, as in paper_plan.png), then the
#: fire layers; the agent and target are drawn as haloed markers in colours no layer uses (cyan, magenta)
PALETTE = PLAN_PALETTE[: len(CellKind)].astype(np.float32)
FIRE_RGB = np.array((255, 90, 0), np.float32)
BURNT_RGB = np.array((45, 35, 35), np.float32)
SMOKE_RGB = np.array((95, 95, 100), np.float32)
HEAT_RGB = np.array((230, 60, 40), np.float32)
TRAIL_RGB = np.array((60, 120, 255), np.float32)
TARGET_RGB = np.array((255, 0, 220), np.float32)
AGENT_RGB = np.array((0, 230, 255), np.float32)


def _disc(img: np.ndarray, cy: float, cx: float, radius: float, rgb: np.ndarray, ring: bool = False) -> None:
    """Paint a haloed disc (or ring) centred at pixel (cy, cx) into img, vectorised over its bounding box: a black
    halo, then white, then the colour, so the marker contrasts with fire, smoke, floor and walls alike."""
    r_out = radius + 2.5
    y0, y1 = max(int(cy - r_out), 0), min(int(cy + r_out) + 2, img.shape[0])
    x0, x1 = max(int(cx - r_out), 0), min(int(cx + r_out) + 2, img.shape[1])
    if y0 >= y1 or x0 >= x1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d = np.hypot(yy + 0.5 - cy, xx + 0.5 - cx)
    box = img[y0:y1, x0:x1]
    if ring:
        width = max(radius * 0.35, 2.0)
        box[(d <= radius + 2.5) & (d >= radius - width - 2.5)] = 0
        box[(d <= radius + 1.2) & (d >= radius - width - 1.2)] = 255
        box[(d <= radius) & (d >= radius - width)] = rgb
    else:
        box[d <= radius + 2.5] = 0
        box[d <= radius + 1.2] = 255
        box[d <= radius] = rgb


def topdown_rgb(
    kind: np.ndarray,
    burn: np.ndarray,
    temp: np.ndarray,
    smoke: np.ndarray,
    pos: np.ndarray,
    heading: int,
    target: np.ndarray,
    trail: np.ndarray | None = None,
    scale: int = 8,
    ambient_c: float = 20.0,
    flame_c: float = 850.0,
) -> np.ndarray:
    """uint8 [H * scale, (F * (W + 1) - 1) * scale, 3]: every floor side by side, one cell gap between."""
    rgb = PALETTE[kind]  # [F, H, W, 3]
    heat = np.clip((temp - ambient_c) / max(flame_c - ambient_c, 1.0), 0.0, 1.0)[..., None]
    rgb = rgb * (1 - 0.6 * heat) + HEAT_RGB * 0.6 * heat
    if trail is not None:
        rgb = np.where(trail[..., None], rgb * 0.5 + TRAIL_RGB * 0.5, rgb)
    veil = (1.0 - np.exp(-0.25 * smoke))[..., None]  # smoke greys the view, like a haze
    rgb = rgb * (1 - 0.7 * veil) + SMOKE_RGB * 0.7 * veil
    rgb = np.where((burn == BURNT_OUT)[..., None], BURNT_RGB, rgb)
    rgb = np.where((burn == BURNING)[..., None], FIRE_RGB, rgb)
    F, H, W, _ = rgb.shape
    canvas = np.full((H, F * (W + 1) - 1, 3), 255, np.float32)
    for f in range(F):  # a handful of floors: a loop over floors, not cells
        canvas[:, f * (W + 1) : f * (W + 1) + W] = rgb[f]
    img = np.repeat(np.repeat(canvas, scale, axis=0), scale, axis=1)
    # markers a few pixels larger than a cell (a one-cell agent on fire was unreadable): the target a magenta ring,
    # the agent a cyan disc with a white heading tick
    ty, tx = (target[1] + 0.5) * scale, (target[0] * (W + 1) + target[2] + 0.5) * scale
    _disc(img, ty, tx, max(scale * 1.1, 5.0), TARGET_RGB, ring=True)
    ay, ax = (pos[1] + 0.5) * scale, (pos[0] * (W + 1) + pos[2] + 0.5) * scale
    r = max(scale * 0.75, 4.0)
    _disc(img, ay, ax, r, AGENT_RGB)
    dy, dx = ((-1, 0), (0, 1), (1, 0), (0, -1))[int(heading) % 4]
    t = max(int(r * 0.45), 1)  # heading tick: a black bar from the centre to the leading edge
    ys = (
        slice(int(ay - t / 2), int(ay + t / 2) + 1)
        if dy == 0
        else slice(int(min(ay, ay + dy * r)), int(max(ay, ay + dy * r)) + 1)
    )
    xs = (
        slice(int(ax - t / 2), int(ax + t / 2) + 1)
        if dx == 0
        else slice(int(min(ax, ax + dx * r)), int(max(ax, ax + dx * r)) + 1)
    )
    img[ys, xs] = 0
    return img.astype(np.uint8)


def core_topdown(core, b: int = 0, scale: int = 8) -> np.ndarray:
    """Top-down picture of env b of a BatchCore."""
    fp = core.fire_params
    return topdown_rgb(
        core.kind[b],
        core.burn[b],
        core.temp[b],
        core.smoke[b],
        core.pos[b],
        int(core.heading[b]),
        core.target[b],
        core.trail[b],
        scale,
        fp.ambient_c,
        fp.flame_c,
    )


class HumanWindow:
    """A pygame window that shows RGB frames."""

    def __init__(self, title: str = "firenav") -> None:
        import pygame

        self._pg = pygame
        pygame.init()
        pygame.display.set_caption(title)
        self.screen = None
        self.clock = pygame.time.Clock()

    def show(self, frame: np.ndarray, fps: int) -> None:
        pg = self._pg
        h, w = frame.shape[:2]
        if self.screen is None or self.screen.get_size() != (w, h):
            self.screen = pg.display.set_mode((w, h))
        surf = pg.surfarray.make_surface(np.ascontiguousarray(frame.swapaxes(0, 1)))
        self.screen.blit(surf, (0, 0))
        pg.event.pump()
        pg.display.flip()
        self.clock.tick(fps)

    def close(self) -> None:
        self._pg.display.quit()


def render_frame(core, b: int, config, sensors=()) -> np.ndarray:
    """What render_mode='rgb_array' returns: the top-down map (camera views join it where available)."""
    top = core_topdown(core, b, config.render_scale)
    try:
        from firenav.sensors.cameras import first_person_panel
    except ImportError:
        return top
    return first_person_panel(core, b, config, top)
