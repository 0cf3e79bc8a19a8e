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
  lockstep_realtime_factor  (a) simulated seconds per wall second of rover_sim_node in lockstep
                            with dob_controller_node (both as processes, use_sim_time on the
                            controller), measured by the simulator from its first step to the
                            end of --lockstep-seconds of simulated time; median of --loop-repeats
  all_nodes_realtime_factor (b) the same for the main job's landing (precland_bringup.landing_run,
                            all four nodes, no recording): sim seconds per wall second over the
                            flown span (after the start request, until the nodes stop; the start
                            script's /clock); median of --loop-repeats landings
  recorded_realtime_factor  (c) (b) with the rosbag2 recorder in the start script's process
  recorded_kept_fraction    (c) messages in the bag / messages the simulator published over the
                            recorded span of sim time, per 400 Hz and 50 Hz stream (best effort:
                            a starved recorder loses samples); medians over the same runs
  *_cpu_s_per_sim_s         where the time goes: CPU seconds (user + system) of each process per
                            simulated second over the same span, medians over the same runs
Goals (issue 3): physics >= 40 000 steps/s, lockstep >= 2 x real time; (issue 12): (b) >= 3,
(c) >= 2 on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from precland_common.core.vehicle import GRAVITY_MPS2
from precland_common.ros import interfaces as itf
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


def _cpu_s(pid: int) -> float | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _own_cpu_s() -> float:
    t = os.times()
    return t.user + t.system


def bench_full_loop(record: bool, time_limit_s: float) -> dict:
    """One main-job landing through landing_run: sim seconds per wall second and CPU per process,
    both over the flown span only: from the first loop turn after the start request
    (START_LANDING_AT_S; start-up and discovery excluded) to the last turn before the nodes stop.
    The start script's /clock gives the sim time (the simulator's own /sim/events report comes
    only at the pause and at the end, which the time limit cuts off)."""
    from precland_bringup.landing_run import LandingRun
    from precland_bringup.scenario import START_LANDING_AT_S, LandingScenario

    span = {}  # 'first' / 'last': (wall_s, sim_s, {process: CPU s})

    def sample(run, sim_t_s):  # each loop turn of the start script
        if sim_t_s is None or sim_t_s <= START_LANDING_AT_S + 0.1:
            return
        cpu = {name: c for name, proc in run.procs.items() if (c := _cpu_s(proc.pid)) is not None}
        cpu[script] = _own_cpu_s()
        span.setdefault("first", (time.monotonic(), sim_t_s, cpu))
        span["last"] = (time.monotonic(), sim_t_s, cpu)

    script = "landing_run" + (" + recorder" if record else "")
    with tempfile.TemporaryDirectory() as tmp:
        run = LandingRun(LandingScenario(time_limit_s=time_limit_s), Path(tmp) / "run", record=record,
                         log=lambda *a, **k: None)
        run.hooks.append(sample)
        result = run.run()
        kept = _kept_fraction(result) if record else {}
    if "first" not in span:
        return {"error": f"the landing never got past the start request ({result.outcome})"}
    (w0, s0, c0), (w1, s1, c1) = span["first"], span["last"]
    sim_s = s1 - s0
    if sim_s <= 0.0:
        return {"error": f"no sim time flown ({result.outcome})"}
    final = run.events[-1] if run.events else {}
    return {"realtime_factor": sim_s / (w1 - w0), "sim_s": sim_s, "outcome": result.outcome,
            "lockstep_timeouts": final.get("lockstep_timeouts"), "kept_fraction": kept,
            "cpu_s_per_sim_s": {k: (c1[k] - c0[k]) / sim_s for k in c1 if k in c0}}


KEPT_TOPICS = {itf.QUAD_ODOM: 400.0, itf.WRENCH_CMD: 400.0, itf.CAMERA_IMAGE: 50.0}


def _kept_fraction(result) -> dict:
    """Per topic of KEPT_TOPICS: bag count / (rate x the bag's /clock span of sim time)."""
    from collections import Counter

    from precland_bringup.recorder import read_bag

    if not result.bag or result.bag_error:
        return {}
    counts, clock = Counter(), []
    for topic, _type, t_ns, _msg in read_bag(result.bag, topics=[*KEPT_TOPICS, itf.CLOCK]):
        counts[topic] += 1
        if topic == itf.CLOCK:
            clock.append(t_ns)
    span_s = (max(clock) - min(clock)) * 1e-9 if len(clock) > 1 else 0.0
    return {t: counts[t] / (rate * span_s) for t, rate in KEPT_TOPICS.items()} if span_s > 0 else {}


def _median_runs(runs: list[dict], prefix: str) -> dict:
    ok = [r for r in runs if "realtime_factor" in r]
    if not ok:
        return {f"{prefix}_realtime_factor": None, f"{prefix}_errors": [r.get("error") for r in runs]}
    out = {f"{prefix}_realtime_factor": statistics.median(r["realtime_factor"] for r in ok),
           f"{prefix}_realtime_factors": [round(r["realtime_factor"], 3) for r in ok],
           f"{prefix}_lockstep_timeouts": [r["lockstep_timeouts"] for r in ok]}
    names = sorted({n for r in ok for n in r["cpu_s_per_sim_s"]})
    out[f"{prefix}_cpu_s_per_sim_s"] = {
        n: round(statistics.median(r["cpu_s_per_sim_s"].get(n, 0.0) for r in ok), 3) for n in names}
    kept = [r["kept_fraction"] for r in ok if r.get("kept_fraction")]
    if kept:
        out[f"{prefix}_kept_fraction"] = {
            t: round(statistics.median(k[t] for k in kept), 3) for t in kept[0]}
    return out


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
    parser.add_argument("--loop-repeats", type=int, default=3, help="runs per lockstep figure (median)")
    parser.add_argument("--landing-time-limit", type=float, default=20.0, help="sim s per landing run")
    args = parser.parse_args(argv)
    res = {}
    res["physics_steps_per_s"] = best_of(args.repeats, bench_physics, args.physics_steps)
    res["physics_realtime_factor"] = res["physics_steps_per_s"] / 400.0
    res["sim_steps_per_s"] = best_of(args.repeats, bench_sim, args.sim_steps)
    res["camera_frames_per_s"] = best_of(args.repeats, bench_camera, args.camera_frames)
    if args.skip_lockstep:
        res["lockstep_realtime_factor"] = None
    else:
        runs = [bench_lockstep(args.lockstep_seconds, args.lockstep_timeout_s)
                for _ in range(args.loop_repeats)]
        ok = [r for r in runs if r.get("lockstep_realtime_factor") is not None]
        res.update(runs[-1] if not ok else dict(
            ok[0], lockstep_realtime_factor=statistics.median(r["lockstep_realtime_factor"] for r in ok),
            lockstep_realtime_factors=[round(r["lockstep_realtime_factor"], 3) for r in ok]))
        for prefix, record in (("all_nodes", False), ("recorded", True)):
            res.update(_median_runs([bench_full_loop(record, args.landing_time_limit)
                                     for _ in range(args.loop_repeats)], prefix))
    res["machine"] = {"python": platform.python_version(), "cpus": os.cpu_count(),
                      "platform": platform.platform()}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(res, indent=2))
    for key in ("physics_steps_per_s", "physics_realtime_factor", "sim_steps_per_s", "camera_frames_per_s",
                "lockstep_realtime_factor", "lockstep_timeouts", "all_nodes_realtime_factor",
                "recorded_realtime_factor"):
        if key in res:
            v = res[key]
            print(f"{key:26s} {v:,.2f}" if isinstance(v, float) else f"{key:26s} {v}")
    for prefix in ("all_nodes", "recorded"):
        for name, v in res.get(f"{prefix}_cpu_s_per_sim_s", {}).items():
            print(f"  {prefix} CPU s per sim s  {name:24s} {v:.3f}")
    for topic, v in res.get("recorded_kept_fraction", {}).items():
        print(f"  recorder kept            {topic:24s} {v:.3f}")
    if res.get("lockstep_error"):
        print(res["lockstep_error"], file=sys.stderr)
    print(f"json: {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
