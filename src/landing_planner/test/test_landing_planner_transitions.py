"""Table tests of the pure transition function (Section III-B, Fig. 5)."""

import pytest
from landing_planner.core.phases import FLYING_PHASES, Conditions, Phase, SearchBudget, transition

P = Phase
MAX = SearchBudget(max_attempts=3)  # no resets: PX4's count, the table below

# (phase, attempt, conditions, expected phase, expected attempt, words in the reason)
TABLE = [
    # Step 1: start from IDLE or after an abort; the attempt counter restarts.
    (P.IDLE, 0, dict(start_requested=True), P.START, 0, "start"),
    (P.ABORTED, 2, dict(start_requested=True), P.START, 0, "start"),
    (P.IDLE, 0, dict(target_visible=True), P.IDLE, 0, ""),
    (P.DONE, 1, dict(start_requested=True), P.DONE, 1, ""),
    # START: vision if visible, else GPS, else search (step 7).
    (P.START, 0, dict(target_visible=True, gps_fresh=True), P.VISION_APPROACH, 0, "visible"),
    (P.START, 0, dict(gps_fresh=True), P.GPS_APPROACH, 0, "GPS"),
    (P.START, 0, dict(), P.SEARCH, 1, "search attempt 1"),
    # Step 2 -> 3.
    (P.GPS_APPROACH, 0, dict(gps_fresh=True), P.GPS_APPROACH, 0, ""),
    (P.GPS_APPROACH, 0, dict(gps_fresh=True, target_visible=True), P.VISION_APPROACH, 0, "found"),
    (P.GPS_APPROACH, 0, dict(), P.SEARCH, 1, "GPS fix lost"),
    # Step 3 -> 4 only when visible and close; lost -> step 7.
    (P.VISION_APPROACH, 0, dict(target_visible=True), P.VISION_APPROACH, 0, ""),
    (P.VISION_APPROACH, 0, dict(target_visible=True, horizontally_close=True), P.DESCEND, 0, "close"),
    (P.VISION_APPROACH, 0, dict(horizontally_close=True), P.VISION_APPROACH, 0, ""),  # stale: no descent
    (P.VISION_APPROACH, 1, dict(target_lost=True), P.SEARCH, 2, "lost during vision approach"),
    (P.VISION_APPROACH, 3, dict(target_lost=True), P.FALLBACK, 3, "3 search attempts used"),
    # Step 4/5/6.
    (P.DESCEND, 0, dict(target_visible=True, horizontally_close=True), P.DESCEND, 0, ""),
    (P.DESCEND, 0, dict(target_visible=True), P.VISION_APPROACH, 0, "too large"),
    (P.DESCEND, 0, dict(horizontally_close=True), P.DESCEND, 0, ""),  # not visible, not yet lost
    (P.DESCEND, 0, dict(target_lost=True, vertically_close=True), P.FINAL_APPROACH, 0, "below the final"),
    (P.DESCEND, 0, dict(target_lost=True), P.SEARCH, 1, "lost during descent"),
    (P.DESCEND, 3, dict(target_lost=True), P.FALLBACK, 3, "fallback"),
    (P.DESCEND, 0, dict(target_visible=True, horizontally_close=True, vertically_close=True),
     P.FINAL_APPROACH, 0, "height reached"),
    (P.DESCEND, 0, dict(landed=True, target_lost=True), P.LANDED, 0, "touchdown"),
    # Final approach is committed: losing the target changes nothing.
    (P.FINAL_APPROACH, 0, dict(target_lost=True), P.FINAL_APPROACH, 0, ""),
    (P.FINAL_APPROACH, 0, dict(target_visible=True), P.FINAL_APPROACH, 0, ""),
    (P.FINAL_APPROACH, 0, dict(landed=True), P.LANDED, 0, "touchdown"),
    (P.FINAL_APPROACH, 0, dict(off_platform=True), P.SEARCH, 1, "slid off the platform edge"),
    (P.FINAL_APPROACH, 3, dict(off_platform=True), P.FALLBACK, 3, "fallback"),
    (P.FINAL_APPROACH, 0, dict(off_platform=True, landed=True), P.LANDED, 0, "touchdown"),
    # Step 7/8: search, time out, attempts, fallback.
    (P.SEARCH, 1, dict(target_lost=True), P.SEARCH, 1, ""),
    (P.SEARCH, 1, dict(target_visible=True), P.VISION_APPROACH, 1, "found during search"),
    (P.SEARCH, 1, dict(search_timed_out=True), P.SEARCH, 2, "search attempt 2"),
    (P.SEARCH, 3, dict(search_timed_out=True), P.FALLBACK, 3, "fallback"),
    (P.FALLBACK, 3, dict(target_visible=True), P.VISION_APPROACH, 3, "found during fallback"),
    (P.FALLBACK, 3, dict(target_lost=True), P.FALLBACK, 3, ""),
    (P.FALLBACK, 3, dict(landed=True, target_visible=True), P.LANDED, 3, "touchdown"),
    # Step 9/10.
    (P.LANDED, 0, dict(), P.LANDED, 0, ""),
    (P.LANDED, 0, dict(landed_settled=True), P.DONE, 0, "complete"),
    (P.DONE, 0, dict(landed_settled=True, abort_requested=True), P.DONE, 0, ""),
    # Abort is refused on the ground and when idle.
    (P.IDLE, 0, dict(abort_requested=True), P.IDLE, 0, ""),
    (P.LANDED, 0, dict(abort_requested=True), P.LANDED, 0, ""),
]


