#!/usr/bin/env python3
"""Accuracy, robustness and speed of ir_beacon_tracker on rendered camera frames.

    ./dev exec python bench/tracker_accuracy.py --json OUT.json [--renderer auto|sim|own]

Images come from the simulator's camera model (rover_sim.core.camera: Gaussian
blob, inverse-square flux, read noise, ground distractors) when it is
installed (``auto``, the default), else from the tracker's own renderer
(ir_beacon_tracker.testing.synth: anti-aliased disc). Odometry is the truth with
white attitude noise (0.005 rad per axis), velocity noise (0.03 m/s) and lidar
noise (0.02 m); the IMU is the truth's specific force with a turn-on bias (0.05
m/s^2 per axis) and white noise (0.02 m/s^2), the simulator's figures; 400 Hz
odometry and IMU, 100 Hz lidar, 50 Hz camera, fixed seeds.

Scenarios (target = beacon on a rover; the vehicle follows it with a bounded,
wandering offset and rolls/pitches +-5 deg):
  * altitude 1, 2, 5, 10 (and 15) m, target 2 m/s, 10 s: rel_pos_rmse_m (3-D and
    horizontal) of the filter and of the single-frame measurement, fraction of frames visible;
  * target 2 and 5 m/s at 3 m altitude, 10 s: target_vel_rmse_mps after 2 s; also a
    manoeuvring target (2 m/s +- 25 % at 0.2 Hz, turning at 0.2 rad/s);
  * a fast rover in a steady turn (10 m/s, 0.15 rad/s: 1.5 m/s^2 across, the rover's turn
    limit) at 3 m altitude, 10 s, the beacon hidden 0.5 s in every 2 s (it leaves the view
    in turns): target_vel_rmse_mps after 2 s, the turn rate read in view (mean, against
    0.15) and rel_pos_error_m at the end of each dropout (mean, worst), for issue 17's turn
    model (``--set target_turn_time_constant_s=0`` gives the Singer model's figures);
  * 3 m altitude, 2 m/s, 12 beacon-like IR sources on the ground around the path and
    the beacon hidden 0.8 s in every 3 s: detection_rate (frames with the beacon in
    view in which the fused blob is the beacon, within 3 px) and false_detection_rate
    (processed frames in which the fused blob is not the beacon);
  * frame_time_ms: BeaconTracker.process_frame per 320 x 200 frame (detection, geometry,
    filter): per-frame minimum over 3 identical runs of a 500-frame scenario (removes the
    load of other processes), and as measured over every frame of every scenario.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np
from ir_beacon_tracker.core.detection import DetectorParams
from ir_beacon_tracker.core.geometry import measure_relative_position, project_relative
from ir_beacon_tracker.core.history import ImuSample
from ir_beacon_tracker.core.tracker import BeaconTracker, TrackerParams
from ir_beacon_tracker.testing.synth import (
    Truth,
    ideal_imu,
    lidar_range,
    render_beacon,
    run_scenario,
    to_mono8,
)
from precland_common.core.camera import CameraModel, CameraMount
from precland_common.core.rotations import quat_from_euler
from precland_common.core.state import VehicleState

CAM = CameraModel()
MOUNT = CameraMount()
# The frames here are stamped at their exposure: the tracker configured as for such a camera
# (its defaults are for a Pixy stamped on arrival, 40 ms later; the tests do the same). With the
# defaults' 40 ms prior against these 0 ms the figures are 2-10x worse (README).
EXPOSURE_STAMPED = {"time_offset_estimation": False, "time_offset_initial_s": 0.0, "timestamp_sigma_s": 0.002}
PARAMS = TrackerParams(**EXPOSURE_STAMPED)  # replaced in main() when --set overrides fields
ATT_NOISE_RAD, VEL_NOISE_MPS, RANGE_NOISE_M = 0.005, 0.03, 0.02
ACCEL_BIAS_MPS2, ACCEL_NOISE_MPS2 = 0.05, 0.02  # rover_sim's ImuParams defaults
PLATFORM_TOP_Z_M = 0.2


def target_path(speed_mps: float, manoeuvre: bool, duration_s: float = 15.0, turn_radps: float = 0.0):
    """p_T(t), v_T(t): straight at 20 deg heading, or (manoeuvre) speed 2 +- 25 % at 0.2 Hz
    while turning at 0.2 rad/s (peak accelerations ~0.6 m/s^2 along, ~0.4 m/s^2 across), or
    (turn_radps) a steady turn at constant speed."""
    if not manoeuvre and turn_radps == 0.0:
        v = speed_mps * np.array([math.cos(math.radians(20.0)), math.sin(math.radians(20.0)), 0.0])
        return lambda t: (np.array([0.0, 0.0, PLATFORM_TOP_Z_M]) + v * t, v)
    ts = np.linspace(0.0, duration_s, int(duration_s * 1000) + 1)
    if manoeuvre:
        speed = speed_mps * (1.0 + 0.25 * np.sin(2 * math.pi * 0.2 * ts))
        heading = math.radians(20.0) + 0.2 * ts
    else:
        speed, heading = np.full_like(ts, speed_mps), math.radians(20.0) + turn_radps * ts
    vs = np.column_stack((speed * np.cos(heading), speed * np.sin(heading), np.zeros_like(ts)))
    ps = np.vstack((np.zeros(3), np.cumsum(0.5 * (vs[1:] + vs[:-1]) * np.diff(ts)[:, None], axis=0)))
    ps[:, 2] = PLATFORM_TOP_Z_M

    def at(t):
        return (np.array([np.interp(t, ts, ps[:, k]) for k in range(3)]),
                np.array([np.interp(t, ts, vs[:, k]) for k in range(3)]))
    return at


def follow(altitude_m: float, speed_mps: float, manoeuvre: bool = False, turn_radps: float = 0.0):
    """Target on ``target_path``; the vehicle follows it with a wandering offset."""
    path = target_path(speed_mps, manoeuvre, turn_radps=turn_radps)
    amp = 0.15 * (altitude_m - PLATFORM_TOP_Z_M)

    def truth_at(t: float) -> Truth:
        p_T, v_T = path(t)
        offset = amp * np.array([math.sin(0.5 * t), math.cos(0.7 * t), 0.0])
        d_offset = amp * np.array([0.5 * math.cos(0.5 * t), -0.7 * math.sin(0.7 * t), 0.0])
        p_V = p_T - offset
        p_V[2] = altitude_m
        v_V = v_T - d_offset
        v_V[2] = 0.0
        a = math.radians(5.0)
        roll, pitch, yaw = a * math.sin(2 * math.pi * t), a * math.cos(2 * math.pi * 0.8 * t), 0.4
        w = np.array([a * 2 * math.pi * math.cos(2 * math.pi * t),
                      -a * 2 * math.pi * 0.8 * math.sin(2 * math.pi * 0.8 * t), 0.0])
        return Truth(t, p_V, v_V, quat_from_euler(roll, pitch, yaw), w, p_T, v_T)

    return truth_at


def noisy_odom(rng: np.random.Generator):
    def odom(truth: Truth) -> VehicleState:
        dq = quat_from_euler(*rng.normal(0.0, ATT_NOISE_RAD, 3))
        from precland_common.core.rotations import quat_multiply

        q = quat_multiply(dq, truth.q_WB_xyzw)
        return VehicleState(truth.t_s, truth.p_V_W_m, truth.v_V_W_mps + rng.normal(0.0, VEL_NOISE_MPS, 3),
                             q / np.linalg.norm(q), truth.w_B_radps)
    return odom


def noisy_imu(truth_at, rng: np.random.Generator):
    exact, bias = ideal_imu(truth_at), rng.normal(0.0, ACCEL_BIAS_MPS2, 3)

    def imu(truth: Truth) -> ImuSample:
        return ImuSample(truth.t_s, exact(truth).f_B_mps2 + bias + rng.normal(0.0, ACCEL_NOISE_MPS2, 3))
    return imu


def noisy_lidar(rng: np.random.Generator):
    def lidar(truth: Truth) -> float:
        r = lidar_range(truth, PARAMS.platform_length_m, PARAMS.platform_width_m, PARAMS.platform_height_m)
        return r + float(rng.normal(0.0, RANGE_NOISE_M))
    return lidar


class Renderer:
    """Frames from rover_sim's camera (if available and asked for) or from synth; records true pixels."""

    def __init__(self, kind: str, seed: int, distractors_W_m: np.ndarray | None = None,
                 hidden=lambda t: False):
        self.rng = np.random.default_rng(seed)
        self.hidden = hidden
        self.truth_uv: dict[float, np.ndarray | None] = {}
        self.sim = None
        if kind in ("auto", "sim"):
            try:
                from rover_sim.core.camera import CameraParams
                from rover_sim.core.camera import CameraRenderer as SimCamera

                self.sim = SimCamera(CameraParams(), self.rng, distractors_W_m=distractors_W_m
                                     if distractors_W_m is not None else np.zeros((0, 3)))
                self.sim_params = CameraParams()
            except ImportError:
                if kind == "sim":
                    raise
        self.kind = "rover_sim.core.camera" if self.sim is not None else "ir_beacon_tracker.testing.synth"
        self.distractors_W_m = distractors_W_m if distractors_W_m is not None else np.zeros((0, 3))

    def __call__(self, truth: Truth) -> np.ndarray:
        hidden = self.hidden(truth.t_s)
        if self.sim is not None:
            beacon = truth.p_T_W_m if not hidden else truth.p_T_W_m + np.array([0.0, 0.0, 1e4])
            frame = self.sim.render(truth.p_V_W_m, truth.q_WB_xyzw, beacon)
            b = frame.beacon
            self.truth_uv[truth.t_s] = np.array([b.u_px, b.v_px]) if (b.in_image and not hidden) else None
            return frame.image
        img, uv = render_beacon(truth.p_rel_W_m, truth.q_WB_xyzw, CAM, MOUNT, self.rng)
        if hidden:
            img, _ = render_beacon(np.array([0.0, 0.0, 1e4]), truth.q_WB_xyzw, CAM, MOUNT, self.rng)
            uv = None
        for src in self.distractors_W_m:
            p_rel = src - truth.p_V_W_m
            d_uv = project_relative(p_rel, truth.q_WB_xyzw, CAM, MOUNT)
            if d_uv is not None and CAM.contains(d_uv):
                from ir_beacon_tracker.testing.synth import draw_ellipse
                draw_ellipse(img, d_uv, 1.5, 1.5, 200.0)
        self.truth_uv[truth.t_s] = uv
        return to_mono8(img)


