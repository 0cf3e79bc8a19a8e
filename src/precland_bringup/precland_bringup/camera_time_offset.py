"""A vehicle's camera time offset measured from a recording (issue 13).

The IR camera's images are stamped on arrival at the companion computer; the
tracker needs ``t_d`` = image stamp - exposure instant, on the odometry's clock
(ir_beacon_tracker README, "Camera time offset"). In flight the node estimates it
online from a prior (``time_offset_initial_s`` +- ``time_offset_sigma_s``); this
tool measures it once from a bag so the prior can be set to the vehicle's own
value:

    ros2 run precland_bringup camera_time_offset BAG [--prior-s 0.05 --prior-sigma-s 0.05]

It replays the bag's odometry, lidar, CameraInfo and images through the
tracker's own core (``BeaconTracker``, configured from config/ir_beacon_tracker.yaml
plus ``--set NAME=VALUE``) with the estimation on and a wide prior, and prints
the estimate after every completed segment and the final value with its sigma.
Record a few seconds of hover over the beacon with gentle rocking (body rates of a
few tenths of rad/s): without rotation or relative motion the images carry no
timing information and the estimate stays at its prior (the tool says so).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ir_beacon_tracker.conversions import camera_from_info, image_to_array, range_sample_from_msg
from ir_beacon_tracker.core.tracker import BeaconTracker, CameraFrame
from ir_beacon_tracker.parameters import build, parameter_defaults
from precland_common.core.frames import FrameNames, prefix_for_namespace
from precland_common.core.params import load_params_file
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import (
    InvalidMessage,
    stamp_to_ns,
    stamp_to_s,
    vehicle_state_from_odometry,
)

from precland_bringup.recorder import bag_namespace, read_bag
from precland_bringup.scenario import params_file

NODE = "ir_beacon_tracker"
# The tracker's odometry input: the companion-side estimate when the bag has it (what the
# tracker consumes under the reality profile), else the flight controller's /quad/odom.
ODOM_TOPICS = (itf.QUAD_ODOM_COMPANION, itf.QUAD_ODOM)
WIDE_PRIOR_S = (0.05, 0.05)  # centre and sigma: covers 0-150 ms at 2 sigma
# A settled estimate has taken this many segments and its sigma has fallen below this share of
# the prior's: otherwise the bag held too little timing information (the tool says so).
SETTLED_SEGMENTS = 5
SETTLED_SIGMA_FRACTION = 0.5


@dataclass
class Measurement:
    odom_topic: str
    offset_s: float
    sigma_s: float
    prior_s: tuple[float, float]
    segments_used: int
    frames: int
    # (image stamp, t_d, sigma) in s, after each completed segment
    trace: list[tuple[float, float, float]] = field(default_factory=list)
    rejected: Counter = field(default_factory=Counter)

    @property
    def settled(self) -> bool:
        return (self.segments_used >= SETTLED_SEGMENTS
                and self.sigma_s <= SETTLED_SIGMA_FRACTION * self.prior_s[1])

    def as_dict(self) -> dict:
        return {"odom_topic": self.odom_topic, "time_offset_s": self.offset_s,
                "time_offset_sigma_s": self.sigma_s, "prior_s": list(self.prior_s),
                "segments_used": self.segments_used, "frames": self.frames, "settled": self.settled,
                "rejected": dict(self.rejected), "trace": [list(t) for t in self.trace]}


def tracker_values(params_path: Path | None, overrides: dict, prior_s: tuple[float, float]) -> dict:
    """The tracker's parameters: defaults, the YAML file, the overrides; estimation on, wide prior."""
    values = parameter_defaults()
    values.update(load_params_file(params_path or params_file(NODE), NODE))
    values.update(overrides)
    values.update({"time_offset_estimation": True, "time_offset_initial_s": float(prior_s[0]),
                   "time_offset_sigma_s": float(prior_s[1])})
    return values


def pick_odom_topic(bag: Path) -> str:
    present = {topic for topic, *_ in read_bag(bag, topics=set(ODOM_TOPICS))}
    for topic in ODOM_TOPICS:
        if topic in present:
            return topic
    raise SystemExit(f"camera_time_offset: {bag} has none of {', '.join(ODOM_TOPICS)}; pass --odom-topic")


