"""core.answers: when a frame's answer goes out (lockstep_answer_slack_s)."""

from ir_beacon_tracker.core.answers import AnswerQueue

MS = 1_000_000


def test_on_a_vehicle_every_answer_goes_out_at_once():
    q = AnswerQueue(slack_s=-1.0)
    q.add(100 * MS, "a")
    q.add(120 * MS, "b")
    assert q.due() == ["a", "b"] and len(q) == 0


def test_in_lockstep_an_answer_waits_for_odometry_at_its_stamp_minus_the_slack():
    q = AnswerQueue(slack_s=0.004)
    q.add(100 * MS, "a")
    q.add(120 * MS, "b")
    assert q.due() == []  # no odometry yet
    q.odometry(95 * MS)
    assert q.due() == []  # 95 < 100 - 4
    q.odometry(96 * MS)
    assert q.due() == ["a"]  # 96 >= 96: exactly at the slack
    q.odometry(90 * MS)  # an older sample does not move the newest back
    q.odometry(115 * MS)
    assert q.due() == [] and len(q) == 1
    q.odometry(125 * MS)
    assert q.due() == ["b"]


def test_answers_keep_their_order_and_are_never_lost_when_the_odometry_stops():
    q = AnswerQueue(slack_s=0.004, max_held=3)
    for i in range(3):
        q.add((100 + 20 * i) * MS, i)
    assert q.due() == []
    q.add(160 * MS, 3)  # a fourth: beyond max_held, the oldest goes out
    assert q.due() == [0]
    q.odometry(200 * MS)
    assert q.due() == [1, 2, 3]


def test_the_slack_can_change_while_answers_wait():
    q = AnswerQueue(slack_s=0.004)
    q.add(100 * MS, "a")
    q.odometry(50 * MS)
    assert q.due() == []
    q.slack_s = -1.0  # ros2 param set ... lockstep_answer_slack_s -1: answer at once
    assert q.due() == ["a"]
