"""The 10-step landing procedure of Section III-B (Fig. 5) as phases and a pure transition function.

Paper step -> phase:

1 Start                                   START
2 GPS-based horizontal approach           GPS_APPROACH
3 vision-based horizontal approach        VISION_APPROACH
4 descend over the landing target         DESCEND
5/6 target lost: vertically close?        DESCEND -> FINAL_APPROACH or SEARCH
6 final approach of the target surface    FINAL_APPROACH (-> SEARCH when the lidar sees the edge)
7 attempts left? climb and search         SEARCH (attempt + 1) or FALLBACK
8 visible -> step 3, else land here       FALLBACK
9 fully landed?                           LANDED
10 finish                                 DONE

plus IDLE (before a start request) and ABORTED (abort at any time: climb to
the search altitude and hold). :func:`transition` sees only the evaluated
conditions (booleans the planner computed from its inputs, with the
hysteresis and timeouts already applied), so it is a pure table.

Counting searches (where we depart from PX4's ``PLD_MAX_SRCH``, which counts
every loss): ``attempt`` counts the searches since the target was last found,
so ``max_search_attempts`` bounds the searches in a row that find nothing.
Under the reality profile every search of 60 tuning landings found the target,
half of them within 0.2 s (the vision approach tilts the camera off the beacon;
the search levels it), yet three quick re-finds used up the attempts and the
fallback landed beside the rover. A find resets the count at most
``max_reacquisitions`` times per landing; after that the count goes on as PX4's
(0 = PX4's count throughout), so a landing that keeps losing the target ends.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass


class Phase(enum.Enum):
    IDLE = "IDLE"
    START = "START"
    GPS_APPROACH = "GPS_APPROACH"
    VISION_APPROACH = "VISION_APPROACH"
    DESCEND = "DESCEND"
    FINAL_APPROACH = "FINAL_APPROACH"
    SEARCH = "SEARCH"
    FALLBACK = "FALLBACK"
    LANDED = "LANDED"
    DONE = "DONE"
    ABORTED = "ABORTED"


# Phases in which the vehicle is flying a landing (abort is accepted).
FLYING_PHASES = frozenset({Phase.START, Phase.GPS_APPROACH, Phase.VISION_APPROACH, Phase.DESCEND,
                           Phase.FINAL_APPROACH, Phase.SEARCH, Phase.FALLBACK})
# Phases from which a start request begins a new landing.
STARTABLE_PHASES = frozenset({Phase.IDLE, Phase.ABORTED})


@dataclass(frozen=True)
class Conditions:
    """What the planner knows at one step (all predicates already evaluated)."""

    start_requested: bool = False
    abort_requested: bool = False
    target_visible: bool = False  # fresh, finite estimate flagged visible
    target_lost: bool = False  # not visible for target_lost_timeout_s
    horizontally_close: bool = False  # with the mode's hysteresis applied
    vertically_close: bool = False  # height above the target < final_approach_height_m
    gps_fresh: bool = False
    search_timed_out: bool = False
    landed: bool = False
    landed_settled: bool = False  # done_delay_s spent in LANDED
    off_platform: bool = False  # the lidar range jumped up by the platform height: beside it
    below_takeoff_height: bool = False  # START on (or near) the ground: climb before approaching
    gps_arrived_blind: bool = False  # gps_arrival_timeout_s near the GPS position, target unseen


@dataclass(frozen=True)
class Transition:
    phase: Phase
    attempt: int
    reason: str
    changed: bool  # True also for a re-entry (a new search attempt): timers restart
    reacquired: int = 0  # finds that reset the attempt count in this landing


@dataclass(frozen=True)
class SearchBudget:
    """The counters' limits (PlannerParams.max_search_attempts, .max_reacquisitions)."""

    max_attempts: int
    max_reacquisitions: int = 0


def transition(phase: Phase, attempt: int, c: Conditions, budget: SearchBudget,
               reacquired: int = 0) -> Transition:
    """One step of the procedure.

    ``attempt`` counts the searches since the target was last found (module docstring),
    ``reacquired`` the finds that reset it; ``budget`` their limits.
    """
    tr = _table(phase, attempt, c, budget.max_attempts)
    if tr.changed and tr.phase is Phase.START:
        return dataclasses.replace(tr, reacquired=0)
    found = tr.changed and tr.phase is Phase.VISION_APPROACH and phase in (Phase.SEARCH, Phase.FALLBACK)
    if found and reacquired < budget.max_reacquisitions:
        n = reacquired + 1
        return dataclasses.replace(tr, attempt=0, reacquired=n,
                                   reason=f"{tr.reason} (find {n} of {budget.max_reacquisitions}: "
                                          "search count reset)")
    return dataclasses.replace(tr, reacquired=reacquired)


