"""An occupancy and semantic map of the floors walked, built from depth frames, a (drifting) pose and detections.

Each frame's pixels are back-projected with the camera model of `firenav.sensors.raycast` (camera at the
centre of its cell, 1.6 m up, pinhole with square pixels; a pixel of column x and row y with z-depth z lies at
cam + z (fwd + u right) in the plane and 1.6 + z v up). Every pixel nearer than `max_range_m` votes for the
class its label (the segmenter's `detections`, or the true `semantic` frame) gives the cell it lands in,
nudged 5 cm along the ray so a wall face counts for the wall cell behind it. The eye-height row of each
column also carves free space: the cells its ray crosses before its first hit get a `free` vote.

A cell is
- `wall` when eye-height rays end in it (on anything but a flame or a person) at least as often as they
  cross it (cells no
  eye-height ray reached: when wall and window pixels are at least half of its pixel votes),
- `door` when door votes (lintel and soffit pixels) are at least `door_share` of its class votes (doorways
  show mostly floor, so the door evidence is a minority by nature) and it is not a wall, or is one with door
  votes at least 1/5 of its door and wall pixels; or, by geometry alone, when it is not a wall, not an exit
  (exits have lintels too) and surfaces 2.0-2.45 m up (lintel height) give at least `door_share` of its
  pixel votes,
- else the class with the most votes (floor for free-only cells),
and unseen when nothing voted for it. Everything is vectorised over the pixels of a batch of frames
(`np.bincount` on flat cell indices); there is no Python loop over cells or pixels.

Pose: `DriftingPose` turns the true poses of a walk into what dead reckoning reports: the floor and heading
are exact (barometer, compass), the position error grows by `fraction` of each step's length in a slowly
turning direction (a random walk of the angle, 0.3 rad per sqrt(m)), plus 5 cm of white jitter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from firenav.sensors.raycast import CAMERA_HEIGHT_M
from firenav.sensors.semantic_classes import NUM_SEMANTIC_CLASSES, SEMANTIC_CLASSES
from firenav.world.cells import CellKind
from firenav.world.motion import DC, DR

FREE = NUM_SEMANTIC_CLASSES
"""Index of the free-space vote (after the semantic classes): one per 1/4 cell of eye-height ray crossing it."""
HIT = NUM_SEMANTIC_CLASSES + 1
"""Index of the eye-height wall-hit vote: one per eye-height ray ending on a wall or window in the cell."""
HIGH = NUM_SEMANTIC_CLASSES + 2
"""Index of the lintel-height vote: one per pixel hitting a surface 2.0-2.45 m up (a lintel, or a wall)."""
NUM_VOTES = NUM_SEMANTIC_CLASSES + 3
FREE_PER_CELL = 4.0
UNSEEN = 255
"""Map value of a cell nothing voted for."""

_WALL, _WINDOW, _DOOR, _FLOOR = (SEMANTIC_CLASSES[k] for k in ("wall", "window", "door", "floor"))
_CEIL, _OUT = SEMANTIC_CLASSES["ceiling"], SEMANTIC_CLASSES["outside"]
_FIRE, _TARGET = SEMANTIC_CLASSES["fire"], SEMANTIC_CLASSES["target"]


@dataclass(frozen=True)
class CameraModel:
    """The pinhole of the depth camera (as `caster.Camera` builds it)."""

    width: int = 64
    height: int = 64
    fov_deg: float = 90.0
    max_depth: float = 100.0

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """(u [W], v [H]): right and up slopes of each column and row."""
        t = math.tan(math.radians(self.fov_deg) / 2.0)
        u = (2.0 * (np.arange(self.width) + 0.5) / self.width - 1.0) * t
        f = (self.width / 2.0) / t
        v = (self.height / 2.0 - (np.arange(self.height) + 0.5)) / f
        return u, v


class SemanticMap:
    """Votes per cell of a building-sized grid [floors, rows, cols, NUM_VOTES]."""

    def __init__(
        self,
        shape: tuple[int, int, int],
        cell_m: float = 1.0,
        camera: CameraModel | None = None,
        max_range_m: float = 8.0,
        door_share: float = 0.08,
    ) -> None:
        self.shape = tuple(int(x) for x in shape)
        self.cell_m = float(cell_m)
        self.camera = camera or CameraModel()
        self.max_range_m = float(max_range_m)
        self.door_share = float(door_share)
        self.votes = np.zeros(self.shape + (NUM_VOTES,), np.float32)
        self._u, self._v = self.camera.rays()

    def _flat(self, floor: np.ndarray, r: np.ndarray, c: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat vote indices of in-grid points (and their mask)."""
        nf, nh, nw = self.shape
        ri = np.floor(r / self.cell_m).astype(np.int64)
        ci = np.floor(c / self.cell_m).astype(np.int64)
        ok = (ri >= 0) & (ri < nh) & (ci >= 0) & (ci < nw) & (floor >= 0) & (floor < nf)
        idx = ((floor[ok] * nh + ri[ok]) * nw + ci[ok]) * NUM_VOTES + k[ok]
        return idx, ok

    def integrate(self, depth: np.ndarray, labels: np.ndarray, poses: np.ndarray) -> None:
        """Add frames: depth float32 [N, H, W] (z-depth, m), labels uint8 [N, H, W] (semantic ids), poses
        float [N, 4] = (floor, row_m, col_m, heading): the camera position in metres from the grid's corner
        (a cell centre is (r + 0.5) * cell_m) and heading 0 N .. 3 E .. (as `pose`)."""
        depth = np.asarray(depth, np.float32)
        labels = np.asarray(labels)
        poses = np.asarray(poses, np.float64)
        if depth.ndim != 3 or labels.shape != depth.shape or poses.shape != (depth.shape[0], 4):
            raise ValueError(
                f"integrate: need depth [N, H, W], labels of the same shape and poses [N, 4]; got {depth.shape}, "
                f"{labels.shape}, {poses.shape}"
            )
        if depth.shape[1:] != (self.camera.height, self.camera.width):
            raise ValueError(f"integrate: frames are {depth.shape[1:]}, the camera model is "
                             f"{(self.camera.height, self.camera.width)}")  # fmt: skip
        h = np.mod(poses[:, 3].astype(np.int64), 4)
        fr, fc = DR[h].astype(np.float64), DC[h].astype(np.float64)  # forward (row, col)
        rr, rc = fc, -fr  # right of forward (N -> E, E -> S, ...)
        u = self._u[None, None, :]
        dr = fr[:, None, None] + u * rr[:, None, None]  # [N, 1, W] ray direction per column (row, col)
        dc = fc[:, None, None] + u * rc[:, None, None]
        norm = np.sqrt(dr * dr + dc * dc)
        z = depth
        horiz = z * norm  # horizontal distance to the hit
        keep = (z < self.camera.max_depth * 0.999) & (horiz <= self.max_range_m) & (labels != _OUT)
        # a face hit lies on a cell boundary: 1 mm further along each axis the ray travels puts it in the cell
        # behind the face (a nudge along the ray instead slips past corners into the next cell)
        pr = poses[:, 1, None, None] + z * dr + 1e-3 * np.sign(dr)
        pc = poses[:, 2, None, None] + z * dc + 1e-3 * np.sign(dc)
        fl = np.broadcast_to(poses[:, 0, None, None].astype(np.int64), z.shape)
        idx, ok = self._flat(fl[keep], pr[keep], pc[keep], labels[keep].astype(np.int64))
        flat = self.votes.reshape(-1)
        flat += np.bincount(idx, minlength=flat.size).astype(np.float32)
        # geometry of doorways: surfaces between 2.0 and 2.45 m (lintels, soffits; walls too) over cells that
        # eye-height rays cross: a door whatever the labels say
        hgt = CAMERA_HEIGHT_M + z * self._v[None, :, None]
        hi = keep & (hgt >= 2.0) & (hgt <= 2.45)
        idx, _ = self._flat(fl[hi], pr[hi], pc[hi], np.full(int(hi.sum()), HIGH, np.int64))
        flat += np.bincount(idx, minlength=flat.size).astype(np.float32)

        # free space along the eye-height rows (the two rows nearest the horizon), up to 10 cm short of the hit
        rows = np.argsort(np.abs(self._v))[:2]
        zh = depth[:, rows, :].min(axis=1)  # [N, W]
        # occupancy: eye-height rays ending on anything but a flame or a person (at 1.6 m only walls and windows
        # stand besides them, so geometry decides and a mislabelled wall pixel still counts); pixels of other
        # rows vote only for classes, so a tall wall face does not outvote the free space in front of it when
        # the pose is off
        zr, lr = depth[:, rows, :], labels[:, rows, :]
        solid = (lr != _FIRE) & (lr != _TARGET) & (lr != _OUT) & (zr < self.camera.max_depth * 0.999)
        hk = solid & (zr * norm <= self.max_range_m)
        hr = poses[:, 1, None, None] + zr * dr + 1e-3 * np.sign(dr)
        hc = poses[:, 2, None, None] + zr * dc + 1e-3 * np.sign(dc)
        flh = np.broadcast_to(poses[:, 0, None, None].astype(np.int64), zr.shape)
        idx, _ = self._flat(flh[hk], hr[hk], hc[hk], np.full(int(hk.sum()), HIT, np.int64))
        flat += np.bincount(idx, minlength=flat.size).astype(np.float32)
        reach = np.minimum(zh * norm[:, 0, :], self.max_range_m) - 0.1  # horizontal metres
        step = 0.25 * self.cell_m
        t = np.arange(step, self.max_range_m, step)  # [T] horizontal metres along the ray
        m = t[None, None, :] < reach[:, :, None]  # [N, W, T]
        scale = t[None, None, :] / norm[:, 0, :, None]  # z for horizontal distance t
        fr_r = poses[:, 1, None, None] + scale * dr[:, 0, :, None]
        fr_c = poses[:, 2, None, None] + scale * dc[:, 0, :, None]
        flf = np.broadcast_to(poses[:, 0, None, None].astype(np.int64), m.shape)
        idx, _ = self._flat(flf[m], fr_r[m], fr_c[m], np.full(int(m.sum()), FREE, np.int64))
        flat += np.bincount(idx, minlength=flat.size).astype(np.float32)

    def classes(self) -> np.ndarray:
        """uint8 [floors, rows, cols]: semantic id of each cell (see the module docstring), UNSEEN if unseen."""
        v = self.votes
        total = v.sum(-1)
        cls_votes = v[..., :NUM_SEMANTIC_CLASSES]
        hits, passes = v[..., HIT], v[..., FREE] / FREE_PER_CELL
        # a wall where eye-height rays end at least as often as they pass through; cells no eye-height ray
        # reached (seen only from above or below) fall back on the class votes of their pixels
        reached = (hits + passes) > 0
        wall = np.where(reached, hits >= passes, (v[..., _WALL] + v[..., _WINDOW]) >= 0.5 * cls_votes.sum(-1))
        wall &= total > 0
        dv = v[..., _DOOR]
        door = (dv >= self.door_share * np.maximum(cls_votes.sum(-1), 1e-9)) & (dv > 0)
        # lintels exist only over doorways: strong lintel evidence beats eye-height hits, which a drifting pose
        # smears into the narrow doorway from the jambs beside it
        door &= (~wall) | (dv >= 0.2 * (dv + v[..., _WALL] + v[..., _WINDOW]))
        # or by geometry: lintel-height surfaces in a cell that eye-height rays mostly cross
        # (exits have lintels too: a cell whose floor reads as exit is an exit)
        geo = (v[..., HIGH] >= self.door_share * np.maximum(cls_votes.sum(-1), 1e-9)) & (v[..., HIGH] >= 3)
        door |= (~wall) & geo & (v[..., SEMANTIC_CLASSES["exit"]] < 0.1 * cls_votes.sum(-1))
        rest = cls_votes.copy()
        # ceiling and free space say only "open cell" (furniture, stairs and flames stand under the eye-height
        # rays); fire and the person stand on a cell of some kind: none of them names the cell's class
        for k in (_CEIL, _FIRE, _TARGET):
            rest[..., k] = 0.0
        rest[..., _FLOOR] += 1e-3 * (v[..., _CEIL] + v[..., FREE] + v[..., _FIRE] + v[..., _TARGET])
        rest[..., _WALL] = 0.0  # occupancy decides walls; a non-wall cell takes its ground-level class
        rest[..., _WINDOW] = 0.0
        out = rest.argmax(-1).astype(np.uint8)
        out[wall] = _WALL
        out[door] = _DOOR
        out[total <= 0] = UNSEEN
        return out

    def seen(self) -> np.ndarray:
        return self.votes.sum(-1) > 0


