"""One end-to-end landing: rover_sim (lockstep) + dob_controller + ir_beacon_tracker + landing_planner.

    ./dev exec python bench/landing_planner_e2e.py [--speed 2.0] [--mode improved] [--seed 1]
        [--duration 40] [--sim-arg -p --sim-arg rover.straight_only:=true] [--planner-arg ...]

Starts the four installed nodes as `ros2 run` would (own ROS domain, localhost
discovery, sim time), the vehicle hovering 3 m up, 3 m behind the rover;
calls /landing_planner/start_landing at 3 s of sim time, prints every phase
change of /landing_planner/state and, at the end, the simulator's touchdown
report from /sim/events (error to the platform centre in platform axes,
vertical speed, tilt, lockstep timeouts). A measurement of the whole loop,
not a test: one run per call.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from precland_common.ros import interfaces as itf
from precland_common.ros.domains import lease_domain
from precland_common.ros.processes import NodeProcess
from std_msgs.msg import String
from std_srvs.srv import Trigger

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=2.0, help="rover speed (m/s)")
    ap.add_argument("--mode", default="improved", choices=("paper", "improved"))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration", type=float, default=40.0, help="simulated seconds")
    ap.add_argument("--sim-arg", action="append", default=[], help="extra rover_sim_node argument")
    ap.add_argument("--planner-arg", action="append", default=[], help="extra landing_planner_node argument")
    args = ap.parse_args()

    lease = lease_domain()  # held until exit: no other run on this machine gets this domain
    domain = lease.domain_id
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    env.pop("ROS_STATIC_PEERS", None)
    logs = Path(tempfile.mkdtemp(prefix="landing_planner_e2e_"))
    cfg = ROOT / "config"
    sim_time = ["-p", "use_sim_time:=true"]
    procs = [
        NodeProcess("landing_planner", "landing_planner_node",
                    ["--ros-args", "--params-file", str(cfg / "landing_planner.yaml"), *sim_time,
                     "-p", "autostart:=true", "-p", f"schedule_mode:={args.mode}", *args.planner_arg],
                    env=env, log_path=logs / "planner.log"),
        NodeProcess("dob_controller", "dob_controller_node",
                    ["--ros-args", "--params-file", str(cfg / "dob_controller.yaml"), *sim_time],
                    env=env, log_path=logs / "dob.log"),
        NodeProcess("ir_beacon_tracker", "ir_beacon_tracker_node",
                    ["--ros-args", "--params-file", str(cfg / "ir_beacon_tracker.yaml"), *sim_time],
                    env=env, log_path=logs / "tracker.log"),
    ]
    time.sleep(2.0)  # let the consumers come up before the lockstep simulator starts
    procs.append(NodeProcess("rover_sim", "rover_sim_node",
                             ["--ros-args", "--params-file", str(cfg / "rover_sim.yaml"),
                              "-p", "initial_z_m:=3.0", "-p", "initial_x_m:=-3.0",
                              "-p", f"rover.speed_mps:={args.speed}", "-p", f"duration_s:={args.duration}",
                              "-p", f"seed:={args.seed}", *args.sim_arg],
                             env=env, log_path=logs / "sim.log"))
    rclpy.init(domain_id=domain)
    node = rclpy.create_node("landing_planner_e2e")
    states, events = [], []
    node.create_subscription(String, itf.PLANNER_STATE, lambda m: states.append(json.loads(m.data)),
                             itf.STATE_QOS)
    node.create_subscription(String, itf.SIM_EVENTS, lambda m: events.append(json.loads(m.data)),
                             itf.STATE_QOS)
    start = node.create_client(Trigger, itf.START_LANDING_SRV)
    started, last_phase = False, None
    deadline = time.monotonic() + 60.0 + 10.0 * args.duration
    try:
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if states and states[-1]["phase"] != last_phase:
                last_phase = states[-1]["phase"]
                print(f"t={states[-1]['t']:7.2f}  {last_phase:15s} attempt {states[-1]['attempt']}: "
                      f"{states[-1]['reason']}", flush=True)
            if not started and states and states[-1]["t"] > 3.0:
                future = start.call_async(Trigger.Request())
                rclpy.spin_until_future_complete(node, future, timeout_sec=5.0)
                reply = future.result()
                print("start_landing:", reply.message if reply else "no answer", flush=True)
                started = True
            if (events and events[-1].get("finished")) or procs[-1].poll() is not None:
                break
    finally:
        for proc in procs:
            proc.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    final = events[-1] if events else {}
    td = final.get("touchdown")
    print(json.dumps({"touchdown": td, "crash": final.get("crash"),
                      "lockstep_timeouts_by_barrier": final.get("lockstep_timeouts_by_barrier"),
                      "logs": str(logs)}, indent=1))
    return 0 if td and td.get("surface") == "platform" and not td.get("crashed") else 1


if __name__ == "__main__":
    sys.exit(main())
