"""The assistant's settings and vocabulary: knowledge tiers, headings, the cues that ask for a move, and the
thresholds of `AssistConfig` (each with its source or marked as an assumption).

Split out of `assistant.py` (issue 28: files under ~500 lines); `firenav.assist.assistant` re-exports every name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from firenav.assist.air import AirModel
from firenav.assist.schema import CueKind

KNOWLEDGE = ("plan", "initial", "observed", "full")
#: cues that ask the person to move (an unheeded one is said again)
MOVE_CUES = (
    CueKind.FORWARD,
    CueKind.BACK_OUT,
    CueKind.TURN_LEFT,
    CueKind.TURN_RIGHT,
    CueKind.TURN_AROUND,
    CueKind.STAIRS_UP,
    CueKind.STAIRS_DOWN,
    CueKind.CLIMB_OVER,
)
HEADINGS = ("N", "E", "S", "W")


@dataclass(frozen=True)
class AssistConfig:
    """Thresholds of the assistant (sources in the comments)."""

    fire_ahead_m: float = 10.0
    """Warn of fire beside or on the route within this many metres ahead."""
    hot_gas_c: float = 100.0
    """Warn of gas this hot on the route ahead: the 10-minute screening limit at 2 m height (ISO 13571 / SFPE,
    ../shared/reference/fire-and-safety.md)."""
    hot_ahead_m: float = 5.0
    """How far ahead along the route hot gas is warned of."""
    dose_warnings: tuple[float, ...] = (0.3, 0.6)
    """Heat-dose (FED) levels announced: 0.3 is the incapacitation threshold for sensitive people (ISO 13571)."""
    low_confidence_m: float = 3.0
    """Position uncertainty above which guidance is 'low' confidence: under 3 m at 95 % is the NIST PSCR target."""
    default_pace_m_s: float = 0.5
    """Walking pace assumed until 20 s of movement have been seen (an assumption: a cautious pace in smoke)."""
    min_pace_m_s: float = 0.3
    """Lowest pace used for the time to the exit (a person standing still still has to walk out)."""
    pace_window_s: float = 60.0
    """Pace is estimated over the last this many seconds."""
    turn_s: float = 1.0
    """Seconds a turn (or climbing over furniture) adds to the time to the exit."""
    hold_on_cut_s: float = 30.0
    """When fire cuts every route to the target, hold (in gas below `hot_gas_c`) this long for a way to open
    before turning back (the replanning planners' safe wait, bounded; an assumption)."""
    anticipate_moves: int = 2
    """A manoeuvre is announced this many moves before it ("In 2 metres, turn left"), so the person can react."""
    hazard_rearm_s: float = 5.0
    """A hazard that cleared is announced again only after being absent this long (no chatter at its edge)."""
    camera_fov_deg: float = 90.0
    """Field of view for registry agents' belief-world cameras."""
    walk_backwards: bool = True
    """Allow routes that back out ("Back out 3 metres"). False: forward-facing routes only, turning round
    instead (two turns), so the thermal camera looks where the person walks. Measured (docs/ASSIST.md): False
    costs 2.8 points observed and 4.1 full on the certified evaluation, the turns' time outweighing what the
    camera sees; kept as an option."""
    do_no_harm: bool = True
    """Do no harm (issue 25): between equally short routes prefer the one that carries on the way the person
    faces, and stay quiet when the person leaves the announced route for one as short (they know their way)."""
    position_filter: bool = True
    """Positions reported with an uncertainty go through a histogram filter over the plan (`locate.py`)."""
    uncertain_spread_m: float = 1.5
    """Above this spread (m, one sigma) of the filtered position, cues name landmarks ("to the door") and the
    position is said to be uncertain (half the 3 m at 95 % of NIST PSCR)."""
    settle_s: float = 1.0
    """Seconds after a new cue during which an off-route correction waits: a person reacts in about 1 s
    (`person.HumanLimits.reaction_s`), so where they stand then is not yet their response to the cue, and a
    correction computed from it is stale when it is acted on. Measured on traced disoriented episodes: without
    the wait, corrections chased the person's lag ("Turn right, then forward 6 metres" / "Turn around, then
    forward 6 metres" alternating for 16 s in hot gas). 0: correct at once."""
    unheeded_s: float = 3.0
    """A cue that asks for a move is said again when the person still stands as they stood when it was said this
    many seconds later (it was probably missed: 5 % of cues in the person models). Longer than a 2 s reaction,
    so a slow person is not told twice; shorter than waiting for them to ask (3 s idle, then 1 s to react)."""
    hot_block_c: float = math.inf
    """Routes do not enter gas believed this hot (the cells are treated like fire; the cell stood on is not).
    inf (default): off. Measured (docs/ASSIST.md): 200 deg C halves the disoriented person's harm but turns a
    quarter of them back out (success -8 points); `dose_limit` does better. When no exit is open without such
    cells, the exit route may cross them."""
    dose_limit: float = math.inf
    """A route to the target along which the person's heat dose (FED, ISO 13571 convective heat, at the
    believed gas temperatures and the person's pace) would pass this is not given: the way round the gas of
    `hot_gas_c` or more is taken, and with none the route counts as cut (hold, then turn back). The person feels
    only the fire beside them, not the gas ahead (traced: "Forward 22 metres" into 180-530 deg C gas,
    incapacitated). inf (default): off. Measured (docs/ASSIST.md, ablations): 0.6 cost the disoriented person
    3 points observed and 5 full with no less harm once the assistant watches first, so it is not the default."""
    release_uncertainty_m: float = 3.0
    """Above this 95 % radius of the position (the larger of the fix's reported uncertainty and twice the
    filter's spread) the assistant stops directing: "Position uncertain to N metres: carry on your own way"
    (`CueKind.OWN_WAY`), hazards still called; directions resume once it is back under. 3 m at 95 % is the NIST
    PSCR target for indoor positioning. Measured (docs/ASSIST.md): directions computed from a cell 2-3 m off
    sent the disoriented person the wrong way (-17 points at sigma 2 m against unaided); the filter's own
    spread stays near 1 m at sigma 2 m, so the fix's reported radius is read too. inf: always direct."""
    watch_first: bool = False
    """Confirm, then watch: the first update says "Carry on your own way" (`CueKind.OWN_WAY`) and nothing more
    is said while the person's own moves keep to a shortest way under the assistant's belief; directions start
    at the first move that does not, or at the first thing the person cannot know (fire cutting the route, gas
    too hot to cross, a turn back, a request). Off in the library and the stream (directions from the start);
    on in `firenav assist evaluate` (`EvalConfig.assist`), where it was measured better for every person model
    (docs/ASSIST.md)."""
    air: AirModel = field(default_factory=AirModel)
    """Cylinder, consumption and alarm figures."""


__all__ = ["AssistConfig", "HEADINGS", "KNOWLEDGE", "MOVE_CUES"]
