"""Top-down pictures of the simulator state for people (vectorised numpy, no per-cell loops)."""

from __future__ import annotations

import numpy as np

from firenav.fire.kernels import BURNING, BURNT_OUT
from firenav.world.cells import CellKind

PALETTE = np.zeros((len(CellKind), 3), np.float32)
PALETTE[CellKind.WALL] = (55, 55, 60)
PALETTE[CellKind.FLOOR] = (225, 222, 210)
PALETTE[CellKind.DOOR] = (165, 115, 60)
PALETTE[CellKind.FURNITURE] = (125, 95, 165)
PALETTE[CellKind.STAIRS_UP] = (90, 170, 230)
PALETTE[CellKind.STAIRS_DOWN] = (45, 115, 185)
PALETTE[CellKind.EXIT] = (60, 200, 95)
PALETTE[CellKind.WINDOW] = (160, 225, 250)
FIRE_RGB = np.array((255, 90, 0), np.float32)
BURNT_RGB = np.array((45, 35, 35), np.float32)
SMOKE_RGB = np.array((95, 95, 100), np.float32)
HEAT_RGB = np.array((230, 60, 40), np.float32)
TRAIL_RGB = np.array((60, 120, 255), np.float32)
TARGET_RGB = np.array((0, 230, 0), np.float32)
AGENT_RGB = np.array((255, 215, 0), np.float32)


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
    rgb[target[0], target[1], target[2]] = TARGET_RGB
    rgb[pos[0], pos[1], pos[2]] = AGENT_RGB
    F, H, W, _ = rgb.shape
    canvas = np.full((H, F * (W + 1) - 1, 3), 255, np.float32)
    for f in range(F):  # a handful of floors: a loop over floors, not cells
        canvas[:, f * (W + 1) : f * (W + 1) + W] = rgb[f]
    img = np.repeat(np.repeat(canvas, scale, axis=0), scale, axis=1)
    # heading tick: a dark bar on the agent cell's leading edge
    y0 = pos[1] * scale
    x0 = (pos[0] * (W + 1) + pos[2]) * scale
    t = max(scale // 4, 1)
    if heading == 0:
        img[y0 : y0 + t, x0 : x0 + scale] = 0
    elif heading == 1:
        img[y0 : y0 + scale, x0 + scale - t : x0 + scale] = 0
    elif heading == 2:
        img[y0 + scale - t : y0 + scale, x0 : x0 + scale] = 0
    else:
        img[y0 : y0 + scale, x0 : x0 + t] = 0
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
