"""The live `firenav assist --plan none` (issue 29): observations carry the helmet's frames, the assistant guides
from the map it has built from them so far.

- A recorded episode (`firenav assist record`) fed to the live command gets, line for line, the guidance the
  evaluation's `MapAssistant` gives the same episode driven directly with the env's frames (float32 depth: a
  lossless stream; thermal frames: the live assistant runs the segmenter as the `detections` sensor does).
- With uint16 millimetre depth (what the recorder sends by default) the live guidance equals the in-loop guidance
  of the recording (the stream is what the assistant read).
- Under --plan none a line without frames gets an error naming `frames.depth` and the line; the stream goes on.
- Old streams (no frames) still parse; a plan-given stream ignores frames.
"""

from __future__ import annotations

import base64
import json
import zlib

import numpy as np
import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

from firenav.assist.evaluate import EvalConfig, certified_specs, load_plan, map_env, run_episode
from firenav.assist.record import encode_depth, record_episode
from firenav.assist.schema import FrameData, HelmetFrames, Observation, parse_observation_line
from firenav.cli import app

PLAN, STEPS = "office", 40
CFG = EvalConfig(person="unfamiliar", plans=(PLAN,), max_steps=STEPS)


def _record(**kw) -> tuple[list[str], list[str], dict]:
    lines: list[str] = []
    said: list[str] = []
    rec = record_episode(PLAN, lines.append, coverage=0.1, episode=0, cfg=CFG, on_guidance=lambda g: said.append(
        g.model_dump_json()), **kw)  # fmt: skip
    return lines, said, rec


def _live(lines: list[str], rec: dict, *extra: str) -> list[dict]:
    args = ["assist", "--plan", "none", "--grid", ",".join(map(str, rec["grid"])), "--cell-m", str(rec["cell_m"])]
    args += ["--target", ",".join(map(str, rec["target"])), "--policy", rec["policy"], *extra]
    res = CliRunner().invoke(app, args, input="".join(x + "\n" for x in lines))
    assert res.exit_code == 0, res.output
    return [json.loads(x) for x in res.stdout.splitlines() if x.startswith("{")]


@pytest.fixture(scope="module")
def exact():
    """An office episode recorded with float32 depth and thermal frames, and the same episode's guidance from the
    evaluation's MapAssistant driven directly (`run_episode` on the env's depth and detections)."""
    lines, said, rec = _record(labels="thermal", depth="float32")
    building = load_plan(PLAN)
    _, spec, _ = certified_specs(PLAN, building, (0.1,), 1, 0, STEPS)[0]
    direct: list[str] = []
    cfg = EvalConfig(person="unfamiliar", plans=(PLAN,), max_steps=STEPS, plan="none", coverages=(0.1,),
                     policy=CFG.policy, assist=CFG.assist)  # fmt: skip
    rec2 = run_episode(building, map_env(building, STEPS), spec, "assisted-observed", cfg,
                       on_guidance=lambda g, _t: direct.append(g.model_dump_json()))  # fmt: skip
    return lines, said, rec, direct, rec2


def test_stream_with_frames_guides_as_the_map_assistant_driven_directly(exact) -> None:
    lines, said, rec, direct, rec2 = exact
    assert rec["lines"] == len(lines) == len(direct) > 5
    assert rec["label_mismatch_frames"] == 0  # the thermal frames' labels are the detections sensor's
    assert said == direct  # the in-loop assistant read the stream's lines and answered as the evaluation's
    assert rec["outcome"] == rec2["outcome"] and rec["steps"] == rec2["steps"]
    live = _live(lines, rec, "--entry", ",".join(map(str, rec["entry"])), "--assist", "watch_first=true")
    assert [json.loads(x) for x in direct] == live
    assert sum(bool(g["spoken"]) for g in live) >= 2 and all("error" not in g for g in live)


def test_compact_stream_gives_the_recorded_guidance_and_entry_defaults_to_the_first_fix() -> None:
    cfg = EvalConfig(person="unfamiliar", plans=(PLAN,), max_steps=STEPS, assist=EvalConfig().assist)
    lines: list[str] = []
    said: list[str] = []
    rec = record_episode(PLAN, lines.append, coverage=0.1, episode=0, cfg=cfg, labels="detections",
                         on_guidance=lambda g: said.append(g.model_dump_json()))  # fmt: skip
    first = json.loads(lines[0])["frames"]
    assert first["depth"]["dtype"] == "uint16" and first["depth"]["compression"] == "zlib"
    assert len(lines[0]) < 12_000  # compact: a 64 x 64 depth + label frame in a few KB
    live = _live(lines, rec, "--assist", "watch_first=true")  # no --entry: the first position is the way in
    assert live == [json.loads(x) for x in said]


def test_no_plan_stream_without_frames_names_the_field_and_line(exact) -> None:
    lines, _, rec, _, _ = exact
    bare = [json.dumps({k: v for k, v in json.loads(x).items() if k != "frames"}) for x in lines[:3]]
    half = json.loads(lines[3])
    del half["frames"]["thermal"]
    out = _live([bare[0], bare[1], json.dumps(half), lines[0]], rec)
    assert [o.get("field") for o in out[:3]] == ["frames.depth", "frames.depth", "frames"]
    assert [o.get("line") for o in out[:3]] == [1, 2, 3]
    assert "no frames.depth" in out[0]["message"] and "frames.thermal" in out[2]["message"]
    assert "cue" in out[3]  # the stream carries on


