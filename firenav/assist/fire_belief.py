"""The assistant's belief of the fire, by knowledge tier (the module docstring of `assistant.py` says what each
tier may hold): each report's cells seen burning or clear, the camera's view cone (the same line-of-sight cone
as `firenav.planners.visibility`), measured temperatures, and the hottest gas in the centre of a thermal frame.

`FireBeliefMixin` is one part of `firenav.assist.assistant.Assistant` (it writes `burning`, `temp`,
`_frame_hot_c`); split out of `assistant.py` (issue 28).
"""

from __future__ import annotations

import math

import numpy as np

from firenav.assist.schema import Observation
from firenav.planners.visibility import mark_visible


class FireBeliefMixin:
    """The fire belief (a part of `Assistant`)."""

    def _update_fire(self, obs: Observation) -> np.ndarray:
        """Take the fire report into the belief; returns the cells it showed (flat bool, a reused buffer)."""
        sn = self._seen_now
        sn[:] = False
        rep = obs.fire
        if rep is None or self.knowledge == "plan":
            return sn
        if self.knowledge == "initial" and self._fire_reports > 0:
            return sn
        self._fire_reports += 1
        F, H, W = self.building.shape
        full = self.knowledge in ("full", "initial") and rep.complete

        def idx(cells: list) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
            if not cells:
                return None
            a = np.asarray(cells, np.int64).reshape(-1, 3)
            ok = (a[:, 0] >= 0) & (a[:, 0] < F) & (a[:, 1] >= 0) & (a[:, 1] < H) & (a[:, 2] >= 0) & (a[:, 2] < W)
            a = a[ok]
            return a[:, 0], a[:, 1], a[:, 2]

        seen: np.ndarray | None = None
        if full:
            self.burning[:] = False
            self.temp[:] = 20.0
        elif rep.view is not None and self.cell is not None and self.heading is not None:
            v = rep.view
            self._view[:] = False
            f, r, c = self.cell
            mark_visible(
                self.kind,
                f,
                r,
                c,
                self.heading,
                math.cos(math.radians(min(v.fov_deg, 359.999) / 2.0)),
                int(v.range_m / self.cell_m),
                int(v.sense_radius_m / self.cell_m),
                self._view,
            )
            seen = self._view
            self.burning[seen] = False
            self.temp[seen] = 20.0
        clear = idx(rep.clear)
        if clear is not None:
            self.burning[clear] = False
        burn = idx(rep.burning)
        if burn is not None:
            self.burning[burn] = True
        if full:
            sn[:] = True
        else:
            if seen is not None:
                sn |= seen.reshape(-1)
            s3 = sn.reshape(F, H, W)
            for cells in (clear, burn):
                if cells is not None:
                    s3[cells] = True
        if rep.temperatures:
            a = np.asarray(rep.temperatures, np.float64).reshape(-1, 4)
            cells = a[:, :3].astype(np.int64)
            ok = (
                (cells[:, 0] >= 0)
                & (cells[:, 0] < F)
                & (cells[:, 1] >= 0)
                & (cells[:, 1] < H)
                & (cells[:, 2] >= 0)
                & (cells[:, 2] < W)
            )
            self.temp[cells[ok, 0], cells[ok, 1], cells[ok, 2]] = a[ok, 3]
        self._frame_hot_c = None
        if rep.thermal_frame:
            self._frame_hot_c = _thermal_frame_centre_max(rep.thermal_frame)
        return sn


def _thermal_frame_centre_max(path: str) -> float | None:
    """Hottest deg C in the central third (columns) of a .npy thermal frame; None if unreadable."""
    try:
        frame = np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        return None
    if frame.ndim < 2 or frame.size == 0:
        return None
    w = frame.shape[1]
    centre = frame[:, w // 3 : max(w - w // 3, w // 3 + 1)]
    val = float(np.nanmax(centre)) if np.isfinite(centre).any() else None
    return val
