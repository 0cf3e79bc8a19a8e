"""The assembled simulation: touchdown on the moving platform, determinism, layering."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from precland_common.core.rotations import euler_from_quat, quat_from_euler
from precland_common.core.validation import ParameterError
from precland_common.core.vehicle import GRAVITY_MPS2
from rover_sim.core.camera import CameraParams
from rover_sim.core.disturbances import PaperDisturbanceParams, WindParams
from rover_sim.core.quadrotor import PlantParams, QuadState
from rover_sim.core.sim import SimParams, Simulation

HOVER = 2.68 * GRAVITY_MPS2


def start_over_platform(sim, offset_fwd, offset_left, height):
    r = sim.rover
    c = r.platform_center_W_m()
    th = r.state.heading_rad
    p = c + np.array([math.cos(th) * offset_fwd - math.sin(th) * offset_left,
                      math.sin(th) * offset_fwd + math.cos(th) * offset_left, height - c[2]])
    sim.plant.state = QuadState(p_W_m=p, v_W_mps=r.platform_velocity_W_mps(p),
                                q_WB_xyzw=quat_from_euler(0, 0, th), motor_forces_n=np.full(4, HOVER / 4))
    sim.plant.on_surface = None


@pytest.mark.parametrize("turning", [False, True])
def test_touchdown_on_moving_platform_is_scored_and_the_vehicle_rides_along(turning):
    rover = dict(speed_variation_mps=0.0, speed_mps=2.0, initial_heading_deg=25.0)
    rover.update(dict(leg_length_min_m=0.5, leg_length_max_m=0.6, turn_steering_deg=10.0,
                      turn_lateral_accel_max_mps2=10.0)
                 if turning else dict(straight_only=True))
    from rover_sim.core.rover import RoverParams
    sim = Simulation(SimParams(plant=PlantParams(linear_drag_per_s=0.0), rover=RoverParams(**rover)))
    if not turning:
        start_over_platform(sim, 0.10, -0.05, 0.6)
    else:
        for _ in range(int(0.3 * 400)):  # into the first turn
            sim.step(np.zeros(4))
        assert sim.rover.state.steering_rad != 0.0
        start_over_platform(sim, 0.0, 0.0, 0.21)
    events = []
    for _ in range(2 * 400):
        events += sim.step([0.97 * HOVER, 0, 0, 0])
        if events:
            break
    assert len(events) == 1
    td = sim.landing
    assert td.surface == "platform" and not td.crashed
    if not turning:
        assert td.error_platform_m == pytest.approx([0.10, -0.05], abs=2e-3)
        assert td.error_m == pytest.approx(math.hypot(0.10, 0.05), abs=2e-3)
        assert td.vertical_speed_mps == pytest.approx(-math.sqrt(2 * 0.03 * GRAVITY_MPS2 * 0.4), rel=0.05)
        assert td.relative_speed_mps < 1e-6
    rel0 = sim.rover.to_platform_frame(sim.truth.p_W_m)
    yaw0 = euler_from_quat(sim.truth.q_WB_xyzw)[2] - sim.rover.state.heading_rad
    for _ in range(2 * 400):
        sim.step([0.3 * HOVER, 0, 0, 0])
    assert sim.plant.on_surface == "platform"
    assert sim.rover.to_platform_frame(sim.truth.p_W_m) == pytest.approx(rel0, abs=1e-3)
    yaw1 = euler_from_quat(sim.truth.q_WB_xyzw)[2] - sim.rover.state.heading_rad
    assert yaw1 == pytest.approx(yaw0, abs=1e-3)
    assert sim.truth.p_W_m[2] == pytest.approx(0.2)
    if turning:
        assert abs(sim.rover.state.heading_rad - math.radians(25.0)) > 0.1  # it really turned


def test_flying_into_the_platform_side_is_a_crash():
    from rover_sim.core.rover import RoverParams
    sim = Simulation(SimParams(rover=RoverParams(straight_only=True, speed_variation_mps=0.0)))
    c = sim.rover.platform_center_W_m()
    # hovering 10 cm above the ground, 1 m ahead of the rover that drives into it
    sim.plant.state = QuadState(p_W_m=np.array([c[0] + 1.0, c[1], 0.1]), motor_forces_n=np.full(4, HOVER / 4))
    sim.plant.on_surface = None
    for _ in range(400):
        sim.step([HOVER, 0, 0, 0])
        if sim.crash:
            break
    assert sim.crash is not None and "side of the platform" in sim.crash.reason


def run(seed, steps=600):
    params = SimParams(seed=seed, wind=WindParams(enabled=True, mean_speed_mps=2.0, gust_rate_per_s=1.0),
                       paper_disturbance=PaperDisturbanceParams(enabled=True), initial_z_m=3.0,
                       camera=CameraParams(distractor_count=3))
    sim = Simulation(params)
    log = []
    for _ in range(steps):
        m = sim.sense()
        s = m.estimate
        roll, pitch, _ = euler_from_quat(s.q_WB_xyzw)
        # level-hold PD on the *estimate* so the noise feeds back into the trajectory
        u = [HOVER + 5.0 * (3.0 - s.p_W_m[2]) - 3.0 * s.v_W_mps[2],
             -0.3 * roll - 0.05 * s.w_B_radps[0], -0.3 * pitch - 0.05 * s.w_B_radps[1], 0.0]
        sim.step(u)
        frames = [f.image.sum() for _, f in m.camera]
        log.append([*sim.truth.p_W_m, *sim.truth.q_WB_xyzw, *m.imu.accel_B_mps2, *frames])
    return np.array([np.array(r, dtype=float)[:10] for r in log])


def test_same_seed_gives_identical_trajectory_and_other_seed_does_not():
    a, b, c = run(7), run(7), run(8)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a[:, :3] - c[:, :3])) > 1e-4


def test_measurement_schedule_and_latencies():
    sim = Simulation(SimParams(initial_z_m=2.0))
    counts = {"range": 0, "camera": 0, "gps": 0, "truth": 0}
    first = {}
    for k in range(400):
        m = sim.sense()
        assert m.stamp_ns == k * 2_500_000
        for name, items in (("range", m.range_m), ("camera", m.camera), ("gps", m.rover_gps)):
            counts[name] += len(items)
            for stamp, _ in items:
                first.setdefault(name, (k * 2_500_000, stamp))
        counts["truth"] += m.truth_due
        sim.step([HOVER, 0, 0, 0])
    assert counts == {"range": 100, "camera": 50 - 1, "gps": 5 - 1, "truth": 100}
    assert first["camera"] == (20_000_000, 0)  # exposed at 0, delivered 20 ms later
    assert first["gps"] == (200_000_000, 0)
    assert first["range"] == (0, 0)


def test_bad_rates_and_latencies_are_refused():
    with pytest.raises(ParameterError) as e:
        SimParams(camera=CameraParams(rate_hz=30.0))
    assert e.value.name == "camera.rate_hz"
    with pytest.raises(ParameterError) as e:
        SimParams(camera=CameraParams(latency_s=0.021))
    assert e.value.name == "camera.latency_s"


def test_core_never_imports_rclpy():
    core = Path(__import__("rover_sim.core", fromlist=["x"]).__file__).parent
    for path in core.glob("*.py"):
        assert "rclpy" not in path.read_text(), path
    code = ("import sys, rover_sim.core.sim, rover_sim.core.camera, rover_sim.core.sensors; "
            "sys.exit(1 if 'rclpy' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_rover_driving_into_a_parked_vehicle_is_a_crash():
    from rover_sim.core.rover import RoverParams
    rover = RoverParams(straight_only=True, speed_variation_mps=0.0)
    sim = Simulation(SimParams(initial_x_m=2.0, rover=rover))
    assert sim.plant.on_surface == "ground"
    for _ in range(2 * 400):
        sim.step(np.zeros(4))
        if sim.crash:
            break
    assert sim.crash is not None and "struck by the side of the platform" in sim.crash.reason
    # the platform's leading edge reached x = 2 m: centre 0.125 + 2 t, half length 0.475
    assert sim.crash.t_s == pytest.approx((2.0 - 0.125 - 0.475) / 2.0, abs=0.01)


def test_simulated_lidar_drops_by_the_platform_height_over_the_rover():
    from rover_sim.core.rover import RoverParams
    from rover_sim.core.sensors import LidarParams
    params = SimParams(rover=RoverParams(speed_mps=0.0, speed_variation_mps=0.0),
                       lidar=LidarParams(noise_std_m=0.0), initial_z_m=2.2, initial_x_m=0.125)
    sim = Simulation(params)
    over = sim.sense().range_m[0][1]
    sim.plant.state = QuadState(p_W_m=np.array([3.0, 0.0, 2.2]))
    sim.k = 4  # next lidar sample
    beside = sim.sense().range_m[0][1]
    assert over == pytest.approx(2.0) and beside == pytest.approx(2.2)


def test_plant_skips_surface_queries_high_above_the_rover():
    sim = Simulation(SimParams(initial_z_m=5.0))
    assert sim.plant._query_above_m == pytest.approx(0.2 + 1.0)
    calls = []
    real = sim.rover.surface
    sim.plant.surface_fn = lambda t, p: calls.append(t) or real(t, p)
    for _ in range(40):
        sim.step([2.68 * GRAVITY_MPS2, 0, 0, 0])
    assert calls == []


def test_state_estimate_latency_delivers_the_same_samples_later():
    from rover_sim.core.sensors import StateEstimateParams
    base = Simulation(SimParams(initial_z_m=2.0))
    late = Simulation(SimParams(initial_z_m=2.0, estimate=StateEstimateParams(latency_s=0.01)))
    hover = [2.68 * GRAVITY_MPS2, 0.0, 0.0, 0.0]
    ref = []
    for k in range(12):
        a, b = base.sense(), late.sense()
        ref.append(a.estimate.p_W_m)
        if k < 4:
            assert b.estimate is None and b.estimate_stamp_ns is None
        else:
            assert b.estimate_stamp_ns == (k - 4) * 2_500_000 and b.stamp_ns == k * 2_500_000
            np.testing.assert_array_equal(b.estimate.p_W_m, ref[k - 4])
        assert b.imu is not None and b.imu_stamp_ns == b.stamp_ns  # IMU undelayed by default
        base.step(hover)
        late.step(hover)
