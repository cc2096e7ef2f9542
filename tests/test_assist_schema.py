"""The assistant's message schemas: bad input is named, the stream carries on, JSON Schemas are exported."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from pydantic import ValidationError

from firenav.assist.schema import ErrorReport, Guidance, Observation, json_schemas, parse_observation_line

ROOT = Path(__file__).resolve().parents[1]


def good(**over):
    d = {"time_s": 1.0, "position": {"floor": 0, "row": 2, "col": 3}, "heading": "E", "air_remaining": 0.8}
    d.update(over)
    return d


def test_good_observation_round_trips() -> None:
    o = Observation.model_validate(
        good(
            fire={"burning": [[0, 1, 1]], "temperatures": [[0, 1, 2, 120.5]], "view": {"fov_deg": 90}}, request="repeat"
        )
    )
    assert o.fire.burning == [(0, 1, 1)] and o.fire.temperatures == [(0, 1, 2, 120.5)]
    assert Observation.model_validate_json(o.model_dump_json()) == o
    metric = Observation.model_validate(good(position={"floor": 1, "x_m": 3.5, "y_m": 2.0, "uncertainty_m": 2}))
    assert metric.position.x_m == 3.5


@pytest.mark.parametrize(
    "data, field",
    [
        (good(position={"floor": 0, "row": 1}), "position"),
        (good(position={"floor": 0, "row": 1, "col": 1, "x_m": 1.0, "y_m": 1.0}), "position"),
        (good(position={"floor": 0, "row": "one", "col": 1}), "position.row"),
        (good(position={"floor": -1, "row": 1, "col": 1}), "position.floor"),
        (good(position={"floor": 0, "row": 1, "col": 1, "uncertainty_m": -2}), "position.uncertainty_m"),
        (good(air_remaining=1.5), "air_remaining"),
        (good(time_s=-1), "time_s"),
        (good(heading="up"), "heading"),
        (good(request="sing"), "request"),
        (good(fire={"burning": [[0, 1]]}), "fire.burning.0"),
        (good(fire={"temperatures": [[0, 1, 1, 5000]]}), "fire.temperatures.0.3"),
        (good(extra_field=1), "extra_field"),
        ({"position": {"floor": 0, "row": 1, "col": 1}}, "time_s"),
    ],
)
def test_bad_observations_name_the_field(data: dict, field: str) -> None:
    with pytest.raises(ValidationError):
        Observation.model_validate(data)
    rep = parse_observation_line(json.dumps(data), line=7)
    assert isinstance(rep, ErrorReport) and rep.error == "invalid_observation" and rep.line == 7
    assert rep.field is not None and rep.field.startswith(field), rep
    assert field.split(".")[0] in rep.message


def test_bad_json_and_non_objects() -> None:
    rep = parse_observation_line("{not json", line=3)
    assert isinstance(rep, ErrorReport) and rep.error == "invalid_json" and "column" in rep.message
    rep = parse_observation_line("[1, 2]", line=4)
    assert isinstance(rep, ErrorReport) and "JSON object" in rep.message


def test_json_schemas_document_every_message() -> None:
    s = json_schemas()
    assert set(s) == {"version", "observation", "guidance", "error"}
    props = s["observation"]["properties"]
    assert {"time_s", "position", "heading", "air_remaining", "fire", "request"} <= set(props)
    g = s["guidance"]["properties"]
    for key in ("cue", "step", "spoken", "reason", "route", "exit_route", "time_to_exit_s", "air_margin_s", "alarm"):
        assert key in g and (g[key].get("description") or key in ("cue", "step", "route", "exit_route"))
    assert Guidance.model_fields["new"].description


def _run_cli(args: list[str], stdin: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ, NUMBA_CACHE_DIR=os.environ.get("NUMBA_CACHE_DIR", str(Path.home() / ".cache/firenav-tests")))
    return subprocess.run(
        [sys.executable, "-m", "firenav.cli", "assist", *args],
        input=stdin,
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=timeout,
    )


def test_cli_stream_keeps_going_after_bad_lines() -> None:
    lines = [
        json.dumps(good(position={"floor": 0, "row": 2, "col": 1}, time_s=0)),
        "garbage",
        json.dumps(good(position={"floor": 0, "row": 99, "col": 1}, time_s=1)),
        json.dumps(good(position={"floor": 0, "row": 0, "col": 0}, time_s=2)),
        json.dumps(good(position={"floor": 0, "row": "x", "col": 1}, time_s=3)),
        json.dumps(good(position={"floor": 0, "row": 2, "col": 2}, time_s=4)),
    ]
    res = _run_cli(["--plan", "tiny", "--target", "0,1,5"], "\n".join(lines) + "\n")
    assert res.returncode == 0, res.stderr
    out = [json.loads(x) for x in res.stdout.splitlines()]
    assert len(out) == 6
    assert out[0]["cue"] == "forward" and out[0]["new"] and out[0]["route"][-1] == [0, 1, 5]
    assert out[1]["error"] == "invalid_json" and out[1]["line"] == 2
    assert out[2]["position"]["status"] == "off_map" and out[2]["confidence"] == "lost"
    assert out[3]["position"]["status"] == "in_wall"
    assert out[4]["error"] == "invalid_observation" and out[4]["field"] == "position.row"
    assert out[5]["position"]["status"] == "ok" and out[5]["cue"] in ("forward", "turn left", "turn right")


def test_cli_rejects_bad_arguments() -> None:
    from typer.testing import CliRunner

    from firenav.cli import app

    runner = CliRunner()
    cases = (
        (["--plan", "no-such-plan"], "no-such-plan"),
        (["--plan", "tiny", "--target", "0,1"], "FLOOR,ROW,COL"),
        (["--plan", "tiny", "--policy", "oracle", "--target", "0,1,5"], "future"),
        (["--plan", "tiny", "--knowledge", "future"], "knowledge"),
    )
    for args, words in cases:
        res = runner.invoke(app, ["assist", *args], input="")
        assert res.exit_code != 0, args
        assert words in res.output, (args, res.output)