@pytest.mark.parametrize(("phase", "attempt", "cond", "want_phase", "want_attempt", "words"), TABLE)
def test_transition_table(phase, attempt, cond, want_phase, want_attempt, words):
    tr = transition(phase, attempt, Conditions(**cond), MAX)
    assert (tr.phase, tr.attempt) == (want_phase, want_attempt)
    assert tr.changed == bool(words)
    assert words in tr.reason


@pytest.mark.parametrize("phase", sorted(FLYING_PHASES, key=lambda p: p.value))
def test_abort_wins_in_every_flying_phase(phase):
    everything = Conditions(target_visible=True, horizontally_close=True, vertically_close=True,
                            landed=True, search_timed_out=True, gps_fresh=True, abort_requested=True)
    tr = transition(phase, 1, everything, MAX)
    assert tr.phase is Phase.ABORTED and tr.attempt == 1 and tr.reason == "abort requested"


@pytest.mark.parametrize(("phase", "cond"), [(P.SEARCH, dict(target_visible=True)),
                                              (P.FALLBACK, dict(target_visible=True))])
def test_a_find_resets_the_search_count_while_resets_are_left(phase, cond):
    budget = SearchBudget(max_attempts=3, max_reacquisitions=2)
    tr = transition(phase, 3, Conditions(**cond), budget, reacquired=1)
    assert (tr.phase, tr.attempt, tr.reacquired) == (P.VISION_APPROACH, 0, 2)
    assert "find 2 of 2: search count reset" in tr.reason
    spent = transition(phase, 3, Conditions(**cond), budget, reacquired=2)
    assert (spent.phase, spent.attempt, spent.reacquired) == (P.VISION_APPROACH, 3, 2)


def test_only_a_find_resets_the_count_and_a_start_clears_both():
    budget = SearchBudget(max_attempts=3, max_reacquisitions=5)
    seen_in_gps = transition(P.GPS_APPROACH, 1, Conditions(gps_fresh=True, target_visible=True), budget, 2)
    assert (seen_in_gps.attempt, seen_in_gps.reacquired) == (1, 2)  # not a search's find
    lost = transition(P.VISION_APPROACH, 1, Conditions(target_lost=True), budget, 2)
    assert (lost.phase, lost.attempt, lost.reacquired) == (P.SEARCH, 2, 2)
    start = transition(P.ABORTED, 2, Conditions(start_requested=True), budget, 4)
    assert (start.phase, start.attempt, start.reacquired) == (P.START, 0, 0)


def test_zero_attempts_goes_straight_to_fallback():
    tr = transition(Phase.VISION_APPROACH, 0, Conditions(target_lost=True), SearchBudget(max_attempts=0))
    assert tr.phase is Phase.FALLBACK


def test_every_phase_is_handled():
    """No phase falls through to an unexpected branch: quiet conditions keep every phase but START."""
    for phase in Phase:
        tr = transition(phase, 0, Conditions(gps_fresh=True), MAX)
        assert tr.changed == (phase is Phase.START), phase
