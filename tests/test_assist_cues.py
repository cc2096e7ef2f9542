"""Cue language a person can follow, do no harm, and noisy positions (issue 25)."""

from __future__ import annotations

import numpy as np
import pytest

from firenav.assist import Assistant, AssistConfig
from firenav.assist.cues import minutes
from firenav.assist.locate import PositionFilter
from firenav.assist.schema import CueKind, HazardKind
from firenav.world.plan_format import parse_plan

HEAD = "firenav-plan 1\nname: {name}\ncell_m: 1.0\nfloor 0\n"


def _plan(name: str, rows: list[str]):  # noqa: ANN202
    return parse_plan(HEAD.format(name=name) + "\n".join(rows) + "\n", source=name)


HALL = _plan("hall", ["############", "EA........T#", "############"])
ELL = _plan("ell", ["#########", "#######T#", "#######.#", "#######.#", "EA......#", "#########"])
RING = _plan("ring", ["#########", "#.......#", "EA#####T#", "#.......#", "#########"])
DOORS = _plan("doors", ["#################", "EA......D......T#", "#################"])


def obs(t: float, r: int, c: int, h: str, **kw):  # noqa: ANN201
    d = {"time_s": t, "position": {"floor": 0, "row": r, "col": c}, "heading": h}
    d.update(kw)
    return d


def test_long_back_out_becomes_turn_around_then_forward() -> None:
    g = Assistant(HALL, target=(0, 1, 10)).update(obs(0, 1, 3, "W"))
    assert g.step.kind == CueKind.TURN_AROUND
    assert g.spoken == "Turn around, then forward 7 metres to the target."
    assert "back out" not in g.spoken.lower()


def test_back_out_is_kept_to_retreat_from_fire_just_ahead() -> None:
    g = Assistant(HALL, target=(0, 1, 10)).update(obs(0, 1, 3, "W", fire={"burning": [[0, 1, 2]]}))
    assert g.step.kind == CueKind.BACK_OUT and g.spoken.startswith("Back out 7 metres")


def test_short_back_out_carries_its_action_in_words() -> None:
    # 2 m back to the corner, then the turn: the words say "Back out", never a bare "In 2 metres"
    g = Assistant(ELL, target=(0, 1, 7)).update(obs(0, 4, 5, "W"))
    assert g.step.kind == CueKind.BACK_OUT and g.step.distance_m == 2.0
    assert g.spoken == "Back out 2 metres, then turn right, then forward 3 metres to the target."


def test_units_read_naturally() -> None:
    g = Assistant(HALL, target=(0, 1, 10)).update(obs(0, 1, 9, "E"))
    assert g.spoken == "Forward 1 metre to the target."
    assert [minutes(s) for s in (0.0, 59.9, 60.0, 150.0)] == [
        "under a minute",
        "under a minute",
        "1 minute",
        "2 minutes",
    ]
    # 40 s above the reserve once out: said as "under a minute", never "0.0 minutes"; status in minutes of air
    a = Assistant(HALL, target=(0, 1, 10))
    g = a.update(dict(obs(0, 1, 9, "E"), air_remaining=0.33 + 60.0 / 60.0 * 100.0 / 1700.0))
    assert "Air: under a minute of air to spare for the way out." in g.spoken and "0.0" not in g.spoken
    g = a.update(dict(obs(1, 1, 9, "E"), air_remaining=0.9, request="status"))
    assert "minutes of air left" in g.spoken and "percent" not in g.spoken


def test_turn_is_announced_with_the_walk_that_leads_to_it() -> None:
    g = Assistant(ELL, target=(0, 1, 7)).update(obs(0, 4, 1, "E"))
    assert g.spoken == "Forward 6 metres, then turn left."
    assert [s.kind for s in g.then] == [CueKind.TURN_LEFT]


