#!/usr/bin/env python3
"""How fast rover_sim runs: in-process physics, camera rendering, multi-process lockstep.

    python bench/sim_speed.py --json out/sim_speed.json

In-process figures are the best of --repeats runs (like timeit: the run least
disturbed by other load on a shared machine). Figures (JSON keys):
  physics_steps_per_s       QuadrotorPlant.step calls per second: one 400 Hz control step each
                            (2 RK4 substeps at the default 800 Hz), airborne, a wrench that
                            changes every step (no mixer cache hit), no sensors
  physics_realtime_factor   physics_steps_per_s / 400
  sim_steps_per_s           Simulation.sense() + Simulation.step(): physics, rover, disturbances
                            and every sensor model at its rate (camera frames included)
  camera_frames_per_s       CameraRenderer.render of a 320 x 200 mono8 frame with the beacon in view
  lockstep_realtime_factor  simulated seconds per wall second of rover_sim_node in lockstep with
                            dob_controller_node (both as processes, use_sim_time on the
                            controller), measured by the simulator from its first step to the
                            end of --lockstep-seconds of simulated time
Goals (issue 3): physics >= 40 000 steps/s, lockstep >= 2 x real time.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from precland_common.core.vehicle import GRAVITY_MPS2
from precland_common.ros.domains import lease_domain
from rover_sim.core.camera import CameraParams, CameraRenderer
from rover_sim.core.quadrotor import PlantParams, QuadrotorPlant, QuadState
from rover_sim.core.sim import SimParams, Simulation


def bench_physics(steps: int) -> float:
    params = PlantParams()
    hover = params.vehicle.mass_kg * GRAVITY_MPS2
    plant = QuadrotorPlant(params, QuadState(p_W_m=np.array([0.0, 0.0, 1000.0]),
                                             motor_forces_n=np.full(4, hover / 4)))
    # fast zero-mean torques (periods of 10-20 steps) keep it near level; every u differs
    us = [[hover * (1.0 + 0.01 * math.sin(0.01 * k)), 0.01 * math.sin(0.6 * k),
           0.01 * math.cos(0.5 * k), 0.005 * math.sin(0.3 * k)] for k in range(steps)]
    t0 = time.perf_counter()
    for u in us:
        plant.step(u)
    dt = time.perf_counter() - t0
    if plant.crash is not None:
        raise RuntimeError(f"benchmark flight crashed: {plant.crash.reason}")
    return steps / dt


def bench_sim(steps: int) -> float:
    sim = Simulation(SimParams(initial_z_m=3.0))
    hover = sim.params.plant.vehicle.mass_kg * GRAVITY_MPS2
    u = np.array([hover, 0.0, 0.0, 0.0])
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.sense()
        sim.step(u)
    return steps / (time.perf_counter() - t0)


def bench_camera(frames: int) -> float:
    cam = CameraRenderer(CameraParams(), np.random.default_rng(0))
    rng = np.random.default_rng(1)
    poses = [(np.array([*rng.uniform(-0.5, 0.5, 2), rng.uniform(1.0, 10.0)]), np.array([0.0, 0.0, 0.0, 1.0]))
             for _ in range(frames)]
    beacon = np.array([0.0, 0.0, 0.2])
    t0 = time.perf_counter()
    for p, q in poses:
        cam.render(p, q, beacon)
    return frames / (time.perf_counter() - t0)


def bench_lockstep(sim_seconds: float, timeout_s: float) -> dict:
    from precland_common.ros.processes import ExecutableNotFound, NodeProcess, find_executable

    try:
        find_executable("dob_controller", "dob_controller_node")
    except ExecutableNotFound as exc:
        return {"lockstep_realtime_factor": None,
                "lockstep_error": f"dob_controller_node not installed: {exc}"}
    env = dict(os.environ)
    lease = lease_domain()  # held while this function runs: no other run gets the domain
    env["ROS_DOMAIN_ID"] = str(lease.domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    with tempfile.TemporaryDirectory() as tmp:
        ctrl = NodeProcess("dob_controller", "dob_controller_node",
                           ["--ros-args", "-p", "use_sim_time:=true"], env=env,
                           log_path=Path(tmp) / "ctrl.log")
        sim = NodeProcess("rover_sim", "rover_sim_node",
                          ["--ros-args", "-p", f"duration_s:={sim_seconds}", "-p", "linger_s:=0.0"],
                          env=env, log_path=Path(tmp) / "sim.log")
        deadline = time.monotonic() + timeout_s
        while sim.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        sim.stop()
        ctrl.stop()
        out = sim.output()
    match = re.search(r"finished at t = [0-9.]+ s: (\{.*\})", out)
    if not match:
        return {"lockstep_realtime_factor": None,
                "lockstep_error": "simulator did not finish:\n" + out[-2000:]}
    summary = json.loads(match.group(1))
    return {"lockstep_realtime_factor": summary["realtime_factor"],
            "lockstep_sim_seconds": summary["t_s"], "lockstep_wall_seconds": summary["wall_time_s"],
            "lockstep_timeouts": summary["lockstep_timeouts"]}


def best_of(repeats: int, fn, n: int) -> float:
    """Highest rate of ``repeats`` runs (like timeit's min): the run least disturbed by other load."""
    return max(fn(n) for _ in range(repeats))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, default=Path("out/sim_speed.json"))
    parser.add_argument("--physics-steps", type=int, default=8000, help="per repeat")
    parser.add_argument("--sim-steps", type=int, default=2000, help="per repeat")
    parser.add_argument("--camera-frames", type=int, default=500, help="per repeat")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--lockstep-seconds", type=float, default=10.0)
    parser.add_argument("--lockstep-timeout-s", type=float, default=120.0)
    parser.add_argument("--skip-lockstep", action="store_true")
    args = parser.parse_args(argv)
    res = {}
    res["physics_steps_per_s"] = best_of(args.repeats, bench_physics, args.physics_steps)
    res["physics_realtime_factor"] = res["physics_steps_per_s"] / 400.0
    res["sim_steps_per_s"] = best_of(args.repeats, bench_sim, args.sim_steps)
    res["camera_frames_per_s"] = best_of(args.repeats, bench_camera, args.camera_frames)
    if args.skip_lockstep:
        res["lockstep_realtime_factor"] = None
    else:
        res.update(bench_lockstep(args.lockstep_seconds, args.lockstep_timeout_s))
    res["machine"] = {"python": platform.python_version(), "cpus": os.cpu_count(),
                      "platform": platform.platform()}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(res, indent=2))
    for key in ("physics_steps_per_s", "physics_realtime_factor", "sim_steps_per_s", "camera_frames_per_s",
                "lockstep_realtime_factor", "lockstep_timeouts"):
        if key in res:
            v = res[key]
            print(f"{key:26s} {v:,.2f}" if isinstance(v, float) else f"{key:26s} {v}")
    if res.get("lockstep_error"):
        print(res["lockstep_error"], file=sys.stderr)
    print(f"json: {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
