"""A platform that pitches, rolls and vibrates (issue 13): the same top for the contact, the
lidar, the beacon and the ground truth; off by default."""

import math

import numpy as np
import pytest
from precland_common.core.rotations import quat_from_euler, rotation_from_euler
from precland_common.core.validation import ParameterError
from precland_common.core.vehicle import GRAVITY_MPS2
from rover_sim.core.quadrotor import PlantParams, QuadState
from rover_sim.core.rover import PlatformMotion, PlatformMotionParams, Rover, RoverParams
from rover_sim.core.sensors import LidarParams
from rover_sim.core.sim import SimParams, Simulation
from rover_sim.params import build

from rover_sim import conversions as conv

HOVER = 2.68 * GRAVITY_MPS2
TILT = PlatformMotionParams(tilt_amplitude_deg=3.0, tilt_frequency_hz=1.0)
MOVING = PlatformMotionParams(tilt_amplitude_deg=3.0, vibration_amplitude_m=0.002, vibration_hz=10.0)
PARKED = RoverParams(speed_mps=0.0, speed_variation_mps=0.0, initial_heading_deg=30.0)


def parked_rover(motion=MOVING, seed=3):
    return Rover(PARKED, np.random.default_rng(0), motion=PlatformMotion(motion, np.random.default_rng(seed)))


def tilted_time(rover, at_least_deg=1.5):
    """A time at which both roll and pitch are well away from zero."""
    for t in np.arange(0.0, 20.0, 0.01):
        roll, pitch = rover.motion.at(t)[:2]
        if min(abs(roll), abs(pitch)) > math.radians(at_least_deg):
            return float(t)
    raise AssertionError("no tilted instant")


def world_point(rover, t, f_m, l_m):
    """The platform-frame point (f forward, l left) of the top, rotated by R_WP = Rz Ry Rx."""
    roll, pitch, _, _, dz, _ = rover.motion.at(t)
    c = rover.platform_center_W_m()
    c[2] = PARKED.platform_height_m + dz
    return c + rotation_from_euler(roll, pitch, rover.state.heading_rad) @ np.array([f_m, l_m, 0.0])


def test_no_motion_by_default_draws_nothing_and_keeps_the_level_top():
    rng = np.random.default_rng(5)
    before = rng.bit_generator.state
    assert not PlatformMotion(PlatformMotionParams(), rng).enabled
    assert rng.bit_generator.state == before
    sim = Simulation(SimParams())
    assert sim.rover.motion is None and sim.rover.max_height_m == 0.2
    surface = sim.rover.surface(0.0, sim.rover.platform_center_W_m())
    assert surface.height_m == 0.2 and surface.normal_W == (0.0, 0.0, 1.0)


def test_the_tilt_moves_the_contact_height_by_offset_times_tan_tilt():
    rover = parked_rover(TILT)
    t = tilted_time(rover)
    roll, pitch = rover.motion.at(t)[:2]
    c, th = rover.platform_center_W_m(), rover.state.heading_rad
    for f_m, l_m, expected in ((0.4, 0.0, -0.4 * math.tan(pitch)),
                               (0.0, 0.3, 0.3 * math.tan(roll) / math.cos(pitch)),
                               (-0.3, -0.2, 0.3 * math.tan(pitch) - 0.2 * math.tan(roll) / math.cos(pitch))):
        # a horizontal offset (f forward, l left) from the centre
        p = c + np.array([f_m * math.cos(th) - l_m * math.sin(th),
                          f_m * math.sin(th) + l_m * math.cos(th), 0.0])
        assert rover.surface(t, p).height_m - 0.2 == pytest.approx(expected, abs=1e-12)
        assert abs(expected) > 0.002  # millimetres to centimetres: not a rounding effect
        q = world_point(rover, t, f_m, l_m)  # the rotated top, point by point
        assert rover.surface(t, q).name == "platform"
        assert rover.surface(t, q).height_m == pytest.approx(q[2], abs=1e-12)
    normal = np.array(rover.surface(t, world_point(rover, t, 0.1, 0.1)).normal_W)
    assert normal == pytest.approx(rotation_from_euler(roll, pitch, th)[:, 2], abs=1e-12)
    assert rover.to_platform_frame(world_point(rover, t, 0.4, 0.0)) == pytest.approx(
        [0.4 * math.cos(pitch), 0.0], abs=1e-12)  # the landing error stays planar


