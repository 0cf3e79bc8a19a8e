"""The simulator's health in words (no ROS): run state, lockstep barriers, commands, touchdown.

:func:`sim_health` turns what the node tracks into precland_common HealthItems, all on sim
time (the node publishes them once per simulated second, on pause and at the end):

* ``simulation``: mode (lockstep / realtime), rate, sim time, paused, finished: always OK;
* ``lockstep``: per barrier whether it is waited for, has a publisher, is stalled, and its
  timeouts; ERROR when the controller left (the vehicle flies on its last command), WARN when
  a peer is declared dead (stalled) or a barrier timed out in the last simulated second;
* ``inputs``: /quad/wrench_cmd against the control rate (one command per state);
* ``rejections``: rejected inputs by reason;
* ``touchdown``: ERROR after a crash, WARN when the vehicle rests on the ground beside the
  platform, else OK (on the platform, or no touchdown yet).
"""

from __future__ import annotations

from dataclasses import dataclass

from precland_common.core import health as common
from precland_common.core.health import ERROR, OK, WARN, HealthItem

from rover_sim.core.quadrotor import ContactEvent
from rover_sim.core.sim import Touchdown

BARRIER_PEERS = {"wrench": "dob_controller", "setpoint": "landing_planner", "visible": "ir_beacon_tracker"}
MIN_COMMAND_RATE_FRACTION = 0.5  # of the control rate: below it most steps fly a stale command


@dataclass(frozen=True)
class BarrierState:
    name: str  # 'wrench', 'setpoint', 'visible'
    waited: bool  # in lockstep_barriers
    present: bool  # its topic has a publisher
    stalled: bool  # its peer was declared dead and it has not published since
    timeouts: int


def _run(lockstep: bool, t_s: float, rate_hz: float, paused: bool, finished: bool,
         resume_srv: str) -> HealthItem:
    mode = "lockstep" if lockstep else "realtime"
    values = {"mode": mode, "t_s": t_s, "control_rate_hz": rate_hz, "paused": paused, "finished": finished}
    if finished:
        return HealthItem("simulation", OK, f"finished at t = {t_s:.3f} s (duration_s)", values)
    if paused:
        return HealthItem("simulation", OK, f"lockstep paused at t = {t_s:.3f} s (lockstep_pause_at_s): "
                          f"call {resume_srv} to go on", values)
    return HealthItem("simulation", OK, f"{mode} at {rate_hz:g} Hz, t = {t_s:.1f} s", values)


def _lockstep(lockstep: bool, barriers: list[BarrierState], recent_timeouts: dict,
              timeout_s: float) -> HealthItem:
    values = {}
    for b in barriers:
        values.update({f"{b.name}.waited": b.waited, f"{b.name}.present": b.present,
                       f"{b.name}.stalled": b.stalled, f"{b.name}.timeouts": b.timeouts})
    if not lockstep:
        return HealthItem("lockstep", OK, "real time: no barriers, every step uses the latest command",
                          values)
    waited = [b for b in barriers if b.waited]
    if any(b.stalled and b.name == "wrench" for b in waited):
        return HealthItem("lockstep", ERROR, f"wrench: {BARRIER_PEERS['wrench']} left the graph: not waiting "
                          "for it, the vehicle flies on its last command; start it again", values)
    problems = [f"{b.name}: {BARRIER_PEERS[b.name]} declared dead ({b.timeouts} timeouts), not waited for "
                "until it publishes again; is it running?" for b in waited if b.stalled]
    problems += [f"{b.name}: {recent_timeouts[b.name]} timeouts in the last simulated second, each waited "
                 f"the dead-node limit ({timeout_s:g} s, wall clock); is {BARRIER_PEERS[b.name]} "
                 "overloaded or stopped?" for b in waited if not b.stalled and recent_timeouts.get(b.name)]
    if problems:
        return HealthItem("lockstep", WARN, "; ".join(problems), values)
    held = [b.name for b in waited if b.present]
    absent = [b.name for b in waited if not b.present]
    text = f"waiting for {', '.join(held) or 'nothing'}; {sum(b.timeouts for b in barriers)} timeouts so far"
    if absent:
        text += f" (no publisher, skipped: {', '.join(absent)})"
    return HealthItem("lockstep", OK, text, values)


def _touchdown(landing: Touchdown | None, touchdowns: int, crash: ContactEvent | None) -> HealthItem:
    values = {"touchdowns": touchdowns, "crashed": crash is not None}
    if landing is not None:
        values.update({"surface": landing.surface, "t_s": landing.t_s, "error_m": landing.error_m,
                       "vertical_speed_mps": landing.vertical_speed_mps})
    if crash is not None:
        return HealthItem("touchdown", ERROR, f"crashed at t = {crash.t_s:.3f} s on the {crash.surface}: "
                          f"{crash.reason}", values)
    if landing is None:
        return HealthItem("touchdown", OK, "no touchdown yet", values)
    where = (f"{landing.error_m:.3f} m from the platform centre, {abs(landing.vertical_speed_mps):.2f} m/s, "
             f"{touchdowns} contacts")
    if landing.surface != "platform":
        return HealthItem("touchdown", WARN, f"last touchdown on the {landing.surface} at t = "
                          f"{landing.t_s:.3f} s, beside the platform ({where})", values)
    return HealthItem("touchdown", OK, f"last touchdown on the platform at t = {landing.t_s:.3f} s ({where})",
                      values)


def sim_health(lockstep: bool, t_s: float, control_rate_hz: float, paused: bool, finished: bool,
               resume_srv: str, barriers: list[BarrierState], recent_timeouts: dict,
               lockstep_timeout_s: float, wrench: common.RateReading, landing: Touchdown | None,
               touchdowns: int, crash: ContactEvent | None, rejected: dict,
               rejected_recent: dict) -> list[HealthItem]:
    """``recent_timeouts``: lockstep timeouts by barrier in the last simulated second;
    ``rejected`` / ``rejected_recent``: rejected inputs by reason since the start / the last report."""
    inputs = common.input_rates({"wrench": (wrench, common.Expectation(
        MIN_COMMAND_RATE_FRACTION * control_rate_hz, control_rate_hz,
        consequence=f"most steps fly a stale command; is {BARRIER_PEERS['wrench']} running?"))})
    return [_run(lockstep, t_s, control_rate_hz, paused, finished, resume_srv),
            _lockstep(lockstep, barriers, recent_timeouts, lockstep_timeout_s), inputs,
            common.rejections(rejected, rejected_recent), _touchdown(landing, touchdowns, crash)]