def _stay(phase: Phase, attempt: int) -> Transition:
    return Transition(phase, attempt, "", False)


def _go(phase: Phase, attempt: int, reason: str) -> Transition:
    return Transition(phase, attempt, reason, True)


def _search_or_fallback(attempt: int, max_attempts: int, why: str) -> Transition:
    """Step 7: climb and search while attempts are left, else step 8."""
    if attempt < max_attempts:
        return _go(Phase.SEARCH, attempt + 1, f"{why}: search attempt {attempt + 1} of {max_attempts}")
    return _go(Phase.FALLBACK, attempt, f"{why}: {max_attempts} search attempts used, fallback landing")


def _table(phase: Phase, attempt: int, c: Conditions, max_attempts: int) -> Transition:
    """The procedure's table, attempt counting as PX4's (transition() adds the resets)."""
    if c.abort_requested and phase in FLYING_PHASES:
        return _go(Phase.ABORTED, attempt, "abort requested")
    if phase in STARTABLE_PHASES:
        return _go(Phase.START, 0, "start requested") if c.start_requested else _stay(phase, attempt)

    if phase is Phase.START:
        if c.below_takeoff_height:
            return _stay(phase, attempt)  # climbing vertically; nothing horizontal near the ground
        if c.target_visible:
            return _go(Phase.VISION_APPROACH, attempt, "target visible at start")
        if c.gps_fresh:
            return _go(Phase.GPS_APPROACH, attempt, "target not visible, approaching the GPS position")
        return _search_or_fallback(attempt, max_attempts, "no target and no GPS fix at start")

    if phase is Phase.GPS_APPROACH:
        if c.target_visible:
            return _go(Phase.VISION_APPROACH, attempt, "target found during GPS approach")
        if not c.gps_fresh:
            return _search_or_fallback(attempt, max_attempts, "GPS fix lost during GPS approach")
        if c.gps_arrived_blind:
            return _search_or_fallback(attempt, max_attempts, "GPS position reached, target not seen")
        return _stay(phase, attempt)

    if phase is Phase.VISION_APPROACH:
        if c.target_lost:
            return _search_or_fallback(attempt, max_attempts, "target lost during vision approach")
        if c.target_visible and c.horizontally_close:
            return _go(Phase.DESCEND, attempt, "horizontally close to the target")
        return _stay(phase, attempt)

    if phase is Phase.DESCEND:
        if c.landed:
            return _go(Phase.LANDED, attempt, "touchdown detected during descent")
        if c.target_lost:
            if c.vertically_close:
                return _go(Phase.FINAL_APPROACH, attempt, "target lost below the final-approach height")
            return _search_or_fallback(attempt, max_attempts, "target lost during descent")
        if c.vertically_close:
            return _go(Phase.FINAL_APPROACH, attempt, "final-approach height reached")
        if c.target_visible and not c.horizontally_close:
            return _go(Phase.VISION_APPROACH, attempt, "horizontal error too large, approach again")
        return _stay(phase, attempt)

    if phase is Phase.FINAL_APPROACH:
        # Committed to the target (the camera is blind this low), except when the lidar shows
        # the vehicle has slid off the platform's edge: go around rather than land beside it.
        if c.landed:
            return _go(Phase.LANDED, attempt, "touchdown detected")
        if c.off_platform:
            return _search_or_fallback(attempt, max_attempts, "slid off the platform edge")
        return _stay(phase, attempt)

    if phase is Phase.SEARCH:
        if c.target_visible:
            return _go(Phase.VISION_APPROACH, attempt, "target found during search")
        if c.search_timed_out:
            return _search_or_fallback(attempt, max_attempts, "search timed out")
        return _stay(phase, attempt)

    if phase is Phase.FALLBACK:
        if c.landed:
            return _go(Phase.LANDED, attempt, "touchdown detected during fallback landing")
        if c.target_visible:
            return _go(Phase.VISION_APPROACH, attempt, "target found during fallback landing")
        return _stay(phase, attempt)

    if phase is Phase.LANDED:
        if c.landed_settled:
            return _go(Phase.DONE, attempt, "landing complete")
        return _stay(phase, attempt)

    return _stay(phase, attempt)  # DONE
