"""The person models' parameters and limits, each with its source or marked as an assumption: `HumanLimits` (how a
person hears and acts on cues), `Drift` (how a person without a directional reference loses track of where they
are), `PersonModel` (what a person knows) and the three models of issue 25 (`PERSON_MODELS`).

Split out of `person.py` (issue 28: files under ~500 lines); `firenav.assist.person` re-exports every name. The
limits' reasons are in `person.py`'s docstring and docs/ASSIST.md has the table.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class HumanLimits:
    """The simulated firefighter's limits (assumptions: see the module docstring)."""

    reaction_s: float = 1.0
    """Seconds from hearing a cue to acting on it."""
    p_miss: float = 0.05
    """Chance a spoken cue is not heard at all."""
    p_mishear: float = 0.05
    """Chance a direction is misheard (left/right swapped, distance off by one metre)."""
    p_slip: float = 0.05
    """Chance a turn does not happen or goes the other way."""
    pace_m_s: float = 0.8
    """Walking pace, metres per second (the simulator caps it at one cell per step)."""
    repeat_after_s: float = 3.0
    """Idle seconds after which the person asks for the cue again."""
    self_reaction_s: float = 0.0
    """Unaided person only: seconds they stand to re-decide when fire they newly feel changes their next move
    (0: instant, the default, which favours the unaided person; `reaction_s` is the aided person's delay for
    every cue). An ablation for a symmetric comparison (docs/ASSIST.md)."""

    def __post_init__(self) -> None:
        for name in ("p_miss", "p_mishear", "p_slip"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"HumanLimits.{name} must be in [0, 1], got {v!r}")
        if self.pace_m_s <= 0 or self.reaction_s < 0 or self.repeat_after_s <= 0 or self.self_reaction_s < 0:
            raise ValueError(
                "HumanLimits: pace_m_s and repeat_after_s must be > 0, reaction_s and self_reaction_s >= 0"
            )


#: a person with no limits: hears everything at once, never slips, walks at the simulator's 1 m/s
PERFECT = HumanLimits(reaction_s=0.0, p_miss=0.0, p_mishear=0.0, p_slip=0.0, pace_m_s=10.0, repeat_after_s=3.0)


# --- person models: who is inside (issue 25) ------------------------------------------------------------------
#
# `expert` is the unaided model above: the plan, its exact position and the target. Real crews entering an
# unfamiliar building in smoke have none of that: disorientation recurs as a contributing factor in NIOSH Fire
# Fighter Fatality Investigation reports, people without a directional reference veer and walk in circles
# (Souman, Frissen, Sreenivasa, Ernst, "Walking straight into circles", Curr Biol 19:1538-1542, 2009), and crews
# search by wall contact, re-orienting at doors, stairs and windows (IFSTA Essentials of Fire Fighting; Denef et
# al., DIS 2008). Sources: ../shared/reference/learning-beyond-the-teacher.md, firefighter-guidance.md.


@dataclass(frozen=True)
class Drift:
    """How a person without a directional reference loses track of where they are (per metre walked)."""

    veer_per_m: float = 1.0 / 16.0
    """Chance per metre walked in open space (no wall beside the person) that the heading drifts by a quarter turn
    unnoticed. Souman et al. 2009 (Curr Biol 19:1538): without a reference people walk in circles, often under
    20 m in diameter; a 20 m circle is about 63 m round, a quarter turn per ~16 m. The grid quantises the veer
    to 90 degrees (a modelling choice). Walking along a wall (wall contact) does not veer."""
    miscount_per_m: float = 0.1
    """Chance per metre that the distance walked is misjudged by one metre (assumption: stride counting in
    smoke; no figure in the project's references)."""
    recall_radius_m: float = 3.0
    """A landmark is matched to the nearest one of its kind within this distance of where the person believes
    they are (assumption); a farther match is not made, and a nearer wrong one misleads."""
    replan_s: float = 1.0
    """Seconds standing to re-plan at a landmark (assumption: the same ~1 s as reacting to a cue)."""

    def __post_init__(self) -> None:
        for name in ("veer_per_m", "miscount_per_m"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"Drift.{name} must be in [0, 1], got {v!r}")
        if self.recall_radius_m < 0 or self.replan_s < 0:
            raise ValueError("Drift: recall_radius_m and replan_s must be >= 0")


@dataclass(frozen=True)
class PersonModel:
    """What a person knows and how they navigate without help."""

    name: str
    knows_plan: bool
    """Has the floor plan (pre-incident plan, or has been in the building)."""
    exact_position: bool
    """Always knows their exact cell and heading (the `expert`: an idealisation)."""
    drift: Drift | None = None
    """How their position belief drifts (None: it does not)."""
    find_radius_cells: int = 1
    """An unfamiliar searcher finds the target when it is this close (a sweep by touch or the tool: assumption)."""
    hint_sectors: int = 8
    """The target's direction from the entry is known to one of this many compass sectors (a radio report: 'the
    north-east of floor 2'; assumption)."""


PERSON_MODELS: dict[str, PersonModel] = {
    "expert": PersonModel("expert", knows_plan=True, exact_position=True),
    "disoriented": PersonModel("disoriented", knows_plan=True, exact_position=False, drift=Drift()),
    "unfamiliar": PersonModel("unfamiliar", knows_plan=False, exact_position=False, drift=Drift()),
}


def person_model(name: str, **drift: float) -> PersonModel:
    """A named model (`expert`, `disoriented`, `unfamiliar`), its Drift fields overridden; ValueError naming it."""
    from dataclasses import replace

    if name not in PERSON_MODELS:
        raise ValueError(f"unknown person model {name!r}; known: {', '.join(PERSON_MODELS)}")
    m = PERSON_MODELS[name]
    if drift:
        if m.drift is None:
            raise ValueError(f"person model {name!r} has no drift to override ({', '.join(drift)})")
        m = replace(m, drift=replace(m.drift, **drift))
    return m


__all__ = ["PERFECT", "PERSON_MODELS", "Drift", "HumanLimits", "PersonModel", "person_model"]
