"""`firenav plan` commands and the plan drawing helpers."""

from __future__ import annotations

import numpy as np
from typer.testing import CliRunner

from firenav.cli import app
from firenav.world.builtin import tiny_building
from firenav.world.cells import CellKind
from firenav.world.draw import PALETTE, START_INDEX, TARGET_INDEX, plan_image, save_plan_png
from firenav.world.plan_format import load_plan

runner = CliRunner()

GOOD = """\
firenav-plan 1
name: two-rooms
floor 0
#########
#A..D.T.#
#.F.#..T#
#########
"""


def test_plan_help_lists_commands() -> None:
    res = runner.invoke(app, ["plan", "--help"])
    assert res.exit_code == 0
    for cmd in ("check", "generate", "show"):
        assert cmd in res.output


def test_check_ok(tmp_path) -> None:
    p = tmp_path / "good.plan"
    p.write_text(GOOD)
    res = runner.invoke(app, ["plan", "check", str(p)])
    assert res.exit_code == 0, res.output
    assert "name: two-rooms" in res.stdout and "targets: 2" in res.stdout


def test_check_builtin_paper() -> None:
    res = runner.invoke(app, ["plan", "check", "paper"])
    assert res.exit_code == 0, res.output
    assert "floors: 3" in res.stdout


def test_check_bad_prints_error(tmp_path) -> None:
    p = tmp_path / "bad.plan"
    p.write_text(GOOD.replace("#.F.#..T#", "#.F.#.QT#"))
    res = runner.invoke(app, ["plan", "check", str(p)])
    assert res.exit_code == 1
    assert f"{p}:6:7: unknown symbol 'Q'" in res.stderr
    assert res.stdout == ""


def test_check_missing_file(tmp_path) -> None:
    p = tmp_path / "missing.plan"
    res = runner.invoke(app, ["plan", "check", str(p)])
    assert res.exit_code == 1
    assert str(p) in res.stderr


def test_generate_writes_a_plan_that_checks(tmp_path) -> None:
    out = tmp_path / "sub" / "gen.plan"
    res = runner.invoke(
        app,
        [
            "plan",
            "generate",
            "--seed",
            "5",
            "--floors",
            "2",
            "--height",
            "15",
            "--width",
            "27",
            "--furniture-density",
            "0.1",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    assert out.exists() and not list(out.parent.glob(".*tmp*"))
    b = load_plan(out)
    assert b.shape == (2, 15, 27)
    assert runner.invoke(app, ["plan", "check", str(out)]).exit_code == 0


def test_generate_bad_size(tmp_path) -> None:
    out = tmp_path / "gen.plan"
    res = runner.invoke(app, ["plan", "generate", "--seed", "1", "--height", "5", "--out", str(out)])
    assert res.exit_code == 1
    assert "height" in res.stderr
    assert not out.exists()


def test_show_writes_png(tmp_path) -> None:
    out = tmp_path / "paper.png"
    res = runner.invoke(app, ["plan", "show", "paper", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = runner.invoke(app, ["plan", "show", str(tmp_path / "nope.plan"), "--out", str(out)])
    assert bad.exit_code == 1 and "nope.plan" in bad.stderr


def test_plan_image_layout_and_colours() -> None:
    b = tiny_building()
    img = plan_image(b, scale=3)
    assert img.dtype == np.uint8 and img.shape == (7 * 3, 12 * 3, 3)
    cell = lambda r, c: img[r * 3 + 1, c * 3 + 1]  # noqa: E731
    assert (cell(0, 0) == PALETTE[CellKind.WALL]).all()
    f, r, c = b.targets[0]
    assert (cell(r, c) == PALETTE[TARGET_INDEX]).all()
    f, r, c = b.starts[0]
    assert (cell(r, c) == PALETTE[START_INDEX]).all()
    from firenav.world.builtin import paper_building

    p = paper_building()
    big = plan_image(p, scale=2, gap=1)
    assert big.shape == (p.height * 2, (p.num_floors * p.width + p.num_floors - 1) * 2, 3)


def test_save_plan_png(tmp_path) -> None:
    out = save_plan_png(tiny_building(), tmp_path / "tiny.png", title="tiny")
    assert out.read_bytes()[:4] == b"\x89PNG"
