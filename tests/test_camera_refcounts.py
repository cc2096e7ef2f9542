"""The camera's arrays are borrowed (`firenav._jit.borrowed`, docs/PERFORMANCE.md "round 4"): no reference counts
in the column loop, the same frames bit for bit. The digests below were made by the code before the change (the
same function on the parent commit's tree); the scenes are random fire states written straight into the arrays
(burning, burnt and smoky cells, hot and cold gas), random poses on every floor and the person in front of the
camera, so they depend on the camera and the plans alone, not on the fire model."""

from __future__ import annotations

import hashlib
import sys

import numba as nb
import numpy as np
import pytest

import firenav
from firenav._jit import borrowed
from firenav.fire.kernels import BURNING, BURNT_OUT
from firenav.sensors import raycast as RC
from firenav.world.cells import CellKind

#: sha256 of every mode's frames of `_scene(plan, res)`, made by the code before borrowing
BEFORE = {
    "paper": "761f2b09e6bd6009d05b7e467cb4906d4f68fa57ef22ba6b16d87aa811f85531",
    "tests/plans/office.plan": "857993966ce453181d81b4c95fb3fd116054a5c205f43301f634ed7c4a39bdb7",
}
RES = {"paper": 16, "tests/plans/office.plan": (12, 20)}


def _scene(plan: str, res, n: int = 160) -> str:
    """Render thermal, rgb, depth and semantic frames of n random poses over random fire states; their sha256."""
    v = firenav.make_vec("firenav/Building-v0", 1, plan=plan, sensors=("thermal",), camera_resolution=res)
    v.reset(seed=0)
    cam = v.sensors[0].camera
    kind1 = v.core.kind[0]
    rng = np.random.default_rng(7)
    open_cells = np.argwhere((kind1 != CellKind.WALL) & (kind1 != CellKind.WINDOW))
    pos = open_cells[rng.integers(len(open_cells), size=n)].astype(np.int64)
    heading = rng.integers(0, 4, n).astype(np.int64)
    kind = np.ascontiguousarray(np.broadcast_to(kind1, (n, *kind1.shape)))
    solid = (kind == CellKind.WALL) | (kind == CellKind.WINDOW)
    burn = rng.choice(np.array([0, BURNING, BURNT_OUT], np.uint8), size=kind.shape, p=[0.7, 0.15, 0.15])
    burn[solid] = 0
    temp = rng.uniform(20.0, 700.0, kind.shape).astype(np.float32)
    temp[rng.random(kind.shape) < 0.5] = 20.0
    smoke = (rng.random(kind.shape) * 2.0).astype(np.float32)
    smoke[(rng.random(kind.shape) < 0.4) | solid] = 0.0
    # the person one to three cells ahead (so columns cross their box), on another floor for every fifth pose
    person = pos.copy()
    step = np.array([(-1, 0), (0, 1), (1, 0), (0, -1)])[heading]
    person[:, 1:] += step * rng.integers(1, 4, (n, 1))
    person[:, 1] = np.clip(person[:, 1], 0, kind1.shape[1] - 1)
    person[:, 2] = np.clip(person[:, 2], 0, kind1.shape[2] - 1)
    person[::5, 0] = (person[::5, 0] + 1) % kind1.shape[0]
    h, w = cam.height, cam.width
    active = np.ones(n, np.bool_)
    outs = {
        RC.MODE_THERMAL: dict(
            sig=np.zeros((n, w, h), np.float32),
            out_u8=np.zeros((n, h, w), np.uint8),
            gain=np.zeros(n, np.int8),
            hot_frac=np.zeros(n),
            keys=np.arange(n, dtype=np.uint64),
            tick=np.full(n, 7, np.int64),
        ),
        RC.MODE_RGB: dict(out_rgb=np.zeros((n, h, w, 3), np.uint8)),
        RC.MODE_DEPTH: dict(out_f32=np.zeros((n, h, w), np.float32)),
        RC.MODE_SEMANTIC: dict(out_u8=np.zeros((n, h, w), np.uint8)),
    }
    digest = hashlib.sha256()
    for mode, kw in outs.items():
        cam.render(mode, kind, burn, temp, smoke, pos, heading, person, active, **kw)
        for k in sorted(kw):
            digest.update(kw[k].tobytes())
    sem = outs[RC.MODE_SEMANTIC]["out_u8"]
    # the scenes hold what the digest is about: fire, the person, doors, and stairs and floors where the plan has them
    want = ["fire", "target", "door"] + (["stairs"] if kind1.shape[0] > 1 else [])
    for name in want:
        assert (sem == firenav.SEMANTIC_CLASSES[name]).any(), name
    assert len(np.unique(pos[:, 0])) == kind1.shape[0]  # poses on every floor
    return digest.hexdigest()


@pytest.mark.parametrize("plan", sorted(BEFORE))
def test_frames_equal_the_frames_before_borrowing(plan: str) -> None:
    assert _scene(plan, RES[plan]) == BEFORE[plan]


@nb.njit(cache=False)
def _write_through(a, n):
    b = borrowed(a)
    for i in range(n):
        row = b[i % b.shape[0]]  # a view of a borrowed array: counted nowhere either
        row[0] += 1.0
    return b.shape[0]


def test_borrowed_arrays_share_data_and_leave_the_count_alone() -> None:
    a = np.zeros((4, 3))
    before = sys.getrefcount(a)
    assert _write_through(a, 1000) == 4
    np.testing.assert_array_equal(a[:, 0], 250.0)
    assert (a[:, 1:] == 0).all()
    assert sys.getrefcount(a) == before  # nothing leaked or released on the caller's array


if __name__ == "__main__":  # print the digests (run from the tree whose frames are the reference)
    for p in sorted(BEFORE):
        print(p, _scene(p, RES[p]))
