"""precland_common's core against analytic results: rotations, quaternion checks, eq. (1) mixing,
the pinhole camera, the vehicle state, stamps, and the parameter builder and its documentation."""

import math

import numpy as np
import pytest
from precland_common.core import stamps
from precland_common.core.camera import DEFAULT_R_BC_ROWMAJOR, CameraModel, CameraMount, check_rotation_matrix
from precland_common.core.params import (
    Doc,
    ParamSpec,
    build,
    build_dataclass,
    coerce,
    load_params_file,
    specs,
    unit_of,
)
from precland_common.core.rotations import (
    QUATERNION_NORM_TOLERANCE,
    body_rates_from_euler_rates,
    euler_from_quat,
    euler_rates_from_body_rates,
    quat_from_euler,
    rotation_from_euler,
    unit_quaternion,
)
from precland_common.core.state import VehicleState, vehicle_state_is_valid
from precland_common.core.validation import ParameterError
from precland_common.core.vehicle import GRAVITY_MPS2, Mixer, VehicleParams, mixing_matrix

VEHICLE = VehicleParams()


# -- rotations and the one quaternion tolerance --------------------------------------------------
def test_rotation_conventions():
    rng = np.random.default_rng(1)
    for _ in range(20):
        euler = rng.uniform([-1.2, -1.2, -3.1], [1.2, 1.2, 3.1])
        q = quat_from_euler(*euler)
        np.testing.assert_allclose(euler_from_quat(q), euler, atol=1e-12)
        rates = rng.uniform(-2, 2, 3)
        np.testing.assert_allclose(
            body_rates_from_euler_rates(euler, euler_rates_from_body_rates(euler, rates)), rates, atol=1e-12)
    # Eq. (2): body z axis in the world for R = Rz Ry Rx.
    phi, theta, psi = 0.2, -0.3, 0.7
    z_B = rotation_from_euler(phi, theta, psi)[:, 2]
    np.testing.assert_allclose(z_B, [
        math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi),
        math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi),
        math.cos(phi) * math.cos(theta)], atol=1e-12)


@pytest.mark.parametrize("q, ok", [
    ((0.0, 0.0, 0.0, 1.0), True),
    ((0.0, 0.0, 0.0, 1.0 + 0.9 * QUATERNION_NORM_TOLERANCE), True),
    ((0.0, 0.0, 0.0, 1.0 + 1.1 * QUATERNION_NORM_TOLERANCE), False),
    ((0.0, 0.0, 0.0, 1.0 - 1.1 * QUATERNION_NORM_TOLERANCE), False),
    ((math.nan, 0.0, 0.0, 1.0), False),
    ((0.0, 0.0, math.inf, 1.0), False),
    ((0.0, 0.0, 0.0), False),
])
def test_unit_quaternion_has_one_tolerance_and_normalises(q, ok):
    out = unit_quaternion(q)
    assert (out is not None) == ok
    if ok:
        assert np.linalg.norm(out) == pytest.approx(1.0, abs=1e-15)


def test_vehicle_state_yaw_and_validity():
    q = quat_from_euler(0.1, -0.2, 2.5)
    s = VehicleState(1.0, np.zeros(3), np.zeros(3), q, np.zeros(3))
    assert s.yaw_rad == pytest.approx(2.5, abs=1e-12)
    assert vehicle_state_is_valid(s)
    assert not vehicle_state_is_valid(VehicleState(1.0, np.array([0.0, math.nan, 0.0]), np.zeros(3), q,
                                                   np.zeros(3)))
    assert not vehicle_state_is_valid(VehicleState(1.0, np.zeros(3), np.zeros(3), 1.01 * q, np.zeros(3)))


