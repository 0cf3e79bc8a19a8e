"""Hostile versions of good messages, for the fuzz tests and the soak benchmark (no node uses this).

:func:`mutate` takes a good ROS message and returns a copy with one field made hostile, chosen
by a seeded ``numpy.random.Generator``: a numeric leaf set to NaN, +-inf, 1e30, 1e39, 3e38,
1e308, a denormal or zero; a quaternion made zero, denormal or far from unit length; the stamp
moved to the far past, far future or backwards; the frame id changed; an array resized or
emptied. Works for any message type by walking its fields (rosidl introspection), so every
node's inputs are attacked the same way.

:func:`mutate_wire` attacks the serialized form instead (what a ``raw=True`` subscription gets,
precland_common/ros/cdr.py): bytes truncated, emptied, big endian, with a string length beyond
the end, with trailing bytes, or random. :class:`FuzzRun` sends one of those for a sixth of its
hostile messages (a typed subscriber drops bytes it cannot deserialize; a raw one must refuse them).
"""

from __future__ import annotations

import copy
import math

import numpy as np

HOSTILE_FLOATS = (math.nan, math.inf, -math.inf, 1e30, -1e30, 1e39, 3e38, -3e38, 1e308, -1e308,
                  5e-324, 0.0)
HOSTILE_STAMP_OFFSETS_S = (3600.0, 1e6, -3600.0, -1e6, 0.5, -0.5)
KINDS = ("number", "quaternion", "stamp", "frame", "array")
WIRE_KINDS = ("truncated", "empty", "big_endian", "string_length", "trailing", "random")
WIRE_FRACTION = 1.0 / 6.0  # of FuzzRun's hostile messages: sent as corrupted bytes


def _leaves(msg, prefix=()):
    """(path, value) of every field, depth first."""
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        path = (*prefix, name)
        if hasattr(value, "get_fields_and_field_types"):
            yield from _leaves(value, path)
        else:
            yield path, value


def _parent(msg, path):
    for name in path[:-1]:
        msg = getattr(msg, name)
    return msg


def _set(msg, path, value) -> bool:
    try:
        setattr(_parent(msg, path), path[-1], value)
        return True
    except (AssertionError, TypeError, ValueError, OverflowError):  # e.g. 1e39 into a float32
        return False


def _quaternions(msg):
    out = []
    for path, _ in _leaves(msg):
        if path[-1] == "w" and all(hasattr(_parent(msg, path), c) for c in "xyz"):
            out.append(path[:-1])
    return out


def mutate(good, rng: np.random.Generator, kind: str | None = None):
    """(hostile copy of ``good``, description). ``kind`` picks the attack (else a random one)."""
    msg = copy.deepcopy(good)
    kinds = list(KINDS)
    for _ in range(20):  # a kind the message has no field for is redrawn
        k = kind or kinds[int(rng.integers(len(kinds)))]
        leaves = list(_leaves(msg))
        if k == "number":
            numbers = [(p, v) for p, v in leaves if isinstance(v, float) and p[-1] not in ("sec", "nanosec")]
            if numbers:
                path, _ = numbers[int(rng.integers(len(numbers)))]
                value = HOSTILE_FLOATS[int(rng.integers(len(HOSTILE_FLOATS)))]
                if _set(msg, path, value):
                    return msg, f"{'.'.join(path)} = {value!r}"
        elif k == "quaternion":
            quats = _quaternions(msg)
            if quats:
                path = quats[int(rng.integers(len(quats)))]
                q = _parent(msg, (*path, "w"))
                choice = int(rng.integers(4))
                values = ([0.0] * 4, [5e-324, 0.0, 0.0, 5e-324], [0.0, 0.0, 0.5, 0.5],
                          [1e30, 0.0, 0.0, 1.0])[choice]
                for c, v in zip("xyzw", values):
                    setattr(q, c, v)
                return msg, f"{'.'.join(path)} = {values}"
        elif k == "stamp":
            stamps = [p[:-1] for p, _ in leaves if p[-1] == "nanosec"]
            if stamps:
                path = stamps[int(rng.integers(len(stamps)))]
                st = _parent(msg, (*path, "sec"))
                offset = HOSTILE_STAMP_OFFSETS_S[int(rng.integers(len(HOSTILE_STAMP_OFFSETS_S)))]
                t = max(0.0, st.sec + st.nanosec * 1e-9 + offset)
                st.sec, st.nanosec = int(min(t, 2**31 - 1)), int((t % 1.0) * 1e9)
                return msg, f"{'.'.join(path)} moved {offset:+g} s"
        elif k == "frame":
            frames = [p for p, v in leaves if p[-1] in ("frame_id", "child_frame_id")]
            if frames:
                path = frames[int(rng.integers(len(frames)))]
                value = ("", "odom", "base_link", "map", "world", "x" * 300)[int(rng.integers(6))]
                if _set(msg, path, value):
                    return msg, f"{'.'.join(path)} = {value[:20]!r}"
        elif k == "array":
            arrays = [(p, v) for p, v in leaves if hasattr(v, "__len__") and not isinstance(v, str)]
            if arrays:
                path, value = arrays[int(rng.integers(len(arrays)))]
                n = len(value)
                new_len = (0, max(0, n - 1), n + 1, 3)[int(rng.integers(4))]
                kind_of = type(value[0]) if n else float
                try:
                    if isinstance(value, (bytes, bytearray)) or kind_of is int or "data" in path[-1]:
                        new = bytes(new_len) if isinstance(value, (bytes, bytearray)) else [0] * new_len
                    else:
                        new = [HOSTILE_FLOATS[int(rng.integers(len(HOSTILE_FLOATS)))]] * new_len
                    if _set(msg, path, new):
                        return msg, f"{'.'.join(path)} resized {n} -> {new_len}"
                except (TypeError, IndexError):
                    pass
        kinds = [x for x in kinds if x != k] or list(KINDS)
        kind = None
    return msg, "unchanged"


