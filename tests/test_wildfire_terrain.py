"""Terrain files, generator and their errors."""

from __future__ import annotations

import numpy as np
import pytest

from firenav.wildfire.fuels import BRUSH, FUEL_MODELS, NON_BURNABLE, SHORT_GRASS, TALL_GRASS
from firenav.wildfire.generator import generate_terrain
from firenav.wildfire.terrain import load_terrain, parse_terrain
from firenav.world.cells import CellKind
from firenav.world.geodesic import UNREACHABLE, distance_field
from firenav.world.plan_format import PlanError

SMALL = """firenav-terrain 1
name: creek
cell_m: 4.0
layout
A..V.==
~~~.X.S
R..P...
elevation
1 2 3 4 5 6 7
0 0 0 1 2 3 4
9 8 7 6 5 4 3
fuel
gGGbg--
---ggg-
-hhttgg
"""


def test_text_round_trip_and_mapping():
    t = parse_terrain(SMALL, "creek.terrain")
    assert t.name == "creek" and t.cell_m == 4.0 and t.shape == (3, 7)
    k = t.building.kind[0]
    assert k[1, 0] == CellKind.WALL and t.water[1, 0] and k[2, 0] == CellKind.WALL and not t.water[2, 0]
    assert k[0, 3] == CellKind.FURNITURE and t.fuel[0, 3] == BRUSH  # dense vegetation keeps its fuel
    assert k[1, 4] == CellKind.FURNITURE and t.fuel[1, 4] == NON_BURNABLE  # fire break
    assert t.road[0, 5] and t.fuel[1, 6] == NON_BURNABLE and t.safety[1, 6]  # safety zone is cleared
    assert t.fuel[0, 0] == SHORT_GRASS and t.fuel[0, 1] == TALL_GRASS
    assert t.elevation[2, 0] == 9.0
    assert {tuple(x) for x in t.building.targets} == {(0, 1, 6), (0, 2, 3)}
    assert [tuple(x) for x in t.building.starts] == [(0, 0, 0)]
    again = parse_terrain(t.to_text())
    assert again.to_text() == t.to_text()
    assert np.array_equal(again.fuel, t.fuel) and np.array_equal(again.water, t.water)


@pytest.mark.parametrize(
    "text, line, col, words",
    [
        ("firenav-plan 1\n", 1, 1, "first line"),
        (SMALL.replace("A..V.==", "A..Q.=="), 5, 4, "unknown layout symbol 'Q'"),
        (SMALL.replace("~~~.X.S", "~~~.X."), 6, 7, "6 cells, expected 7"),
        (SMALL.replace("0 0 0 1 2 3 4", "0 0 x 1 2 3 4"), 10, 5, "'x' is not a number"),
        (SMALL.replace("0 0 0 1 2 3 4", "0 0 0 1 2 3"), 10, 1, "6 values, expected 7"),
        (SMALL.replace("---ggg-", "---gZg-"), 14, 5, "unknown fuel symbol 'Z'"),
        (SMALL.replace("cell_m: 4.0", "cell_m: -1"), 3, 1, "cell_m must be > 0"),
        (SMALL.replace("S\nR..P", ".\nR...").replace("A..V", "A..V"), None, None, "no safety zone"),
    ],
)
def test_errors_name_line_and_column(text, line, col, words):
    with pytest.raises(PlanError) as e:
        parse_terrain(text, "bad.terrain")
    assert words in e.value.reason
    assert e.value.path == "bad.terrain"
    if line is not None:
        assert e.value.line == line and e.value.column == col


def test_vegetation_needs_fuel_and_targets_need_a_way():
    with pytest.raises(PlanError, match="dense vegetation"):
        parse_terrain(SMALL.replace("gGGbg--", "gGG-g--"), "v.terrain")
    walled = SMALL.replace("A..V.==", "A~~V.==").replace("~~~.X.S", "~~~.X.S").replace("R..P...", "R~.P...")
    with pytest.raises(PlanError, match="reachable"):
        parse_terrain(walled.replace("R~.P", "~~.P"), "w.terrain")


