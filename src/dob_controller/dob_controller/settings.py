"""The controller's parameters: names, documentation, and the core objects they build (no ROS).

Used by dob_controller_node and by the in-process closed loop, so both fly
the same controller from the same config/dob_controller.yaml. Gains, the
reference-filter bandwidths and the timeouts may change while flying
(:meth:`ControlSupervisor.apply` keeps the observer estimate, integrators and
reference state continuous); the vehicle model, the controller type and the
rate are read-only after start-up.
"""

from __future__ import annotations

from dataclasses import dataclass

from precland_common.core.envelope import ENVELOPE_DOCS, Envelope
from precland_common.core.frames import normalized_prefix
from precland_common.core.params import Doc, ParamSpec, build_dataclass, specs
from precland_common.core.validation import ParameterError, require_in_range, require_positive
from precland_common.core.vehicle import VehicleParams

from dob_controller.core.dob import ATTITUDE_MODELS, NORMALISATIONS, DobController, DobGains
from dob_controller.core.pid import PidController, PidGains
from dob_controller.core.reference_filter import ReferenceFilter, ReferenceFilterParams
from dob_controller.core.supervisor import ControlSupervisor

CONTROLLERS = ("dob", "pid")


@dataclass(frozen=True)
class TopLevel:
    controller: str = "dob"
    rate_hz: float = 400.0
    state_timeout_s: float = 0.1
    setpoint_timeout_s: float = 0.5
    setpoint_max_tilt_deg: float = 45.0
    frame_prefix: str = ""  # this vehicle's frame ids: '<prefix>base_link', ... (precland_common.core.frames)

    def __post_init__(self):
        if self.controller not in CONTROLLERS:
            raise ParameterError("controller", f"must be one of {CONTROLLERS}, got {self.controller!r}")
        require_positive("rate_hz", self.rate_hz)
        require_positive("state_timeout_s", self.state_timeout_s)
        require_positive("setpoint_timeout_s", self.setpoint_timeout_s)
        require_in_range("setpoint_max_tilt_deg", self.setpoint_max_tilt_deg, 1.0, 80.0)
        normalized_prefix(self.frame_prefix)  # ParameterError naming frame_prefix


VEHICLE_DOCS = {
    "mass_kg": Doc("vehicle mass m (the controller's model; calibrate it), Table 2", low=0.0),
    "inertia_x_kgm2": Doc("J_x, Table 2", low=0.0), "inertia_y_kgm2": Doc("J_y, Table 2", low=0.0),
    "inertia_z_kgm2": Doc("J_z, Table 2", low=0.0),
    "arm_length_m": Doc("arm length L of eq. (1)", low=0.0),
    "force_to_torque_m": Doc("c_d of eq. (1): yaw torque per rotor force", low=0.0),
    "motor_force_min_n": Doc("lowest rotor force", low=0.0),
    "motor_force_max_n": Doc("highest rotor force", low=0.0),
}
TOP_DOCS = {
    "controller": Doc("dob (eq. (13)-(18)) or pid (cascaded baseline)", choices=CONTROLLERS),
    "rate_hz": Doc("control rate; also the observer's integration step", low=0.0),
    "state_timeout_s": Doc("state older than this is stale: stop commanding", low=0.0, runtime=True),
    "setpoint_timeout_s": Doc("setpoint older than this: hold level attitude and the last altitude",
                              low=0.0, runtime=True),
    "setpoint_max_tilt_deg": Doc("setpoints tilted more than this are rejected", low=1.0, high=80.0,
                                 runtime=True),
    "frame_prefix": Doc("prefix of this vehicle's frame ids ('uav1/': /quad/odom's child_frame_id must be "
                        "uav1/base_link, the wrench is in uav1/base_link, the estimate in uav1/dob_channels; "
                        "map is shared); empty = the plain names"),
}
DOB_DOCS = {
    "lambda_per_s": Doc("Lambda of eq. (13) per channel [z, roll, pitch, yaw]", runtime=True),
    "k_per_s": Doc("K of eq. (14) per channel", runtime=True),
    "gamma_per_s": Doc("observer gain Gamma of eq. (17)-(18) per channel; Gamma / rate_hz < 1",
                       runtime=True),
    "normalisation": Doc("per_channel (default) or vector: the e (e^T e + 1)^-1/2 term of eq. (13)",
                         choices=NORMALISATIONS),
    "attitude_model": Doc("rigid_body (exact Euler-angle dynamics) or paper (eq. (3))",
                          choices=ATTITUDE_MODELS),
    "actuator_lag_s": Doc("rotor lag the observer models; 0 = the paper's observer", low=0.0, runtime=True),
    "disturbance_filter_hz": Doc("cutoff of the first-order low-pass on the d_hat the control law cancels, "
                                 "per channel; 0 = unfiltered (the paper); below rate_hz / 2", low=0.0,
                                 runtime=True),
}
PID_DOCS = {
    "angle_p_per_s": Doc("outer P gain per channel", runtime=True),
    "rate_p_per_s": Doc("rate P gain per channel", runtime=True),
    "rate_i_per_s2": Doc("rate I gain per channel", runtime=True),
    "rate_d": Doc("rate D gain per channel", unit="-", runtime=True),
    "integrator_limit": Doc("clamp of each I term (m/s^2 or rad/s^2)", unit="-", runtime=True),
}
REF_DOCS = {"bandwidth_radps": Doc("reference filter bandwidth w per channel; lag 3 / w", runtime=True)}