def test_old_streams_parse_and_a_plan_given_stream_ignores_frames(exact) -> None:
    lines, _, rec, _, _ = exact
    old = {"time_s": 0, "position": {"floor": 0, "row": 6, "col": 1}, "heading": "E", "air_remaining": 0.9}
    o = Observation.model_validate(old)
    assert o.frames is None and Observation.model_validate_json(o.model_dump_json()) == o
    bare = [json.dumps({k: v for k, v in json.loads(x).items() if k != "frames"}) for x in lines[:6]]
    args = ["assist", "--plan", PLAN, "--target", ",".join(map(str, rec["target"]))]
    r1 = CliRunner().invoke(app, args, input="\n".join(lines[:6]) + "\n")
    r2 = CliRunner().invoke(app, args, input="\n".join(bare) + "\n")
    assert r1.exit_code == 0 and r1.stdout == r2.stdout and '"cue"' in r1.stdout


def _frames(**over) -> dict:
    d = {"depth": FrameData.encode(np.full((64, 64), 3.0, np.float32)).model_dump(),
         "detections": FrameData.encode(np.zeros((64, 64), np.uint8)).model_dump()}  # fmt: skip
    d.update(over)
    return d


@pytest.mark.parametrize(
    "frames, field, words",
    [
        (_frames(depth={"dtype": "uint16", "shape": [64, 64], "data": "@@@"}), "frames.depth", "base64"),
        (_frames(depth={"dtype": "uint16", "shape": [64, 64], "data": base64.b64encode(b"x" * 100).decode()}),
         "frames.depth", "needs 8192"),
        (_frames(depth=FrameData.encode(np.zeros((64, 64), np.uint8)).model_dump()), "frames.depth", "uint8"),
        (_frames(depth=FrameData.encode(np.full((64, 64), -1.0, np.float32)).model_dump()), "frames.depth",
         "negative"),
        (_frames(detections=FrameData.encode(np.full((64, 64), 99, np.uint8)).model_dump()), "frames.detections",
         "class id 99"),
        (_frames(detections=FrameData.encode(np.zeros((32, 64), np.uint8)).model_dump()), "frames", "depth is"),
        (_frames(thermal=FrameData.encode(np.zeros((64, 64), np.uint8)).model_dump()), "frames", "one of the two"),
        ({"detections": _frames()["detections"]}, "frames.depth", "required"),
        (_frames(depth={"dtype": "uint16", "shape": [64, 64], "compression": "zlib",
                        "data": base64.b64encode(zlib.compress(b"\0" * 10**6)).decode()}), "frames.depth",
         "more than the 8192 bytes"),  # a zlib bomb stops at the frame's size
        (_frames(depth={"dtype": "uint16", "shape": [64, 99999], "data": ""}), "frames.depth.shape", "less than"),
    ],
)  # fmt: skip
def test_bad_frames_name_the_field(frames: dict, field: str, words: str) -> None:
    data = {"time_s": 1.0, "position": {"floor": 0, "row": 1, "col": 1}, "frames": frames}
    with pytest.raises(ValidationError):
        Observation.model_validate(data)
    rep = parse_observation_line(json.dumps(data), line=9)
    assert rep.line == 9 and rep.field.startswith(field) and words in rep.message, rep


def test_depth_encodings_decode_to_the_simulator_frame() -> None:
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.1, 30.0, (64, 64)).astype(np.float32)
    depth[:4] = 40.0  # 'nothing hit': the camera's max depth
    lab = FrameData.encode(np.zeros((64, 64), np.uint8)).model_dump()
    for dtype, tol in (("float32", 0.0), ("uint16", 5e-4)):
        for comp in ("none", "zlib"):
            f = encode_depth(depth, 40.0, dtype, comp)
            hf = HelmetFrames.model_validate({"depth": f.model_dump(), "detections": lab})
            back = hf.depth_m(40.0)
            assert back.dtype == np.float32 and np.abs(back - depth).max() <= tol, (dtype, comp)
            assert (back[:4] == np.float32(40.0)).all()  # no return stays no return


def test_no_plan_arguments_are_checked_at_start_up() -> None:
    runner = CliRunner()
    cases = (
        (["--plan", "none", "--target", "0,1,1"], "--grid"),
        (["--plan", "none", "--grid", "1,13,31"], "--target"),
        (["--plan", "none", "--grid", "1,13,31", "--target", "0,40,1"], "outside --grid"),
        (["--plan", "none", "--grid", "1,13", "--target", "0,1,1"], "FLOOR,ROW,COL"),
        (["--plan", "none", "--grid", "1,13,31", "--target", "0,1,1", "--camera-resolution", "50"], "multiple of 16"),
        (["--plan", "office", "--grid", "1,13,31"], "--plan none"),
    )
    for args, words in cases:
        res = runner.invoke(app, ["assist", *args], input="")
        assert res.exit_code != 0 and words in res.output, (args, res.output)


def test_frames_of_another_size_than_the_camera_are_refused() -> None:
    line = {"time_s": 0, "position": {"floor": 0, "row": 6, "col": 1}, "heading": "E",
            "frames": {"depth": FrameData.encode(np.full((32, 32), 3.0, np.float32)).model_dump(),
                       "detections": FrameData.encode(np.zeros((32, 32), np.uint8)).model_dump()}}  # fmt: skip
    res = CliRunner().invoke(
        app, ["assist", "--plan", "none", "--grid", "1,13,31", "--target", "0,1,1"], input=json.dumps(line) + "\n"
    )
    out = json.loads(res.stdout.splitlines()[0])
    assert out["field"] == "frames.depth" and out["line"] == 1 and "[32, 32]" in out["message"]
