"""The simulator's health items (no ROS): run state, lockstep barriers, commands, touchdown."""

import numpy as np
from precland_common.core.health import ERROR, OK, WARN, RateMeter
from precland_common.ros import interfaces as itf
from rover_sim.core.health import BarrierState, sim_health
from rover_sim.core.quadrotor import ContactEvent
from rover_sim.core.sim import Touchdown

SRV = itf.SIM_RESUME_SRV
ALL_HELD = [BarrierState("visible", True, True, False, 0), BarrierState("setpoint", True, True, False, 0),
            BarrierState("wrench", True, True, False, 0)]


def _wrench(hz=400.0, seconds=3.0):
    meter = RateMeter(itf.WRENCH_CMD)
    for k in range(int(hz * seconds)):
        meter.tick(k / hz)
    return meter.read(seconds)


def _touchdown(surface="platform", error_m=0.05):
    return Touchdown(2.5, surface, np.array([error_m, 0.0]), error_m, -0.3, 0.1, 2.0, False, "")


def _items(lockstep=True, paused=False, finished=False, barriers=ALL_HELD, recent=None, wrench_hz=400.0,
           landing=None, crash=None, rejected=None, rejected_recent=None):
    items = sim_health(lockstep, 3.0, 400.0, paused, finished, SRV, barriers, recent or {}, 3.0,
                       _wrench(wrench_hz), landing, 0 if landing is None else 4, crash, rejected or {},
                       rejected_recent or {})
    return {item.name: item for item in items}


def test_a_lockstep_run_with_every_peer_is_ok():
    items = _items()
    assert {n: i.level for n, i in items.items()} == {
        "simulation": OK, "lockstep": OK, "inputs": OK, "rejections": OK, "touchdown": OK}
    assert items["simulation"].message == "lockstep at 400 Hz, t = 3.0 s"
    assert items["lockstep"].message == "waiting for visible, setpoint, wrench; 0 timeouts so far"
    assert items["inputs"].message == "wrench 400 Hz (expected 400 Hz)"
    assert items["touchdown"].message == "no touchdown yet"


def test_run_states_and_real_time():
    assert _items(paused=True)["simulation"].message == (
        f"lockstep paused at t = 3.000 s (lockstep_pause_at_s): call {SRV} to go on")
    assert _items(finished=True)["simulation"].message == "finished at t = 3.000 s (duration_s)"
    realtime = _items(lockstep=False)
    assert realtime["simulation"].message.startswith("realtime at 400 Hz")
    assert realtime["lockstep"].level == OK
    assert realtime["lockstep"].message.startswith("real time: no barriers")


def test_barriers_dead_peers_and_timeouts():
    no_planner = [ALL_HELD[0], BarrierState("setpoint", True, False, False, 0), ALL_HELD[2]]
    item = _items(barriers=no_planner)["lockstep"]
    assert item.level == OK and item.message.endswith("(no publisher, skipped: setpoint)")
    stalled = [ALL_HELD[0], BarrierState("setpoint", True, True, True, 1), ALL_HELD[2]]
    item = _items(barriers=stalled)["lockstep"]
    assert item.level == WARN and item.message.startswith(
        "setpoint: landing_planner declared dead (1 timeouts), not waited for until it publishes again")
    assert item.values["setpoint.stalled"] is True and item.values["setpoint.timeouts"] == 1
    late = [*ALL_HELD[:2], BarrierState("wrench", True, True, False, 4)]
    item = _items(barriers=late, recent={"wrench": 2})["lockstep"]
    assert item.level == WARN and item.message.startswith("wrench: 2 timeouts in the last simulated second")
    assert _items(barriers=late)["lockstep"].level == OK  # old timeouts only counted
    gone = [*ALL_HELD[:2], BarrierState("wrench", True, False, True, 1)]
    item = _items(barriers=gone)["lockstep"]
    assert item.level == ERROR and item.message.startswith("wrench: dob_controller left the graph")


def test_commands_rejections_and_touchdowns():
    slow = _items(wrench_hz=100.0)["inputs"]
    assert slow.level == WARN
    assert slow.message.startswith(f"{itf.WRENCH_CMD} at 100 Hz, below the 200 Hz needed")
    rejected = _items(rejected={"wrench_nonfinite": 5}, rejected_recent={"wrench_nonfinite": 2})["rejections"]
    assert rejected.level == WARN and "wrench_nonfinite 2" in rejected.message
    landed = _items(landing=_touchdown())["touchdown"]
    assert landed.level == OK
    assert landed.message == ("last touchdown on the platform at t = 2.500 s (0.050 m from the platform "
                              "centre, 0.30 m/s, 4 contacts)")
    beside = _items(landing=_touchdown("ground", 0.9))["touchdown"]
    assert beside.level == WARN and beside.message.startswith("last touchdown on the ground at t = 2.500 s")
    crash = ContactEvent(2.5, "ground", np.zeros(3), -3.0, 70.0, True, "tilt 70 deg")
    crashed = _items(landing=_touchdown("ground"), crash=crash)["touchdown"]
    assert crashed.level == ERROR and crashed.message == "crashed at t = 2.500 s on the ground: tilt 70 deg"