def timed_tracker(times_ms: list[float]) -> BeaconTracker:
    tracker = BeaconTracker(PARAMS, DetectorParams(), MOUNT)
    inner = tracker.process_frame

    def process_frame(frame):
        t0 = time.perf_counter()
        result = inner(frame)
        times_ms.append((time.perf_counter() - t0) * 1e3)
        return result

    tracker.process_frame = process_frame
    return tracker


def rmse(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(np.asarray(errors) ** 2, axis=1)))) if len(errors) else math.nan


def run(kind: str, altitude_m: float, speed_mps: float, seed: int, duration_s: float, times_ms: list,
        distractors_W_m=None, hidden=lambda t: False, manoeuvre=False, turn_radps=0.0):
    renderer = Renderer(kind, seed, distractors_W_m, hidden)
    rng = np.random.default_rng(seed + 1000)
    truth_at = follow(altitude_m, speed_mps, manoeuvre, turn_radps)
    results = run_scenario(timed_tracker(times_ms), truth_at, duration_s, renderer, CAM,
                           lidar=noisy_lidar(rng), odom=noisy_odom(rng), imu=noisy_imu(truth_at, rng))
    return results, renderer


def altitude_case(kind, altitude_m, times_ms):
    results, renderer = run(kind, altitude_m, 2.0, int(altitude_m * 10), 10.0, times_ms)
    est = [(r, tr) for r, tr in results if r.estimate is not None]
    err = np.array([r.estimate.p_rel_W_m - tr.p_rel_W_m for r, tr in est])
    # Single-frame measurement (no filter), from the truth-attitude back-projection of the fused blob.
    raw = []
    for r, tr in results:
        if r.fused_uv_px is not None and r.plane is not None:
            m = measure_relative_position(r.fused_uv_px, CAM, MOUNT, tr.q_WB_xyzw, r.plane.height_m, 0, 0, 0)
            if m is not None:
                raw.append(m.p_rel_W_m - tr.p_rel_W_m)
    raw = np.array(raw).reshape(-1, 3)
    return {
        "altitude_m": altitude_m,
        "rel_pos_rmse_m": rmse(err),
        "rel_pos_horizontal_rmse_m": rmse(err[:, :2]) if len(err) else math.nan,
        "measurement_horizontal_rmse_m": rmse(raw[:, :2]),
        "frames": len(results),
        "frames_with_estimate": len(est),
        "visible_fraction": sum(r.visible for r, _ in results) / max(1, len(results)),
        "renderer": renderer.kind,
    }


