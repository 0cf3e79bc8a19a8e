"""Parameter values (flat ROS names) -> the controller's core objects. No ROS.

Used by dob_controller_node and by the in-process closed loop, so both fly
the same controller from the same config/dob_controller.yaml.
"""

from __future__ import annotations

from dob_controller.core.dob import DobController, DobGains
from dob_controller.core.model import VehicleParams
from dob_controller.core.pid import PidController, PidGains
from dob_controller.core.reference_filter import ReferenceFilter, ReferenceFilterParams
from dob_controller.core.supervisor import ControlSupervisor
from dob_controller.core.validation import ParameterError, require_in_range, require_positive
from dob_controller.params_util import build_dataclass

CONTROLLERS = ("dob", "pid")
TOP_LEVEL_DEFAULTS = {
    "controller": "dob",
    "rate_hz": 400.0,
    "state_timeout_s": 0.1,
    "setpoint_timeout_s": 0.5,
    "setpoint_max_tilt_deg": 45.0,
}


def build_supervisor(values: dict) -> tuple[ControlSupervisor, VehicleParams]:
    """Raises ParameterError naming the ROS parameter."""
    values = {**TOP_LEVEL_DEFAULTS, **values}
    if values["controller"] not in CONTROLLERS:
        raise ParameterError("controller", f"must be one of {CONTROLLERS}, got {values['controller']!r}")
    rate = values["rate_hz"]
    require_positive("rate_hz", rate)
    require_positive("state_timeout_s", values["state_timeout_s"])
    require_in_range("setpoint_max_tilt_deg", values["setpoint_max_tilt_deg"], 1.0, 80.0)
    vehicle = build_dataclass(VehicleParams, values, "vehicle.")
    ref = build_dataclass(ReferenceFilterParams, values, "reference.", rate_hz=rate)
    if values["controller"] == "dob":
        controller = DobController(vehicle, build_dataclass(DobGains, values, "dob.", rate_hz=rate))
    else:
        controller = PidController(vehicle, build_dataclass(PidGains, values, "pid.", rate_hz=rate))
    return ControlSupervisor(controller, ReferenceFilter(ref), values["setpoint_timeout_s"]), vehicle
