"""The controller's health items (no ROS): levels and sentences of the watchdog, inputs, rejections."""

from dob_controller.core.health import controller_health
from dob_controller.core.supervisor import HOLD, IDLE, TRACK
from precland_common.core.health import ERROR, OK, WARN, RateMeter
from precland_common.ros import interfaces as itf

ODOM, SETPOINT = itf.QUAD_ODOM, itf.SETPOINT_ATT_ALT


def _rate(topic, hz, seconds=2.0):
    meter = RateMeter(topic)
    for k in range(int(hz * seconds)):
        meter.tick(k / hz)
    return meter.read(seconds)


def _items(mode=TRACK, seen=True, stale=False, setpoint_age_s=0.01, odom_hz=400.0, setpoint_hz=100.0,
           rejected=None, recent=None):
    items = controller_health(mode, seen, stale, setpoint_age_s, 400.0, 0.1, 0.5, {"steps": 800},
                              _rate(ODOM, odom_hz), _rate(SETPOINT, setpoint_hz), rejected or {},
                              recent or {})
    return {item.name: item for item in items}


def test_tracking_at_the_state_rate_is_all_ok():
    items = _items()
    assert [items[n].level for n in ("watchdog", "inputs", "rejections")] == [OK, OK, OK]
    assert items["watchdog"].message == "commanding: tracking the setpoints"
    assert items["inputs"].message == "odom 400 Hz (expected 400 Hz), setpoint 100 Hz (at least 2 Hz)"
    assert items["watchdog"].values["steps"] == 800 and items["watchdog"].values["mode"] == TRACK


def test_watchdog_warns_before_the_first_state_while_idle_and_while_holding():
    first = _items(mode=IDLE, seen=False, setpoint_hz=0.0)["watchdog"]
    assert first.level == WARN and first.message.startswith(f"no valid state on {ODOM} yet: not commanding")
    idle = _items(mode=IDLE, setpoint_hz=0.0)
    assert idle["watchdog"].level == WARN
    assert idle["watchdog"].message.startswith(f"idle, waiting for a setpoint on {SETPOINT}: zero wrench")
    assert idle["inputs"].level == OK  # no setpoint yet is the watchdog's idle, not an input fault
    hold = _items(mode=HOLD, setpoint_age_s=0.73)["watchdog"]
    assert hold.level == WARN and hold.message.startswith("setpoint 0.73 s old (limit 0.5 s): holding level")


def test_a_stale_state_is_an_error_saying_the_node_stopped_commanding():
    item = _items(stale=True)["watchdog"]
    assert item.level == ERROR
    assert item.message.startswith("no valid state for more than 0.1 s: stopped commanding until one returns")


def test_slow_inputs_warn_with_what_the_controller_then_does():
    slow = _items(odom_hz=150.0)["inputs"]
    assert slow.level == WARN and slow.message == (f"{ODOM} at 150 Hz, below the 200 Hz needed: the "
                                                   "controller steps once per state: the loop runs too slow")
    sparse = _items(setpoint_hz=1.0)["inputs"]
    assert sparse.level == WARN and "before the next: the controller holds" in sparse.message


def test_rejections_by_reason_and_the_internal_fault():
    warn = _items(rejected={"odom_implausible": 3}, recent={"odom_implausible": 1})["rejections"]
    assert warn.level == WARN and "odom_implausible 1" in warn.message
    assert warn.values == {"odom_implausible": 3}
    fault = _items(rejected={"internal_nonfinite": 1}, recent={"internal_nonfinite": 1})["rejections"]
    assert fault.level == ERROR and "internal_nonfinite 1" in fault.message
