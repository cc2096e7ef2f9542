"""Issue 25, second round: cues timed to the person's reaction, hot gas the person cannot feel, a position too
uncertain to direct from, belief-replan as a route policy, and the person models' responses to them."""

from __future__ import annotations

import numpy as np
import pytest

from firenav.assist import Assistant, AssistConfig
from firenav.assist.person import Firefighter, HumanLimits, person_model
from firenav.assist.policy import EpisodePrior
from firenav.assist.schema import CueKind, Mode, Step
from firenav.env.kernels import FORWARD, TURN_LEFT
from firenav.planners.graph import state_graph
from firenav.world.plan_format import parse_plan

HEAD = "firenav-plan 1\nname: {name}\ncell_m: 1.0\nfloor 0\n"
LOOP = parse_plan(
    HEAD.format(name="loop") + "\n".join(["##########", "EA......T#", "#.######.#", "#........#", "##########"]) + "\n",
    source="loop",
)
LINE = parse_plan(HEAD.format(name="line") + "\n".join(["#########", "EA.....T#", "#########"]) + "\n", source="line")


def obs(t: float, f: int, r: int, c: int, h: str, **kw: object) -> dict:
    d: dict = {"time_s": t, "position": {"floor": f, "row": r, "col": c}, "heading": h}
    d.update(kw)
    return d


def test_off_route_correction_waits_for_the_reaction() -> None:
    a = Assistant(LOOP, target=(0, 1, 8))
    assert a.update(obs(0, 0, 1, 1, "E")).new
    g = a.update(obs(1, 0, 1, 1, "S"))  # turned right a second after the cue: not yet a response to it
    assert not g.new and g.spoken == "" and g.reason.startswith("off route just after a cue")
    g = a.update(obs(2, 0, 2, 1, "S"))  # still off the announced route a second later: corrected now
    assert g.new and g.reason.startswith("off route")
    # without the settle window the first deviation is corrected at once (the earlier behaviour)
    b = Assistant(LOOP, target=(0, 1, 8), config=AssistConfig(settle_s=0.0))
    b.update(obs(0, 0, 1, 1, "E"))
    assert b.update(obs(1, 0, 1, 1, "S")).reason.startswith("off route: corrected")


def test_second_half_of_a_turn_around_is_not_said_again() -> None:
    a = Assistant(LINE, target=(0, 1, 7), config=AssistConfig(walk_backwards=False))
    g = a.update(obs(0, 0, 1, 4, "W"))
    assert g.new and g.step.kind == CueKind.TURN_AROUND
    g = a.update(obs(1, 0, 1, 4, "S"))  # half way round (two left turns)
    assert not g.new, g.spoken
    g = a.update(obs(2, 0, 1, 4, "E"))
    assert not g.new  # facing the way; the walk after the turn was announced with it


def test_a_cue_left_unheeded_is_said_again() -> None:
    a = Assistant(LINE, target=(0, 1, 7))
    g0 = a.update(obs(0, 0, 1, 2, "E"))
    assert g0.new and g0.step.kind == CueKind.FORWARD
    assert not a.update(obs(1, 0, 1, 2, "E")).new
    assert not a.update(obs(2, 0, 1, 2, "E")).new  # 2 s: a slow person may still be about to move
    g = a.update(obs(3, 0, 1, 2, "E"))
    assert g.new and g.spoken == g0.spoken and g.reason == "no move since the cue: said again"
    assert not a.update(obs(4, 0, 1, 2, "E")).new  # at most once per unheeded_s
    off = Assistant(LINE, target=(0, 1, 7), config=AssistConfig(unheeded_s=0.0))
    for t in range(4):
        g = off.update(obs(t, 0, 1, 2, "E"))
    assert not g.new


