"""Pictures of floor plans: a vectorised RGB image and a titled PNG with a legend."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from firenav.io import atomic_open
from firenav.world.building import Building
from firenav.world.cells import NUM_KINDS, CellKind

#: RGB per CellKind value, then target, start and the gap between floors.
PALETTE = np.array(
    [
        (55, 55, 60),  # WALL
        (236, 234, 224),  # FLOOR
        (232, 176, 52),  # DOOR
        (140, 92, 52),  # FURNITURE
        (70, 120, 220),  # STAIRS_UP
        (30, 60, 150),  # STAIRS_DOWN
        (40, 185, 70),  # EXIT
        (140, 215, 245),  # WINDOW
        (220, 40, 40),  # target candidate
        (170, 60, 210),  # start candidate
        (255, 255, 255),  # gap
    ],
    dtype=np.uint8,
)
TARGET_INDEX = NUM_KINDS
START_INDEX = NUM_KINDS + 1
GAP_INDEX = NUM_KINDS + 2
LABELS = {
    CellKind.WALL: "wall",
    CellKind.FLOOR: "floor",
    CellKind.DOOR: "door",
    CellKind.FURNITURE: "furniture",
    CellKind.STAIRS_UP: "stairs up",
    CellKind.STAIRS_DOWN: "stairs down",
    CellKind.EXIT: "exit",
    CellKind.WINDOW: "window",
}


def _index_grid(b: Building) -> np.ndarray:
    """int [F, H, W] palette index: the cell kind, overridden by target / start markers."""
    idx = b.kind.astype(np.intp)
    if len(b.targets):
        idx[b.targets[:, 0], b.targets[:, 1], b.targets[:, 2]] = TARGET_INDEX
    if len(b.starts):
        idx[b.starts[:, 0], b.starts[:, 1], b.starts[:, 2]] = START_INDEX
    return idx


def plan_image(b: Building, scale: int = 8, gap: int = 1) -> np.ndarray:
    """uint8 [H*scale, (F*W + (F-1)*gap)*scale, 3]: all floors side by side, `gap` cells apart."""
    if int(scale) < 1:
        raise ValueError(f"scale must be >= 1, got {scale}")
    if int(gap) < 0:
        raise ValueError(f"gap must be >= 0, got {gap}")
    idx = _index_grid(b)
    nf, nh, nw = idx.shape
    sep = np.full((nh, int(gap)), GAP_INDEX, dtype=np.intp)
    parts: list[np.ndarray] = []
    for f in range(nf):
        if f:
            parts.append(sep)
        parts.append(idx[f])
    rgb = PALETTE[np.concatenate(parts, axis=1)]
    s = int(scale)
    return np.repeat(np.repeat(rgb, s, axis=0), s, axis=1)


def save_plan_png(
    b: Building, path: str | os.PathLike[str], title: str | None = None, scale: int = 8, dpi: int = 100
) -> Path:
    """Write a PNG of every floor (titled 'floor k') with a legend of cell kinds and markers; return the path.

    The file is written atomically (temporary file + os.replace).
    """
    from matplotlib.figure import Figure  # no pyplot: no global backend state, renders with Agg
    from matplotlib.patches import Patch

    out = Path(path)
    nf, nh, nw = b.shape
    fig_w = max(6.0, 0.16 * nw * nf + 0.6 * nf)
    fig_h = 0.16 * nh + 1.6
    fig = Figure(figsize=(fig_w, fig_h))
    axes = fig.subplots(1, nf, squeeze=False)
    for f in range(nf):
        ax = axes[0, f]
        ax.imshow(plan_image(_single_floor(b, f), scale=scale), interpolation="nearest")
        n_t = int((b.targets[:, 0] == f).sum())
        ax.set_title(f"floor {f}  ({n_t} targets)", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    handles = [Patch(facecolor=PALETTE[int(k)] / 255.0, edgecolor="black", label=LABELS[k]) for k in CellKind]
    handles.append(Patch(facecolor=PALETTE[TARGET_INDEX] / 255.0, edgecolor="black", label="target (T)"))
    handles.append(Patch(facecolor=PALETTE[START_INDEX] / 255.0, edgecolor="black", label="start (A)"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 5), fontsize=8, frameon=False)
    fig.suptitle(title if title is not None else f"{b.name}: {nf} x {nh} x {nw} cells", fontsize=11)
    fig.subplots_adjust(left=0.02, right=0.98, top=1 - 0.5 / fig_h, bottom=1.0 / fig_h, wspace=0.05)
    with atomic_open(out, "wb") as fh:
        fig.savefig(fh, format="png", dpi=dpi)
    return out


def _single_floor(b: Building, f: int) -> Building:
    t = b.targets[b.targets[:, 0] == f].copy()
    s = b.starts[b.starts[:, 0] == f].copy()
    t[:, 0] = 0
    s[:, 0] = 0
    return Building(kind=b.kind[f : f + 1], targets=t, starts=s, cell_m=b.cell_m, name=b.name)
