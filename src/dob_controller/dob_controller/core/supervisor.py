"""What the controller flies when its setpoint is missing or stale (no ROS).

The node and the in-process closed loop (precland_bringup.closed_loop) both run
one :class:`ControlSupervisor` step per state sample:

* no setpoint yet: mode ``idle``, zero wrench (motors idle), controller and
  reference filter reset, so nothing is wound up on the ground;
* setpoint older than ``setpoint_timeout_s``: mode ``hold``: level attitude,
  the last yaw and the last altitude setpoint;
* otherwise ``track``: the setpoint through the reference filter, which
  starts from the measured state (never a jump).

The supervisor also guards the numbers: if a step's command or disturbance
estimate is not finite (an input the node's checks missed, a numeric blow-up),
the observer and the reference are reset to the measured state and the step is
recomputed; if it is still not finite the command is hover thrust with zero
torques. ``nonfinite_resets`` counts it and the step says so (``reset``): a
non-finite value never reaches an output.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from precland_common.core.validation import require_positive

from dob_controller.core.reference_filter import ReferenceFilter, ReferenceFilterParams
from dob_controller.core.types import AltAttState, ControlOutput

IDLE, HOLD, TRACK = "idle", "hold", "track"


@dataclass(frozen=True)
class SupervisorStep:
    mode: str
    u: np.ndarray
    disturbance_estimate: np.ndarray
    output: ControlOutput | None  # None when idle
    setpoint_age_s: float
    reset: bool = False  # a non-finite value was caught in this step (module docstring)


class ControlSupervisor:
    def __init__(self, controller, reference: ReferenceFilter, setpoint_timeout_s: float):
        require_positive("setpoint_timeout_s", setpoint_timeout_s)
        self.controller = controller
        self.reference = reference
        self.setpoint_timeout_s = setpoint_timeout_s
        self._hold_xi = None
        self.nonfinite_resets = 0

    def apply(self, gains, reference: ReferenceFilterParams, setpoint_timeout_s: float) -> None:
        """Run-time change of the controller gains, the reference bandwidths and the timeout.

        Nothing is reset: the observer estimate (or the PID integrators) and the reference
        state carry over, so the command does not jump (dob_controller README).
        """
        require_positive("setpoint_timeout_s", setpoint_timeout_s)
        ReferenceFilter(reference)  # raises before anything changes if the bandwidths cannot be built
        self.controller.set_gains(gains)
        self.reference.set_params(reference)
        self.setpoint_timeout_s = setpoint_timeout_s

    def step(self, state: AltAttState, t_s: float, setpoint_xi: np.ndarray | None,
             setpoint_t_s: float | None) -> SupervisorStep:
        if setpoint_xi is None:
            self.controller.reset()
            self.reference.reset()
            self._hold_xi = None
            return SupervisorStep(IDLE, np.zeros(4), np.zeros(4), None, float("inf"))
        age_s = t_s - setpoint_t_s
        if age_s > self.setpoint_timeout_s:
            if self._hold_xi is None:
                self._hold_xi = np.array([setpoint_xi[0], 0.0, 0.0, setpoint_xi[3]])
            mode, target = HOLD, self._hold_xi
        else:
            self._hold_xi = None
            mode, target = TRACK, setpoint_xi
        if not self.reference.initialised:
            self.reference.reset(state.xi)
        out = self.controller.update(state, self.reference.update(target))
        if np.all(np.isfinite(out.u)) and np.all(np.isfinite(out.disturbance_estimate)):
            return SupervisorStep(mode, out.u, out.disturbance_estimate, out, age_s)
        # A non-finite number inside: start the observer and the reference again from here.
        self.nonfinite_resets += 1
        self.controller.reset()
        self.reference.reset(state.xi)
        out = self.controller.update(state, self.reference.update(target))
        if np.all(np.isfinite(out.u)) and np.all(np.isfinite(out.disturbance_estimate)):
            return SupervisorStep(mode, out.u, out.disturbance_estimate, out, age_s, reset=True)
        self.controller.reset()
        self.reference.reset()
        hover = np.array([self.controller.vehicle.hover_thrust_n, 0.0, 0.0, 0.0])
        return SupervisorStep(mode, hover, np.zeros(4), None, age_s, reset=True)