def test_route_through_hot_gas_goes_round_or_holds() -> None:
    hot = [[0, 1, c, 400.0] for c in (3, 4, 5, 6)]  # the top corridor full of 400 deg C gas
    on = AssistConfig(dose_limit=0.6)
    a = Assistant(LOOP, target=(0, 1, 8), config=on)
    g = a.update(obs(0, 0, 1, 1, "E", fire={"temperatures": hot}))
    cells = set(g.route)
    assert g.route[-1] == (0, 1, 8) and not cells & {(0, 1, c) for c in (3, 4, 5, 6)}  # the way round, south
    # dose check off (the default): the shortest route straight through the gas (the person cannot feel it)
    b = Assistant(LOOP, target=(0, 1, 8))
    g = b.update(obs(0, 0, 1, 1, "E", fire={"temperatures": hot}))
    assert (0, 1, 4) in g.route
    # no way round: the route counts as cut, the person holds (then turns back)
    hot2 = hot + [[0, 3, c, 400.0] for c in (3, 4, 5, 6)]
    c = Assistant(LOOP, target=(0, 1, 8), config=on)
    g = c.update(obs(0, 0, 1, 1, "E", fire={"temperatures": hot2}))
    assert g.cue == CueKind.STOP and "hold" in g.reason and g.mode == Mode.TARGET
    # a short crossing of mild gas stays within the dose budget: taken
    d = Assistant(LOOP, target=(0, 1, 8), config=on)
    g = d.update(obs(0, 0, 1, 1, "E", fire={"temperatures": [[0, 1, 4, 120.0]]}))
    assert (0, 1, 4) in g.route


def _noisy(t: float, r: int, c: int, unc: float, h: str = "E") -> dict:
    return {"time_s": t, "position": {"floor": 0, "x_m": c + 0.5, "y_m": r + 0.5, "uncertainty_m": unc}, "heading": h}


def test_uncertain_position_releases_the_person_then_directs_again() -> None:
    a = Assistant(LOOP, target=(0, 1, 8))
    g = a.update(_noisy(0, 1, 1, 12.0))  # a fix spread over metres: too uncertain to direct
    assert g.cue == CueKind.OWN_WAY and g.new and g.route == []
    assert g.spoken.startswith("Position uncertain to") and "carry on your own way" in g.spoken
    assert not a.update(_noisy(1, 1, 1, 12.0)).new  # said once
    g = a.update(obs(2, 0, 1, 2, "E"))  # an exact fix again: directions resume
    assert g.new and g.step.kind == CueKind.FORWARD and g.route[-1] == (0, 1, 8)
    # release off: directions from the uncertain fix (landmark words)
    b = Assistant(LOOP, target=(0, 1, 8), config=AssistConfig(release_uncertainty_m=float("inf")))
    assert b.update(_noisy(0, 1, 1, 12.0)).cue != CueKind.OWN_WAY


def test_person_resumes_own_navigation_on_own_way() -> None:
    from firenav.assist.schema import Guidance

    g = state_graph(LOOP)
    quiet = HumanLimits(p_miss=0.0, p_mishear=0.0, p_slip=0.0, pace_m_s=1.0, reaction_s=1.0)
    p = Firefighter(
        person_model("disoriented", veer_per_m=0.0, miscount_per_m=0.0),
        g,
        quiet,
        seed=1,
        target=(0, 1, 8),
        start_state=g.state(0, 1, 1, 1),
        aided=True,
    )
    p.own_valid = False  # has followed cues: waits for the next one
    msg = Guidance.model_construct(new=True, step=Step(kind=CueKind.OWN_WAY), then=[], route=[])
    p.hear(msg, 0.0)
    burning = np.zeros(g.shape, np.bool_)
    s = g.state(0, 1, 1, 1)
    p.act(s, burning, 0.0)  # still taking the cue in
    assert not p.own_valid
    p.act(s, burning, 1.0)  # takes it: re-plans from its belief (stands replan_s)
    assert p.own_valid and p.cues.taken == CueKind.OWN_WAY
    assert p.act(s, burning, 2.0) == FORWARD  # walks its own plan east along the corridor


