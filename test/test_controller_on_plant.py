"""The controller against the simulator's rigid-body plant (two packages: this lives in test/).

Full plant (motor lag, rigid body, Euler's equations), the controller's own model:
hover under a constant eq. (28)-style disturbance, analytic expectations only.
"""

import numpy as np
from dob_controller.core.dob import DobController, DobGains
from dob_controller.core.pid import PidController, PidGains
from dob_controller.core.types import Reference, state_from_pose_twist
from precland_common.core.vehicle import VehicleParams
from rover_sim.core.quadrotor import Disturbance, PlantParams, QuadrotorPlant, QuadState


def _hover_plant(disturbance, controller):
    vehicle = controller.vehicle
    params = PlantParams(vehicle=vehicle, control_rate_hz=controller.gains.rate_hz)
    start = QuadState(p_W_m=np.array([0.0, 0.0, 2.0]),
                      motor_forces_n=np.full(4, vehicle.hover_thrust_n / 4))
    plant = QuadrotorPlant(params, start)
    dist = Disturbance(accel_z_mps2=disturbance[0], ang_accel_B_radps2=np.array(disturbance[1:]))
    ref = Reference.constant([2.0, 0.0, 0.0, 0.0])
    errors = []
    for _ in range(int(6.0 * controller.gains.rate_hz)):
        s = plant.state
        state = state_from_pose_twist(s.p_W_m, s.v_W_mps, s.q_WB_xyzw, s.w_B_radps)
        out = controller.update(state, ref)
        plant.step(out.u, dist)
        errors.append(out.tracking_error)
    assert plant.crash is None
    return np.array(errors)


def test_dob_holds_hover_on_the_rigid_body_plant_under_constant_disturbance():
    """Full plant (motor lag, rigid body): zero steady-state error, thrust carries the extra load."""
    errors = _hover_plant([-1.5, 0.8, -0.6, 0.4], DobController(VehicleParams(), DobGains()))
    assert np.max(np.abs(errors[-400:]), axis=0).max() < 1e-3
    assert np.max(np.abs(errors[:, 0])) < 0.2  # never dropped more than 20 cm


def test_pid_baseline_holds_hover_and_integrates_out_altitude_disturbance():
    errors = _hover_plant([-1.5, 0.0, 0.0, 0.0], PidController(VehicleParams(), PidGains()))
    assert abs(errors[-1, 0]) < 0.2 * np.max(np.abs(errors[:, 0]))  # the I term is removing it
    assert abs(errors[-1, 0]) < abs(errors[-400, 0])
    assert np.max(np.abs(errors[-400:, 1:])) < 1e-3
