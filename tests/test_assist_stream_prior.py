"""`belief-replan` on a live stream (issue 25): the stream knows the reported fire extent and the fire model before
entry, and takes the entry and heading from its first located observation (`policy.EntryPrior`). The guidance
must be the one an assistant given the same prior up front (`EpisodePrior`, as `firenav assist evaluate` gives
it) says, and the command line must run it and refuse it without the extent."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from firenav.assist.assistant import Assistant
from firenav.assist.policy import EntryPrior, EpisodePrior, stream_prior
from firenav.cli import app
from firenav.env.config import FireConfig
from firenav.world.builtin import builtin_building

TARGET = (0, 1, 5)


def _walk() -> list[dict]:
    """Observations of a person walking from (0, 2, 2) east, with fire seen ahead from the fourth on."""
    cells = [(0, 2, 2), (0, 2, 3), (0, 2, 4), (0, 2, 4), (0, 1, 4), (0, 1, 4), (0, 1, 5)]
    heads = ["E", "E", "E", "N", "N", "E", "E"]
    out = []
    for t, ((f, r, c), h) in enumerate(zip(cells, heads, strict=True)):
        o = {"time_s": float(t), "position": {"floor": f, "row": r, "col": c}, "heading": h}
        if t >= 3:
            o["fire"] = {"burning": [[0, 3, 4]], "view": {"fov_deg": 90, "range_m": 20, "sense_radius_m": 1}}
        out.append(o)
    return out


def test_the_stream_prior_gives_the_guidance_of_the_prior_given_up_front() -> None:
    b = builtin_building("tiny")
    scenario = FireConfig().scenario(0.2)
    given = Assistant(b, policy="belief-replan", target=TARGET, prior=EpisodePrior((0, 2, 2), 1, 0.2, scenario))
    live_prior = stream_prior("belief-replan", 0.2)
    assert isinstance(live_prior, EntryPrior)
    live = Assistant(b, policy="belief-replan", target=TARGET, prior=live_prior)
    assert live.policy is None  # made at the first located update
    for i, o in enumerate(_walk()):
        g1, g2 = given.update(o), live.update(o)
        if i == 0:
            assert live._prior == given._prior  # the entry and heading taken from the first line
            assert np.array_equal(live.policy.belief.burn, given.policy.belief.burn)
        assert g2.model_dump() == g1.model_dump(), f"update {i}"
    assert live.policy.name == "belief-replan"


def test_stream_prior_is_only_for_belief_replan_and_needs_the_extent() -> None:
    assert stream_prior("dstar-lite", None) is None
    assert stream_prior("forecast-replan", 0.3) is None
    for bad, msg in ((None, "--coverage"), (1.5, "[0, 1]")):
        try:
            stream_prior("belief-replan:4", bad)
        except ValueError as exc:
            assert msg in str(exc)
        else:
            raise AssertionError(f"no error for coverage {bad!r}")


def test_the_command_line_stream_runs_belief_replan() -> None:
    lines = "\n".join(json.dumps(o) for o in _walk()) + "\n"
    args = ["assist", "--plan", "tiny", "--target", "0,1,5", "--policy", "belief-replan"]
    res = CliRunner().invoke(app, [*args, "--coverage", "0.2"], input=lines)
    assert res.exit_code == 0, res.output
    out = [json.loads(x) for x in res.stdout.splitlines() if x.startswith("{")]
    assert len(out) == 7 and all("error" not in o for o in out), out
    assert {o["policy"] for o in out} == {"belief-replan"}
    assert out[-1]["cue"] == "arrived"
    res = CliRunner().invoke(app, args, input=lines)
    assert res.exit_code != 0 and "--coverage" in res.output
