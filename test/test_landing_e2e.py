"""The main job end to end, every node in its own process (precland_bringup.landing_run).

What a user runs before flying: the simulator in lockstep, the tracker, the
planner (driven through its lifecycle services) and the DOB controller as
separate processes, started as `ros2 run` starts them; recorded, reported, and
the recording read back. The fault cases are in test_landing_e2e_faults.py (a
file of their own: pytest-xdist runs each file on one worker).
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from collections import Counter

import pytest
from precland_bringup.recorder import read_bag
from precland_bringup.scenario import LandingScenario
from precland_common.core.frames import DOB_CHANNELS
from precland_common.ros import interfaces as itf


@pytest.fixture(scope="module")
def landed(tmp_path_factory, e2e):
    """The main job's landing (./dev land: 2 m/s, default wind, seed 1), recorded, shared below.

    One landing under the reality profile (the main job's), not a statistic: lockstep makes it the
    same landing on every run (the repeatability test below), so this test asks for the landing (on
    the platform, upright) and leaves precision to the campaign's evaluation seeds.
    """
    from precland_common.ros.domains import lease_domain

    tmp = tmp_path_factory.mktemp("landing")
    # The main job's scenario, its 90 s limit too: this landing searched and descended again on a
    # clean clone and was 0.1 s into its final approach at 60 s, the limit this test had.
    scn = LandingScenario()
    with lease_domain() as lease:
        return e2e.fly(tmp, lease.domain_id, scn, record=True)


def test_lands_on_the_rover_at_2mps_with_wind(landed, e2e):
    run, result = landed
    assert result.outcome == "landed", result.as_dict()
    assert result.success
    assert result.row["surface"] == "platform"
    assert result.row["planar_error_m"] < 0.61  # on the 0.95 x 0.75 m platform: its half-diagonal 0.605
    assert not result.died
    assert e2e.pids_gone(run)  # every node and its children stopped
    # One touchdown line at INFO, however often the gear hops while the vehicle settles.
    sim_log = open(result.logs["rover_sim"]).read().splitlines()
    touchdown_lines = [line for line in sim_log if re.search(r"\[INFO\].*touchdown \d+:", line)]
    assert len(touchdown_lines) == 1 and "touchdown 1:" in touchdown_lines[0], sim_log[-20:]


def test_the_main_job_flies_the_same_landing_twice_message_for_message(landed, e2e, tmp_path):
    """Issue 12: lockstep is exact. The main job flown again in fresh processes (the suite's other
    worker busy beside it) gives the same result.json and a recording whose every message is the
    same byte for byte (bag_compare: the wall-clock /diagnostics and /sim/events' wall-time
    fields left out), ending at the same simulated step. The second flight resends every
    barrier's inputs after 2 ms without an answer (lockstep_resend_s; 0.5 s by default): most
    steps' inputs arrive twice, and the flight is still the same message for message."""
    from precland_bringup.bag_compare import compare
    from precland_common.ros.domains import lease_domain

    run, first = landed
    resend = {"rover_sim": {"lockstep_resend_s": 0.002}}
    resending = dataclasses.replace(run.scn, extra={**run.scn.extra, **resend})
    with lease_domain() as lease:
        run2, second = e2e.fly(tmp_path, lease.domain_id, resending, record=True)

    def outcome(r, out) -> dict:
        wall = ("wall_time_s", "lockstep_resends")
        text = json.dumps({k: v for k, v in r.as_dict().items() if k not in wall}, default=str)
        return json.loads(text.replace(str(out), "OUT"))

    assert second.lockstep_resends > 0
    assert outcome(second, run2.out) == outcome(first, run.out)
    assert compare(first.bag, second.bag) == []


def test_recording_reads_back_with_counts_and_types(landed):
    _, result = landed
    types, counts, stamps, odom_stamps = {}, Counter(), {}, []
    for topic, ros_type, t_ns, msg in read_bag(result.bag):
        types[topic] = ros_type
        counts[topic] += 1
        if topic == itf.QUAD_ODOM:
            odom_stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
        first, last = stamps.get(topic, (t_ns, t_ns))
        stamps[topic] = (min(first, t_ns), max(last, t_ns))
    sim_s = result.sim_time_s
    assert types[itf.QUAD_ODOM] == "nav_msgs/msg/Odometry"
    assert types[itf.CAMERA_IMAGE] == "sensor_msgs/msg/Image"
    assert types[itf.WRENCH_CMD] == "geometry_msgs/msg/WrenchStamped"
    assert types[itf.PLANNER_STATE] == "std_msgs/msg/String"
    # Rates of the topic table over the recorded span of sim time. Publishers keep only
    # their last sample (commands: reliable, depth 1; sensors: best effort), so a Python
    # recorder on a loaded machine may miss some: counts are bounded, not exact.
    first_clock_s, last_clock_s = (t * 1e-9 for t in stamps[itf.CLOCK])
    # The simulator steps only once the recorder's /clock reader has matched: the bag starts
    # with the flight (a reader matched late used to miss its first second), ...
    assert first_clock_s < 0.1, first_clock_s
    # ... and the summary's sim time is the newest /clock (the last step), not the
    # simulator's last event.
    assert abs(last_clock_s - sim_s) < 0.1, (last_clock_s, sim_s)
    # Offered QoS stored, so `ros2 bag play` replays the state topics transient-local.
    import yaml

    meta = yaml.safe_load(open(os.path.join(result.bag, "metadata.yaml")))["rosbag2_bagfile_information"]
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
           for t in meta["topics_with_message_count"]}
    assert qos["/landing_planner/state"][0]["durability"] == "transient_local"
    assert qos["/quad/odom"][0]["reliability"] == "best_effort"
    rates = ((itf.QUAD_ODOM, 400), (itf.WRENCH_CMD, 400), (itf.SETPOINT_ATT_ALT, 100),
             (itf.CAMERA_IMAGE, 50), (itf.LANDING_TARGET_VISIBLE, 50), (itf.QUAD_RANGE, 100))
    for topic, rate_hz in rates:
        # At most what the simulator published over the topic's own span of sim time (the
        # recorder can miss the first or last /clock samples, best effort, while it still has the
        # topic's). No lower bound: a starved recorder loses best-effort samples in the socket,
        # a figure of the machine's load, not of the code (58 % of /quad/odom kept on a clean
        # clone beside two campaign workers); bench/sim_speed.py reports it (recorded_kept_*).
        own_s = (stamps[topic][1] - stamps[topic][0]) * 1e-9
        assert 1 <= counts[topic] <= 1.02 * rate_hz * own_s + 5, (topic, counts[topic])
    # What it kept is the simulator's stream, each step's odometry once, on the 2.5 ms grid.
    assert len(set(odom_stamps)) == len(odom_stamps)
    assert all(s % 2_500_000 == 0 for s in odom_stamps)
    report = result.report_dir
    for name in ("fig12_approach.png", "fig13_altitude.png", "fig14_control.png", "fig15_attitude.png",
                 "fig16_top_view.png"):
        assert os.path.getsize(os.path.join(report, name)) > 10_000
    # The top view's footprints come from the recorded camera_info and the mount on /tf_static.
    from precland_bringup.report import _footprints, load_run

    prints = _footprints(load_run(result.bag))
    assert len(prints) >= 10 and sum(poly is not None for *_, poly in prints) >= 10
    table = open(os.path.join(report, "landing_table.md")).read()
    assert f"{100 * result.row['planar_error_m']:.1f}" in table and "| yes |" in table