def test_the_surface_speed_is_the_rate_of_its_height_at_the_point_under_the_vehicle():
    rover = parked_rover()
    t, dt = tilted_time(rover), 1e-6
    for f_m, l_m in ((0.0, 0.0), (0.45, -0.3), (-0.4, 0.35)):
        p = world_point(rover, t, f_m, l_m)
        rate = (rover.surface(t + dt, p).height_m - rover.surface(t - dt, p).height_m) / (2 * dt)
        # the platform point moves sideways by < 1e-3 of its height change: the same point to 1e-9
        assert rover.surface(t, p).velocity_W_mps[2] == pytest.approx(rate, rel=1e-4, abs=1e-6)
    assert abs(rover.surface(t, world_point(rover, t, 0.0, 0.0)).velocity_W_mps[2]) > 0.02  # 10 Hz x 2 mm


def test_vibration_amplitude_and_frequency_in_the_platform_height():
    rover = parked_rover(PlatformMotionParams(vibration_amplitude_m=0.0005, vibration_hz=20.0))
    z = []
    for _ in range(400):  # 1 s at 400 Hz
        z.append(rover.beacon_W_m()[2])
        rover.step(0.0025)
    z = np.array(z) - 0.2
    assert np.max(np.abs(z)) == pytest.approx(0.0005, rel=0.02)
    spectrum = np.abs(np.fft.rfft(z))
    assert np.argmax(spectrum) == 20  # 1 Hz bins
    assert rover.max_height_m == pytest.approx(0.2005)


def test_tilt_stays_within_its_amplitude_around_its_frequency():
    rover = parked_rover(TILT)
    t = np.arange(0.0, 64.0, 1.0 / 64.0)
    roll = np.array([rover.motion.at(v)[0] for v in t])
    assert np.max(np.abs(roll)) <= math.radians(3.0) + 1e-12
    assert np.max(np.abs(roll)) > math.radians(1.5) and np.std(roll) > math.radians(0.8)
    peak_hz = np.argmax(np.abs(np.fft.rfft(roll))) / 64.0
    assert 0.5 <= peak_hz <= 1.5


def sim_with(motion, **kw):
    return Simulation(SimParams(rover=PARKED, platform=motion, lidar=LidarParams(noise_std_m=0.0), seed=4,
                                **kw))


@pytest.mark.parametrize("tilt_vehicle", [False, True])
def test_the_beacon_and_the_lidar_agree_with_the_surface(tilt_vehicle):
    sim = sim_with(MOVING)
    r = sim.rover
    tilted = tilted_time(r)
    while sim.t_s < tilted or sim.k % 4:  # to a lidar step with the top tilted
        sim.step(np.zeros(4))
    t = sim.t_s
    beacon = r.beacon_W_m()
    assert beacon[2] == pytest.approx(r.surface(t, beacon).height_m, abs=1e-12)  # on the top's centre
    above = world_point(r, t, 0.3, -0.2) + np.array([0.0, 0.0, 1.0])
    q = quat_from_euler(0.15, -0.1, 0.4) if tilt_vehicle else np.array([0.0, 0.0, 0.0, 1.0])
    sim.plant.state = QuadState(p_W_m=above, q_WB_xyzw=q)
    sim.plant.on_surface = None
    rng = sim.sense().range_m[0][1]
    hit = above - rotation_from_euler(0.15, -0.1, 0.4)[:, 2] * rng if tilt_vehicle else above - [0, 0, rng]
    assert r.surface(t, hit).name == "platform"
    assert hit[2] == pytest.approx(r.surface(t, hit).height_m, abs=1e-9)
    level = sim_with(PlatformMotionParams())
    level.plant.state = QuadState(p_W_m=above, q_WB_xyzw=q)
    assert abs(level.sense().range_m[0][1] - rng) > 1e-3  # the tilt changed what the lidar reads


def test_touchdown_on_a_tilted_platform_meets_its_top_and_rides_its_vibration():
    sim = sim_with(MOVING, plant=PlantParams(linear_drag_per_s=0.0))
    r = sim.rover
    p = world_point(r, 0.0, 0.25, 0.15) + np.array([0.0, 0.0, 0.05])
    sim.plant.state = QuadState(p_W_m=p, q_WB_xyzw=quat_from_euler(0.0, 0.0, r.state.heading_rad),
                                motor_forces_n=np.full(4, 0.9 * HOVER / 4))
    sim.plant.on_surface = None
    events = []
    for _ in range(400):
        events += sim.step([0.9 * HOVER, 0.0, 0.0, 0.0])
        if events:
            break
    td = events[0]
    assert td.surface == "platform" and not td.crashed
    assert td.error_m == pytest.approx(math.hypot(0.25, 0.15), abs=0.01)  # planar, from the centre
    roll, pitch = r.motion.at(td.t_s)[:2]
    platform_tilt = math.degrees(math.acos(math.cos(roll) * math.cos(pitch)))
    assert td.tilt_deg == pytest.approx(platform_tilt, abs=0.05)  # a level vehicle on a tilted top
    heights = []
    for _ in range(40):
        sim.step([0.3 * HOVER, 0.0, 0.0, 0.0])
        heights.append(sim.truth.p_W_m[2] - r.surface(sim.t_s, sim.truth.p_W_m).height_m)
    assert sim.plant.on_surface == "platform"
    assert np.max(np.abs(heights)) < 1e-3  # stays on the moving top (within one step of its motion)