# -- eq. (1) mixing ---------------------------------------------------------------------------
def test_mixing_matrix_is_eq1():
    L, cd = VEHICLE.arm_length_m, VEHICLE.force_to_torque_m
    forces = np.array([1.0, 2.0, 3.0, 4.0])
    u = mixing_matrix(L, cd) @ forces
    np.testing.assert_allclose(u, [10.0, L * (2 - 4), L * (3 - 1), cd * (-1 + 2 - 3 + 4)])


def test_allocation_round_trip_when_feasible():
    mixer = Mixer(VEHICLE)
    rng = np.random.default_rng(0)
    for _ in range(50):
        forces = rng.uniform(1.0, 12.0, 4)
        u = mixer.forces_to_wrench(forces)
        alloc = mixer.allocate(u)
        assert not alloc.saturated
        np.testing.assert_allclose(alloc.motor_forces_n, forces, atol=1e-9)
        np.testing.assert_allclose(alloc.u_achieved, u, atol=1e-9)


def test_saturation_keeps_motors_in_limits_and_sacrifices_yaw_first():
    mixer = Mixer(VEHICLE)
    u = np.array([30.0, 0.5, -0.4, 2.0])  # yaw far beyond what the motors can give
    alloc = mixer.allocate(u)
    assert alloc.saturated
    assert np.all(alloc.motor_forces_n >= VEHICLE.motor_force_min_n - 1e-12)
    assert np.all(alloc.motor_forces_n <= VEHICLE.motor_force_max_n + 1e-12)
    np.testing.assert_allclose(alloc.u_achieved[:3], u[:3], atol=1e-9)  # thrust, roll, pitch kept
    assert 0.0 < alloc.u_achieved[3] < u[3]  # yaw reduced, same sign


def test_roll_pitch_before_thrust_at_full_throttle():
    mixer = Mixer(VEHICLE)
    u = np.array([4 * VEHICLE.motor_force_max_n, 0.8, 0.0, 0.0])
    alloc = mixer.allocate(u)
    assert alloc.u_achieved[1] == pytest.approx(0.8)  # roll torque fully kept
    assert alloc.u_achieved[0] < u[0]  # collective gives way
    assert np.all(alloc.motor_forces_n <= VEHICLE.motor_force_max_n + 1e-12)


def test_infeasible_roll_is_scaled_within_limits():
    mixer = Mixer(VEHICLE)
    u = np.array([26.0, 10.0, 0.0, 0.0])  # needs a 89 N spread; the motors give 14 N
    alloc = mixer.allocate(u)
    span = VEHICLE.motor_force_max_n - VEHICLE.motor_force_min_n
    assert alloc.u_achieved[1] == pytest.approx(VEHICLE.arm_length_m * span)
    assert np.all(alloc.motor_forces_n >= -1e-12)


def test_thrust_beyond_max_saturates_every_motor():
    alloc = Mixer(VEHICLE).allocate(np.array([100.0, 0.0, 0.0, 0.0]))
    np.testing.assert_allclose(alloc.motor_forces_n, VEHICLE.motor_force_max_n)




def test_gravity_and_hover_thrust():
    assert GRAVITY_MPS2 == 9.81  # Table 2, defined once
    assert VEHICLE.hover_thrust_n == pytest.approx(2.68 * 9.81)


# -- the pinhole camera -----------------------------------------------------------------------
def test_default_intrinsics_are_the_ir_lock_60_by_35_degree_camera():
    cam = CameraModel()
    assert (cam.width_px, cam.height_px, cam.cx_px, cam.cy_px) == (320, 200, 159.5, 99.5)
    # Half the width over fx is tan(30 deg), half the height over fy tan(17.5 deg).
    assert 160.0 / cam.fx_px == pytest.approx(math.tan(math.radians(30.0)), rel=1e-12)
    assert 100.0 / cam.fy_px == pytest.approx(math.tan(math.radians(17.5)), rel=1e-12)