def truth_classes(kind: np.ndarray) -> np.ndarray:
    """uint8 [floors, rows, cols]: the map class each cell kind should get (walls and windows: wall)."""
    lut = np.full(256, _FLOOR, np.uint8)
    lut[CellKind.WALL] = _WALL
    lut[CellKind.WINDOW] = _WALL
    lut[CellKind.DOOR] = _DOOR
    lut[CellKind.FURNITURE] = SEMANTIC_CLASSES["furniture"]
    lut[CellKind.STAIRS_UP] = SEMANTIC_CLASSES["stairs"]
    lut[CellKind.STAIRS_DOWN] = SEMANTIC_CLASSES["stairs"]
    lut[CellKind.EXIT] = SEMANTIC_CLASSES["exit"]
    return lut[np.asarray(kind, np.uint8)]


def map_scores(pred: np.ndarray, kind: np.ndarray) -> dict[str, float | int]:
    """Wall IoU and door recall of a map over its seen cells, and the number of cells seen."""
    truth = truth_classes(kind)
    seen = pred != UNSEEN
    pw, tw = (pred == _WALL) & seen, (truth == _WALL) & seen
    union = int((pw | tw).sum())
    doors = (truth == _DOOR) & seen
    pd = (pred == _DOOR) & seen
    return {
        "door_precision": float((pd & doors).sum() / pd.sum()) if pd.any() else 0.0,
        "wall_iou": float((pw & tw).sum() / union) if union else 0.0,
        "door_recall": float(((pred == _DOOR) & doors).sum() / doors.sum()) if doors.any() else 0.0,
        "cells_seen": int(seen.sum()),
        "doors_seen": int(doors.sum()),
    }