def test_a_vehicle_carried_fast_on_a_tilted_top_stays_on_it_and_the_lidar_sees_the_top():
    # Issue 17: resting on a 10 m/s rover's tilting top, the vehicle sat up to 1.2 mm below the
    # plane (its height taken where it was a step before), so the lidar looked through the top to the
    # ground 0.2 m below and the planner took it for the platform's edge.
    fast = RoverParams(speed_mps=10.0, speed_variation_mps=0.0, initial_heading_deg=30.0, straight_only=True)
    sim = Simulation(SimParams(rover=fast, platform=MOVING, lidar=LidarParams(noise_std_m=0.0), seed=4))
    r = sim.rover
    sim.plant.state = QuadState(p_W_m=r.beacon_W_m() + np.array([0.0, 0.0, 0.01]),
                                v_W_mps=r.platform_velocity_W_mps(),
                                q_WB_xyzw=quat_from_euler(0.0, 0.0, r.state.heading_rad),
                                motor_forces_n=np.full(4, 0.3 * HOVER / 4))
    sim.plant.on_surface = None
    depth_m, ranges_m = [], []
    for _ in range(800):  # 2 s
        m = sim.sense()
        ranges_m += [rng for _, rng in m.range_m]
        sim.step([0.3 * HOVER, 0.0, 0.0, 0.0])
        if sim.plant.on_surface == "platform":
            depth_m.append(r.surface(sim.t_s, sim.truth.p_W_m).height_m - sim.truth.p_W_m[2])
    assert len(depth_m) > 700 and not sim.plant.crash
    assert np.max(np.abs(depth_m)) < 1e-4
    assert max(ranges_m[50:]) < 0.01  # the top under the gear, never the ground


def test_ground_truth_carries_the_platform_pose():
    r = parked_rover()
    for _ in range(37):
        r.step(0.0025)
    pose = r.platform_pose()
    roll, pitch, roll_rate, pitch_rate, dz, dz_rate = r.motion.at(r.state.t_s)
    msg = conv.rover_truth_msg(0, r.state, pose)
    o = msg.pose.pose.orientation
    assert [o.x, o.y, o.z, o.w] == pytest.approx(list(quat_from_euler(roll, pitch, r.state.heading_rad)))
    assert msg.pose.pose.position.z == pytest.approx(0.2 + dz)
    assert msg.twist.twist.linear.z == pytest.approx(dz_rate)
    assert msg.twist.twist.angular.x == pytest.approx(roll_rate)
    assert msg.twist.twist.angular.y == pytest.approx(pitch_rate)


def test_the_motion_has_its_own_stream_and_belongs_to_the_seed():
    still, moving = sim_with(PlatformMotionParams()), sim_with(MOVING)
    again = sim_with(MOVING)
    assert moving.rover.motion.at(1.3) == again.rover.motion.at(1.3)
    for sim in (still, moving):
        sim.rover.params = RoverParams(initial_heading_deg=30.0)  # drive: the path draws must agree
    for _ in range(2000):
        still.rover.step(0.0025)
        moving.rover.step(0.0025)
    assert still.rover.state == moving.rover.state


@pytest.mark.parametrize("name,value", [("platform.tilt_amplitude_deg", -1.0),
                                        ("platform.tilt_amplitude_deg", 20.0),
                                        ("platform.tilt_frequency_hz", 0.0),
                                        ("platform.vibration_amplitude_m", 0.05),
                                        ("platform.vibration_amplitude_m", 0.002),  # 3.2 g at 20 Hz
                                        ("platform.vibration_hz", 0.0), ("platform.vibration_hz", 150.0)])
def test_bad_platform_motion_is_refused_naming_the_parameter(name, value):
    with pytest.raises(ParameterError) as e:
        build(SimParams(), {name: value})
    assert e.value.name == name