def test_pinhole_projection_matches_hand_computed_pixels_and_inverts():
    cam = CameraModel()
    uv = cam.project_C(np.array([0.5, -0.25, 2.0]))
    # By hand: u = 277.1281 * 0.5 / 2 + 159.5, v = 317.1594 * -0.25 / 2 + 99.5.
    assert uv == pytest.approx([228.78203, 59.85507], abs=1e-5)
    assert cam.pixels_to_normalised(uv)[0] == pytest.approx([0.25, -0.125], abs=1e-12)
    assert cam.project_C(np.array([0.0, 0.0, -1.0])) is None  # behind the camera


def test_distorted_projection_and_undistortion_invert_each_other():
    cam = CameraModel(distortion=(-0.12, 0.03, 0.001, -0.0005, 0.0))
    for xy in ([0.3, -0.2], [-0.5, 0.25], [0.0, 0.0]):
        uv = cam.project_C(np.array([*xy, 1.0]))
        assert cam.pixels_to_normalised(uv)[0] == pytest.approx(xy, abs=1e-6)


@pytest.mark.parametrize("distortion", [(), (-0.36, 0.18, 0.0, 0.0, 0.0)])
def test_many_points_project_as_each_one_does(distortion):
    cam = CameraModel(distortion=distortion)
    points = np.array([[0.3, -0.2, 1.5], [-0.5, 0.25, 2.0], [0.0, 0.0, 3.0], [0.7, 0.4, 1.0]])
    many = cam.project_points_C(points)
    assert many.shape == (4, 2)
    for p, uv in zip(points, many):
        assert np.array_equal(uv, cam.project_C(p))
        assert cam.pixels_to_normalised(uv)[0] == pytest.approx(p[:2] / p[2], abs=1e-4)  # 0.03 px


def test_contains_is_the_half_open_pixel_area():
    cam = CameraModel()
    assert cam.contains((-0.5, -0.5)) and cam.contains((319.49, 199.49))
    assert not cam.contains((319.5, 100.0)) and not cam.contains((100.0, 199.5))
    assert not cam.contains((-0.51, 100.0))


def test_mount_and_intrinsics_are_validated_naming_the_field():
    assert np.allclose(CameraMount().R_BC, np.array(DEFAULT_R_BC_ROWMAJOR).reshape(3, 3))
    with pytest.raises(ParameterError, match="R_BC_rowmajor"):
        CameraMount(R_BC_rowmajor=(1.0,) * 9)
    with pytest.raises(ParameterError, match="mount"):
        check_rotation_matrix("mount", (1, 0, 0, 0, 1, 0, 0, 0, -1))  # a reflection, det -1
    with pytest.raises(ParameterError, match="fx_px"):
        CameraModel(fx_px=0.0)
    with pytest.raises(ParameterError, match="width_px"):
        CameraModel(width_px=320.5)


# -- stamps -----------------------------------------------------------------------------------
@pytest.mark.parametrize("t_ns", [0, 5, 999_999_999, 3_000_000_001, -1, -2_000_000_000])
def test_stamp_arithmetic_round_trips(t_ns):
    sec, nanosec = stamps.sec_nanosec_from_ns(t_ns)
    assert 0 <= nanosec < stamps.NS_PER_S
    assert stamps.ns_from_sec_nanosec(sec, nanosec) == t_ns
    assert stamps.ns_from_s(stamps.s_from_ns(t_ns)) == t_ns


# -- parameters -------------------------------------------------------------------------------
def test_coerce_widens_integers_for_floats_and_refuses_what_does_not_fit():
    assert coerce(1.0, 4, "x") == 4.0 and isinstance(coerce(1.0, 4, "x"), float)
    assert coerce((1.0, 2.0), [3, 4], "x") == (3.0, 4.0)
    assert coerce(3, 4.0, "n") == 4 and isinstance(coerce(3, 4.0, "n"), int)
    for default, value, why in ((1.0, "abc", "number"), (1.0, True, "number"), (3, 4.5, "integer"),
                                (3, math.nan, "integer"), (True, 1, "true/false"), ((1.0,), "ab", "list"),
                                ("a", 3, "string"), ((1.0, 2.0), [1, "b"], "number")):
        with pytest.raises(ParameterError, match=why):
            coerce(default, value, "p")