class DriftingPose:
    """Dead-reckoned camera positions of a walk (see the module docstring); `fraction` 0 gives the exact pose."""

    def __init__(
        self, fraction: float, seed: int = 0, jitter_m: float = 0.05, turn_rad_per_sqrt_m: float = 0.3
    ) -> None:
        if not (isinstance(fraction, (int, float)) and 0.0 <= fraction <= 1.0):
            raise ValueError(f"pose drift must be a fraction of distance walked in [0, 1], got {fraction!r}")
        self.fraction = float(fraction)
        self.rng = np.random.default_rng(seed)
        self.jitter = float(jitter_m) if fraction > 0 else 0.0
        self.turn = float(turn_rad_per_sqrt_m)

    def estimate(self, poses: np.ndarray, episode: np.ndarray, cell_m: float = 1.0) -> np.ndarray:
        """poses int [N, 4] (floor, row, col, heading) of consecutive frames, episode ids [N] -> float [N, 4]
        (floor, row_m, col_m, heading) as dead reckoning reports them; the error restarts at each episode
        (each walk starts from a known entry point)."""
        p = np.asarray(poses, np.float64)
        true_m = (p[:, 1:3] + 0.5) * cell_m
        step = np.zeros(len(p))
        step[1:] = np.hypot(*(true_m[1:] - true_m[:-1]).T)
        new = np.ones(len(p), np.bool_)
        new[1:] = np.asarray(episode)[1:] != np.asarray(episode)[:-1]
        step[new] = 0.0
        angle = self.rng.uniform(0, 2 * np.pi, len(p))
        walk = self.rng.standard_normal(len(p)) * self.turn * np.sqrt(step)
        # the drift direction: a random start per episode, then a random walk of the angle
        ang = np.empty(len(p))
        err = np.zeros((len(p), 2))
        for i in range(len(p)):  # one pass over frames (not cells): a cumulative sum with resets
            if new[i]:
                ang[i] = angle[i]
                err[i] = 0.0
            else:
                ang[i] = ang[i - 1] + walk[i]
                err[i] = err[i - 1] + self.fraction * step[i] * np.array([np.cos(ang[i]), np.sin(ang[i])])
        out = np.empty_like(p)
        out[:, 0] = p[:, 0]
        out[:, 3] = p[:, 3]
        out[:, 1:3] = true_m + err + self.jitter * self.rng.standard_normal((len(p), 2))
        return out


