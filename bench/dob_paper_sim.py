#!/usr/bin/env python3
"""Section IV-A of the paper, reproduced on a plant with model mismatch.

Scenario (paper, Section IV-A): 400 Hz control; armed on the ground at
t = 0; at t = 5 s take off to 3 m and track the attitude setpoints of
eq. (29); at t = 20 s land while still tracking them; disturbance eq. (28)
with white noise. The plant is rover_sim.core.quadrotor (full rigid body,
quaternion attitude, motor lag, thrust saturation), not the controller's
eq. (3) model. Both the DOB controller and the baseline PID fly it with the
same disturbance realisation (same seed).

    python bench/dob_paper_sim.py --json out/dob_paper_sim.json --figures out/

Metrics (per controller, in the JSON and the printed table):
  altitude_delay_s        lag of z behind the altitude reference z_ref (the
                          reference filter's output), best cross-correlation
                          shift over the take-off and landing windows
  attitude_max_error_deg  max |xi - xi_sp| over roll/pitch/yaw for t in [8, 20] s
                          (after the take-off transient, before landing)
  attitude_rms_error_deg  RMS over the same window and channels
  attitude_delay_s        lag of roll/pitch behind their setpoints (cross-correlation)
  observer_mean_rel_error mean |d_hat - d_sin| / mean |d_sin| over the window,
                          against the sinusoidal part of eq. (28)
  observer_delay_s        lag of d_hat behind d_sin (cross-correlation)
  control_total_variation sum |u[k+1] - u[k]| per second, per channel summed
                          over the window (chattering shows as large values)
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from dob_controller.core.dob import DobController, DobGains
from dob_controller.core.pid import PidController, PidGains
from dob_controller.core.reference_filter import ReferenceFilter, ReferenceFilterParams
from dob_controller.core.types import Reference, state_from_pose_twist
from precland_common.core.rotations import body_rates_from_euler_rates
from precland_common.core.vehicle import VehicleParams
from rover_sim.core.disturbances import (
    PaperDisturbanceParams,
    paper_disturbance,
    paper_disturbance_deterministic,
)
from rover_sim.core.quadrotor import Disturbance, PlantParams, QuadrotorPlant

RATE_HZ = 400.0
T_END_S = 30.0
T_TAKEOFF_S = 5.0
T_LAND_S = 20.0
ALT_SP_M = 3.0
WINDOW_S = (8.0, 20.0)


def attitude_setpoint(t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (29) and its exact derivatives: [phi, theta, psi] and rates."""
    w = 0.2
    phi = math.pi / 12 * math.sin(w * t_s)
    theta = math.pi / 9 * math.cos(w * t_s + math.pi / 2)
    ang = np.array([phi, theta, 0.0])
    rate = np.array([math.pi / 12 * w * math.cos(w * t_s),
                     -math.pi / 9 * w * math.sin(w * t_s + math.pi / 2), 0.0])
    acc = np.array([-math.pi / 12 * w * w * math.sin(w * t_s),
                    -math.pi / 9 * w * w * math.cos(w * t_s + math.pi / 2), 0.0])
    return ang, rate, acc


@dataclass
class Log:
    t: np.ndarray
    xi: np.ndarray
    xi_sp: np.ndarray
    xi_ref: np.ndarray
    u: np.ndarray
    d_hat: np.ndarray
    d_sin: np.ndarray
    touchdown_t_s: float | None = None