def test_array_files(tmp_path):
    rng = np.random.default_rng(0)
    dem = rng.uniform(0, 50, (3, 7)).astype(np.float32)
    np.save(tmp_path / "dem.npy", dem)
    fuel_codes = np.array([[1, 3, 3, 6, 1, 0, 0], [0, 0, 0, 1, 1, 1, 0], [0, 9, 9, 8, 8, 1, 1]])
    np.save(tmp_path / "fuel.npy", fuel_codes)
    head, rest = SMALL.split("elevation\n")
    layout_only = head + "\n"
    text = layout_only.replace("cell_m: 4.0", "cell_m: 4.0\nelevation_file: dem.npy\nfuel_file: fuel.npy")
    (tmp_path / "a.terrain").write_text(text)
    t = load_terrain(tmp_path / "a.terrain")
    assert np.allclose(t.elevation, dem)
    assert t.fuel[2, 1] == 9 and FUEL_MODELS[int(t.fuel[2, 1])].code == "FM9"  # standard numbers
    # PNG elevation: grey level x scale + offset
    import imageio.v3 as iio

    iio.imwrite(tmp_path / "dem.png", (np.arange(21).reshape(3, 7) * 10).astype(np.uint8))
    png = text.replace(
        "elevation_file: dem.npy", "elevation_file: dem.png\nelevation_scale_m: 0.5\nelevation_offset_m: 100"
    )
    (tmp_path / "b.terrain").write_text(png)
    assert load_terrain(tmp_path / "b.terrain").elevation[2, 6] == pytest.approx(100 + 0.5 * 200)
    good = fuel_codes.copy()
    good[0, 1:4] = (4, 102, 145)  # chaparral, GR2, SH5: every standard model
    np.save(tmp_path / "fuel.npy", good)
    assert list(load_terrain(tmp_path / "a.terrain").fuel[0, 1:4]) == [4, 102, 145]
    bad = fuel_codes.copy()
    bad[1, 2] = 14  # not a standard number
    np.save(tmp_path / "fuel.npy", bad)
    with pytest.raises(PlanError, match=r"fuel model 14 at row 1, column 2"):
        load_terrain(tmp_path / "a.terrain")
    np.save(tmp_path / "dem.npy", dem[:2])
    with pytest.raises(PlanError, match=r"shape \(2, 7\)"):
        load_terrain(tmp_path / "a.terrain")
    with pytest.raises(PlanError, match="cannot read"):
        load_terrain(tmp_path / "missing.terrain")


def test_generator_is_deterministic_and_navigable():
    a, b, c = generate_terrain(3), generate_terrain(3, height=48), generate_terrain(4)
    assert a.to_text() == b.to_text() and a.to_text() != c.to_text()
    for t in (a, c):
        g = t.layout_grid()
        for sym in "=~VSPA":
            assert (g == sym).any(), sym
        assert t.elevation.max() - t.elevation.min() == pytest.approx(40.0, rel=1e-3)
        d = distance_field(t.building.kind, t.building.starts)
        reach = d[tuple(t.building.targets.T)] < UNREACHABLE
        assert reach.mean() >= 0.8  # nearly every target reachable from a crew start
        assert parse_terrain(t.to_text()).to_text() == t.to_text()
    with pytest.raises(ValueError, match="16 x 16"):
        generate_terrain(0, height=8)


def test_fuel_rows_of_model_codes_round_trip():
    """Any standard model in a fuel section, as space-separated codes or numbers; to_text writes codes back."""
    rows = ["GR2 GR2 SH5 TL3 FM4 -   -", "NB0 NB0 NB0 102 1   fm1 0", "0   FM9 FM9 FM8 FM8 GR2 GR2"]
    text = SMALL.split("fuel\n")[0] + "fuel\n" + "\n".join(rows) + "\n"
    text = text.replace(" -   -", " NB0 NB0")
    t = parse_terrain(text)
    assert list(t.fuel[0, :5]) == [102, 102, 145, 183, 4] and t.fuel[1, 3] == 102 and t.fuel[1, 5] == 1
    again = parse_terrain(t.to_text())
    assert np.array_equal(again.fuel, t.fuel)
    with pytest.raises(PlanError, match=r"unknown fuel model code 'GRX'") as e:
        parse_terrain(text.replace("GR2 GR2 SH5", "GR2 GRX SH5"))
    assert (e.value.line, e.value.column) == (13, 5)
    with pytest.raises(PlanError, match="fuel row has 6 models, expected 7"):
        parse_terrain(text.replace("GR2 GR2 SH5", "GR2 SH5"))
