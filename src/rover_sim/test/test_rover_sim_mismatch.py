"""Calibration error and model mismatch drawn per landing (issue 13 item 3): what the simulator
flies and renders with, while the nominal parameters (what CameraInfo and the controller get) stay."""

import dataclasses

import numpy as np
import pytest
from precland_common.core.validation import ParameterError
from rover_sim.core.mismatch import CalibrationErrorParams, ModelMismatchParams, true_camera, true_plant
from rover_sim.core.quadrotor import PlantParams, QuadrotorPlant
from rover_sim.core.sim import SimParams, Simulation
from rover_sim.params import build

CALIB = CalibrationErrorParams(mount_spread_deg=1.0, focal_spread_frac=0.02, principal_point_spread_px=5.0)
MISMATCH = ModelMismatchParams(mass_spread_frac=0.1, inertia_spread_frac=0.2,
                               motor_time_constant_spread_frac=0.3, thrust_gain_spread_frac=0.05,
                               thrust_expo_spread=0.15)


def test_no_spread_keeps_the_nominal_parameters_and_draws_nothing():
    rng = np.random.default_rng(1)
    state = rng.bit_generator.state
    sim = SimParams()
    assert true_camera(sim.camera, CalibrationErrorParams(), rng) is sim.camera
    assert true_plant(sim.plant, ModelMismatchParams(), rng) is sim.plant
    assert rng.bit_generator.state == state


def test_draws_stay_within_their_spreads_and_differ_between_landings():
    nominal = SimParams()
    cams, plants = [], []
    for seed in range(200):
        rng = np.random.default_rng(seed)
        cams.append(true_camera(nominal.camera, CALIB, rng))
        plants.append(true_plant(nominal.plant, MISMATCH, rng))
    fx = np.array([c.fx_px for c in cams]) / nominal.camera.fx_px
    assert fx.min() >= 0.98 and fx.max() <= 1.02 and np.ptp(fx) > 0.03
    cx = np.array([c.cx_px for c in cams]) - nominal.camera.cx_px
    assert np.abs(cx).max() <= 5.0 and np.ptp(cx) > 8.0
    r0 = np.array(nominal.camera.mount_R_BC).reshape(3, 3)
    angles = [np.degrees(np.arccos(np.clip((np.trace(r0.T @ np.array(c.mount_R_BC).reshape(3, 3)) - 1) / 2,
                                           -1, 1))) for c in cams]
    assert max(angles) <= np.sqrt(3.0) * 1.0 + 1e-9 and max(angles) > 0.5  # within the per-axis box
    m = np.array([p.vehicle.mass_kg for p in plants]) / nominal.plant.vehicle.mass_kg
    assert m.min() >= 0.9 and m.max() <= 1.1 and np.ptp(m) > 0.15
    tau = np.array([p.motor_time_constant_s for p in plants]) / nominal.plant.motor_time_constant_s
    assert tau.min() >= 0.7 and tau.max() <= 1.3
    expo = np.array([p.thrust_expo for p in plants])
    assert np.abs(expo).max() <= 0.15 and np.ptp(expo) > 0.2


def test_the_simulation_flies_and_renders_the_true_ones_and_keeps_the_nominal_ones():
    p = build(SimParams(), {"calibration.focal_spread_frac": 0.02, "mismatch.mass_spread_frac": 0.1,
                            "seed": 7})
    sim = Simulation(p)
    assert sim.params.camera == SimParams().camera  # what CameraInfo is built from
    assert sim.camera.params.fx_px != p.camera.fx_px and sim.camera.params is sim.true_camera_params
    assert sim.plant.params.vehicle.mass_kg != p.plant.vehicle.mass_kg
    again = Simulation(p)  # the draw belongs to the landing's seed
    assert again.true_plant_params == sim.true_plant_params
    assert again.true_camera_params == sim.true_camera_params


def test_thrust_curve_and_battery_sag_change_the_delivered_rotor_force():
    exact = QuadrotorPlant(PlantParams())
    f_max = exact.vehicle.motor_force_max_n
    cmd = (0.5 * f_max,) * 4
    curved = QuadrotorPlant(dataclasses.replace(PlantParams(), thrust_expo=0.2, thrust_gain=0.95,
                                                battery_sag_per_min=0.02))
    assert curved.delivered_forces(cmd, 0.0) == pytest.approx((0.95 * f_max * (0.8 * 0.5 + 0.2 * 0.25),) * 4)
    assert curved.delivered_forces(cmd, 60.0) == pytest.approx(
        tuple(0.98 * f for f in curved.delivered_forces(cmd, 0.0)))
    assert curved.delivered_forces((f_max,) * 4, 0.0) == pytest.approx((0.95 * f_max,) * 4)
    # the default plant delivers what it is commanded (and takes the unchanged fast path)
    hover = np.array([exact.vehicle.hover_thrust_n, 0.0, 0.0, 0.0])
    a, b = QuadrotorPlant(PlantParams()), QuadrotorPlant(dataclasses.replace(PlantParams(), thrust_expo=0.2))
    for _ in range(40):
        a.step(hover)
        b.step(hover)
    assert a.state.p_W_m[2] == pytest.approx(0.0, abs=1e-9)  # hovers (on the ground: stays)
    assert b.state.motor_forces_n.sum() < a.state.motor_forces_n.sum()  # the curve delivers less at hover


@pytest.mark.parametrize("name,value", [("calibration.mount_spread_deg", -1.0),
                                        ("mismatch.mass_spread_frac", 0.9),
                                        ("plant.thrust_expo", 0.7), ("plant.battery_sag_per_min", -0.1)])
def test_bad_spreads_are_refused_naming_the_parameter(name, value):
    with pytest.raises(ParameterError, match=name.split(".")[-1]):
        build(SimParams(), {name: value})