def mutate_wire(raw: bytes, rng: np.random.Generator, kind: str | None = None) -> tuple[bytes, str]:
    """(corrupted copy of the serialized message ``raw``, the attack): one of WIRE_KINDS."""
    k = kind or WIRE_KINDS[int(rng.integers(len(WIRE_KINDS)))]
    if k == "truncated":
        return raw[:int(rng.integers(0, len(raw)))], k
    if k == "empty":
        return b"", k
    if k == "big_endian":  # encapsulation CDR_BE: the values would read byte-swapped
        return b"\x00\x00" + raw[2:], k
    if k == "string_length":  # the header's frame_id length (after the stamp) far beyond the end
        return raw[:12] + (0xFFFFFFF0).to_bytes(4, "little") + raw[16:], k
    if k == "trailing":
        return raw + rng.bytes(int(rng.integers(4, 17))), k
    if k == "random":
        return rng.bytes(int(rng.integers(1, 2 * len(raw) + 2))), k
    raise ValueError(f"unknown wire attack {k!r}; one of {WIRE_KINDS}")


def all_finite_numbers(msg) -> bool:
    """True if every float field (recursively, arrays included) of ``msg`` is finite."""
    for _, value in _leaves(msg):
        if isinstance(value, float) and not math.isfinite(value):
            return False
        if hasattr(value, "__len__") and not isinstance(value, (str, bytes, bytearray)):
            try:
                if any(isinstance(v, float) and not math.isfinite(v) for v in value):
                    return False
            except TypeError:
                pass
    return True


