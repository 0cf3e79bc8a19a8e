"""The 400 Hz messages in their wire form (CDR), without building Python message objects.

rclpy turns every received message into a tree of Python objects (a nav_msgs/Odometry:
~60 us on a 2-core companion computer) and every published one back; at 400 Hz and three
readers of /quad/odom that was most of what the nodes did in a lockstep landing. A
``raw=True`` subscription hands over the serialized bytes instead and ``publish(bytes)``
sends bytes as they are; this module reads and writes those bytes for the few message
types that are std_msgs/Header, then string fields, then only float64 values:

    nav_msgs/Odometry          header, child_frame_id, 85 float64 (pose 7, covariance 36,
                               twist 6, covariance 36)
    sensor_msgs/Imu            header, 37 float64 (orientation 4 + covariance 9, angular
                               velocity 3 + 9, linear acceleration 3 + 9)
    geometry_msgs/WrenchStamped header, 6 float64 (force, torque)

The wire format is the one every ROS 2 middleware uses (XCDR1, little endian here):
a 4-byte encapsulation header (0x00 0x01 = CDR little endian), then the fields in order,
each aligned to its own size counted from after the encapsulation header; a string is a
uint32 length (with the terminating NUL) and its bytes. Nothing else changes for a user:
``ros2 topic echo``, the recorder and a typed subscriber see the same messages
(test_common_cdr.py checks both directions against rclpy's own serialization).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from precland_common.core import stamps

ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"
_ENCAPSULATION_BYTES = 4
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_UINT32 = struct.Struct("<I")


class MalformedMessage(ValueError):
    """Bytes that are not a little-endian CDR message of the expected layout."""


@dataclass(frozen=True)
class Layout:
    """A message type as Header + ``strings`` more strings + ``doubles`` float64 values."""

    type_name: str
    strings: int
    doubles: int


ODOMETRY = Layout("nav_msgs/msg/Odometry", strings=1, doubles=85)
IMU = Layout("sensor_msgs/msg/Imu", strings=0, doubles=37)
WRENCH_STAMPED = Layout("geometry_msgs/msg/WrenchStamped", strings=0, doubles=6)

# Where the fields lie among the float64 values (slices of Decoded.values / Writer offsets).
ODOM_POSITION, ODOM_ORIENTATION, ODOM_POSE_COVARIANCE = slice(0, 3), slice(3, 7), slice(7, 43)
ODOM_LINEAR, ODOM_ANGULAR, ODOM_TWIST_COVARIANCE = slice(43, 46), slice(46, 49), slice(49, 85)
IMU_ORIENTATION, IMU_ORIENTATION_COVARIANCE = slice(0, 4), slice(4, 13)
IMU_ANGULAR_VELOCITY, IMU_ANGULAR_VELOCITY_COVARIANCE = slice(13, 16), slice(16, 25)
IMU_LINEAR_ACCELERATION, IMU_LINEAR_ACCELERATION_COVARIANCE = slice(25, 28), slice(28, 37)
WRENCH_FORCE, WRENCH_TORQUE = slice(0, 3), slice(3, 6)


@dataclass(frozen=True)
class Decoded:
    """One message read from its bytes: header stamp and frame, the other strings, the values."""

    sec: int
    nanosec: int
    frame_id: str
    strings: tuple[str, ...]
    values: np.ndarray  # float64, a view of the received bytes (read-only for bytes): copy to keep

    @property
    def stamp_ns(self) -> int:
        return stamps.ns_from_sec_nanosec(self.sec, self.nanosec)


def _pad8(offset: int) -> int:
    return (offset + 7) & ~7


def time_bytes(t_ns: int) -> bytes:
    """A serialized message that is one builtin_interfaces/Time (rosgraph_msgs/Clock)."""
    return ENCAPSULATION_CDR_LE + _STAMP.pack(*_sec_nanosec(t_ns, "rosgraph_msgs/msg/Clock"))


def _sec_nanosec(t_ns: int, what: str) -> tuple[int, int]:
    """(sec, nanosec) of a stamp to write; ValueError if sec does not fit the message's int32."""
    sec, nanosec = stamps.sec_nanosec_from_ns(t_ns)
    if not -2**31 <= sec < 2**31:
        raise ValueError(f"{what}: stamp {t_ns} ns does not fit an int32 sec")
    return sec, nanosec


def _check_nanosec(what: str, nanosec: int) -> None:
    why = stamps.nanosec_problem(nanosec)
    if why is not None:
        raise MalformedMessage(f"{what}: {why}")


def stamp_ns(raw: bytes) -> int:
    """The header stamp (integer ns) of any serialized message that starts with a std_msgs/Header."""
    if len(raw) < _ENCAPSULATION_BYTES + _STAMP.size:
        raise MalformedMessage(f"{len(raw)} bytes: too short for a header stamp")
    sec, nanosec = _STAMP.unpack_from(raw, _ENCAPSULATION_BYTES)
    _check_nanosec("header", nanosec)
    return stamps.ns_from_sec_nanosec(sec, nanosec)


