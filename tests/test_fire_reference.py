"""The numba fire step against the readable numpy model of the same update rules (`firenav.fire.reference`).

The kernel indexes its arrays flat and unsigned so that LLVM vectorises it; the reference instead pads the
grid and shifts whole arrays, so an indexing mistake at a row, floor or grid edge shows up as a mismatch.
Both evaluate the same float32 expressions in the same order, so they must agree bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from firenav.fire import kernels as K
from firenav.fire.reference import reference_step
from firenav.fire.scenario import EpisodeSpec, FireScenario, init_fire
from firenav.world.builtin import paper_building, tiny_building
from firenav.world.cells import CellKind
from firenav.world.generator import generate_building


def _open_edges(building):
    """The same layout with its outer wall ring opened (floor), so the grid edge itself is open."""
    kind = building.kind.copy()
    for sl in (
        (slice(None), 0, slice(None)),
        (slice(None), -1, slice(None)),
        (slice(None), slice(None), 0),
        (slice(None), slice(None), -1),
    ):
        ring = kind[sl]
        ring[ring == CellKind.WALL] = CellKind.FLOOR
    return kind


@pytest.mark.parametrize("case", ["paper", "tiny", "generated-1-floor", "paper-open-edges", "paper-1.3m-cells"])
def test_fire_step_matches_numpy_reference(case):
    cell_area = 1.0
    if case in ("paper", "paper-1.3m-cells"):
        # 1.3 m cells: the burn per step (0.25 MW/m^2 x 1.69 m^2 x 1 s) is not a float32 value, so the kernel
        # takes its float64 fuel path rather than the float32 one
        cell_area = 1.69 if case == "paper-1.3m-cells" else 1.0
        b = paper_building()
        kind = b.kind
    elif case == "tiny":
        b = tiny_building()
        kind = b.kind
    elif case == "generated-1-floor":
        b = generate_building(seed=7, floors=1, height=15, width=23)
        kind = b.kind
    else:
        b = paper_building()
        kind = _open_edges(b)
    sc = FireScenario(coverage=0.6)
    spec = EpisodeSpec(start=tuple(b.starts[0]), target=tuple(b.targets[-1]), heading=0, seed=3, coverage=0.6)
    init = init_fire(kind, b.cell_m, spec, sc)
    nbr = K.neighbour_masks(kind)
    p = sc.params.as_array()
    fuel, burn, temp, smoke = init.fuel.copy(), init.burn.copy(), init.temp.copy(), init.smoke.copy()
    if not (burn == K.BURNING).any():  # make sure the step has fire to work on
        burn.reshape(-1)[np.flatnonzero(((nbr & K.M_SELF_OPEN) != 0).reshape(-1) & (fuel.reshape(-1) > 0))[:3]] = (
            K.BURNING
        )
    sb, st, ss = np.empty_like(burn), np.empty_like(temp), np.empty_like(smoke)
    cov = K.burning_fraction(kind, burn)
    for t in range(init.t0, init.t0 + 25):
        ref = reference_step(kind, nbr, fuel, burn, temp, smoke, init.key, t, 0.6, cell_area, p, cov)
        cov = K.fire_step_one(kind, nbr, fuel, burn, temp, smoke, sb, st, ss, init.key, t, 0.6, cell_area, p, cov)
        for name, a, r in zip(("fuel", "burn", "temp", "smoke"), (fuel, burn, temp, smoke), ref[:4], strict=True):
            np.testing.assert_array_equal(a, r, err_msg=f"{case}: {name} differs at fire step {t}")
        assert cov == pytest.approx(ref[4], abs=0)


def test_smoke_traces_are_flushed_and_static_maps_are_safe_to_change():
    b = paper_building()
    spec = EpisodeSpec(start=tuple(b.starts[0]), target=tuple(b.targets[0]), heading=0, seed=5, coverage=0.5)
    init = init_fire(b.kind, b.cell_m, spec, FireScenario(coverage=0.5))
    s = init.smoke
    assert ((s == 0) | (s >= K.SMOKE_FLOOR_PER_M)).all(), "no smoke traces (and no float32 denormals) below the floor"
    a = K.neighbour_masks(b.kind)
    a[:] = 0  # a caller changing its copy must not change what the next caller gets
    assert K.neighbour_masks(b.kind).any()
