"""Plan text format: parsing, every error case with its position, round trips, validation of Buildings."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from firenav.world.building import Building
from firenav.world.builtin import builtin_names, paper_building, resolve_scenario, tiny_building
from firenav.world.cells import CellKind
from firenav.world.generator import generate_building
from firenav.world.plan_format import PlanError, load_plan, parse_plan
from firenav.world.validate import validate_building

SRC = "plans/x.plan"

EXAMPLE = """\
firenav-plan 1
name: tiny-house
cell_m: 1.0
floor 0
#######
#A..^.#
#.F.D.T
#######
floor 1
#######
#T..v.#
#.F.D.#
#######
"""


def lines_of(text: str) -> list[str]:
    return text.rstrip("\n").split("\n")


def with_lines(replace: dict[int, str] | None = None, drop: tuple[int, ...] = (), base: str = EXAMPLE) -> str:
    """EXAMPLE with 1-based lines replaced or dropped."""
    out = []
    for i, ln in enumerate(lines_of(base), start=1):
        if i in drop:
            continue
        out.append((replace or {}).get(i, ln))
    return "\n".join(out) + "\n"


def expect_error(text: str, line: int | None, column: int | None, *needles: str) -> PlanError:
    with pytest.raises(PlanError) as info:
        parse_plan(text, source=SRC)
    err = info.value
    assert err.path == SRC
    assert (err.line, err.column) == (line, column), str(err)
    prefix = SRC + (f":{line}" if line is not None else "") + (f":{column}" if column is not None else "") + ": "
    assert str(err).startswith(prefix), str(err)
    for needle in needles:
        assert needle in err.reason, str(err)
    return err


# --- accepted plans -----------------------------------------------------------------------------------------


def test_parse_example_two_floors() -> None:
    b = parse_plan(EXAMPLE, source=SRC)
    assert b.shape == (2, 4, 7)
    assert b.name == "tiny-house"
    assert b.cell_m == 1.0
    assert list(b.header.items()) == [("name", "tiny-house"), ("cell_m", "1.0")]
    assert b.kind[0, 1, 4] == CellKind.STAIRS_UP and b.kind[1, 1, 4] == CellKind.STAIRS_DOWN
    assert b.kind[0, 2, 2] == CellKind.FURNITURE and b.kind[0, 2, 4] == CellKind.DOOR
    assert b.kind[0, 2, 6] == CellKind.FLOOR  # 'T' is a floor cell
    assert b.targets.tolist() == [[0, 2, 6], [1, 1, 1]]
    assert b.starts.tolist() == [[0, 1, 1]]
    assert b.kind[0, 0].tolist() == [CellKind.WALL] * 7


def test_extra_header_keys_kept_in_order_and_cell_m_parsed() -> None:
    text = with_lines({2: "author: someone: with colons", 3: "cell_m: 0.5"})
    text = text.replace("author: someone: with colons\n", "author: someone: with colons\nname: h\n")
    b = parse_plan(text)
    assert list(b.header) == ["author", "name", "cell_m"]
    assert b.header["author"] == "someone: with colons"
    assert b.cell_m == 0.5 and b.name == "h"


def test_defaults_crlf_and_trailing_blank_lines() -> None:
    text = with_lines(drop=(2, 3)).replace("\n", "\r\n") + "\r\n\r\n\n"
    b = parse_plan(text, source="dir/house.plan")
    assert b.cell_m == 1.0
    assert b.name == "house"  # default name: file stem
    assert parse_plan(with_lines(drop=(2, 3))).name == "building"


def test_blank_lines_between_floors_are_ok() -> None:
    text = EXAMPLE.replace("#######\nfloor 1", "#######\n\nfloor 1")
    assert parse_plan(text).shape == (2, 4, 7)


def test_load_plan_reads_file(tmp_path) -> None:
    p = tmp_path / "house.plan"
    p.write_text(EXAMPLE)
    b = load_plan(p)
    assert b.name == "tiny-house" and b.shape == (2, 4, 7)


# --- errors -------------------------------------------------------------------------------------------------


def test_error_empty_text() -> None:
    expect_error("", 1, None, "empty plan")


def test_error_missing_magic() -> None:
    expect_error(with_lines(drop=(1,)), 1, None, "bad first line", "firenav-plan 1")


def test_error_bad_magic_version() -> None:
    expect_error(with_lines({1: "firenav-plan 2"}), 1, None, "unsupported plan version '2'")


def test_error_header_without_colon() -> None:
    expect_error(with_lines({2: "name tiny-house"}), 2, None, "bad header line", "key: value")


def test_error_header_empty_key() -> None:
    expect_error(with_lines({2: ": tiny-house"}), 2, 1, "empty key")


def test_error_header_duplicate_key() -> None:
    expect_error(with_lines({3: "name: again"}), 3, 1, "duplicate header key 'name'")


@pytest.mark.parametrize("value", ["abc", "-1", "0", "nan", "inf"])
def test_error_bad_cell_m(value: str) -> None:
    expect_error(with_lines({3: f"cell_m: {value}"}), 3, 9, "bad cell_m", "positive")


def test_error_grid_before_floor_line() -> None:
    expect_error(with_lines(drop=(4,)), 4, None, "before any floor line", "floor 0")


def test_error_no_floor_at_all() -> None:
    expect_error("firenav-plan 1\nname: x\n", 2, None, "missing floor line")


def test_error_floor_numbers_out_of_order() -> None:
    expect_error(with_lines({9: "floor 2"}), 9, None, "out of order", "expected 'floor 1'", "'floor 2'")


def test_error_first_floor_not_zero() -> None:
    expect_error(with_lines({4: "floor 1"}), 4, None, "out of order", "expected 'floor 0'")


def test_error_bad_floor_number() -> None:
    expect_error(with_lines({9: "floor one"}), 9, None, "bad floor line")


def test_error_unknown_symbol() -> None:
    err = expect_error(with_lines({7: "#.F.DQT"}), 7, 6, "unknown symbol 'Q'")
    assert "(legend: # . D F ^ v E T A W)" in str(err)


def test_error_ragged_row_short_and_long() -> None:
    expect_error(with_lines({6: "#A..^."}), 6, 7, "ragged row", "width 6", "has 7")
    expect_error(with_lines({11: "#T..v.##"}), 11, 8, "ragged row", "width 8")


def test_error_floor_height_differs() -> None:
    expect_error(with_lines(drop=(12,)), 9, None, "floor 1 is 3x7", "floor 0 is 4x7", "same size")


def test_error_floor_width_differs() -> None:
    text = "\n".join(lines_of(EXAMPLE)[:9] + ["#" * 8, "#T..v..#", "#......#", "#" * 8]) + "\n"
    expect_error(text, 9, None, "floor 1 is 4x8", "floor 0 is 4x7")


def test_error_empty_floor() -> None:
    text = EXAMPLE.replace("floor 1\n", "floor 1\nfloor 2\n")
    expect_error(text, 9, None, "empty floor 1")
    expect_error("firenav-plan 1\nfloor 0\n", 2, None, "empty floor 0")


def test_error_blank_line_inside_grid() -> None:
    text = EXAMPLE.replace("#A..^.#\n", "#A..^.#\n\n")
    expect_error(text, 7, None, "blank line inside the grid of floor 0")


def test_error_up_stairs_without_down_above() -> None:
    expect_error(with_lines({11: "#T....#"}), 6, 5, "unpaired stairs", "'^' on floor 0", "no 'v'")


def test_error_down_stairs_without_up_below() -> None:
    expect_error(with_lines({6: "#A....#"}), 11, 5, "unpaired stairs", "'v' on floor 1", "no '^'")


def test_error_up_stairs_on_top_floor() -> None:
    expect_error(with_lines({11: "#T..v^#"}), 11, 6, "'^' on the top floor")


def test_error_down_stairs_on_floor_zero() -> None:
    expect_error(with_lines({7: "#.FvD.T"}), 7, 4, "'v' on floor 0")


def test_error_no_walkable_cell() -> None:
    expect_error("firenav-plan 1\nfloor 0\n###\n#F#\n###\n", 2, None, "no walkable cell")


def test_error_no_targets() -> None:
    expect_error(with_lines({7: "#.F.D.#", 11: "#...v.#"}), 4, None, "no target candidates")


def test_error_no_starts() -> None:
    expect_error(with_lines({6: "#...^.#"}), 4, None, "no start candidates")


def test_error_no_target_reachable() -> None:
    text = "firenav-plan 1\nname: cut\nfloor 0\n#######\n#A.#T.#\n#..#..#\n#######\n"
    expect_error(text, 5, 5, "no target reachable from any start")


def test_furniture_jump_counts_as_reachable() -> None:
    text = "firenav-plan 1\nfloor 0\n#######\n#A.F.T#\n#######\n"
    assert len(parse_plan(text).targets) == 1


def test_load_plan_missing_and_directory(tmp_path) -> None:
    missing = tmp_path / "nope.plan"
    with pytest.raises(PlanError) as info:
        load_plan(missing)
    assert str(info.value) == f"{missing}: no such plan file"
    with pytest.raises(PlanError) as info:
        load_plan(tmp_path)
    assert str(tmp_path) in str(info.value) and "directory" in str(info.value)


def test_load_plan_error_names_the_file(tmp_path) -> None:
    p = tmp_path / "bad.plan"
    p.write_text(with_lines({7: "#.F.DQT"}))
    with pytest.raises(PlanError, match=r"bad\.plan:7:6: unknown symbol 'Q'"):
        load_plan(p)


def test_plan_error_is_value_error_and_picklable() -> None:
    err = PlanError("a.plan", 3, None, "oops")
    assert isinstance(err, ValueError) and str(err) == "a.plan:3: oops"
    again = pickle.loads(pickle.dumps(err))
    assert (again.path, again.line, again.column, again.reason) == ("a.plan", 3, None, "oops")
    assert str(PlanError("a.plan", None, None, "x")) == "a.plan: x"


# --- validate_building on in-memory buildings ----------------------------------------------------------------


def _box() -> np.ndarray:
    kind = np.full((1, 4, 6), CellKind.WALL, dtype=np.uint8)
    kind[0, 1:3, 1:5] = CellKind.FLOOR
    return kind


def test_validate_ok_and_positions_follow_to_text() -> None:
    kind = _box()
    kind[0, 2, 2] = CellKind.FURNITURE
    b = Building(kind=kind, targets=[(0, 2, 2)], starts=[(0, 1, 1)], name="box", header={"extra": "1"})
    with pytest.raises(PlanError) as info:
        validate_building(b, source="mem")
    err = info.value
    assert err.path == "mem" and "FURNITURE" in err.reason
    rendered = b.to_text().split("\n")
    assert rendered[err.line - 1][err.column - 1] == "T"  # the error points at that cell in to_text()
    validate_building(Building(kind=_box(), targets=[(0, 2, 4)], starts=[(0, 1, 1)]))


@pytest.mark.parametrize(
    ("targets", "starts", "needle"),
    [
        ([(0, 5, 1)], [(0, 1, 1)], "outside"),
        ([(0, 0, 0)], [(0, 1, 1)], "WALL"),
        ([(0, 1, 2), (0, 1, 2)], [(0, 1, 1)], "duplicate target"),
        ([(0, 1, 1)], [(0, 1, 1)], "both a target and a start"),
        ([], [(0, 1, 1)], "no target candidates"),
        ([(0, 1, 2)], [], "no start candidates"),
    ],
)
def test_validate_marker_errors(targets, starts, needle) -> None:
    b = Building(kind=_box(), targets=targets, starts=starts)
    with pytest.raises(PlanError, match=needle):
        validate_building(b)


def test_validate_stairs_in_memory() -> None:
    kind = np.repeat(_box(), 2, axis=0)
    kind[0, 1, 3] = CellKind.STAIRS_UP
    b = Building(kind=kind.copy(), targets=[(1, 2, 4)], starts=[(0, 1, 1)])
    with pytest.raises(PlanError, match="unpaired stairs") as info:
        validate_building(b)
    assert b.to_text().split("\n")[info.value.line - 1][info.value.column - 1] == "^"
    kind[1, 1, 3] = CellKind.STAIRS_DOWN
    validate_building(Building(kind=kind, targets=[(1, 2, 4)], starts=[(0, 1, 1)]))


# --- round trips ---------------------------------------------------------------------------------------------


def assert_same(a: Building, b: Building) -> None:
    assert np.array_equal(a.kind, b.kind)
    assert np.array_equal(a.targets, b.targets)
    assert np.array_equal(a.starts, b.starts)
    assert a.name == b.name and a.cell_m == b.cell_m
    assert list(a.header.items()) == list(b.header.items())


@pytest.mark.parametrize("name", ["tiny", "paper"])
def test_round_trip_builtin(name: str) -> None:
    b = resolve_scenario(name)
    again = parse_plan(b.to_text())
    assert_same(b, again)
    assert again.to_text() == b.to_text()


def test_round_trip_example_and_generated() -> None:
    b = parse_plan(EXAMPLE)
    assert_same(b, parse_plan(b.to_text()))
    assert b.to_text() == EXAMPLE
    for seed in range(5):
        g = generate_building(seed, floors=2, height=15, width=27)
        assert_same(g, parse_plan(g.to_text()))


def test_cell_m_normalised_for_round_trip() -> None:
    b = parse_plan(with_lines({3: "cell_m: 2"}))
    assert b.header["cell_m"] == "2.0"
    assert_same(b, parse_plan(b.to_text()))


# --- built-in buildings --------------------------------------------------------------------------------------


def test_builtin_names_and_resolve(tmp_path) -> None:
    assert {"paper", "tiny"} <= set(builtin_names())
    assert resolve_scenario("paper") is paper_building()
    p = tmp_path / "h.plan"
    p.write_text(EXAMPLE)
    assert resolve_scenario(str(p)).name == "tiny-house"
    with pytest.raises(PlanError, match="unknown scenario") as info:
        resolve_scenario("no-such-building")
    assert info.value.path == "no-such-building" and "paper" in info.value.reason


def test_paper_building_is_a_building() -> None:
    b = paper_building()
    assert b.name == "paper"
    assert b.header["source"].startswith("generated by firenav.world.generator seed=")
    assert b.num_floors >= 3
    assert b.kind.size <= 3000
    per_floor = np.bincount(b.targets[:, 0], minlength=b.num_floors)
    assert len(b.targets) >= 100 and (per_floor >= 25).all()
    assert len({tuple(t) for t in b.targets.tolist()}) == len(b.targets)
    assert b.count(CellKind.FURNITURE) > 0 and b.count(CellKind.DOOR) > 0 and b.count(CellKind.WINDOW) > 0
    assert b.count(CellKind.EXIT) > 0 and (b.kind[1:] != CellKind.EXIT).all()
    up = b.kind == CellKind.STAIRS_UP
    down = b.kind == CellKind.STAIRS_DOWN
    for k in range(b.num_floors - 1):
        assert up[k].any() and np.array_equal(up[k], down[k + 1])
    assert (b.starts[:, 0] == 0).all()
    validate_building(b)


def test_tiny_building() -> None:
    b = tiny_building()
    assert b.shape == (1, 7, 12)
    assert b.count(CellKind.DOOR) == 1 and b.count(CellKind.FURNITURE) >= 3
    assert len(b.targets) >= 5 and len(b.starts) >= 2
