"""One error style across the command line (issue 26): `error: WHAT` on one line, exit status 2, the same for the
same bad value in every command; a missing plan named once; an unknown agent with a suggestion; help text whose
`[...]` survives (no Rich markup) and shows its defaults."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from firenav.cli import app


def run(*args: str):
    return CliRunner().invoke(app, list(args))


def _error_line(res) -> str:
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1, res.output  # one line, no box, no usage block
    assert lines[0].startswith("error: "), res.output
    return lines[0]


def test_the_same_bad_coverage_reads_the_same_in_bench_and_episode(tmp_path) -> None:
    a = run("bench", "--coverage", "1.5", "--out", str(tmp_path / "b"))
    b = run("episode", "--coverage", "1.5", "--out", str(tmp_path / "e.gif"))
    assert a.exit_code == b.exit_code == 2
    assert _error_line(a) == _error_line(b) == "error: coverage must be in [0, 1], got 1.5"


def test_click_usage_errors_have_the_same_form() -> None:
    res = run("bench", "--no-such-option")
    assert res.exit_code == 2
    assert "No such option: --no-such-option" in _error_line(res) and "--help" in _error_line(res)


def test_a_missing_plan_file_is_named_once(tmp_path) -> None:
    missing = str(tmp_path / "nope.plan")
    for args in (("episode", "--scenario", missing, "--out", str(tmp_path / "x.gif")), ("plan", "show", missing)):
        res = run(*args, *(("--out", str(tmp_path / "x.png")) if args[0] == "plan" else ()))
        line = _error_line(res)
        assert line.count(missing) == 1, line
        assert "no such plan file" in line


def test_an_unknown_agent_gets_a_suggestion(tmp_path) -> None:
    res = run("episode", "--agent", "dstarlite", "--out", str(tmp_path / "x.gif"))
    assert res.exit_code == 2 and "did you mean 'dstar-lite'?" in _error_line(res)


@pytest.mark.parametrize("args", [["--help"], ["bench", "--help"]])
def test_help_is_plain_and_keeps_brackets_and_defaults(args) -> None:
    res = run(*args)
    assert res.exit_code == 0
    text = " ".join(res.output.split())
    assert "<bool>" not in text and "╭" not in text
    if args[0] == "bench":
        assert "pip install 'firenav[ray]'" in text  # Rich markup ate the [ray]
        assert "[default: 0.1,...,0.8]" in text and "[default: 100]" in text  # --coverage, --episodes


def test_the_license_is_an_spdx_string() -> None:
    """setuptools warned three times per install that a `license = {text = ...}` table is deprecated (PEP 639)."""
    import tomllib
    from pathlib import Path

    meta = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text(encoding="utf-8"))
    assert meta["project"]["license"] == "MIT"


def test_episode_gif_carries_its_title_and_legend(tmp_path) -> None:
    """`firenav episode` writes the same labelled frames as the demo: title bar, floor titles, legend (issue 26)."""
    import imageio.v3 as iio

    out = tmp_path / "ep.gif"
    res = run(
        "episode", "--scenario", "tiny", "--agent", "astar", "--coverage", "0.2", "--scale", "8", "--out", str(out)
    )
    assert res.exit_code == 0, res.output
    frames = iio.imread(out)
    from firenav.world.builtin import tiny_building

    b = tiny_building()
    raw_h = max(b.height * 8, 160)  # the map and the thermal panel beside it
    assert frames.shape[1] > raw_h + 26 + 18 + 20  # + title bar + floor titles + legend
    assert frames[0][:26].std() > 5 and frames[-1][:26].std() > 5  # text in the title bar