def run(controller_name: str, seed: int = 1, noise: PaperDisturbanceParams | None = None,
        vehicle: VehicleParams | None = None, plant_params: PlantParams | None = None) -> Log:
    vehicle = vehicle or VehicleParams()
    plant_params = plant_params or PlantParams(vehicle=vehicle, control_rate_hz=RATE_HZ)
    noise = noise or PaperDisturbanceParams()
    if controller_name == "dob":
        ctrl = DobController(vehicle, DobGains(rate_hz=RATE_HZ))
    elif controller_name == "pid":
        ctrl = PidController(vehicle, PidGains(rate_hz=RATE_HZ))
    else:
        raise ValueError(controller_name)
    alt_filter = ReferenceFilter(ReferenceFilterParams(rate_hz=RATE_HZ))
    plant = QuadrotorPlant(plant_params)
    rng = np.random.default_rng(seed)
    n = int(round(T_END_S * RATE_HZ))
    log = Log(*(np.zeros((n, 4)) for _ in range(7)))
    log.t = np.arange(n) / RATE_HZ
    engaged = False
    for k in range(n):
        t = k / RATE_HZ
        s = plant.state
        state = state_from_pose_twist(s.p_W_m, s.v_W_mps, s.q_WB_xyzw, s.w_B_radps)
        z_sp = ALT_SP_M if T_TAKEOFF_S <= t < T_LAND_S else 0.0
        if t >= T_TAKEOFF_S:
            ang, rate, acc = attitude_setpoint(t)
        else:
            ang, rate, acc = np.zeros(3), np.zeros(3), np.zeros(3)
        xi_sp = np.array([z_sp, *ang])
        # Altitude steps go through the reference filter; eq. (29) is smooth and
        # its derivatives are known exactly, as in the paper's simulation.
        zr = alt_filter.update(xi_sp)
        ref = Reference(np.array([zr.xi[0], *ang]), np.array([zr.xi_dot[0], *rate]),
                        np.array([zr.xi_ddot[0], *acc]))
        d = paper_disturbance(t, noise, rng)
        if t >= T_TAKEOFF_S and not engaged:
            ctrl.reset()
            engaged = True
        if engaged:
            out = ctrl.update(state, ref)
            u, d_hat = out.u, out.disturbance_estimate
        else:  # armed, motors idle, on the ground
            u, d_hat = np.zeros(4), np.zeros(4)
        # Eq. (28) acts on the Euler-angle accelerations (eq. (3)); the rigid body
        # needs the body angular acceleration that produces them: W^-1 d_att.
        ang_accel_B = body_rates_from_euler_rates(state.xi[1:], d[1:])
        plant.step(u, Disturbance(accel_z_mps2=d[0], ang_accel_B_radps2=ang_accel_B))
        log.xi[k] = state.xi
        log.xi_sp[k] = xi_sp
        log.xi_ref[k] = ref.xi
        log.u[k] = u
        log.d_hat[k] = d_hat
        log.d_sin[k] = paper_disturbance_deterministic(t)
        if t > T_LAND_S and plant.contacts:
            # Touchdown ends the run: eq. (29) keeps the vehicle tilted by up to
            # 20 deg, so it arrives with metres per second of horizontal speed
            # (the paper's eq. (3)-(4) simulation has no horizontal motion); the
            # plant rightly scores that as a tip-over, which is not what this
            # benchmark measures.
            log.touchdown_t_s = t
            break
        if plant.crash is not None:
            raise RuntimeError(f"{controller_name}: crash at t={t:.2f}s: {plant.crash.reason}")
    n_used = k + 1
    for name in ("t", "xi", "xi_sp", "xi_ref", "u", "d_hat", "d_sin"):
        setattr(log, name, getattr(log, name)[:n_used])
    return log


def lag_s(reference: np.ndarray, response: np.ndarray, max_lag_s: float = 0.5) -> float:
    """Shift (s, >= 0) of ``response`` that best matches ``reference`` (least squares)."""
    max_k = int(max_lag_s * RATE_HZ)
    best_k, best_err = 0, math.inf
    n = len(reference)
    for k in range(0, max_k + 1):
        err = float(np.mean((response[k:] - reference[: n - k]) ** 2))
        if err < best_err:
            best_k, best_err = k, err
    return best_k / RATE_HZ