def velocity_case(kind, speed_mps, times_ms, manoeuvre=False):
    results, renderer = run(kind, 3.0, speed_mps, int(speed_mps * 100), 10.0, times_ms, manoeuvre=manoeuvre)
    late = [(r, tr) for r, tr in results if r.estimate is not None and tr.t_s >= 2.0]
    err = np.array([r.estimate.v_target_W_mps - tr.v_T_W_mps for r, tr in late])
    return {"target_speed_mps": speed_mps, "manoeuvre": manoeuvre, "target_vel_rmse_mps": rmse(err),
            "target_vel_horizontal_rmse_mps": rmse(err[:, :2]) if len(err) else math.nan,
            "frames_scored": len(late), "renderer": renderer.kind}


FAST_TURN = (10.0, 0.15)  # m/s, rad/s


def fast_turn_case(kind, times_ms):
    """The steady fast turn with 0.5 s dropouts every 2 s (module docstring)."""
    speed_mps, turn_radps = FAST_TURN
    hidden = lambda t: (t % 2.0) >= 1.5  # noqa: E731
    results, renderer = run(kind, 3.0, speed_mps, 1015, 10.0, times_ms, hidden=hidden, turn_radps=turn_radps)
    late = [(r, tr) for r, tr in results if r.estimate is not None and tr.t_s >= 2.0]
    in_view = [(r, tr) for r, tr in late if not hidden(tr.t_s)]
    v_err = np.array([r.estimate.v_target_W_mps - tr.v_T_W_mps for r, tr in in_view])
    omega = [r.estimate.turn_rate_radps for r, _ in in_view if r.estimate.turn_rate_radps is not None]
    # The last frame of each dropout (t mod 2 just under 2 s).
    ends = [float(np.linalg.norm(r.estimate.p_rel_W_m[:2] - tr.p_rel_W_m[:2])) for r, tr in late
            if hidden(tr.t_s) and not hidden(tr.t_s + 0.021)]
    return {"target_speed_mps": speed_mps, "turn_radps": turn_radps, "target_vel_rmse_mps": rmse(v_err),
            "turn_rate_mean_radps": float(np.mean(omega)) if omega else math.nan,
            "dropout_end_rel_pos_error_m_mean": float(np.mean(ends)) if ends else math.nan,
            "dropout_end_rel_pos_error_m_max": float(np.max(ends)) if ends else math.nan,
            "dropouts": len(ends), "renderer": renderer.kind}


