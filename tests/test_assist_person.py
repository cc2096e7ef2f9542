"""Person models (firenav.assist.person): expert, disoriented, unfamiliar; drift, landmarks, no plan reading."""

from __future__ import annotations

import numpy as np
import pytest

from firenav.assist.evaluate import EvalConfig, certified_specs, load_plan, run_episode
from firenav.assist.person import Drift, Firefighter, HumanLimits, person_model
from firenav.env.kernels import FORWARD, TURN_LEFT, TURN_RIGHT
from firenav.planners.graph import state_graph

QUIET = HumanLimits(p_slip=0.0, pace_m_s=1.0)


def _person(name: str, start: tuple[int, int, int, int], **drift: float) -> tuple[Firefighter, object]:
    b = load_plan("office")
    g = state_graph(b)
    m = person_model(name, **drift)
    p = Firefighter(m, g, QUIET, seed=3, target=(0, 1, 1), start_state=g.state(*start), aided=False)
    return p, g


def test_models_and_overrides_are_checked() -> None:
    assert person_model("expert").drift is None
    assert person_model("disoriented", veer_per_m=0.2).drift.veer_per_m == 0.2
    with pytest.raises(ValueError, match="unknown person model"):
        person_model("novice")
    with pytest.raises(ValueError, match="no drift"):
        person_model("expert", veer_per_m=0.1)
    with pytest.raises(ValueError, match="veer_per_m"):
        Drift(veer_per_m=2.0)
    with pytest.raises(ValueError, match="unknown person model"):
        EvalConfig(person="novice")


def test_disoriented_belief_resets_at_a_door() -> None:
    # the office corridor is rows 5-6; a door at (0, 4, 3) opens north off it
    p, g = _person("disoriented", (0, 5, 3, 0), veer_per_m=0.0, miscount_per_m=0.0)
    p.bpos = [0, 5, 5]  # believes 2 m further east than they are
    s = g.state(0, 5, 3, 0)
    assert p.belief_error_m(s) == pytest.approx(2.0)
    burning = np.zeros(g.shape, np.bool_)
    p.body.tick()  # a metre of walking credit
    a = p._do(s, g.pose(s), FORWARD, burning.reshape(-1), following=False, now=0.0)
    assert a == FORWARD
    s2 = g.step(s, FORWARD)
    assert g.pose(s2)[:3] == (0, 4, 3)
    assert p.belief_error_m(s2) == 0.0  # matched to the nearest door within 3 m: this one
    assert p.busy_until == pytest.approx(p.drift.replan_s)  # stands to re-plan there


def test_drift_grows_in_open_space_and_not_along_a_wall() -> None:
    # (0, 2, 2) is inside an office with floor on both sides: open space; veer every metre
    p, g = _person("disoriented", (0, 2, 2, 0), veer_per_m=1.0, miscount_per_m=0.0)
    s = g.state(0, 2, 2, 0)
    burning = np.zeros(g.shape, np.bool_).reshape(-1)
    p.body.tick()
    a = p._do(s, g.pose(s), FORWARD, burning, following=False, now=0.0)
    assert a in (TURN_LEFT, TURN_RIGHT) and p.veers == 1  # the heading veered unnoticed
    assert p.belief_error_m(s) == pytest.approx(1.0)  # believes a metre on
    # in the corridor beside the north wall of row 5? (0, 5, 10) has a wall to its north: no veer walking east
    q, _ = _person("disoriented", (0, 5, 10, 1), veer_per_m=1.0, miscount_per_m=0.0)
    s = g.state(0, 5, 10, 1)
    q.body.tick()
    assert q._do(s, g.pose(s), FORWARD, burning, following=False, now=0.0) == FORWARD and q.veers == 0


def test_unfamiliar_never_reads_the_plan(monkeypatch: pytest.MonkeyPatch) -> None:
    import firenav.planners.dstar_lite as dl
    import firenav.planners.searches as se

    inside = [False]  # planning is refused while the person decides (the evaluation's own egress may plan)

    def guard(fn):  # noqa: ANN001, ANN202
        def wrapped(*a: object, **k: object):  # noqa: ANN202
            if inside[0]:
                raise AssertionError("the unfamiliar person planned on the floor plan")
            return fn(*a, **k)

        return wrapped

    monkeypatch.setattr(se.GraphSearch, "astar", guard(se.GraphSearch.astar))
    monkeypatch.setattr(dl.DStarLite, "__init__", guard(dl.DStarLite.__init__))
    orig = Firefighter.act
    far: list = []

    def act(self: Firefighter, state: int, burning: np.ndarray, now: float) -> int:
        before = set(self.sensed)
        inside[0] = True
        try:
            out = orig(self, state, burning, now)
        finally:
            inside[0] = False
        f, r, c, _ = self.graph.pose(state)
        far.extend(x for x in self.sensed - before if x[0] != f or max(abs(x[1] - r), abs(x[2] - c)) > 1)
        return out

    monkeypatch.setattr(Firefighter, "act", act)
    from firenav.env.fire_env import FireEnv

    cfg = EvalConfig(plans=("office",), coverages=(0.1,), episodes=2, person="unfamiliar", conditions=("unaided",))
    b = load_plan("office")
    env = FireEnv(plan=b, sensors=("pose",), max_steps=cfg.max_steps, fire_coverage=0.0)
    for _, spec, _ in certified_specs("office", b, cfg.coverages, cfg.episodes, cfg.seed, cfg.max_steps):
        rec = run_episode(b, env, spec, "unaided", cfg)
        assert rec["steps"] > 0
    assert far == []  # it touched only the cells within reach


def test_aided_person_keeps_their_own_senses() -> None:
    from firenav.assist.schema import CueKind, Guidance, Mode, PositionFix, PositionStatus, Step

    b = load_plan("office")
    g = state_graph(b)
    p = Firefighter(person_model("unfamiliar"), g, QUIET, 1, (0, 1, 1), g.state(0, 5, 3, 1), aided=True)
    step = Step(kind=CueKind.FORWARD, distance_m=3.0, moves=3)
    fix = PositionFix(status=PositionStatus.OK, cell=(0, 5, 3))
    cue = Guidance(
        time_s=0, cue=CueKind.FORWARD, step=step, new=True, spoken="Forward 3 metres.", reason="t", mode=Mode.TARGET,
        position=fix, confidence="good", policy="dstar-lite", knowledge="observed",
    )  # fmt: skip
    p.cues.limits = HumanLimits(p_miss=0.0, p_mishear=0.0, p_slip=0.0, reaction_s=0.0, pace_m_s=1.0)
    p.hear(cue, 0.0)
    burning = np.zeros(g.shape, np.bool_)
    burning[0, 5, 4] = True  # fire right ahead
    s = g.state(0, 5, 3, 1)
    for t in range(3):
        a = p.act(s, burning, float(t))
        s = g.step(s, a)
        assert g.pose(s)[:3] != (0, 5, 4)  # never steps into fire it feels