def metrics(log: Log) -> dict:
    t = log.t
    win = (t >= WINDOW_S[0]) & (t < WINDOW_S[1])
    att_err = np.degrees(log.xi[win, 1:] - log.xi_sp[win, 1:])
    takeoff = (t >= T_TAKEOFF_S) & (t < T_TAKEOFF_S + 5.0)
    landing = t >= T_LAND_S
    alt_delay = max(lag_s(log.xi_ref[takeoff, 0], log.xi[takeoff, 0]),
                    lag_s(log.xi_ref[landing, 0], log.xi[landing, 0]))
    att_delay = max(lag_s(log.xi_sp[win, i], log.xi[win, i]) for i in (1, 2))
    d_sin, d_hat = log.d_sin[win], log.d_hat[win]
    rel_err = float(np.mean(np.abs(d_hat - d_sin)) / np.mean(np.abs(d_sin)))
    rel_err_ch = np.mean(np.abs(d_hat - d_sin), axis=0) / np.mean(np.abs(d_sin), axis=0)
    obs_delay = max(lag_s(d_sin[:, i], d_hat[:, i]) for i in range(4))
    du = np.abs(np.diff(log.u[win], axis=0)).sum(axis=0) / (WINDOW_S[1] - WINDOW_S[0])
    return {
        "altitude_delay_s": alt_delay,
        "attitude_max_error_deg": float(np.max(np.abs(att_err))),
        "attitude_rms_error_deg": float(np.sqrt(np.mean(att_err ** 2))),
        "attitude_delay_s": att_delay,
        "observer_mean_rel_error": rel_err,
        "observer_delay_s": obs_delay,
        "observer_rel_error_per_channel": [float(v) for v in rel_err_ch],
        "control_total_variation": float(du.sum()),
        "control_total_variation_per_channel": [float(v) for v in du],
        "touchdown_t_s": log.touchdown_t_s,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, default=Path("out/dob_paper_sim.json"))
    parser.add_argument("--figures", type=Path, default=None, help="folder for Fig. 6-8 PNGs")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    results, logs = {}, {}
    for name in ("dob", "pid"):
        t0 = time.perf_counter()
        logs[name] = run(name, seed=args.seed)
        results[name] = metrics(logs[name])
        if name == "pid":  # no observer: its d_hat is identically zero
            for key in ("observer_mean_rel_error", "observer_delay_s", "observer_rel_error_per_channel"):
                results[name][key] = None
        results[name]["wall_time_s"] = time.perf_counter() - t0
    results["dob_over_pid_attitude_rms"] = (
        results["dob"]["attitude_rms_error_deg"] / results["pid"]["attitude_rms_error_deg"])
    noise = PaperDisturbanceParams()
    results["scenario"] = {
        "rate_hz": RATE_HZ, "seed": args.seed, "metrics_window_s": list(WINDOW_S),
        "noise_std_z_mps2": noise.noise_std_z_mps2, "noise_std_att_radps2": noise.noise_std_att_radps2,
        "plant": "rover_sim QuadrotorPlant: rigid body + motor lag 0.03 s + per-motor limits",
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(results, indent=2))
    print_table(results)
    if args.figures is not None:
        from figures import paper_figures  # sibling module; matplotlib only when asked

        for path in paper_figures(logs, args.figures):
            print(f"figure: {path}")
    print(f"json: {args.json}")
    return 0


PAPER_GOALS = {
    "altitude_delay_s": ("<", 0.25), "attitude_max_error_deg": ("<", 0.2),
    "attitude_delay_s": ("<", 0.05), "observer_mean_rel_error": ("<", 0.07),
    "observer_delay_s": ("<", 0.1),
}


def print_table(results: dict) -> None:
    keys = ["altitude_delay_s", "attitude_max_error_deg", "attitude_rms_error_deg", "attitude_delay_s",
            "observer_mean_rel_error", "observer_delay_s", "control_total_variation"]
    print(f"| {'metric':<26} | {'paper goal':>10} | {'DOB':>9} | {'PID':>9} |")
    print(f"|{'-' * 28}|{'-' * 12}|{'-' * 11}|{'-' * 11}|")
    for k in keys:
        goal = PAPER_GOALS.get(k)
        goal_s = f"{goal[0]} {goal[1]}" if goal else ""
        cells = [f"{results[c][k]:>9.4f}" if results[c][k] is not None else f"{'n/a':>9}"
                 for c in ("dob", "pid")]
        print(f"| {k:<26} | {goal_s:>10} | {cells[0]} | {cells[1]} |")
    print(f"dob_over_pid_attitude_rms = {results['dob_over_pid_attitude_rms']:.4f}")


if __name__ == "__main__":
    sys.exit(main())