def test_build_names_the_nested_ros_parameter():
    from dataclasses import dataclass, field

    @dataclass(frozen=True)
    class Inner:
        gain_per_s: float = 1.0

        def __post_init__(self):
            if self.gain_per_s <= 0.0:
                raise ParameterError("gain_per_s", "must be > 0")

    @dataclass(frozen=True)
    class Outer:
        inner: Inner = field(default_factory=Inner)
        rate_hz: float = 10.0

    assert build(Outer(), {"inner.gain_per_s": 2}).inner.gain_per_s == 2.0
    with pytest.raises(ParameterError) as err:
        build(Outer(), {"ctrl.inner.gain_per_s": -1.0}, "ctrl.")
    assert err.value.name == "ctrl.inner.gain_per_s"
    assert build_dataclass(Inner, {"x.gain_per_s": 3}, "x.").gain_per_s == 3.0


@pytest.mark.parametrize("name, unit", [
    ("descent_rate_max_mps", "m/s"), ("accel_max_mps2", "m/s^2"), ("k_per_s", "1/s"),
    ("rate_i_per_s2", "1/s^2"), ("vehicle.mass_kg", "kg"), ("vehicle.inertia_x_kgm2", "kg m^2"),
    ("tilt_max_deg", "deg"), ("yaw_rate_max_degps", "deg/s"), ("rate_hz", "Hz"), ("motor_force_max_n", "N"),
    ("odom_timeout_s", "s"), ("detector.max_blob_area_px_m2", "px m^2"), ("camera.fx_px", "px"),
    ("bandwidth_radps", "rad/s"), ("camera.beacon_flux_dn_at_1m", "DN px^2"), ("controller", None),
])
def test_units_come_from_the_name_suffix(name, unit):
    assert unit_of(name) == unit


def test_specs_document_every_field_or_fail():
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class P:
        gain_per_s: float = 1.0
        mode: str = "a"

    out = specs(P(), {"gain_per_s": Doc("loop gain", low=0.0, runtime=True), "mode": "a or b"}, "x.")
    assert [s.name for s in out] == ["x.gain_per_s", "x.mode"]
    assert out[0].description == "loop gain [1/s]" and out[0].constraints() == ">= 0; can change at run time"
    assert out[1].description == "a or b" and "read-only" in out[1].constraints()
    with pytest.raises(KeyError, match="x.mode"):
        specs(P(), {"gain_per_s": "loop gain"}, "x.")
    assert ParamSpec("n", 1, Doc("count", unit="-")).description == "count"


def test_load_params_file_flattens_the_node_section(tmp_path):
    path = tmp_path / "node.yaml"
    path.write_text("node:\n  ros__parameters:\n    rate_hz: 400\n    dob:\n      k_per_s: [1.0, 2.0]\n")
    assert load_params_file(path, "node") == {"rate_hz": 400, "dob.k_per_s": [1.0, 2.0]}
    with pytest.raises(KeyError, match="other"):
        load_params_file(path, "other")
    path.write_text("/**:\n  ros__parameters:\n    use_sim_time: true\n    rate_hz: 1\n"
                    "node:\n  ros__parameters:\n    rate_hz: 400\n")
    assert load_params_file(path, "node") == {"use_sim_time": True, "rate_hz": 400}


def test_a_parameter_error_survives_pickling_with_its_name():
    """A campaign worker (multiprocessing) raising one: the pool unpickles it, it must not die."""
    import pickle

    err = pickle.loads(pickle.dumps(ParameterError("camera.latency_s", "must be whole steps")))
    assert isinstance(err, ParameterError) and err.name == "camera.latency_s"
    assert str(err) == "parameter 'camera.latency_s': must be whole steps"