def decode(layout: Layout, raw: bytes) -> Decoded:
    """``raw`` (a serialized ``layout.type_name``) -> Decoded; MalformedMessage if it is not one."""
    if raw[:2] != ENCAPSULATION_CDR_LE[:2]:
        raise MalformedMessage(f"{layout.type_name}: encapsulation {bytes(raw[:2]).hex()}, "
                               "expected CDR little endian (0001)")
    size = len(raw) - _ENCAPSULATION_BYTES
    if size < _STAMP.size:
        raise MalformedMessage(f"{layout.type_name}: {len(raw)} bytes, too short")
    sec, nanosec = _STAMP.unpack_from(raw, _ENCAPSULATION_BYTES)
    _check_nanosec(layout.type_name, nanosec)
    offset = _STAMP.size  # from here on counted from after the encapsulation header
    strings = []
    for _ in range(1 + layout.strings):
        offset = (offset + 3) & ~3
        if offset + 4 > size:
            raise MalformedMessage(f"{layout.type_name}: ends inside a string length")
        (n,) = _UINT32.unpack_from(raw, _ENCAPSULATION_BYTES + offset)
        start = _ENCAPSULATION_BYTES + offset + 4
        if n < 1 or offset + 4 + n > size or raw[start + n - 1] != 0:
            raise MalformedMessage(f"{layout.type_name}: string of length {n} does not fit "
                                   f"or is not NUL-terminated")
        try:
            strings.append(bytes(raw[start:start + n - 1]).decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise MalformedMessage(f"{layout.type_name}: a string is not UTF-8 ({exc})") from None
        offset += 4 + n
    offset = _pad8(offset)
    # A writer may pad the payload to a multiple of 4 (XCDR: the padding count is in the
    # encapsulation options); ours end on a float64, so there is none, but it is no error.
    if not 0 <= size - offset - 8 * layout.doubles <= 3:
        raise MalformedMessage(f"{layout.type_name}: {size - offset} bytes of values, "
                               f"expected {8 * layout.doubles}")
    values = np.frombuffer(raw, dtype="<f8", count=layout.doubles, offset=_ENCAPSULATION_BYTES + offset)
    return Decoded(sec, nanosec, strings[0], tuple(strings[1:]), values)


class Writer:
    """Serialized messages of one layout with fixed strings (the frames): only the stamp and the
    values that change are written per message; the rest (covariances) is set once.

    ``write(t_ns, (start, values), ...)`` -> bytes for ``Publisher.publish``.
    """

    def __init__(self, layout: Layout, frame_id: str, strings: tuple[str, ...] = (),
                 values=None):
        if len(strings) != layout.strings:
            raise ValueError(f"{layout.type_name}: {layout.strings} strings after the header, "
                             f"got {len(strings)}")
        head = bytearray(_STAMP.size)
        for s in (frame_id, *strings):
            head += bytes((-len(head)) % 4)
            data = s.encode("utf-8") + b"\x00"
            head += _UINT32.pack(len(data)) + data
        head += bytes(_pad8(len(head)) - len(head))
        self._values_at = _ENCAPSULATION_BYTES + len(head)
        self._buf = bytearray(ENCAPSULATION_CDR_LE) + head + bytes(8 * layout.doubles)
        self._layout = layout
        self._formats: dict[int, struct.Struct] = {}
        if values is not None:
            v = np.asarray(values, dtype="<f8")
            if v.shape != (layout.doubles,):
                raise ValueError(f"{layout.type_name}: {layout.doubles} values, got shape {v.shape}")
            self._buf[self._values_at:] = v.tobytes()

    def write(self, t_ns: int, *chunks: tuple[int, object]) -> bytes:
        """The message stamped ``t_ns`` with ``values`` written from index ``start`` for each
        (start, values) chunk; the values not written keep what they had."""
        sec, nanosec = _sec_nanosec(t_ns, self._layout.type_name)
        for start, values in chunks:  # all checked before any is written
            if start < 0 or start + len(values) > self._layout.doubles:
                raise ValueError(f"{self._layout.type_name}: values {start}..{start + len(values)} "
                                 f"outside 0..{self._layout.doubles}")
        _STAMP.pack_into(self._buf, _ENCAPSULATION_BYTES, sec, nanosec)
        for start, values in chunks:
            n = len(values)
            fmt = self._formats.get(n)
            if fmt is None:
                fmt = self._formats[n] = struct.Struct(f"<{n}d")
            fmt.pack_into(self._buf, self._values_at + 8 * start, *values)
        return bytes(self._buf)
