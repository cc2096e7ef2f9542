"""`firenav assist`'s stream against hostile or careless input (issue 26): deep nesting, cells outside the plan, time
going backwards and thermal frames from anywhere each get an error object and the stream carries on; --speak and
--replay refuse bad places at start-up."""

from __future__ import annotations

import base64
import io
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from firenav.cli import app


def obs(t: float, **over) -> str:
    d = {"time_s": t, "position": {"floor": 0, "row": 2, "col": 2}, "heading": "E"}
    d.update(over)
    return json.dumps(d)


def run(lines: list[str], *args: str):
    res = CliRunner().invoke(
        app, ["assist", "--plan", "tiny", "--target", "0,1,5", *args], input="\n".join(lines) + "\n"
    )
    return res, [json.loads(x) for x in res.stdout.splitlines() if x.startswith("{")]


def test_deep_nesting_gets_an_error_object_and_the_stream_goes_on() -> None:
    deep = '{"time_s": 0, "position": ' + "[" * 3000 + "]" * 3000 + "}"  # ~6 KB
    assert len(deep) > 6000
    res, out = run([obs(0), deep, "[" * 5000, obs(1)])
    assert res.exit_code == 0, res.output
    assert len(out) == 4
    assert out[1]["error"] == "invalid_json" and out[1]["line"] == 2 and "nested deeper" in out[1]["message"]
    assert out[2]["error"] == "invalid_json" and out[2]["line"] == 3
    assert "cue" in out[3]  # the line after still gets its guidance


def test_cells_outside_the_plan_and_time_going_back_are_refused() -> None:
    res, out = run(
        [
            obs(0),
            obs(1, fire={"burning": [[0, 999, 999]]}),
            obs(2, fire={"temperatures": [[0, 1, 1, 80.0], [5, 1, 1, 90.0]]}),
            obs(3, position={"floor": 4, "row": 1, "col": 1}),
            obs(10),
            obs(4),
            obs(11, fire={"burning": [[0, 3, 3]]}),
        ]
    )
    assert res.exit_code == 0, res.output
    assert [o.get("error") for o in out] == [None, "invalid_observation", "invalid_observation", "invalid_observation",
                                             None, "invalid_observation", None]  # fmt: skip
    assert out[1]["field"] == "fire.burning.0" and "outside the plan" in out[1]["message"]
    assert out[2]["field"] == "fire.temperatures.1"
    assert out[3]["field"] == "position.floor"
    assert out[5]["field"] == "time_s" and "backwards" in out[5]["message"]


def _npy(frame: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, frame, allow_pickle=False)
    return buf.getvalue()


def test_thermal_frames_only_inline_or_under_the_given_folder(tmp_path) -> None:
    hot = np.full((8, 12), 400.0, np.float32)
    (tmp_path / "frames").mkdir()
    (tmp_path / "frames" / "f1.npy").write_bytes(_npy(hot))
    (tmp_path / "outside.npy").write_bytes(_npy(hot))
    inline = "data:application/x-npy;base64," + base64.b64encode(_npy(hot)).decode()
    lines = [
        obs(0, fire={"thermal_frame": "/etc/passwd"}),
        obs(1, fire={"thermal_frame": inline}),
    ]
    res, out = run(lines)
    assert out[0]["error"] == "invalid_observation" and out[0]["field"] == "fire.thermal_frame"
    assert "--thermal-dir" in out[0]["message"]
    assert "error" not in out[1]  # inline data needs no folder, and the frame is read
    assert any(h["kind"] == "hot gas" and h["temperature_c"] == 400 for h in out[1]["hazards"])
    lines = [
        obs(0, fire={"thermal_frame": "/etc/passwd"}),
        obs(1, fire={"thermal_frame": "../outside.npy"}),
        obs(2, fire={"thermal_frame": "f1.npy"}),
        obs(3, fire={"thermal_frame": str(tmp_path / "frames" / "f1.npy")}),
        obs(4, fire={"thermal_frame": "missing.npy"}),
    ]
    res, out = run(lines, "--thermal-dir", str(tmp_path / "frames"))
    assert res.exit_code == 0, res.output
    assert [o.get("field") for o in out] == [
        "fire.thermal_frame",
        "fire.thermal_frame",
        None,
        None,
        "fire.thermal_frame",
    ]
    assert "not under" in out[1]["message"] and "file not found" in out[4]["message"]
    for i in (2, 3):  # the accepted files are read: the hot frame raises the thermal camera's warning
        assert any(h["kind"] == "hot gas" and h["temperature_c"] == 400 for h in out[i]["hazards"]), out[i]


def test_speak_refuses_a_file_or_a_used_folder_at_start_up(tmp_path) -> None:
    f = tmp_path / "cue.wav"
    f.write_bytes(b"x")
    used = tmp_path / "used"
    used.mkdir()
    (used / "cue_00001.wav").write_bytes(b"x")
    for target, words in ((f, "is a file"), (used, "not empty")):
        res = CliRunner().invoke(app, ["assist", "--plan", "tiny", "--speak", str(target)], input=obs(0) + "\n")
        assert res.exit_code == 2, res.output
        assert words in res.output and res.stdout.strip() == ""  # refused before any line is read


def test_replay_of_a_missing_file_says_file_not_found(tmp_path) -> None:
    res = CliRunner().invoke(app, ["assist", "--plan", "tiny", "--replay", str(tmp_path / "nope.jsonl")])
    assert res.exit_code == 2
    assert "file not found" in res.output and "no record" not in res.output


@pytest.mark.parametrize("bad", ["{", "[" * 100])
def test_error_lines_are_json_objects(bad: str) -> None:
    res, out = run([bad])
    assert len(out) == 1 and out[0]["error"] == "invalid_json"


def test_bounded_json_loader() -> None:
    from firenav.io import MAX_JSON_DEPTH, JSONDepthError, loads_bounded

    assert loads_bounded('{"a": [[1, "]]]["], {"b": "{{{"}]}') == {"a": [[1, "]]]["], {"b": "{{{"}]}
    ok = "[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH
    assert loads_bounded(ok) is not None
    for bad in ("[" * (MAX_JSON_DEPTH + 1) + "]" * (MAX_JSON_DEPTH + 1), "[" * 5000, "{" * 200):
        with pytest.raises(JSONDepthError, match="nested deeper"):
            loads_bounded(bad)
    with pytest.raises(json.JSONDecodeError):  # shallow broken JSON keeps the parser's message and column
        loads_bounded("{not json")
