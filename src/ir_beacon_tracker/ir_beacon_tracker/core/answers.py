"""When the tracker publishes a frame's answer (ROS-free; the node's lockstep_answer_slack_s).

On a vehicle each answer goes out as soon as the frame is processed. In lockstep simulation
the simulator waits for the answer to an image once the odometry it has published reaches the
image stamp minus a slack (precland_common.ros.interfaces.LOCKSTEP_IMAGE_ANSWER_SLACK_NS); an
answer published sooner reaches the planner at whatever sim time the processes' speed gives, so
no two runs would be alike. ``AnswerQueue`` holds each answer until then, in frame order.
"""

from __future__ import annotations

from collections import deque


class AnswerQueue:
    """Answers keyed by their image stamp (ns), released in order once due.

    ``slack_s`` < 0: every answer is due at once. Otherwise an answer is due when odometry
    stamped at or after (image stamp - slack) has arrived. More than ``max_held`` held answers
    (an odometry stream that stopped) go out anyway, oldest first: never lost.
    """

    def __init__(self, slack_s: float = -1.0, max_held: int = 50):
        self.slack_s = slack_s
        self.max_held = max_held
        self._held: deque[tuple[int, object]] = deque()
        self._newest_odom_ns: int | None = None

    def __len__(self) -> int:
        return len(self._held)

    def add(self, image_stamp_ns: int, answer) -> None:
        self._held.append((int(image_stamp_ns), answer))

    def odometry(self, stamp_ns: int) -> None:
        """An accepted odometry sample (only the newest stamp matters)."""
        if self._newest_odom_ns is None or stamp_ns > self._newest_odom_ns:
            self._newest_odom_ns = int(stamp_ns)

    def due(self) -> list:
        """The answers to publish now, in the order they were added."""
        out = []
        slack_ns = round(self.slack_s * 1e9)
        newest = self._newest_odom_ns
        while self._held:
            stamp_ns, answer = self._held[0]
            if not (self.slack_s < 0.0 or len(self._held) > self.max_held
                    or (newest is not None and newest >= stamp_ns - slack_ns)):
                break
            self._held.popleft()
            out.append(answer)
        return out
