"""Episode pictures that read without a caption: a title bar with the agent, its tier, the step and the outcome;
floor titles over the top-down map and over the thermal view; and a legend strip of every colour used (the
colours are firenav.env.render's, which takes the plan's from firenav.world.draw, so every figure agrees).

Text is drawn with pygame's font (already a dependency, no extra font files)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

BAR_BG = (30, 30, 30)
WIN = (120, 230, 120)
LOSS = (255, 140, 110)
NEUTRAL = (230, 230, 230)


def _font(size: int):
    import pygame

    if not pygame.font.get_init():
        pygame.font.init()
    return pygame.font.Font(None, size)


def text_image(text: str, colour: tuple[int, int, int], bg: tuple[int, int, int], size: int = 22) -> np.ndarray:
    """uint8 [h, w, 3] of one line of text."""
    import pygame

    surf = _font(size).render(text, True, colour, bg)
    return pygame.surfarray.array3d(surf).transpose(1, 0, 2)


def _paste(canvas: np.ndarray, img: np.ndarray, y: int, x: int) -> None:
    h = min(img.shape[0], canvas.shape[0] - y)
    w = min(img.shape[1], canvas.shape[1] - x)
    if h > 0 and w > 0:
        canvas[y : y + h, x : x + w] = img[:h, :w]


def caption(img: np.ndarray, text: str, colour: tuple[int, int, int], bar_h: int = 26) -> np.ndarray:
    """The frame with a title bar on top."""
    out = np.zeros((img.shape[0] + bar_h, img.shape[1], 3), np.uint8)
    out[bar_h:] = img[..., :3]
    out[:bar_h] = BAR_BG
    _paste(out, text_image(text, colour, BAR_BG, 22), 4, 6)
    return out


def floor_titles(frame_w: int, floors: int, width: int, scale: int, map_w: int, row_h: int = 18) -> np.ndarray:
    """A white row naming each floor over its column of the top-down map and the thermal view beside it."""
    row = np.full((row_h, frame_w, 3), 255, np.uint8)
    ink = (40, 40, 40)
    for f in range(floors):
        name = "floor 0 (ground)" if f == 0 else f"floor {f}"
        _paste(row, text_image(name, ink, (255, 255, 255), 18), 2, f * (width + 1) * scale + 2)
    if frame_w > map_w + 8:
        _paste(row, text_image("thermal camera", ink, (255, 255, 255), 18), 2, map_w + 6)
    return row


def legend_strip(frame_w: int) -> np.ndarray:
    """Swatches of every colour of the top-down map, wrapped to the frame's width."""
    from firenav.env import render as R
    from firenav.world.cells import CellKind

    items: list[tuple[str, Any]] = [
        ("agent", R.AGENT_RGB),
        ("target", R.TARGET_RGB),
        ("fire", R.FIRE_RGB),
        ("burnt out", R.BURNT_RGB),
        ("hot gas", R.HEAT_RGB),
        ("smoke", R.SMOKE_RGB),
        ("walked", R.TRAIL_RGB * 0.5 + R.PALETTE[CellKind.FLOOR] * 0.5),
    ]
    items += [
        (n, R.PALETTE[k])
        for n, k in (
            ("wall", CellKind.WALL),
            ("floor", CellKind.FLOOR),
            ("door", CellKind.DOOR),
            ("furniture", CellKind.FURNITURE),
            ("stairs up", CellKind.STAIRS_UP),
            ("stairs down", CellKind.STAIRS_DOWN),
            ("exit", CellKind.EXIT),
            ("window", CellKind.WINDOW),
        )
    ]
    ink, bg = (40, 40, 40), (255, 255, 255)
    cells = []
    for name, rgb in items:
        label = text_image(name, ink, bg, 18)
        sw = np.zeros((label.shape[0], 16 + 4 + label.shape[1] + 14, 3), np.uint8)
        sw[:] = bg
        sw[2:-2, :16] = 0  # a black frame around each swatch: white and dark colours show too
        sw[3:-3, 1:15] = np.asarray(rgb, np.float32).astype(np.uint8)
        sw[:, 20 : 20 + label.shape[1]] = label
        cells.append(sw)
    rows: list[list[np.ndarray]] = [[]]
    used = 0
    for c in cells:
        if used + c.shape[1] > frame_w - 8 and rows[-1]:
            rows.append([])
            used = 0
        rows[-1].append(c)
        used += c.shape[1]
    h = cells[0].shape[0] + 4
    out = np.full((h * len(rows) + 4, frame_w, 3), 255, np.uint8)
    for i, row in enumerate(rows):
        x = 6
        for c in row:
            _paste(out, c, 4 + i * h, x)
            x += c.shape[1]
    return out


def panel(
    frame: np.ndarray, title: str, colour: tuple[int, int, int], floors: int, width: int, scale: int
) -> np.ndarray:
    """One episode frame with its title bar and floor titles."""
    map_w = (floors * (width + 1) - 1) * scale
    body = np.concatenate([floor_titles(frame.shape[1], floors, width, scale, map_w), frame[..., :3]], axis=0)
    return caption(body, title, colour)


def status_line(name: str, tier: str, rec: dict[str, Any], i: int, n_frames: int) -> tuple[str, tuple[int, int, int]]:
    """(text, colour) of an episode's title at frame i of n_frames: the step, then the outcome on the last frame."""
    done = i >= n_frames - 1
    if done:
        text = f"{name} (tier {tier}): {rec['outcome']} after {rec['steps']} steps"
        return text, WIN if rec["success"] else LOSS
    return f"{name} (tier {tier}): step {i}", NEUTRAL


def labelled_episode(
    frames: Sequence[np.ndarray], name: str, tier: str, rec: dict[str, Any], floors: int, width: int, scale: int
) -> list[np.ndarray]:
    """Every frame of one episode with its title (step, then outcome), floor titles and the legend."""
    legend = None
    out = []
    for i, f in enumerate(frames):
        text, colour = status_line(name, tier, rec, i, len(frames))
        p = panel(f, text, colour, floors, width, scale)
        if legend is None:
            legend = legend_strip(p.shape[1])
        out.append(np.concatenate([p, legend], axis=0))
    return out