@pytest.mark.parametrize("policy", ["dstar-lite", "astar-replan"])
def test_do_no_harm_stays_quiet_on_an_equally_short_route(policy: str) -> None:
    # two routes of 11 actions round the block: whichever the assistant picked, the person takes the other
    a = Assistant(RING, policy=policy, target=(0, 2, 7))
    g0 = a.update(obs(0, 2, 1, "E"))
    assert g0.new and g0.step.kind in (CueKind.TURN_LEFT, CueKind.TURN_RIGHT)
    other = "S" if g0.step.kind == CueKind.TURN_LEFT else "N"
    g1 = a.update(obs(1, 2, 1, other))
    assert not g1.new and g1.spoken == "" and "confirmed silently" in g1.reason
    r = 3 if other == "S" else 1
    g2 = a.update(obs(2, r, 1, other))
    # at the corner the cue is the person's own next move (turn towards the target side), not a correction
    assert g2.step.kind == (CueKind.TURN_LEFT if other == "S" else CueKind.TURN_RIGHT)
    assert "off route" not in g2.reason
    # without the rule the assistant corrects a person who was doing fine
    # (settle_s=0: corrected at once rather than a second later, after the reaction window)
    b = Assistant(RING, policy=policy, target=(0, 2, 7), config=AssistConfig(do_no_harm=False, settle_s=0.0))
    b.update(obs(0, 2, 1, "E"))
    assert b.update(obs(1, 2, 1, other)).new


def test_carry_on_prefers_walking_on_between_equal_routes() -> None:
    a = Assistant(RING, target=(0, 2, 7))
    g = a.update(obs(0, 1, 1, "E"))  # on the north side facing east: walking on is a shortest way
    assert g.step.kind == CueKind.FORWARD


def test_filter_beats_raw_noise_and_says_when_it_is_unsure() -> None:
    rng = np.random.default_rng(0)
    pf = PositionFilter(DOORS)
    raw, filt = [], []
    for t in range(16):
        c = 1 + (4 * t) // 5  # 0.8 m/s
        x, y = c + 0.5 + rng.normal(0, 2.0), 1.5 + rng.normal(0, 2.0)
        (f, r, cc), spread = pf.update(0, x, y, 4.0, 1)
        raw.append(np.hypot(x - (c + 0.5), y - 1.5))
        filt.append(np.hypot(cc - c, r - 1))
        assert f == 0 and spread >= 0.0
    assert np.mean(filt[4:]) < np.mean(raw[4:])
    # a dropout only predicts; a first dropout gives nothing
    assert PositionFilter(DOORS).update(0, 3.0, 1.5, 50.0, 1) is None
    # the assistant with big noise, still directing (release off): says the position is uncertain and cues by
    # landmark (with the release on it stops directing instead: tests/test_assist_timing.py)
    a = Assistant(DOORS, target=(0, 1, 15), config=AssistConfig(release_uncertainty_m=float("inf")))
    gs = []
    for t in range(3):
        pos = {"floor": 0, "x_m": max(1.5 + rng.normal(0, 6.0), 0.0), "y_m": 1.5, "uncertainty_m": 12.0}
        gs.append(a.update({"time_s": t, "position": pos, "heading": "E"}))
    assert any(h.kind == HazardKind.POSITION and "uncertain" in h.message for g in gs for h in g.hazards)
    said = [g for g in gs if g.new and g.step.kind == CueKind.FORWARD]
    assert said and "about" in said[0].spoken and said[0].step.until in ("door", "target")


def test_forecast_replan_policy_guides_round_seen_fire() -> None:
    from firenav.assist.policy import check_policy_name

    check_policy_name("forecast-replan")
    a = Assistant(RING, policy="forecast-replan", target=(0, 2, 7))
    # fire seen on the north side: the forecast route goes round the south
    g = a.update(obs(0, 2, 1, "E", fire={"burning": [[0, 1, 3], [0, 1, 4]]}))
    assert g.route and all(cell[1] != 1 for cell in g.route)
    assert g.new and g.step.kind in (CueKind.TURN_LEFT, CueKind.TURN_RIGHT) and g.route[-1] == (0, 2, 7)