class FuzzRun:
    """Attack one running node over ROS: hostile messages interleaved with good ones.

    ``inputs``: topic -> (message type, QoS, factory(t_ns) -> a good message stamped t_ns).
    ``outputs``: topic -> (message type, QoS, check(msg) -> None or why the output is bad).
    Every output is checked (non-finite numbers are always bad); :meth:`attack` publishes
    ``n`` rounds of good traffic on every input topic, replacing each message by a hostile
    copy with probability ``hostile_fraction``; :meth:`recover` sends good traffic only and
    returns the number of good outputs that came back. ``report()`` is what the tests assert
    on and the soak benchmark sums: messages tried, hostile ones by kind, outputs, violations.
    The node's clock is the test's (no sim time): stamps are "now" on the wall clock.
    """

    def __init__(self, node, executor, spin, inputs: dict, outputs: dict, seed: int = 0):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.serialization import serialize_message

        self._serialize = serialize_message

        self.node, self.executor, self.spin = node, executor, spin
        self.rng = np.random.default_rng(seed)
        self._inputs = {}
        for topic, (msg_type, qos, factory) in inputs.items():
            self._inputs[topic] = (node.create_publisher(msg_type, topic, qos), factory)
        self.outputs: dict[str, list] = {}
        self.violations: list[str] = []
        deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        for topic, (msg_type, qos, check) in outputs.items():
            self.outputs[topic] = []
            self._make_sub(msg_type, topic, check, qos if qos is not None else deep)
        self.sent_good = 0
        self.sent_hostile: dict[str, int] = {}
        self.unpublishable = 0

    def _make_sub(self, msg_type, topic, check, qos):
        def on_msg(msg):
            self.outputs[topic].append(msg)
            why = None if all_finite_numbers(msg) else "non-finite number"
            if why is None and check is not None:
                why = check(msg)
            if why is not None:
                self.violations.append(f"{topic}: {why}")
        self.node.create_subscription(msg_type, topic, on_msg, qos)

    def wait_matched(self, timeout_s: float = 20.0) -> bool:
        return self.spin(self.executor, lambda: all(p.get_subscription_count() > 0
                                                    for p, _ in self._inputs.values()), timeout_s)

    def _round(self, hostile_fraction: float, period_s: float) -> None:
        t_ns = self.node.get_clock().now().nanoseconds
        for pub, factory in self._inputs.values():
            msg = factory(t_ns)
            if msg is None:
                continue
            hostile = self.rng.random() < hostile_fraction
            if hostile and self.rng.random() < WIRE_FRACTION:
                raw, what = mutate_wire(self._serialize(msg), self.rng)
                pub.publish(raw)
                self.sent_hostile[f"wire_{what}"] = self.sent_hostile.get(f"wire_{what}", 0) + 1
            elif hostile:
                msg, what = mutate(msg, self.rng)
                kind = what.split(" ")[0].split("=")[0].split(".")[-1] or what
                try:
                    pub.publish(msg)
                except Exception:  # noqa: BLE001 - rclpy refuses to serialise some (wrong sizes)
                    self.unpublishable += 1
                    continue
                self.sent_hostile[kind] = self.sent_hostile.get(kind, 0) + 1
            else:
                pub.publish(msg)
                self.sent_good += 1
        end = self.node.get_clock().now().nanoseconds + int(period_s * 1e9)
        self.spin(self.executor, lambda: self.node.get_clock().now().nanoseconds >= end, period_s + 1.0,
                  step_s=period_s / 4)

    def attack(self, rounds: int, hostile_fraction: float = 0.5, period_s: float = 0.003) -> None:
        for _ in range(rounds):
            self._round(hostile_fraction, period_s)

    def recover(self, rounds: int, output_topic: str, period_s: float = 0.003) -> int:
        """Good traffic only; the number of messages on ``output_topic`` meanwhile (checked as always)."""
        before = len(self.outputs[output_topic])
        for _ in range(rounds):
            self._round(0.0, period_s)
        self.spin(self.executor, lambda: False, 0.2)  # the last answers
        return len(self.outputs[output_topic]) - before

    def report(self) -> dict:
        return {"good": self.sent_good, "hostile": sum(self.sent_hostile.values()),
                "hostile_by_kind": dict(sorted(self.sent_hostile.items())),
                "unpublishable": self.unpublishable,
                "outputs": {t: len(v) for t, v in self.outputs.items()},
                "violations": list(self.violations)}


def rounds_from_env(default: int) -> int:
    """Fuzz rounds per test: ``PRECLAND_FUZZ_ROUNDS`` (the soak benchmark) or ``default``."""
    import os

    return int(os.environ.get("PRECLAND_FUZZ_ROUNDS", default))


def record(name: str, report: dict, proc=None) -> None:
    """Append ``report`` to ``PRECLAND_FUZZ_REPORT`` (JSON lines) if set: the soak benchmark's input.

    ``proc`` (the node's process, anything with ``poll()``) adds ``crashed``: call this before
    asserting that the node is alive, so a crash reaches the soak's table, not only pytest's.
    """
    import json
    import os

    if proc is not None:
        report = {**report, "crashed": proc.poll() is not None}
    path = os.environ.get("PRECLAND_FUZZ_REPORT")
    if path:
        with open(path, "a") as f:
            f.write(json.dumps({"test": name, **report}) + "\n")