class ScanMatcher:
    """Drift correction by correlative scan matching (Olson, ICRA 2009, in its simplest translational form):
    each frame's eye-height wall hits are scored against a fine (0.1 m) grid of the wall hits mapped so far,
    blurred with a 5 x 5 stamp, over offsets within `window_m`; the best offset (ties and weak evidence keep
    the current correction) is added to the dead-reckoned position before the frame is mapped."""

    def __init__(self, shape: tuple[int, int, int], cell_m: float, camera: CameraModel, res_m: float = 0.1,
                 window_m: float = 0.4, max_range_m: float = 6.0) -> None:  # fmt: skip
        nf, nh, nw = shape
        self.res = float(res_m)
        self.k = int(round(window_m / res_m))
        self.fine_shape = (nf, int(math.ceil(nh * cell_m / res_m)), int(math.ceil(nw * cell_m / res_m)))
        self.grid = np.zeros(self.fine_shape, np.float32)
        self.camera = camera
        self.max_range = float(max_range_m)
        u, v = camera.rays()
        self._u = u
        self._rows = np.argsort(np.abs(v))[:2]
        g = np.arange(-2, 3)
        w = np.exp(-0.5 * (g / 1.0) ** 2)
        self._stamp = (w[:, None] * w[None, :]).astype(np.float32)
        self._sr, self._sc = np.meshgrid(g, g, indexing="ij")
        d = np.arange(-self.k, self.k + 1)
        self._dr, self._dc = (x.ravel() for x in np.meshgrid(d, d, indexing="ij"))
        self._prior = 0.02 * (self._dr.astype(np.float32) ** 2 + self._dc.astype(np.float32) ** 2)

    def points(self, depth: np.ndarray, labels: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """Fine-grid (row, col) float coordinates [P, 2] of one frame's eye-height wall hits at `pose`."""
        h = int(pose[3]) % 4
        fr, fc = float(DR[h]), float(DC[h])
        dr, dc = fr + self._u * fc, fc - self._u * fr
        z = depth[self._rows]  # [2, W]
        lab = labels[self._rows]
        norm = np.sqrt(dr * dr + dc * dc)
        ok = ((lab == _WALL) | (lab == _WINDOW)) & (z * norm <= self.max_range)
        pr = (pose[1] + z * dr + 1e-3 * np.sign(dr))[ok] / self.res
        pc = (pose[2] + z * dc + 1e-3 * np.sign(dc))[ok] / self.res
        return np.stack([pr, pc], 1)

    def match(self, floor: int, pts: np.ndarray) -> tuple[float, float]:
        """Best (d_row_m, d_col_m) offset of these points against the grid of `floor` ((0, 0) without evidence)."""
        if len(pts) < 8:
            return 0.0, 0.0
        _, fh, fw = self.fine_shape
        ri = np.floor(pts[:, 0]).astype(np.int64)[None, :] + self._dr[:, None]
        ci = np.floor(pts[:, 1]).astype(np.int64)[None, :] + self._dc[:, None]
        ok = (ri >= 0) & (ri < fh) & (ci >= 0) & (ci < fw)
        vals = np.where(ok, self.grid[floor][np.clip(ri, 0, fh - 1), np.clip(ci, 0, fw - 1)], 0.0)
        score = vals.mean(1)
        centre = len(score) // 2
        if score.max() < 0.5:  # the map knows too little here to correct anything
            return 0.0, 0.0
        best = int(np.argmax(score - self._prior * score.max()))
        if score[best] <= score[centre] * 1.02:
            return 0.0, 0.0
        return float(self._dr[best] * self.res), float(self._dc[best] * self.res)

    def add(self, floor: int, pts: np.ndarray) -> None:
        if not len(pts):
            return
        _, fh, fw = self.fine_shape
        ri = (np.floor(pts[:, 0]).astype(np.int64)[:, None, None] + self._sr[None]).ravel()
        ci = (np.floor(pts[:, 1]).astype(np.int64)[:, None, None] + self._sc[None]).ravel()
        w = np.broadcast_to(self._stamp[None], (len(pts),) + self._stamp.shape).ravel()
        ok = (ri >= 0) & (ri < fh) & (ci >= 0) & (ci < fw)
        g = self.grid[floor]
        np.add.at(g, (ri[ok], ci[ok]), w[ok])
        np.minimum(g, 4.0, out=g)  # saturate: a wall seen from many frames is no more a wall


def build_map(
    shape: tuple[int, int, int],
    cell_m: float,
    camera: CameraModel,
    depth: np.ndarray,
    labels: np.ndarray,
    poses: np.ndarray,
    episode: np.ndarray,
    match: bool = True,
) -> tuple[SemanticMap, np.ndarray]:
    """The map of consecutive frames at estimated poses (float [N, 4], `DriftingPose.estimate`), with scan
    matching unless `match` is False; also returns the corrected poses. The correction restarts with each
    episode, as the dead-reckoning error does."""
    m = SemanticMap(shape, cell_m, camera)
    poses = np.asarray(poses, np.float64)
    if not match:
        m.integrate(depth, labels, poses)
        return m, poses
    sm = ScanMatcher(shape, cell_m, camera)
    out = poses.copy()
    corr = np.zeros(2)
    episode = np.asarray(episode)
    for i in range(len(poses)):  # frames are sequential: each is matched against the map of those before it
        if i == 0 or episode[i] != episode[i - 1]:
            corr[:] = 0.0
        p = poses[i].copy()
        p[1:3] += corr
        f = int(p[0])
        pts = sm.points(depth[i], labels[i], p)
        d = sm.match(f, pts)
        if d != (0.0, 0.0):
            corr += d
            p[1:3] += d
            pts = pts + np.array(d) / sm.res
        sm.add(f, pts)
        out[i] = p
    m.integrate(depth, labels, out)
    return m, out