def measure(bag: Path, values: dict, odom_topic: str) -> Measurement:
    """Replay ``bag`` through a BeaconTracker built from ``values`` (tracker_values)."""
    detector, mount, tracker_params, node_params = build(values)
    tracker = BeaconTracker(tracker_params, detector, mount)
    prior = (float(values["time_offset_initial_s"]), float(values["time_offset_sigma_s"]))
    out = Measurement(odom_topic, *tracker.time_offset, prior, 0, 0)
    camera, last = None, tracker.time_offset
    topics = {odom_topic, itf.QUAD_RANGE, itf.CAMERA_INFO, itf.CAMERA_IMAGE}
    frames = FrameNames.from_parameter(prefix_for_namespace(bag_namespace(bag)))  # as landing_run set it
    # Messages in the order the recorder received them: as the node would have seen them.
    for topic, _, _, msg in read_bag(bag, topics=topics):
        try:
            if topic == odom_topic:
                tracker.add_odom(vehicle_state_from_odometry(msg, node_params.envelope, frames.world,
                                                             frames.body))
            elif topic == itf.QUAD_RANGE:
                sample, low, high = range_sample_from_msg(msg)
                if math.isfinite(sample.range_m) and not tracker.add_range(sample, low, high):
                    out.rejected["range_invalid"] += 1
            elif topic == itf.CAMERA_INFO:
                camera = camera_from_info(msg)
            elif camera is not None:
                key = stamp_to_ns(msg.header.stamp)
                tracker.submit_frame(CameraFrame(key * 1e-9, image_to_array(msg), camera, key))
                out.frames += 1
        except InvalidMessage as exc:
            out.rejected[exc.reason] += 1
        if tracker.time_offset != last:
            last = tracker.time_offset
            out.trace.append((stamp_to_s(msg.header.stamp), *last))
    out.offset_s, out.sigma_s = tracker.time_offset
    out.segments_used = tracker.offset.segments_used
    return out


def _parse_set(items: list[str]) -> dict:
    import yaml

    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise SystemExit(f"camera_time_offset: --set expects NAME=VALUE, got '{item}'")
        out[name] = yaml.safe_load(text)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", type=Path, help="a rosbag2 (MCAP) recording, e.g. landing_run's run/bag")
    parser.add_argument("--odom-topic", default=None,
                        help=f"the tracker's odometry (default: the first of {', '.join(ODOM_TOPICS)} "
                             "in the bag)")
    parser.add_argument("--params", type=Path, default=None,
                        help="the tracker's parameter file (default: config/ir_beacon_tracker.yaml)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override one tracker parameter (repeatable)")
    parser.add_argument("--prior-s", type=float, default=WIDE_PRIOR_S[0], help="prior centre of t_d [s]")
    parser.add_argument("--prior-sigma-s", type=float, default=WIDE_PRIOR_S[1], help="prior sigma of t_d [s]")
    parser.add_argument("--json", type=Path, default=None, help="also write the measurement as JSON")
    args = parser.parse_args(argv)
    if not args.bag.exists():
        parser.error(f"no bag at {args.bag}")
    if args.odom_topic is None:
        odom_topic = pick_odom_topic(args.bag)
    else:  # as `ros2 bag info` shows it (/uav1/quad/odom) or as the interface names it (quad/odom)
        odom_topic = itf.relative_to("/" + args.odom_topic.lstrip("/"), bag_namespace(args.bag))
        if not any(True for _ in read_bag(args.bag, topics={odom_topic})):
            parser.error(f"--odom-topic {args.odom_topic}: no such topic with messages in {args.bag}")
    values = tracker_values(args.params, _parse_set(args.set), (args.prior_s, args.prior_sigma_s))
    m = measure(args.bag, values, odom_topic)
    print(f"odometry {m.odom_topic}; {m.frames} frames; prior {1e3 * m.prior_s[0]:.1f} +- "
          f"{1e3 * m.prior_s[1]:.1f} ms")
    print("| image stamp s | t_d ms | sigma ms |\n|---:|---:|---:|")
    for t_s, td_s, sigma_s in m.trace:
        print(f"| {t_s:.2f} | {1e3 * td_s:.1f} | {1e3 * sigma_s:.1f} |")
    if m.rejected:
        print(f"rejected messages: {dict(m.rejected)}")
    print(f"time_offset_s: {m.offset_s:.4f} (sigma {m.sigma_s:.4f} s, {m.segments_used} segments)")
    if m.settled:
        print(f"set it as the tracker's prior: time_offset_initial_s: {m.offset_s:.3f}, "
              f"time_offset_sigma_s: {max(m.sigma_s, 0.005):.3f}")
    else:
        print(f"not settled (fewer than {SETTLED_SEGMENTS} segments or sigma above "
              f"{SETTLED_SIGMA_FRACTION:g} x the prior's): record longer over the beacon, rocking gently")
    if args.json is not None:
        args.json.write_text(json.dumps(m.as_dict(), indent=1) + "\n")
    return 0 if m.settled else 1


if __name__ == "__main__":
    sys.exit(main())