def distractor_case(kind, times_ms):
    rng = np.random.default_rng(77)
    # 12 IR sources on the ground within 4 m of the 20 m path (beacon-like point sources).
    along = rng.uniform(-2.0, 22.0, 12)
    across = rng.uniform(-4.0, 4.0, 12)
    h = math.radians(20.0)
    sources = np.column_stack((along * math.cos(h) - across * math.sin(h),
                               along * math.sin(h) + across * math.cos(h), np.zeros(12)))
    results, renderer = run(kind, 3.0, 2.0, 5, 10.0, times_ms, distractors_W_m=sources,
                            hidden=lambda t: (t % 3.0) > 2.2)
    in_view = tp = fp = multi = 0
    for r, tr in results:
        uv = renderer.truth_uv.get(tr.t_s)
        multi += len(r.blobs) > 1
        if uv is not None:
            in_view += 1
        if r.visible:
            if uv is not None and np.linalg.norm(r.fused_uv_px - uv) < 3.0:
                tp += 1
            else:
                fp += 1
    return {"detection_rate": tp / max(1, in_view), "false_detection_rate": fp / max(1, len(results)),
            "frames": len(results), "frames_beacon_in_view": in_view,
            "frames_with_several_blobs": multi, "renderer": renderer.kind}


def frame_time_case(kind, repeats=3):
    """The same 10 s scenario (3 m, 2 m/s, same seeds: the same frames and the same work) run
    ``repeats`` times; the per-frame minimum removes what other processes on the machine cost."""
    runs = []
    for _ in range(repeats):
        times: list[float] = []
        run(kind, 3.0, 2.0, 3, 10.0, times)
        runs.append(times)
    best = np.min(np.array(runs), axis=0)
    return {"mean": float(best.mean()), "median": float(np.median(best)),
            "p99": float(np.percentile(best, 99)), "max": float(best.max()), "frames": len(best),
            "repeats": repeats}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", required=True, help="output JSON file")
    parser.add_argument("--renderer", choices=("auto", "sim", "own"), default="auto")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="override a TrackerParams field, e.g. --set gate_chi2=7.81")
    args = parser.parse_args(argv)
    global PARAMS
    overrides = {}
    for item in args.set:
        name, value = item.split("=", 1)
        default = getattr(TrackerParams(), name)
        if isinstance(default, bool):  # before int: bool is an int
            if value.lower() not in ("true", "false", "1", "0"):
                parser.error(f"--set {name}: true or false, got {value!r}")
            overrides[name] = value.lower() in ("true", "1")
        elif isinstance(default, str):
            overrides[name] = value
        else:
            overrides[name] = int(value) if isinstance(default, int) else float(value)
    PARAMS = TrackerParams(**{**EXPOSURE_STAMPED, **overrides})
    times_ms: list[float] = []
    altitudes = [altitude_case(args.renderer, h, times_ms) for h in (1.0, 2.0, 5.0, 10.0, 15.0)]
    velocities = [velocity_case(args.renderer, v, times_ms) for v in (2.0, 5.0)]
    manoeuvring = velocity_case(args.renderer, 2.0, times_ms, manoeuvre=True)
    fast_turn = fast_turn_case(args.renderer, times_ms)
    distract = distractor_case(args.renderer, times_ms)
    t = np.array(times_ms)
    intrinsic = frame_time_case(args.renderer)
    out = {
        "renderer": altitudes[0]["renderer"],
        "overrides": overrides,
        "rel_pos_rmse_m": {f"{a['altitude_m']:g}": a["rel_pos_rmse_m"] for a in altitudes},
        "target_vel_rmse_mps": {f"{v['target_speed_mps']:g}": v["target_vel_rmse_mps"] for v in velocities},
        "detection_rate": distract["detection_rate"],
        "false_detection_rate": distract["false_detection_rate"],
        "frame_time_ms": intrinsic,
        "frame_time_ms_all_runs_as_measured": {"mean": float(t.mean()), "median": float(np.median(t)),
                                               "p99": float(np.percentile(t, 99)), "frames": len(t)},
        "target_vel_rmse_mps_manoeuvring_2mps": manoeuvring["target_vel_rmse_mps"],
        "fast_turn": fast_turn,
        "details": {"altitude": altitudes, "velocity": velocities + [manoeuvring], "distractors": distract},
    }
    with open(args.json, "w") as fh:
        json.dump(out, fh, indent=2)
    print(f"renderer: {out['renderer']}")
    print("| altitude m | rel_pos_rmse_m (3-D) | horizontal | single frame, true attitude, horizontal "
          "| frames visible |")
    print("|---|---|---|---|---|")
    for a in altitudes:
        print(f"| {a['altitude_m']:g} | {a['rel_pos_rmse_m']:.4f} | {a['rel_pos_horizontal_rmse_m']:.4f} "
              f"| {a['measurement_horizontal_rmse_m']:.4f} | {a['visible_fraction']:.3f} |")
    for v in velocities:
        print(f"target {v['target_speed_mps']:g} m/s: target_vel_rmse_mps {v['target_vel_rmse_mps']:.4f} "
              f"(horizontal {v['target_vel_horizontal_rmse_mps']:.4f})")
    print(f"manoeuvring target 2 m/s +- 25 %, turning 0.2 rad/s: target_vel_rmse_mps "
          f"{manoeuvring['target_vel_rmse_mps']:.4f}")
    ft_ = fast_turn
    print(f"fast turn {ft_['target_speed_mps']:g} m/s at {ft_['turn_radps']:g} rad/s, 0.5 s dropouts: "
          f"target_vel_rmse_mps {ft_['target_vel_rmse_mps']:.4f}, "
          f"turn rate {ft_['turn_rate_mean_radps']:.3f} rad/s, rel_pos_error_m after a dropout mean "
          f"{ft_['dropout_end_rel_pos_error_m_mean']:.3f} / "
          f"worst {ft_['dropout_end_rel_pos_error_m_max']:.3f} ({ft_['dropouts']} dropouts)")
    print(f"detection_rate {distract['detection_rate']:.4f}, false_detection_rate "
          f"{distract['false_detection_rate']:.4f} ({distract['frames_with_several_blobs']} of "
          f"{distract['frames']} frames with several blobs)")
    ft, raw = out["frame_time_ms"], out["frame_time_ms_all_runs_as_measured"]
    print(f"frame_time_ms (per-frame min of {ft['repeats']} runs) mean {ft['mean']:.3f}, median "
          f"{ft['median']:.3f}, p99 {ft['p99']:.3f}, max {ft['max']:.3f}")
    print(f"frame_time_ms (every frame as measured) mean {raw['mean']:.3f}, median {raw['median']:.3f}, "
          f"p99 {raw['p99']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