def test_the_camera_offset_measured_from_the_recording_is_the_simulators(landed, tmp_path):
    """camera_time_offset on the main job's bag (images stamped on arrival, this landing's lag
    drawn from 40 +- 20 ms, +-10 ms jitter and a drifting offset on top): the offset it measures
    from a wide prior (50 +- 50 ms) is the simulator's lag, which nothing told the tracker."""
    from precland_bringup.closed_loop import build_simulation

    from precland_bringup import camera_time_offset

    run, result = landed
    truth_s = build_simulation(run.scn).camera_latency_s  # the per-landing draw, as rover_sim made it
    out = tmp_path / "offset.json"
    code = camera_time_offset.main([str(result.bag), "--json", str(out)])
    m = json.loads(out.read_text())
    assert m["odom_topic"] == itf.QUAD_ODOM_COMPANION  # the tracker's own input under reality
    assert code == 0 and m["settled"], m
    # Within 3 sigma of its own uncertainty plus the drift the landing-mean cannot hold (5 ms).
    assert abs(m["time_offset_s"] - truth_s) < 3 * m["time_offset_sigma_s"] + 0.005, (m, truth_s)
    assert m["prior_s"] == [0.05, 0.05] and len(m["trace"]) >= 5  # one line per segment


def test_the_in_process_loop_hands_its_cores_the_stamps_the_nodes_received(landed):
    """Issue 13: under the reality profile's latencies (companion odometry 40 Hz, 20 ms late; lidar
    20 ms late; images stamped on arrival 20-60 ms after the exposure, with jitter) every input
    stamp the recording holds is one that the in-process loop (closed_loop, the campaign's) hands
    the same core for the same landing. Compared over the first second, before the start request,
    while both loops hover the same way; a misstamped input (closed_loop once stamped a late
    estimate with the step's time) shifts a whole stream off the recorded stamps."""
    from collections import defaultdict

    from precland_bringup.closed_loop import InProcessLanding

    run, result = landed
    window_ns = 1_000_000_000
    values = run.scn.node_values("rover_sim")
    assert values["companion_estimate.latency_s"] > 0 and values["lidar.latency_s"] > 0
    assert values["camera.stamp_on_arrival"] and values["camera.latency_s"] > 0
    landing = InProcessLanding(dataclasses.replace(run.scn, time_limit_s=2.0))  # later deliveries too
    handed = defaultdict(set)

    def tap(core, method: str, topic: str, stamp_ns):
        inner = getattr(core, method)

        def wrapped(*args):
            handed[topic].add(stamp_ns(*args))
            return inner(*args)

        setattr(core, method, wrapped)

    def ns(t_s: float) -> int:
        return int(round(t_s * 1e9))

    tap(landing.supervisor, "step", itf.QUAD_ODOM, lambda state, t_s, *_: ns(t_s))
    tap(landing.tracker, "add_odom", itf.QUAD_ODOM_COMPANION, lambda s: ns(s.t_s))
    tap(landing.planner, "update_range", itf.QUAD_RANGE, lambda s: ns(s.t_s))
    tap(landing.planner, "update_gps", itf.ROVER_GPS, lambda fix: ns(fix.t_s))
    tap(landing.tracker, "submit_frame", itf.CAMERA_IMAGE, lambda frame: frame.key)
    landing.run()
    recorded = defaultdict(set)
    for topic, _, _, msg in read_bag(result.bag):
        if topic in handed:
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if stamp < window_ns:
                recorded[topic].add(stamp)
    for topic in handed:
        # The recorder may miss best-effort samples on a loaded machine: what it kept must match.
        assert recorded[topic], topic
        assert recorded[topic] <= handed[topic], (topic, sorted(recorded[topic] - handed[topic])[:5])