def parameter_specs() -> list[ParamSpec]:
    """Every ROS parameter of dob_controller_node (rate_hz is the gains' rate too)."""
    return (specs(TopLevel(), TOP_DOCS) + specs(VehicleParams(), VEHICLE_DOCS, "vehicle.")
            + specs(DobGains(), DOB_DOCS, "dob.", skip=("rate_hz",))
            + specs(PidGains(), PID_DOCS, "pid.", skip=("rate_hz",))
            + specs(ReferenceFilterParams(), REF_DOCS, "reference.", skip=("rate_hz",))
            + specs(Envelope(), ENVELOPE_DOCS, "envelope."))


@dataclass(frozen=True)
class ControllerSettings:
    top: TopLevel
    vehicle: VehicleParams
    dob: DobGains
    pid: PidGains
    reference: ReferenceFilterParams
    envelope: Envelope = Envelope()  # what a state or a setpoint may be (the node's input checks)


def build_settings(values: dict) -> ControllerSettings:
    """Validated settings from flat ROS values; raises ParameterError naming the parameter."""
    top = build_dataclass(TopLevel, values, "")
    rate = top.rate_hz
    return ControllerSettings(
        top=top,
        vehicle=build_dataclass(VehicleParams, values, "vehicle."),
        dob=build_dataclass(DobGains, values, "dob.", rate_hz=rate),
        pid=build_dataclass(PidGains, values, "pid.", rate_hz=rate),
        reference=build_dataclass(ReferenceFilterParams, values, "reference.", rate_hz=rate),
        envelope=build_dataclass(Envelope, values, "envelope."))


def build_supervisor(values: dict | ControllerSettings) -> tuple[ControlSupervisor, VehicleParams]:
    """The supervisor (controller + reference filter) of the settings; raises ParameterError."""
    s = values if isinstance(values, ControllerSettings) else build_settings(values)
    if s.top.controller == "dob":
        controller = DobController(s.vehicle, s.dob)
    else:
        controller = PidController(s.vehicle, s.pid)
    return ControlSupervisor(controller, ReferenceFilter(s.reference), s.top.setpoint_timeout_s), s.vehicle


def controller_gains(s: ControllerSettings):
    """The gains of the configured controller type."""
    return s.dob if s.top.controller == "dob" else s.pid
