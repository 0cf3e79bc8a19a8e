"""The bridge's health in words: link, streams, EKF origin, time sync, setpoint stream.

:func:`bridge_health` turns the bridge's state into :class:`HealthItem` s, one
per concern, each with a level (OK / WARN / ERROR, the diagnostic_msgs
levels), a sentence saying what is wrong and what to do, and key values (the
levels and :class:`HealthItem` are every node's: precland_common.core.health).
The node publishes them as ``diagnostic_msgs/DiagnosticArray`` on
``/diagnostics`` (rqt_robot_monitor, Foxglove; precland_common.ros.diagnostics)
and logs a change of level. ROS-free: everything is an argument.
"""

from __future__ import annotations

from precland_common.core.health import ERROR, OK, WARN, HealthItem

__all__ = ["ERROR", "OK", "WARN", "HealthItem", "bridge_health"]

NO_ORIGIN_TEXT = ("no LOCAL_POSITION_NED although attitude streams: the FCU's EKF has no origin yet "
                  "(ArduPilot: a GPS fix or SET_GPS_GLOBAL_ORIGIN, ~40 s after start in SITL; PX4: no "
                  "local position estimate); /quad/odom stays silent until it has one")


def _link(fcu, link_stats: dict, link_timeout_s: float) -> HealthItem:
    values = {"autopilot": fcu.autopilot, "system_id": fcu.system_id, "mode": fcu.mode,
              "armed": fcu.armed, "link_losses": fcu.link_losses, "heartbeats": fcu.heartbeats,
              **{f"link.{k}": v for k, v in sorted(link_stats.items())}}
    if not fcu.connected:
        text = ("no FCU heartbeat yet" if fcu.heartbeats == 0
                else f"FCU link lost: no heartbeat for {link_timeout_s:g} s")
        return HealthItem("link", ERROR, text, values)
    return HealthItem("link", OK, f"connected to {fcu.autopilot} (system {fcu.system_id}), mode "
                      f"{fcu.mode}, {'armed' if fcu.armed else 'disarmed'}", values)


def _streams(connected: bool, report: dict, reboots: int) -> HealthItem:
    values = {f"{name}.{k}": v for name, r in report.items() for k, v in r.items()
              if k in ("state", "requested_hz", "observed_hz", "last_result")}
    values["fcu_reboots"] = reboots
    if not connected:
        return HealthItem("streams", ERROR, "no FCU link", values)
    missing = [f"{name} ({r['state']}{': ' + r['last_result'] if r['last_result'] else ''})"
               for name, r in sorted(report.items()) if r["state"] != "ok"]
    if missing:
        return HealthItem("streams", WARN, "not streaming: " + ", ".join(missing), values)
    slow = [f"{name} {r['observed_hz']:g} of {r['requested_hz']:g} Hz" for name, r in sorted(report.items())
            if r["observed_hz"] < 0.5 * r["requested_hz"]]
    if slow:
        return HealthItem("streams", WARN, "below half the requested rate: " + ", ".join(slow), values)
    return HealthItem("streams", OK, f"{len(report)} streams at their requested rates", values)


def _ekf_origin(connected: bool, attitude_ok: bool, position_ok: bool) -> HealthItem:
    values = {"local_position": position_ok, "attitude": attitude_ok}
    if not connected:
        return HealthItem("ekf_origin", ERROR, "no FCU link", values)
    if position_ok:
        return HealthItem("ekf_origin", OK, "local position streaming", values)
    if attitude_ok:
        return HealthItem("ekf_origin", WARN, NO_ORIGIN_TEXT, values)
    return HealthItem("ekf_origin", WARN, "no attitude and no local position from the FCU yet", values)


def _time_sync(offset_s: float | None, stats: dict) -> HealthItem:
    values = {"fcu_time_offset_s": offset_s, **stats}
    if offset_s is None:
        return HealthItem("time_sync", WARN, "FCU clock not confirmed yet: telemetry is held back", values)
    return HealthItem("time_sync", OK, f"FCU boot time + {offset_s:.3f} s = ROS time", values)


def _setpoints(streaming: bool, reason: str, failsafe_engaged: bool, failsafes: int) -> HealthItem:
    values = {"streaming": streaming, "reason": reason, "failsafe_engagements": failsafes}
    if failsafe_engaged:
        return HealthItem("setpoint_stream", WARN, f"failsafe: input stale ({reason}); level hold sent",
                          values)
    if streaming:
        return HealthItem("setpoint_stream", OK, "streaming SET_ATTITUDE_TARGET", values)
    return HealthItem("setpoint_stream", OK, f"idle ({reason})", values)


def bridge_health(fcu, link_stats: dict, link_timeout_s: float, stream_report: dict, reboots: int,
                  attitude_ok: bool, position_ok: bool, offset_s: float | None, time_stats: dict,
                  streaming: bool, stream_reason: str, failsafe_engaged: bool,
                  failsafes: int) -> list[HealthItem]:
    return [_link(fcu, link_stats, link_timeout_s), _streams(fcu.connected, stream_report, reboots),
            _ekf_origin(fcu.connected, attitude_ok, position_ok), _time_sync(offset_s, time_stats),
            _setpoints(streaming, stream_reason, failsafe_engaged, failsafes)]