# Frame ids that name no place: the disturbance estimate's channels (dob_controller README).
NOT_TF_FRAMES = {DOB_CHANNELS}


def test_the_recording_holds_tf_for_every_frame_and_diagnostics_of_every_node(landed):
    """The main job's bag: /tf and /tf_static connect every frame id any recorded message uses to
    map, and /diagnostics holds the statuses of every node of the run."""
    _, result = landed
    used, edges, statuses = set(), {}, set()
    for topic, _, _, msg in read_bag(result.bag):
        if topic in (itf.TF, itf.TF_STATIC):
            for t in msg.transforms:
                edges[t.child_frame_id] = t.header.frame_id
        elif topic == itf.DIAGNOSTICS:
            statuses.update(s.name.split(":")[0] for s in msg.status)
        elif hasattr(msg, "header"):
            used.add(msg.header.frame_id)
            if getattr(msg, "child_frame_id", ""):
                used.add(msg.child_frame_id)
    used -= NOT_TF_FRAMES | {""}

    def reaches_map(frame, hops=0):
        if frame == itf.WORLD_FRAME:
            return True
        return frame in edges and hops < 10 and reaches_map(edges[frame], hops + 1)

    assert {"map", "base_link", "camera_optical", "lidar_link", "quad_enu", "landing_target",
            "rover_truth"} <= used, used
    assert all(reaches_map(f) for f in used), (sorted(f for f in used if not reaches_map(f)), edges)
    assert statuses >= {"dob_controller", "ir_beacon_tracker", "landing_planner", "rover_sim"}, statuses
