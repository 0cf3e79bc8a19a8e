"""Compare the planner's paper and improved modes on the kinematic closed loop (no ROS).

    ./dev exec python bench/landing_planner_modes.py [--seeds 20] [--speeds 0 2 5]
        [--noise-m 0.05] [--noise-mps 0.1] [--gps-noise-m 1.0] [--wind 0.0] [--dropout 0.0]

For every mode and rover speed, runs ``--seeds`` landings with a noisy, late
tracker (landing_planner.testing.kinematic_sim) and prints one Markdown table
row: touchdown error to the beacon (mean / max), landings on the 0.95 x 0.75 m
platform, descent entries and altitude-setpoint jumps back up per landing
(the chatter of Section IV-C), and time to touchdown. This measures the
planner's decisions against an idealised controller, not the DOB controller
or the full simulator.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from landing_planner.core.params import PlannerParams
from landing_planner.core.planner import LandingPlanner
from landing_planner.testing.kinematic_sim import SimConfig, run


def row(mode: str, speed: float, args) -> str:
    errors, entries, rises, times, on = [], [], [], [], 0
    for seed in range(args.seeds):
        cfg = SimConfig(rover_speed_mps=speed, noise_std_m=args.noise_m, noise_std_mps=args.noise_mps,
                        gps_noise_std_m=args.gps_noise_m, dropout_probability=args.dropout,
                        wind_accel_W_mps2=(args.wind, 0.0))
        result = run(LandingPlanner(PlannerParams(schedule_mode=mode)), cfg, np.random.default_rng(seed))
        on += result.on_platform
        entries.append(result.descend_entries)
        rises.append(result.setpoint_rises)
        if result.touchdown_error_m is not None:
            errors.append(100.0 * result.touchdown_error_m)
            times.append(result.touchdown_t_s)
    if not errors:
        return (f"| {mode} | {speed:g} | - | - | 0/{args.seeds} | {np.mean(entries):.1f} | "
                f"{np.mean(rises):.1f} | - |")
    return (f"| {mode} | {speed:g} | {np.mean(errors):.1f} | {np.max(errors):.1f} | {on}/{args.seeds} | "
            f"{np.mean(entries):.1f} | {np.mean(rises):.1f} | {np.mean(times):.1f} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.0, 2.0, 5.0])
    parser.add_argument("--noise-m", type=float, default=0.05, help="tracker position noise std (m)")
    parser.add_argument("--noise-mps", type=float, default=0.1, help="tracker velocity noise std (m/s)")
    parser.add_argument("--gps-noise-m", type=float, default=1.0, help="rover GPS noise std (m)")
    parser.add_argument("--dropout", type=float, default=0.0, help="probability a camera frame is missed")
    parser.add_argument("--wind", type=float, default=0.0, help="steady wind acceleration along x (m/s^2)")
    args = parser.parse_args()

    print("| mode | rover speed (m/s) | error mean (cm) | error max (cm) | on platform | "
          "descent entries | setpoint jumps up | touchdown (s) |")
    print("|---|---|---|---|---|---|---|---|")
    t0 = time.monotonic()
    for mode in ("paper", "improved"):
        for speed in args.speeds:
            print(row(mode, speed, args), flush=True)
    print(f"\n{2 * len(args.speeds) * args.seeds} landings in {time.monotonic() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
