"""Compare two recordings of a landing message by message (is the lockstep loop repeatable?).

    python -m precland_bringup.bag_compare out/run_a/bag out/run_b/bag

Per topic, the sequence of decoded messages (header stamps and payloads; not the recorder's
receive times, which are the recorder's own race with /clock) must be equal. Topics with more
than one publisher (/tf: the simulator's and the tracker's transforms) interleave in the order the
recorder happened to receive them, so they are compared as sorted multisets. What is wall clock
by design is left out and said so: /diagnostics (each node's rates, measured on its own timer) and
the wall-clock fields of /sim/events and /dob_controller/status (WALL_CLOCK_JSON_KEYS). In a run
whose simulator resent (lockstep_resend_s: a barrier's inputs, unanswered that long, again; its
/sim/events count them) a copy of /quad/odom, /quad/odom_companion, /clock or of the answer a
peer sends again for it (/quad/wrench_cmd, /setpoint/attitude_altitude) right after the message
it repeats counts as that one message. Exit 0 when the recordings agree, 1 with the first
difference of every topic otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

from precland_common.ros import interfaces as itf

from precland_bringup.recorder import bag_typestore, read_bag

WALL_CLOCK_TOPICS = frozenset({itf.DIAGNOSTICS})
WALL_CLOCK_EVENT_KEYS = ("wall_time_s", "realtime_factor", "lockstep_resends", "lockstep_resends_by_barrier")
# JSON topics and their fields that count what the wall clock did (a resend is one: a wait that long).
WALL_CLOCK_JSON_KEYS = {itf.SIM_EVENTS: WALL_CLOCK_EVENT_KEYS, itf.CONTROLLER_STATUS: ("repeated_state",)}
# What a resend repeats: the barriers' inputs, and the answers a peer sends again for a copy.
RESENT_TOPICS = frozenset({itf.QUAD_ODOM, itf.QUAD_ODOM_COMPANION, itf.CLOCK, itf.WRENCH_CMD,
                           itf.SETPOINT_ATT_ALT})
MULTI_PUBLISHER_TOPICS = frozenset({itf.TF})


@dataclass(frozen=True)
class TopicDifference:
    topic: str
    count_a: int
    count_b: int
    first_index: int | None  # the first message that differs (None: only the counts do)
    detail: str

    def __str__(self) -> str:
        at = "" if self.first_index is None else f", first difference at message {self.first_index}"
        return f"{self.topic}: {self.count_a} vs {self.count_b} messages{at}: {self.detail}"


def _decode(ros_type: str, data: bytes):
    return bag_typestore().deserialize_cdr(data, ros_type)


def load(bag: Path) -> dict[str, list[tuple[str, bytes]]]:
    """topic -> its (type, serialized message) in recorded order (multi-publisher topics sorted);
    wall clock left out; in a run that resent (its /sim/events count them), a copy right after
    the message it repeats on a RESENT_TOPICS topic read as that one message."""
    out: dict[str, list] = {}
    resends = 0
    for topic, ros_type, _t_ns, data in read_bag(bag, raw=True):
        if topic in WALL_CLOCK_TOPICS:
            continue
        if topic in WALL_CLOCK_JSON_KEYS:
            fields = json.loads(_decode(ros_type, data).data)
            if topic == itf.SIM_EVENTS:
                resends = max(resends, int(fields.get("lockstep_resends") or 0))
            data = json.dumps({k: v for k, v in fields.items() if k not in WALL_CLOCK_JSON_KEYS[topic]},
                              sort_keys=True).encode()
        out.setdefault(topic, []).append((ros_type, bytes(data)))
    if resends:  # only then: a message twice in a run without resends is a difference
        for topic in RESENT_TOPICS & out.keys():
            messages = out[topic]
            out[topic] = [m for i, m in enumerate(messages) if i == 0 or m != messages[i - 1]]
    for topic in MULTI_PUBLISHER_TOPICS & out.keys():
        out[topic].sort()
    return out


def _shown(item: tuple[str, bytes]) -> str:
    ros_type, data = item
    try:
        return str(_decode(ros_type, data))[:300]
    except Exception:  # our JSON of /sim/events, or a type the store lacks
        return data[:300].decode(errors="replace")


def compare(bag_a: Path, bag_b: Path) -> list[TopicDifference]:
    """Every topic on which the two recordings differ (empty: the same flight, message for message:
    the same serialized bytes, so the same stamps and payloads to the last bit)."""
    a, b = load(bag_a), load(bag_b)
    differences = []
    for topic in sorted(a.keys() | b.keys()):
        ma, mb = a.get(topic, []), b.get(topic, [])
        first = next((i for i, (x, y) in enumerate(zip(ma, mb, strict=False)) if x != y), None)
        if first is not None:
            detail = f"{_shown(ma[first])} != {_shown(mb[first])}"
        elif len(ma) != len(mb):
            detail = "one recording has more (a run that stopped later)"
        else:
            continue
        differences.append(TopicDifference(topic, len(ma), len(mb), first, detail))
    return differences


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("bag_a", type=Path)
    p.add_argument("bag_b", type=Path)
    args = p.parse_args(argv)
    for path in (args.bag_a, args.bag_b):
        if not (path / "metadata.yaml").is_file():
            print(f"bag_compare: {path} is not a rosbag2 directory (no metadata.yaml)", file=sys.stderr)
            return 2
    differences = compare(args.bag_a, args.bag_b)
    for d in differences:
        print(d)
    left_out = "; ".join([", ".join(sorted(WALL_CLOCK_TOPICS))]
                         + [f"{t} {'/'.join(keys)}" for t, keys in WALL_CLOCK_JSON_KEYS.items()])
    print(f"bag_compare: {'the same' if not differences else f'{len(differences)} topics differ'} "
          f"(wall clock left out: {left_out})")
    return 0 if not differences else 1


if __name__ == "__main__":
    sys.exit(main())