def test_miscount_at_the_end_of_a_walk_does_not_change_the_next_turn() -> None:
    g = state_graph(LINE)
    lim = HumanLimits(p_miss=0.0, p_mishear=0.0, p_slip=0.0, pace_m_s=1.0, reaction_s=0.0)
    turns = []
    for seed in range(40):
        p = Firefighter(
            person_model("disoriented", veer_per_m=0.0, miscount_per_m=1.0),
            g,
            lim,
            seed=seed,
            target=(0, 1, 7),
            start_state=g.state(0, 1, 2, 1),
            aided=True,
        )
        c = p.cues
        c.task, c.left, c.queue = Step(kind=CueKind.FORWARD, distance_m=1.0, moves=1), 1, [Step(kind=CueKind.TURN_LEFT)]
        p.body.tick()
        s = g.state(0, 1, 2, 1)
        p._do(s, g.pose(s), FORWARD, np.zeros(g.num_cells, np.bool_), following=True, now=0.0)
        # the turn after the walk stays one turn: either next, or after one more metre ("a metre short")
        seq = [(c.task.kind, c.left)] + [(q.kind, 1) for q in c.queue] if c.task is not None else []
        turns.append(seq)
    for seq in turns:
        assert seq in ([(CueKind.TURN_LEFT, 1)], [(CueKind.FORWARD, 1), (CueKind.TURN_LEFT, 1)]), seq
    assert [(CueKind.FORWARD, 1), (CueKind.TURN_LEFT, 1)] in turns and [(CueKind.TURN_LEFT, 1)] in turns
    assert TURN_LEFT != FORWARD


def test_belief_replan_needs_the_prior_and_matches_the_agents_hypotheses() -> None:
    from firenav.agents.base import EpisodeContext, make_agent
    from firenav.assist.evaluate import certified_specs, load_plan
    from firenav.env.fire_env import FireEnv

    with pytest.raises(ValueError, match="needs the incident's prior"):
        Assistant(LOOP, policy="belief-replan", target=(0, 1, 8))
    with pytest.raises(ValueError, match="number of hypotheses"):
        Assistant(LOOP, policy="belief-replan:x", target=(0, 1, 8))
    assert "seed" not in EpisodePrior.__dataclass_fields__  # the prior cannot carry the episode's fire seed
    b = load_plan("office")
    (_, spec, _), *_ = certified_specs("office", b, (0.2,), 1, 0, 400)
    env = FireEnv(plan=b, sensors=("pose",), max_steps=400, fire_coverage=0.0)
    obs0, info = env.reset(
        seed=int(spec.seed),
        options={
            "start": spec.start,
            "target": spec.target,
            "heading": spec.heading,
            "fire_seed": spec.seed,
            "coverage": spec.coverage,
        },
    )
    ctx = EpisodeContext.from_env(env)
    prior = EpisodePrior(tuple(spec.start), int(spec.heading), float(spec.coverage), ctx.scenario)
    a = Assistant(b, policy="belief-replan:4", target=spec.target, prior=prior)
    agent = make_agent("belief-replan:4")
    agent.reset(ctx, obs0, info)
    # the same hypotheses as the registry's agent: drawn from the prior, not from the episode's seed
    assert np.array_equal(a.policy.belief.burn[:, : agent.belief.burn.shape[1]], agent.belief.burn)
    f, r, c = spec.start
    g = a.update(obs(0, f, r, c, "NESW"[spec.heading], fire={"burning": [], "view": {"fov_deg": 90.0}}))
    assert g.route and g.route[-1] == tuple(spec.target)


def test_watch_first_confirms_then_directs_from_the_first_wrong_move() -> None:
    from firenav.assist.cli import _assist_config
    from firenav.assist.evaluate import EvalConfig

    # the evaluation measures the watching assistant; the library and the stream direct from the start
    assert EvalConfig().assist.watch_first and not AssistConfig().watch_first
    assert _assist_config("settle_s=0", EvalConfig().assist).watch_first
    a = Assistant(LINE, target=(0, 1, 7), config=AssistConfig(watch_first=True))
    g = a.update(obs(0, 0, 1, 2, "E"))
    assert g.new and g.cue == CueKind.OWN_WAY and g.spoken.startswith("Carry on your own way")
    assert not a.update(obs(1, 0, 1, 3, "E")).new  # a step along the shortest way: nothing said
    assert not a.update(obs(2, 0, 1, 4, "E")).new
    g = a.update(obs(3, 0, 1, 4, "W"))  # turned away from the target: directions start
    assert g.new and g.cue == CueKind.TURN_AROUND
